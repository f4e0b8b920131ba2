// Frames: Draco .glb frames decode in Draco's own decoder (C++ and the draco_decoder
// CLI) with positions within half a quantisation step, plain .glb frames keep the floats, and
// both kinds pass the Khronos glTF validator with 0 errors.
#include "plateau/protocol/frame.hpp"
#include "support/temp_dir.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/engine/quality.hpp"
#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

namespace {

namespace fs = std::filesystem;
namespace pp = plateau::protocol;
using plateau::test::read_file;
using plateau::test::TempDir;
using plateau::test::write_file;
using nlohmann::json;
using plateau::engine::Mesh;
using plateau::engine::Vec3;

struct Command {
  int code = -1;
  std::string out;
  std::string err;
};

// Runs a shell command with its output captured, so nothing reaches the test's stdout.
Command run(const std::string& command, const TempDir& dir) {
  const fs::path out = dir / "cmd.out";
  const fs::path err = dir / "cmd.err";
  const int status =
      std::system((command + " >'" + out.string() + "' 2>'" + err.string() + "'").c_str());
  Command c;
  c.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  c.out = read_file(out);
  c.err = read_file(err);
  return c;
}

// A catenoid between rings at z = +-0.6 as the engine first builds it: boundary loops (NaN
// curvature there), Poisson-disk vertices, a realistic frame.
Mesh catenoid_mesh(int vertices) {
  return plateau::engine::build_initial_model(plateau::test::catenoid_problem(0.6, vertices)).mesh;
}

// Draco's quantisation grid: (2^bits - 1) steps over the largest extent of the bounding box.
double quantisation_step(const Mesh& mesh, int bits) {
  Vec3 lo = mesh.point(0), hi = mesh.point(0);
  for (int i = 1; i < mesh.num_vertices(); ++i) {
    lo = lo.cwiseMin(mesh.point(i));
    hi = hi.cwiseMax(mesh.point(i));
  }
  return (hi - lo).maxCoeff() / (std::pow(2.0, bits) - 1.0);
}

// For each original vertex, the decoded vertex nearest to it (a uniform grid of cell `cell`;
// Edgebreaker reorders vertices, so order cannot be used). -1 when none lies within `cell`.
std::vector<int> match_vertices(const Mesh& mesh, const std::vector<float>& decoded, double cell) {
  const auto key = [cell](double x, double y, double z) {
    return std::array<long long, 3>{static_cast<long long>(std::floor(x / cell)),
                                    static_cast<long long>(std::floor(y / cell)),
                                    static_cast<long long>(std::floor(z / cell))};
  };
  std::map<std::array<long long, 3>, std::vector<int>> grid;
  const int n = static_cast<int>(decoded.size() / 3);
  for (int j = 0; j < n; ++j) {
    grid[key(decoded[3 * j], decoded[3 * j + 1], decoded[3 * j + 2])].push_back(j);
  }
  std::vector<int> match(static_cast<std::size_t>(mesh.num_vertices()), -1);
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    const Vec3 p = mesh.point(i);
    const auto k = key(p.x(), p.y(), p.z());
    double best = cell;
    for (long long dx = -1; dx <= 1; ++dx) {
      for (long long dy = -1; dy <= 1; ++dy) {
        for (long long dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
          if (it == grid.end()) continue;
          for (int j : it->second) {
            const Vec3 q(decoded[3 * j], decoded[3 * j + 1], decoded[3 * j + 2]);
            const double d = (q - p).norm();
            if (d < best) {
              best = d;
              match[static_cast<std::size_t>(i)] = j;
            }
          }
        }
      }
    }
  }
  return match;
}

// Checks a Draco frame against its mesh: same counts, a one-to-one vertex match with every
// coordinate within half a quantisation step, the same triangles (as rotations of the
// original corner order, so orientation survives), unit normals and finite curvature.
void check_draco_frame(const Mesh& mesh, const pp::DecodedFrame& frame, int position_bits) {
  REQUIRE(frame.draco);
  REQUIRE(frame.positions.size() == static_cast<std::size_t>(3 * mesh.num_vertices()));
  REQUIRE(frame.indices.size() == static_cast<std::size_t>(3 * mesh.num_faces()));
  REQUIRE((frame.normals.empty() || frame.normals.size() == frame.positions.size()));
  REQUIRE(frame.curvature.size() == frame.positions.size() / 3);
  const double half_step = 0.5 * quantisation_step(mesh, position_bits);
  // Float rounding of the input and of the dequantised output adds a few ulps.
  const double tolerance = half_step * (1.0 + 1e-6) + 4.0 * std::numeric_limits<float>::epsilon();
  const std::vector<int> match = match_vertices(mesh, frame.positions, 8.0 * half_step);
  std::vector<int> inverse(match.size(), -1);
  double worst = 0.0;
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    const int j = match[static_cast<std::size_t>(i)];
    REQUIRE(j >= 0);
    REQUIRE(inverse[static_cast<std::size_t>(j)] == -1);  // one to one
    inverse[static_cast<std::size_t>(j)] = i;
    for (int c = 0; c < 3; ++c) {
      worst = std::max(worst, std::abs(frame.positions[3 * j + c] - mesh.x[3 * i + c]));
    }
  }
  CAPTURE(half_step);
  CHECK(worst <= tolerance);

  std::set<std::array<int, 3>> faces;
  const auto canonical = [](std::array<int, 3> f) {
    std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
    return f;
  };
  for (const auto& f : mesh.faces) faces.insert(canonical({f[0], f[1], f[2]}));
  int missing = 0;
  for (std::size_t k = 0; k < frame.indices.size(); k += 3) {
    const std::array<int, 3> f = {inverse[frame.indices[k]], inverse[frame.indices[k + 1]],
                                  inverse[frame.indices[k + 2]]};
    if (faces.count(canonical(f)) == 0) ++missing;
  }
  CHECK(missing == 0);

  for (std::size_t j = 0; j < frame.curvature.size(); ++j) {
    if (!frame.normals.empty()) {
      const Vec3 n(frame.normals[3 * j], frame.normals[3 * j + 1], frame.normals[3 * j + 2]);
      CHECK(std::abs(n.norm() - 1.0) < 1e-3);
    }
    CHECK(std::isfinite(frame.curvature[j]));
  }
}

// The JSON chunk's objects must never be null (tinygltf writes {} as null).
int count_nulls(const json& j) {
  if (j.is_null()) return 1;
  int n = 0;
  if (j.is_structured()) {
    for (const json& e : j) n += count_nulls(e);
  }
  return n;
}

Mesh with_nan(Mesh mesh) {
  mesh.x[4] = std::nan("");
  return mesh;
}

}  // namespace

TEST_CASE("frame: Draco frames decode with positions within half a quantisation step") {
  const std::vector<std::pair<const char*, Mesh>> meshes = {
      {"icosphere", plateau::test::icosphere(3, 2.0)},
      {"catenoid", catenoid_mesh(3000)},
      {"jittered grid", plateau::test::jittered_grid(30, 0.3, 0.2, 5)},
  };
  for (const auto& [name, mesh] : meshes) {
    for (int bits : {14, 11, 8}) {
      CAPTURE(name);
      CAPTURE(bits);
      pp::FrameOptions options;
      options.position_bits = bits;
      options.normals = bits == 11;  // with and without normals
      const std::string glb = pp::encode_mesh_glb(mesh, options, json{{"iteration", 3}});
      check_draco_frame(mesh, pp::decode_frame_glb(glb), bits);
    }
  }
}

TEST_CASE("frame: Draco normals and curvature follow the mesh") {
  // On a sphere of radius 2 with outward normals every normal is radial and H = 1/2.
  const Mesh sphere = plateau::test::icosphere(3, 2.0);
  pp::FrameOptions with_normals;
  with_normals.normals = true;
  const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_mesh_glb(sphere, with_normals));
  REQUIRE(frame.normals.size() == frame.positions.size());
  for (std::size_t j = 0; j < frame.curvature.size(); ++j) {
    const Vec3 p(frame.positions[3 * j], frame.positions[3 * j + 1], frame.positions[3 * j + 2]);
    const Vec3 n(frame.normals[3 * j], frame.normals[3 * j + 1], frame.normals[3 * j + 2]);
    CHECK(n.dot(p.normalized()) > 0.999);
    CHECK(frame.curvature[j] == doctest::Approx(0.5).epsilon(0.03));
  }
}

TEST_CASE("frame: plain .glb frames keep every float and the vertex order") {
  const Mesh mesh = catenoid_mesh(1500);
  pp::FrameOptions options;
  options.format = pp::FrameFormat::Glb;
  options.normals = true;
  const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_mesh_glb(mesh, options));
  CHECK_FALSE(frame.draco);
  REQUIRE(frame.positions.size() == static_cast<std::size_t>(3 * mesh.num_vertices()));
  for (int i = 0; i < 3 * mesh.num_vertices(); ++i) {
    CHECK(frame.positions[static_cast<std::size_t>(i)] == static_cast<float>(mesh.x[i]));
  }
  REQUIRE(frame.indices.size() == static_cast<std::size_t>(3 * mesh.num_faces()));
  for (int f = 0; f < mesh.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      CHECK(frame.indices[static_cast<std::size_t>(3 * f + c)] ==
            static_cast<std::uint32_t>(mesh.faces[static_cast<std::size_t>(f)][c]));
    }
  }
  const std::vector<float> normals = pp::vertex_normals(mesh);
  CHECK(frame.normals == normals);
  CHECK(frame.curvature == pp::frame_curvature(mesh));
}

TEST_CASE("frame: boundary curvature is filled from the neighbours, never NaN") {
  const Mesh mesh = catenoid_mesh(2000);
  const plateau::engine::Topology topo = plateau::engine::build_topology(mesh);
  const std::vector<double> h = plateau::engine::mean_curvature(mesh, topo);
  const std::vector<float> filled = pp::frame_curvature(mesh);
  REQUIRE(filled.size() == h.size());
  int boundary = 0;
  for (std::size_t i = 0; i < h.size(); ++i) {
    CHECK(std::isfinite(filled[i]));
    if (std::isnan(h[i])) {
      ++boundary;
    } else {
      CHECK(filled[i] == static_cast<float>(h[i]));
    }
  }
  CHECK(boundary >= 2 * 20);  // both rings
  // A flat patch: interior H = 0, so its boundary ring must be 0 too, not an arbitrary value.
  const std::vector<float> flat = pp::frame_curvature(plateau::test::hex_patch(4, 0.1));
  for (float x : flat) CHECK(std::abs(x) < 1e-9);
  // A lone triangle has no finite value anywhere: all zero.
  Mesh tri;
  tri.x = Eigen::VectorXd::Zero(9);
  tri.x << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  tri.faces = {{0, 1, 2}};
  CHECK(pp::frame_curvature(tri) == std::vector<float>{0.0f, 0.0f, 0.0f});
}

TEST_CASE("frame: the glTF JSON has extras, named objects, no null and the extension") {
  const Mesh mesh = catenoid_mesh(1000);
  plateau::engine::IterationStatus status;
  status.iteration = 321;
  status.area = 7.5;
  status.volume = std::nan("");  // absent from the written extras
  status.grad_norm = std::numeric_limits<double>::infinity();
  status.vertices = mesh.num_vertices();
  for (pp::FrameFormat format : {pp::FrameFormat::Draco, pp::FrameFormat::Glb}) {
    pp::FrameOptions options;
    options.format = format;
    const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_frame(mesh, status, options));
    CAPTURE(frame.gltf.dump());
    CHECK(count_nulls(frame.gltf) == 0);
    CHECK(frame.extras["iteration"] == 321);
    CHECK(frame.extras["area"] == 7.5);
    CHECK(frame.extras["protocol"] == 1);
    CHECK(frame.extras["vertices"] == mesh.num_vertices());
    CHECK_FALSE(frame.extras.contains("volume"));
    CHECK_FALSE(frame.extras.contains("grad_norm"));
    for (const char* key : {"scenes", "nodes", "meshes", "materials"}) {
      CAPTURE(key);
      REQUIRE(frame.gltf[key].size() == 1);
      CHECK(frame.gltf[key][0].is_object());
      CHECK_FALSE(frame.gltf[key][0].empty());
    }
    const json& prim = frame.gltf["meshes"][0]["primitives"][0];
    CHECK(prim["mode"] == 4);
    CHECK(prim["attributes"].contains("_CURVATURE"));
    const bool draco = format == pp::FrameFormat::Draco;
    CHECK(frame.draco == draco);
    CHECK(frame.gltf.contains("extensionsRequired") == draco);
    if (draco) {
      CHECK(frame.gltf["extensionsUsed"] == json::array({"KHR_draco_mesh_compression"}));
      CHECK(frame.gltf["extensionsRequired"] == json::array({"KHR_draco_mesh_compression"}));
    }
  }
  // Empty extras (and nested empty objects) are left out rather than written as null.
  const pp::DecodedFrame bare =
      pp::decode_frame_glb(pp::encode_mesh_glb(mesh, {}, json{{"nested", json::object()}}));
  CHECK(bare.extras.is_null());
  CHECK(count_nulls(bare.gltf) == 0);
}

TEST_CASE("frame: unusable meshes and options give a clear error") {
  const Mesh sphere = plateau::test::icosphere(1, 1.0);
  CHECK_THROWS_WITH_AS(pp::encode_mesh_glb(Mesh{}, {}),
                       doctest::Contains("empty mesh (0 vertices, 0 faces)"),
                       plateau::engine::InvalidInput);
  Mesh points_only = sphere;
  points_only.faces.clear();
  CHECK_THROWS_WITH_AS(pp::encode_mesh_glb(points_only, {}), doctest::Contains("empty mesh"),
                       plateau::engine::InvalidInput);
  CHECK_THROWS_WITH_AS(pp::encode_mesh_glb(with_nan(sphere), {}),
                       doctest::Contains("vertex 1 has a coordinate"),
                       plateau::engine::InvalidInput);
  Mesh bad_index = sphere;
  bad_index.faces[3][1] = sphere.num_vertices();
  CHECK_THROWS_WITH_AS(pp::encode_mesh_glb(bad_index, {}), doctest::Contains("face 3 refers"),
                       plateau::engine::InvalidInput);
  pp::FrameOptions options;
  options.position_bits = 31;
  CHECK_THROWS_AS(pp::encode_mesh_glb(sphere, options), plateau::engine::InvalidInput);
  options = {};
  options.encoder_speed = 11;
  CHECK_THROWS_AS(pp::encode_mesh_glb(sphere, options), plateau::engine::InvalidInput);
  CHECK_THROWS_AS(pp::decode_frame_glb("glTF"), plateau::engine::InvalidInput);
  CHECK_THROWS_AS(pp::decode_frame_glb(std::string(64, 'x')), plateau::engine::InvalidInput);
}

TEST_CASE("frame: unused and non-manifold vertices keep accessor counts honest") {
  // An unused vertex: dropped from the frame, since Edgebreaker would drop it anyway.
  Mesh mesh = plateau::test::icosphere(2, 1.0);
  mesh.x.conservativeResize(mesh.x.size() + 3);
  mesh.x.tail<3>() = Vec3(5, 5, 5);
  for (pp::FrameFormat format : {pp::FrameFormat::Draco, pp::FrameFormat::Glb}) {
    pp::FrameOptions options;
    options.format = format;
    const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_mesh_glb(mesh, options));
    CHECK(frame.positions.size() == static_cast<std::size_t>(3 * (mesh.num_vertices() - 1)));
  }
  // Three sheets on one edge (a Plateau border): Draco may split vertices, and the accessor
  // counts must equal what it decodes (decode_frame_glb checks that).
  Mesh fins;
  fins.x.resize(15);
  fins.x << 0, 0, 0, 0, 0, 1, 1, 0, 0.5, -0.5, 0.8, 0.5, -0.5, -0.8, 0.5;
  fins.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_mesh_glb(fins, {}));
  CHECK(frame.indices.size() == 9);
  CHECK(frame.positions.size() >= 15);
}

TEST_CASE("frame: coarser quantisation gives smaller frames, and Draco beats plain glb sevenfold at 10k vertices") {
  const Mesh mesh = catenoid_mesh(10000);
  std::size_t previous = std::numeric_limits<std::size_t>::max();
  for (int bits : {16, 14, 11}) {
    pp::FrameOptions options;
    options.position_bits = bits;
    const std::size_t size = pp::encode_mesh_glb(mesh, options).size();
    CAPTURE(bits);
    CHECK(size < previous);
    previous = size;
  }
  pp::FrameOptions draco;
  pp::FrameOptions plain;
  plain.format = pp::FrameFormat::Glb;
  const std::size_t compressed = pp::encode_mesh_glb(mesh, draco).size();
  const std::size_t raw = pp::encode_mesh_glb(mesh, plain).size();
  CAPTURE(compressed);
  CAPTURE(raw);
  // Measured at 10k vertices (bench/results/frame.md) on this initial mesh: 34 KB Draco (11-bit
  // positions, no normals, 8-bit curvature) against 278 KB plain (no normals), 8.2x; 55 KB
  // before normals were left out. Checked with margin: under 40 KB and at least 7x.
  CHECK(compressed < 40 * 1024);
  CHECK(raw > 7 * compressed);
}

TEST_CASE("frame: draco_decoder reads the Draco buffer of a frame") {
  TempDir dir("plateau-frame");
  const Mesh mesh = catenoid_mesh(2000);
  const std::string glb = pp::encode_mesh_glb(mesh, {});
  write_file(dir / "frame.drc", pp::extract_draco_buffer(glb));
  const Command c = run("draco_decoder -i '" + (dir / "frame.drc").string() + "' -o '" +
                            (dir / "frame.obj").string() + "'",
                        dir);
  INFO(c.out);
  INFO(c.err);
  REQUIRE(c.code == 0);
  const Mesh decoded = plateau::engine::read_mesh_file((dir / "frame.obj").string());
  CHECK(decoded.num_vertices() == mesh.num_vertices());
  CHECK(decoded.num_faces() == mesh.num_faces());
  std::vector<float> positions(static_cast<std::size_t>(decoded.x.size()));
  for (Eigen::Index i = 0; i < decoded.x.size(); ++i) {
    positions[static_cast<std::size_t>(i)] = static_cast<float>(decoded.x[i]);
  }
  // The default frame's positions use the mesh's own bits (auto_position_bits).
  const double half_step = 0.5 * quantisation_step(mesh, pp::auto_position_bits(mesh));
  const std::vector<int> match = match_vertices(mesh, positions, 8.0 * half_step);
  double worst = 0.0;
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    const int j = match[static_cast<std::size_t>(i)];
    REQUIRE(j >= 0);
    worst = std::max(worst, (decoded.point(j) - mesh.point(i)).cwiseAbs().maxCoeff());
  }
  // The OBJ writer prints about 6 significant digits: allow that on top of half a step.
  CHECK(worst <= half_step * 1.001 + 1e-5);
}

TEST_CASE("frame: both kinds of frame pass the Khronos glTF validator with 0 errors") {
  TempDir dir("plateau-frame");
  std::vector<std::string> files;
  const std::vector<std::pair<std::string, Mesh>> meshes = {
      {"catenoid", catenoid_mesh(2000)},
      {"sphere", plateau::test::icosphere(3, 1.0)},
      {"big", plateau::test::jittered_grid(300, 0.2, 0.1, 3)},  // 90k vertices: 32-bit indices
  };
  for (const auto& [name, mesh] : meshes) {
    for (pp::FrameFormat format : {pp::FrameFormat::Draco, pp::FrameFormat::Glb}) {
      pp::FrameOptions options;
      options.format = format;
      plateau::engine::IterationStatus status;
      status.iteration = 12;
      status.vertices = mesh.num_vertices();
      const fs::path path = dir / (name + "-" + pp::to_string(format) + ".glb");
      write_file(path, pp::encode_frame(mesh, status, options));
      files.push_back(path.string());
    }
  }
  std::string command = "node '" PLATEAU_SOURCE_DIR "/tests/tools/validate_gltf.mjs'";
  for (const std::string& f : files) command += " '" + f + "'";
  const Command c = run(command, dir);
  INFO(c.out);
  INFO(c.err);
  // 3: web/node_modules is missing (npm ci --prefix web); that is a failure, not a skip.
  REQUIRE_MESSAGE(c.code != 3, "gltf-validator is not installed: run npm ci --prefix web");
  CHECK(c.code == 0);
  std::istringstream lines(c.out);
  std::string line;
  int reports = 0;
  while (std::getline(lines, line)) {
    const json report = json::parse(line);
    CAPTURE(line);
    CHECK(report["errors"] == 0);
    ++reports;
  }
  CHECK(reports == static_cast<int>(files.size()));
}

TEST_CASE("frame: normals are left out unless asked for, in both formats") {
  const Mesh mesh = catenoid_mesh(800);
  for (pp::FrameFormat format : {pp::FrameFormat::Draco, pp::FrameFormat::Glb}) {
    CAPTURE(static_cast<int>(format));
    pp::FrameOptions off;
    off.format = format;
    const std::string without = pp::encode_mesh_glb(mesh, off);
    const pp::DecodedFrame a = pp::decode_frame_glb(without);
    CHECK(a.normals.empty());
    const json& attributes = a.gltf["meshes"][0]["primitives"][0]["attributes"];
    CHECK_FALSE(attributes.contains("NORMAL"));
    CHECK(attributes.contains("POSITION"));
    CHECK(attributes.contains("_CURVATURE"));
    CHECK(a.curvature.size() == a.positions.size() / 3);

    pp::FrameOptions on = off;
    on.normals = true;
    const std::string with = pp::encode_mesh_glb(mesh, on);
    const pp::DecodedFrame b = pp::decode_frame_glb(with);
    REQUIRE(b.normals.size() == b.positions.size());
    CHECK(b.gltf["meshes"][0]["primitives"][0]["attributes"].contains("NORMAL"));
    for (std::size_t j = 0; j < b.normals.size() / 3; ++j) {
      const Vec3 n(b.normals[3 * j], b.normals[3 * j + 1], b.normals[3 * j + 2]);
      CHECK(std::abs(n.norm() - 1.0) < 1e-3);
    }
    CHECK(without.size() < with.size());
  }
}

TEST_CASE("frame: position bits follow the mesh's extent and edge length") {
  // steps = extent / (mean_edge / 16): 2.4 / (0.03 / 16) = 1280, and 2^10 - 1 = 1023 < 1280 <=
  // 2047 = 2^11 - 1, so 11 bits.
  CHECK(pp::auto_position_bits(2.4, 0.03) == 11);
  // 1 / (1 / 16) = 16 steps need 5 bits; 8 is the floor.
  CHECK(pp::auto_position_bits(1.0, 1.0) == 8);
  // 1 / (1e-3 / 16) = 16000 steps: 2^14 - 1 = 16383 >= 16000 > 8191.
  CHECK(pp::auto_position_bits(1.0, 1e-3) == 14);
  CHECK(pp::auto_position_bits(1e9, 1e-9) == 24);  // the ceiling
  CHECK(pp::auto_position_bits(0.0, 1.0) == 8);    // degenerate: the floor
  CHECK(pp::auto_position_bits(1.0, 0.0) == 8);
  // Scaling the mesh changes nothing; refining it adds about a bit per halved edge.
  const Mesh coarse = catenoid_mesh(1000);
  const Mesh fine = catenoid_mesh(16000);
  Mesh scaled = coarse;
  scaled.x *= 1000.0;
  CHECK(pp::auto_position_bits(scaled) == pp::auto_position_bits(coarse));
  CHECK(pp::auto_position_bits(fine) >= pp::auto_position_bits(coarse) + 1);
  // A default frame decodes within half a step of those bits, and that half step is at most
  // 1/32 of the mean edge.
  for (const Mesh* m : {&coarse, &fine}) {
    const int bits = pp::auto_position_bits(*m);
    CAPTURE(bits);
    check_draco_frame(*m, pp::decode_frame_glb(pp::encode_mesh_glb(*m, {})), bits);
    double edges = 0.0;
    for (const auto& f : m->faces) {
      for (int k = 0; k < 3; ++k) edges += (m->point(f[k]) - m->point(f[(k + 1) % 3])).norm();
    }
    const double mean_edge = edges / (3.0 * m->num_faces());
    CHECK(0.5 * quantisation_step(*m, bits) <= mean_edge / 32.0 * (1.0 + 1e-9));
  }
}

TEST_CASE("frame: curvature decodes within half a step of generic_bits over its range") {
  const Mesh mesh = catenoid_mesh(2000);
  const std::vector<float> h = pp::frame_curvature(mesh);
  const auto [lo, hi] = std::minmax_element(h.begin(), h.end());
  const double range = static_cast<double>(*hi) - *lo;
  REQUIRE(range > 0.0);
  double largest = 0.0;
  for (float v : h) largest = std::max(largest, std::abs(static_cast<double>(v)));
  for (int bits : {8, 10}) {
    CAPTURE(bits);
    pp::FrameOptions options;
    options.generic_bits = bits;
    options.position_bits = 14;  // fine positions: the vertex match below is unambiguous
    const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_mesh_glb(mesh, options));
    const double half_pos = 0.5 * quantisation_step(mesh, 14);
    const std::vector<int> match = match_vertices(mesh, frame.positions, 8.0 * half_pos);
    // Draco: (2^bits - 1) steps over [min, max]; rounding to the nearest step errs by at most
    // half a step, plus float rounding of the values.
    const double half_step = 0.5 * range / (std::pow(2.0, bits) - 1.0);
    const double tolerance =
        half_step * (1.0 + 1e-6) + 8.0 * std::numeric_limits<float>::epsilon() * largest;
    double worst = 0.0;
    for (int i = 0; i < mesh.num_vertices(); ++i) {
      const int j = match[static_cast<std::size_t>(i)];
      REQUIRE(j >= 0);
      worst = std::max(worst, std::abs(static_cast<double>(frame.curvature[j]) -
                                       h[static_cast<std::size_t>(i)]));
    }
    CAPTURE(worst);
    CAPTURE(half_step);
    CHECK(worst <= tolerance);
    // And the error is not far below the bound either: the bits are what is used.
    CHECK(worst > 0.25 * half_step);
  }
}

TEST_CASE("frame: a positions-only frame has no attribute but POSITION") {
  const Mesh mesh = catenoid_mesh(500);
  pp::FrameOptions options;
  options.curvature = false;
  const pp::DecodedFrame frame = pp::decode_frame_glb(pp::encode_mesh_glb(mesh, options));
  CHECK(frame.curvature.empty());
  CHECK(frame.normals.empty());
  CHECK(frame.gltf["meshes"][0]["primitives"][0]["attributes"].size() == 1);
  CHECK(frame.positions.size() == static_cast<std::size_t>(3 * mesh.num_vertices()));
}
