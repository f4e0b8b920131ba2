// Tests for mesh files and user-mesh validation (engine/src/io.cpp).
#include "plateau/engine/io.hpp"

#include "plateau/engine/errors.hpp"
#include "support/temp_dir.hpp"

#include <doctest/doctest.h>

// OpenMesh serves as the independent implementation of the formats: files we write must read
// back in OpenMesh, and files OpenMesh writes must read back here.
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace plateau::engine;
namespace fs = std::filesystem;
using plateau::test::TempDir;

struct OmTraits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<OmTraits>;

const std::string kField = "/initial/data";

Mesh make_mesh(const std::vector<double>& x, std::vector<Face> faces) {
  Mesh mesh;
  mesh.x = Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
  mesh.faces = std::move(faces);
  return mesh;
}

// A closed octahedron, faces counter-clockwise seen from outside, with coordinates that no short
// decimal represents, so a writer that drops digits is caught.
Mesh octahedron() {
  const double a = std::sqrt(2.0), b = M_PI / 3.0, c = 1.0 / 7.0, d = 1e-9 / 3.0;
  return make_mesh(
      {a, d, 0, -a, 0, d, d, b, 0, 0, -b, -d, 0, d, c, -d, 0, -c},
      {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}});
}

// Three sheets meeting along the edge (0, 1): a Plateau border, legal in the engine.
Mesh plateau_border() {
  return make_mesh({0, 0, 0, 0, 0, 1, 1, 0, 0.5, -0.5, 0.8, 0.5, -0.5, -0.8, 0.5},
                   {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}});
}

double max_abs_diff(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  REQUIRE(a.size() == b.size());
  return a.size() == 0 ? 0.0 : (a - b).cwiseAbs().maxCoeff();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// The InvalidInput that f throws; fails the test when f throws nothing or something else.
template <class F>
InvalidInput expect_invalid(F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e;
  } catch (const std::exception& e) {
    FAIL("expected InvalidInput, got: " << e.what());
  }
  FAIL("expected InvalidInput, nothing was thrown");
  return InvalidInput("", "");
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// The point as STL stores it. Through a volatile float: GCC 12.2 at -O2 (SLP vectorisation) was
// seen to drop the double -> float -> double round trip of the first two coordinates of a plain
// loop here, so the expectation silently kept full precision.
Vec3 float_rounded(const Vec3& p) {
  Vec3 r;
  for (int k = 0; k < 3; ++k) {
    volatile float f = static_cast<float>(p[k]);
    r[k] = f;
  }
  return r;
}

}  // namespace

TEST_CASE("io: format names and extensions") {
  CHECK(parse_mesh_format("OBJ", "/f") == MeshFormat::Obj);
  CHECK(parse_mesh_format("off", "/f") == MeshFormat::Off);
  CHECK(parse_mesh_format("Ply", "/f") == MeshFormat::Ply);
  CHECK(parse_mesh_format("stl", "/f") == MeshFormat::Stl);
  CHECK(mesh_format_from_path("/a.b/c/mesh.OBJ", "/f") == MeshFormat::Obj);
  CHECK(mesh_format_from_path("x.stl", "/f") == MeshFormat::Stl);
  const InvalidInput bad_name =
      expect_invalid([] { parse_mesh_format("gltf", "/initial/format"); });
  CHECK(bad_name.field() == "/initial/format");
  CHECK(contains(bad_name.what(), "'gltf'"));
  const InvalidInput bad_ext = expect_invalid([] { mesh_format_from_path("mesh.xyz", "/path"); });
  CHECK(bad_ext.field() == "/path");
  CHECK(contains(bad_ext.what(), "'.xyz'"));
  CHECK(expect_invalid([] { mesh_format_from_path("dir.obj/mesh", "/p"); }).field() == "/p");
}

TEST_CASE("io: OBJ, OFF and PLY files round-trip every double exactly") {
  const Mesh mesh = octahedron();
  TempDir dir("plateau-io");
  for (const char* name : {"m.obj", "m.off", "m.ply"}) {
    CAPTURE(name);
    const std::string path = (dir / name).string();
    write_mesh_file(mesh, path);
    const Mesh back = read_mesh_file(path);
    REQUIRE(back.num_vertices() == mesh.num_vertices());
    REQUIRE(back.num_faces() == mesh.num_faces());
    CHECK(back.faces == mesh.faces);
    // Shortest round-trip decimals: not within 1e-12 but bit for bit.
    CHECK(max_abs_diff(back.x, mesh.x) == 0.0);
    validate_surface_mesh(back, name);
  }
}

TEST_CASE("io: a binary STL file round-trips in float precision with shared vertices merged") {
  const Mesh mesh = octahedron();
  TempDir dir("plateau-io");
  const std::string path = (dir / "m.stl").string();
  write_mesh_file(mesh, path);
  CHECK(fs::file_size(path) == 84u + 50u * 8u);
  const Mesh back = read_mesh_file(path);
  // STL stores each facet's corners separately; equal corners must become one vertex again.
  REQUIRE(back.num_vertices() == mesh.num_vertices());
  REQUIRE(back.num_faces() == mesh.num_faces());
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) {
      CAPTURE(f);
      CAPTURE(c);
      const Vec3 expected = float_rounded(mesh.point(mesh.faces[f][c]));
      CHECK(back.point(back.faces[f][c]) == expected);
    }
  validate_surface_mesh(back, "stl");
}

TEST_CASE("io: write_mesh_string and read_mesh_string agree for every format") {
  const Mesh mesh = octahedron();
  for (MeshFormat format : {MeshFormat::Obj, MeshFormat::Off, MeshFormat::Ply, MeshFormat::Stl}) {
    CAPTURE(static_cast<int>(format));
    const Mesh back = read_mesh_string(write_mesh_string(mesh, format), format, kField);
    REQUIRE(back.num_vertices() == mesh.num_vertices());
    REQUIRE(back.num_faces() == mesh.num_faces());
    if (format != MeshFormat::Stl) {
      CHECK(back.faces == mesh.faces);
      CHECK(max_abs_diff(back.x, mesh.x) == 0.0);
      continue;
    }
    // STL numbers merged vertices by first appearance: compare the corners.
    for (int f = 0; f < mesh.num_faces(); ++f)
      for (int c = 0; c < 3; ++c)
        CHECK(back.point(back.faces[f][c]) == float_rounded(mesh.point(mesh.faces[f][c])));
  }
}

TEST_CASE("io: non-manifold complexes are written and read back unaltered") {
  // OpenMesh would drop or re-wire the third sheet; the engine must keep it.
  const Mesh mesh = plateau_border();
  for (MeshFormat format : {MeshFormat::Obj, MeshFormat::Off, MeshFormat::Ply, MeshFormat::Stl}) {
    CAPTURE(static_cast<int>(format));
    const Mesh back = read_mesh_string(write_mesh_string(mesh, format), format, kField);
    CHECK(back.num_vertices() == 5);
    CHECK(back.faces == mesh.faces);
  }
}

TEST_CASE("io: read_mesh_string parses hand-written OBJ") {
  const std::string obj =
      "# a unit square as a quad and a triangle\n"
      "mtllib none.mtl\n"
      "o square\n"
      "v 0 0 0\n"
      "v 1.0 0 0 1.0\n"           // with the optional w
      "v +1 1e0 0 0.5 0.5 0.5\n"  // with a vertex colour
      "v 0 \\\n"
      "  1 0\n"  // continued line
      "vt 0 0\nvn 0 0 1\n"
      "g part\ns off\nusemtl none\n"
      "f 1/1/1 2/1/1 3/1/1 4/1/1\n"  // a quad: two triangles
      "f -4//1 -2//1 -1//1   # relative indices\n"
      "l 1 2\n";
  const Mesh mesh = read_mesh_string(obj, MeshFormat::Obj, kField);
  REQUIRE(mesh.num_vertices() == 4);
  CHECK(mesh.point(3) == Vec3(0, 1, 0));
  CHECK(mesh.point(2) == Vec3(1, 1, 0));
  REQUIRE(mesh.num_faces() == 3);
  CHECK(mesh.faces[0] == Face{0, 1, 2});
  CHECK(mesh.faces[1] == Face{0, 2, 3});
  CHECK(mesh.faces[2] == Face{0, 2, 3});
}

TEST_CASE("io: read_mesh_string parses hand-written OFF") {
  const std::string off =
      "OFF # header\n"
      "# counts on their own line, after a comment\n"
      "5 2 0\n"
      "0 0 0\n"
      "1 0 0\n"
      "\n"
      "1 1 0\n"
      "0 1 0\n"
      "0.5 0.5 1\n"
      "4 0 1 2 3 255 0 0\n"  // a quad with a colour
      "3 0 1 4\n";
  const Mesh mesh = read_mesh_string(off, MeshFormat::Off, kField);
  REQUIRE(mesh.num_vertices() == 5);
  REQUIRE(mesh.num_faces() == 3);
  CHECK(mesh.faces[0] == Face{0, 1, 2});
  CHECK(mesh.faces[1] == Face{0, 2, 3});
  CHECK(mesh.faces[2] == Face{0, 1, 4});
  CHECK(mesh.point(4) == Vec3(0.5, 0.5, 1));

  // Counts on the keyword line, and a coloured-vertex variant.
  const Mesh coff =
      read_mesh_string("COFF 3 1 0\n0 0 0 1 0 0 1\n1 0 0 0 1 0 1\n0 1 0 0 0 1 1\n3 0 1 2\n",
                       MeshFormat::Off, kField);
  CHECK(coff.num_vertices() == 3);
  CHECK(coff.faces == std::vector<Face>{{0, 1, 2}});
}

TEST_CASE("io: read_mesh_string parses hand-written ASCII PLY") {
  const std::string ply =
      "ply\r\n"
      "format ascii 1.0\r\n"
      "comment extra properties and elements are read past\r\n"
      "element vertex 4\r\n"
      "property float x\r\n"
      "property float y\r\n"
      "property double z\r\n"
      "property uchar red\r\n"
      "element face 1\r\n"
      "property uchar flags\r\n"
      "property list uchar int vertex_index\r\n"
      "element edge 1\r\n"
      "property int vertex1\r\n"
      "property int vertex2\r\n"
      "end_header\r\n"
      "0 0 0 255\r\n"
      "1 0 0 255\r\n"
      "1 1 0.1234567890123456789 255\r\n"
      "0 1 0 255\r\n"
      "7 4 0 1 2 3\r\n"
      "0 1\r\n";
  const Mesh mesh = read_mesh_string(ply, MeshFormat::Ply, kField);
  REQUIRE(mesh.num_vertices() == 4);
  CHECK(mesh.faces == std::vector<Face>{{0, 1, 2}, {0, 2, 3}});
  CHECK(mesh.x[8] == 0.1234567890123456789);
}

TEST_CASE("io: binary PLY in either byte order keeps double coordinates") {
  const Mesh mesh = octahedron();
  for (bool big_endian : {false, true}) {
    CAPTURE(big_endian);
    std::string data = "ply\nformat ";
    data += big_endian ? "binary_big_endian" : "binary_little_endian";
    data +=
        " 1.0\nelement vertex 6\nproperty double x\nproperty double y\nproperty double z\n"
        "element face 8\nproperty list uchar uint vertex_indices\nend_header\n";
    auto put = [&](std::uint64_t bits, int size) {
      for (int i = 0; i < size; ++i) {
        const int shift = big_endian ? 8 * (size - 1 - i) : 8 * i;
        data.push_back(static_cast<char>((bits >> shift) & 0xffu));
      }
    };
    for (Eigen::Index i = 0; i < mesh.x.size(); ++i) {
      std::uint64_t bits;
      const double v = mesh.x[i];
      std::memcpy(&bits, &v, sizeof bits);
      put(bits, 8);
    }
    for (const Face& f : mesh.faces) {
      put(3, 1);
      for (int v : f) put(static_cast<std::uint64_t>(v), 4);
    }
    const Mesh back = read_mesh_string(data, MeshFormat::Ply, kField);
    CHECK(back.faces == mesh.faces);
    CHECK(max_abs_diff(back.x, mesh.x) == 0.0);

    const InvalidInput truncated = expect_invalid(
        [&] { read_mesh_string(data.substr(0, data.size() - 3), MeshFormat::Ply, kField); });
    CHECK(contains(truncated.what(), "face 7: data ends early"));
  }
}

TEST_CASE("io: ASCII STL corners with equal coordinates become one vertex") {
  const std::string stl =
      "solid square\n"
      "  facet normal 0 0 1\n    outer loop\n"
      "      vertex 0 0 0\n      vertex 1 0 0\n      vertex 1 1 0\n"
      "    endloop\n  endfacet\n"
      "  facet normal 0 0 1\n    outer loop\n"
      "      vertex -0 0 0\n      vertex 1 1 0\n      vertex 0 1 0\n"  // -0 equals 0
      "    endloop\n  endfacet\n"
      "endsolid square\n";
  const Mesh mesh = read_mesh_string(stl, MeshFormat::Stl, kField);
  CHECK(mesh.num_vertices() == 4);
  CHECK(mesh.faces == std::vector<Face>{{0, 1, 2}, {0, 2, 3}});
  validate_surface_mesh(mesh, kField);
}

TEST_CASE("io: files written by OpenMesh are read") {
  OmMesh om;
  std::vector<OmMesh::VertexHandle> vh;
  const Mesh ref = octahedron();
  for (int v = 0; v < ref.num_vertices(); ++v) {
    const Vec3 p = ref.point(v);
    vh.push_back(om.add_vertex(OmMesh::Point(p.x(), p.y(), p.z())));
  }
  for (const Face& f : ref.faces) om.add_face(vh[f[0]], vh[f[1]], vh[f[2]]);
  omlog().disable();  // OpenMesh's writers announce every file on it
  TempDir dir("plateau-io");
  struct Case {
    const char* name;
    OpenMesh::IO::Options options;
  };
  for (const Case& c :
       {Case{"om.obj", {}}, Case{"om.off", {}}, Case{"om.ply", {}}, Case{"om_ascii.stl", {}},
        Case{"om_binary.stl", OpenMesh::IO::Options::Binary},
        Case{"om_binary.ply", OpenMesh::IO::Options::Binary}}) {
    CAPTURE(c.name);
    const std::string path = (dir / c.name).string();
    REQUIRE(OpenMesh::IO::write_mesh(om, path, c.options, 17));
    const Mesh back = read_mesh_file(path);
    REQUIRE(back.num_vertices() == ref.num_vertices());
    REQUIRE(back.num_faces() == ref.num_faces());
    // OpenMesh writes single precision (ASCII STL: 10 digits) and may start STL facets at another
    // corner, which renumbers the merged vertices: compare positions as a set.
    for (int v = 0; v < back.num_vertices(); ++v) {
      double nearest = std::numeric_limits<double>::infinity();
      for (int w = 0; w < ref.num_vertices(); ++w)
        nearest = std::min(nearest, (back.point(v) - ref.point(w)).norm());
      CHECK(nearest <= 1e-7);
    }
    validate_surface_mesh(back, c.name);
  }
  omlog().enable();
}

TEST_CASE("io: files written by Plateau are read by OpenMesh") {
  const Mesh mesh = octahedron();
  TempDir dir("plateau-io");
  for (const char* name : {"p.obj", "p.off", "p.ply", "p.stl"}) {
    CAPTURE(name);
    const std::string path = (dir / name).string();
    write_mesh_file(mesh, path);
    OmMesh om;
    OpenMesh::IO::Options options;
    REQUIRE(OpenMesh::IO::read_mesh(om, path, options));
    REQUIRE(om.n_vertices() == static_cast<std::size_t>(mesh.num_vertices()));
    REQUIRE(om.n_faces() == static_cast<std::size_t>(mesh.num_faces()));
    // OpenMesh renumbers STL vertices and may start a face at another corner, but keeps the
    // face order and the orientation: compare corner positions up to a cyclic shift.
    int f = 0;
    for (const auto fh : om.faces()) {
      std::vector<Vec3> corners;
      for (const auto v : om.fv_range(fh)) {
        const auto p = om.point(v);
        corners.emplace_back(p[0], p[1], p[2]);
      }
      REQUIRE(corners.size() == 3u);
      bool matched = false;
      for (int shift = 0; shift < 3; ++shift) {
        bool all = true;
        for (int c = 0; c < 3; ++c)
          all = all && (corners[(c + shift) % 3] - mesh.point(mesh.faces[f][c])).norm() <= 1e-6;
        matched = matched || all;
      }
      CHECK_MESSAGE(matched, "face " << f);
      ++f;
    }
  }
}

TEST_CASE("io: unreadable data gives InvalidInput naming the line or element") {
  struct Case {
    MeshFormat format;
    std::string data;
    std::string expected;  // part of the message
  };
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  const std::string ply_head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::vector<Case> cases = {
      {MeshFormat::Obj, tri + "f 1 2 40\n",
       "line 4: face 0: vertex index 40 out of range (mesh has 3 vertices)"},
      {MeshFormat::Obj, "v 0 0 0\nv 1 x 0\n", "line 2: vertex 1: cannot parse coordinate 'x'"},
      {MeshFormat::Obj, "v 0 0 0\nv 1 0 0\nv 0 nan 0\n", "line 3: vertex 2: coordinate is NaN"},
      {MeshFormat::Obj, "v 0 0 0\nv 1 0 inf\n", "line 2: vertex 1: coordinate is infinite"},
      {MeshFormat::Obj, "v 0 0\n", "line 1: vertex 0: expected 3 coordinates"},
      {MeshFormat::Obj, tri + "f 1 2\n", "line 4: face 0 has 2 vertices (at least 3 needed)"},
      {MeshFormat::Obj, tri + "f 1 0 2\n", "line 4: face index 0 is invalid"},
      {MeshFormat::Obj, tri + "f 1 2 -4\n", "line 4: relative face index -4 refers to no vertex"},
      {MeshFormat::Obj, tri + "f 1 2 c\n", "line 4: cannot parse face index 'c'"},
      {MeshFormat::Obj, tri + "# no faces\n", "the mesh has no faces"},
      {MeshFormat::Obj, "", "the mesh has no vertices"},
      {MeshFormat::Off, "", "empty OFF data"},
      {MeshFormat::Off, "OFF\n3 x 0\n", "line 2: expected the vertex and face counts"},
      {MeshFormat::Off, "OFF\n3 1 0\n0 0 0\n1 0 0\n", "OFF data ends after 2 of 3 vertices"},
      {MeshFormat::Off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n", "OFF data ends after 0 of 1 faces"},
      {MeshFormat::Off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n",
       "line 6: face 0: vertex index 9 out of range (mesh has 3 vertices)"},
      {MeshFormat::Off, "OFF\n3 1 0\n0 0 0\n1 0 -nan\n0 1 0\n3 0 1 2\n",
       "line 4: vertex 1: coordinate is NaN"},
      {MeshFormat::Off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n",
       "line 6: face 0: expected 4 vertex indices"},
      {MeshFormat::Off, "OFF BINARY\n", "line 1: binary OFF is not supported"},
      {MeshFormat::Off, "4OFF\n", "line 1: '4OFF': homogeneous"},
      {MeshFormat::Ply, "off\n", "line 1: not a PLY file"},
      {MeshFormat::Ply, "ply\nformat ascii 1.0\nelement vertex 3\n", "no 'end_header'"},
      {MeshFormat::Ply, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float128 x\n",
       "line 4: unknown property type 'float128'"},
      {MeshFormat::Ply, ply_head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
       "line 13: face 0: vertex index 3 out of range (mesh has 3 vertices)"},
      {MeshFormat::Ply, ply_head + "0 0 0\n1 0 0\n0 1 nan\n3 0 1 2\n",
       "line 12: vertex 2: coordinate is NaN"},
      {MeshFormat::Ply, ply_head + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "face 0: data ends early"},
      {MeshFormat::Ply, ply_head + "0 0 0\n1 0 0\n0 y 0\n3 0 1 2\n",
       "line 12: vertex 2: cannot parse 'y'"},
      {MeshFormat::Stl,
       "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
       "vertex 1 1 0\nendloop\nendfacet\nendsolid s\n",
       "line 2: facet 0 has 4 vertices (STL facets are triangles)"},
      {MeshFormat::Stl, "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 inf\n",
       "line 5: facet 0: coordinate is not finite"},
      {MeshFormat::Stl, "solid s\nendsolid s\n", "the mesh has no vertices"},
      {MeshFormat::Stl, "garbage", "not an STL file"},
      {MeshFormat::Stl, std::string(80, 'x') + std::string("\x05\0\0\0", 4) + "short",
       "binary STL header announces 5 facets but the data holds 89 bytes"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.data);
    const InvalidInput e = expect_invalid([&] { read_mesh_string(c.data, c.format, kField); });
    CHECK(e.field() == kField);
    CHECK_MESSAGE(contains(e.what(), c.expected), "message: " << e.what());
  }

  // Binary STL with a NaN corner names the facet: vertex 5 first appears in facet 4, corner 2.
  Mesh mesh = octahedron();
  mesh.x[3 * 5 + 2] = std::numeric_limits<double>::quiet_NaN();
  const InvalidInput nan_stl = expect_invalid(
      [&] { read_mesh_string(write_mesh_string(mesh, MeshFormat::Stl), MeshFormat::Stl, kField); });
  CHECK(contains(nan_stl.what(), "facet 4: corner 2: coordinate is not finite"));
}

TEST_CASE("io: read_mesh_file names the path for a missing or bad file") {
  TempDir dir("plateau-io");
  const std::string missing = (dir / "missing.obj").string();
  const InvalidInput e = expect_invalid([&] { read_mesh_file(missing); });
  CHECK(e.field() == missing);
  CHECK(contains(e.what(), "cannot open file"));

  const std::string bad = (dir / "bad.off").string();
  write_text(bad, "OFF\n1 1 0\n0 0 0\n3 0 0 5\n");
  const InvalidInput e2 = expect_invalid([&] { read_mesh_file(bad); });
  CHECK(e2.field() == bad);
  CHECK(contains(e2.what(), "line 4: face 0: vertex index 5 out of range"));

  CHECK_THROWS_AS(write_mesh_file(octahedron(), (dir / "no/such/dir/m.obj").string()), Error);
}

TEST_CASE("io: written text is what the formats prescribe") {
  const Mesh tri = make_mesh({0, 0, 0, 1, 0, 0, 0, 0.1, 0}, {{0, 1, 2}});
  CHECK(write_mesh_string(tri, MeshFormat::Obj) ==
        "# Plateau mesh: 3 vertices, 1 faces\nv 0 0 0\nv 1 0 0\nv 0 0.1 0\nf 1 2 3\n");
  CHECK(write_mesh_string(tri, MeshFormat::Off) == "OFF\n3 1 0\n0 0 0\n1 0 0\n0 0.1 0\n3 0 1 2\n");
  const std::string ply = write_mesh_string(tri, MeshFormat::Ply);
  CHECK(contains(ply, "property double x\n"));
  CHECK(contains(ply, "end_header\n0 0 0\n1 0 0\n0 0.1 0\n3 0 1 2\n"));
  const std::string stl = write_mesh_string(tri, MeshFormat::Stl);
  REQUIRE(stl.size() == 134u);
  CHECK(stl.compare(0, 5, "solid") != 0);  // or sniffing readers take it for ASCII
  float normal_z;
  std::memcpy(&normal_z, stl.data() + 84 + 8, 4);
  CHECK(normal_z == 1.0f);

  Mesh broken = tri;
  broken.faces[0][2] = 3;
  CHECK_THROWS_AS(write_mesh_string(broken, MeshFormat::Stl), InvalidInput);
}

TEST_CASE("io: validate_surface_mesh accepts closed and open oriented surfaces") {
  validate_surface_mesh(octahedron(), kField);
  // A square fan around a centre vertex: a disk with one boundary loop.
  validate_surface_mesh(make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1, 0},
                                  {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}}),
                        kField);
  // Two separate components are fine.
  Mesh two = octahedron();
  const int n = two.num_vertices();
  two.x.conservativeResize(2 * two.x.size());
  two.x.tail(3 * n) = two.x.head(3 * n).array() + 10.0;
  for (int f = 0; f < 8; ++f) {
    const Face t = two.faces[f];
    two.faces.push_back({t[0] + n, t[1] + n, t[2] + n});
  }
  validate_surface_mesh(two, kField);
}

TEST_CASE("io: validate_surface_mesh names the element at fault") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    Mesh mesh;
    std::string expected;
  };
  std::vector<Case> cases;
  {
    Mesh m = octahedron();
    m.x[3 * 3 + 1] = nan;
    cases.push_back({m, "vertex 3: coordinate is NaN"});
    m.x[3 * 3 + 1] = -inf;
    cases.push_back({m, "vertex 3: coordinate is infinite"});
  }
  {
    Mesh m = octahedron();
    m.faces[4][1] = 6;
    cases.push_back({m, "face 4: vertex index 6 out of range (mesh has 6 vertices)"});
    m.faces[4][1] = -1;
    cases.push_back({m, "face 4: vertex index -1 out of range"});
  }
  {
    Mesh m = octahedron();
    m.faces[2] = {1, 3, 1};
    cases.push_back({m, "face 2: repeated vertex (1, 3, 1)"});
  }
  {
    // Vertex 4 moved onto the segment between 0 and 2: face 0 becomes collinear.
    Mesh m = octahedron();
    m.set_point(4, 0.5 * (m.point(0) + m.point(2)));
    cases.push_back({m, "face 0: zero area"});
    m.set_point(4, m.point(0));  // coincident with a distinct vertex
    cases.push_back({m, "face 0: zero area"});
  }
  {
    Mesh m = octahedron();
    m.faces.push_back({4, 2, 0});  // face 0 turned over: a zero-volume pillow glued to it
    cases.push_back({m, "face 8: same vertices as face 0 (duplicate face)"});
  }
  cases.push_back({plateau_border(), "edge (0, 1): shared by 3 faces (non-manifold)"});
  {
    // Two triangles touching only at vertex 0 (a bow tie).
    const Mesh m =
        make_mesh({0, 0, 0, 1, 0, 0, 1, 1, 0, -1, 0, 0, -1, -1, 0}, {{0, 1, 2}, {0, 3, 4}});
    cases.push_back({m, "vertex 0: faces do not form a single fan (non-manifold vertex"});
  }
  {
    Mesh m = octahedron();
    std::swap(m.faces[6][0], m.faces[6][1]);  // (1, 3, 5) instead of (3, 1, 5)
    cases.push_back({m, "face 6: orientation disagrees with its neighbour face"});
  }
  {
    // A Moebius-like seam: the last face of a fan turned over.
    const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, -1, 0, 0}, {{0, 1, 2}, {0, 3, 2}});
    cases.push_back(
        {m, "face 1: orientation disagrees with its neighbour face 0 across edge (0, 2)"});
  }
  {
    Mesh m = octahedron();
    m.x.conservativeResize(m.x.size() + 3);
    m.x.tail(3) << 5, 5, 5;
    cases.push_back({m, "vertex 6: used by no face"});
  }
  cases.push_back({Mesh{}, "the mesh has no vertices"});
  cases.push_back({make_mesh({0, 0, 0}, {}), "the mesh has no faces"});
  {
    Mesh m = octahedron();
    m.x.conservativeResize(m.x.size() + 1);
    m.x.tail(1) << 1;
    cases.push_back({m, "position array length 19 is not a multiple of 3"});
  }
  for (const Case& c : cases) {
    CAPTURE(c.expected);
    const InvalidInput e = expect_invalid([&] { validate_surface_mesh(c.mesh, "/initial/mesh"); });
    CHECK(e.field() == "/initial/mesh");
    CHECK_MESSAGE(contains(e.what(), c.expected), "message: " << e.what());
  }
}

TEST_CASE("io: a non-manifold user file reads unaltered and validation rejects it") {
  // Regression for OpenMesh's importer, which silently duplicates vertices to add such faces.
  const std::string obj =
      "v 0 0 0\nv 0 0 1\nv 1 0 0.5\nv -0.5 0.8 0.5\nv -0.5 -0.8 0.5\n"
      "f 1 2 3\nf 1 2 4\nf 1 2 5\n";
  const Mesh mesh = read_mesh_string(obj, MeshFormat::Obj, kField);
  CHECK(mesh.num_vertices() == 5);
  CHECK(mesh.num_faces() == 3);
  const InvalidInput e = expect_invalid([&] { validate_surface_mesh(mesh, kField); });
  CHECK(contains(e.what(), "edge (0, 1): shared by 3 faces (non-manifold)"));
}

TEST_CASE("io: corrupted data gives InvalidInput or a mesh, never a crash") {
  // Seeded byte flips, insertions and truncations of valid data in every format; with the
  // sanitizer build this also catches out-of-bounds reads in the parsers.
  const Mesh mesh = octahedron();
  const char alphabet[] = "0123456789 -+.eE\n#/fvFACETNOnan\xff";
  std::uint64_t state = 12345;
  auto next = [&state]() {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<std::size_t>(state >> 33);
  };
  for (MeshFormat format : {MeshFormat::Obj, MeshFormat::Off, MeshFormat::Ply, MeshFormat::Stl}) {
    const std::string valid = write_mesh_string(mesh, format);
    for (int trial = 0; trial < 300; ++trial) {
      CAPTURE(static_cast<int>(format));
      CAPTURE(trial);
      std::string data = valid;
      const int edits = 1 + static_cast<int>(next() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = next() % data.size();
        switch (next() % 3) {
          case 0:
            data[at] = alphabet[next() % (sizeof alphabet - 1)];
            break;
          case 1:
            data.insert(at, 1, alphabet[next() % (sizeof alphabet - 1)]);
            break;
          default:
            data.resize(std::max<std::size_t>(1, at));
        }
      }
      try {
        const Mesh back = read_mesh_string(data, format, kField);
        CHECK(back.num_faces() > 0);
        CHECK(back.x.allFinite());
        for (const Face& f : back.faces)
          for (int v : f) CHECK((v >= 0 && v < back.num_vertices()));
      } catch (const InvalidInput& e) {
        CHECK(e.field() == kField);
      }
    }
  }
}
