// Mesh files (OBJ, OFF, PLY, STL) and the validation of user meshes.
//
// The readers and writers are our own, not OpenMesh's. Checked against OpenMesh 9.0: its OBJ,
// OFF and PLY writers store single-precision coordinates even for a mesh with double points, its
// PLY reader narrows double properties to float, its STL reader drops facets with coincident
// vertices without a word, and its mesh importer duplicates vertices to squeeze in non-manifold
// faces. A user's mesh must arrive exactly as written or be rejected with the line or element at
// fault, and a Plateau-border complex (edges on three faces) must be writable, so none of that
// will do. The formats are small; the parsers below follow the published descriptions (Wavefront
// OBJ, Geomview OFF, Turk's PLY, 3D Systems STL).
#include "plateau/engine/io.hpp"

#include "plateau/engine/errors.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace plateau::engine {
namespace {

// ----------------------------------------------------------------------------------------------
// Small text utilities.

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

// Splits on whitespace into `out` (reused between lines to avoid allocation in the hot loop).
void split(std::string_view s, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && is_space(s[i])) ++i;
    const std::size_t start = i;
    while (i < s.size() && !is_space(s[i])) ++i;
    if (i > start) out.push_back(s.substr(start, i - start));
  }
}

// Removes a '#' comment.
std::string_view strip_comment(std::string_view s) {
  const std::size_t hash = s.find('#');
  return hash == std::string_view::npos ? s : s.substr(0, hash);
}

// from_chars is locale-independent (strtod is not) and exact; it rejects a leading '+'.
bool parse_double(std::string_view s, double& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && end == s.data() + s.size();
}

bool parse_int(std::string_view s, long long& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && end == s.data() + s.size();
}

std::string quoted(std::string_view s) {
  constexpr std::size_t kMax = 40;  // keep messages readable when the token is a whole binary blob
  std::string out = "'";
  out.append(s.substr(0, kMax));
  if (s.size() > kMax) out += "...";
  return out + "'";
}

bool ends_with_backslash(std::string_view s) {
  s = trim(s);
  return !s.empty() && s.back() == '\\';
}

std::string line_prefix(int line) {
  return "line " + std::to_string(line) + ": ";
}

// Iterates over lines ("\n" or "\r\n" terminated), counting them from 1.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}

  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    const std::size_t nl = text_.find('\n', pos_);
    const std::size_t end = nl == std::string_view::npos ? text_.size() : nl;
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = nl == std::string_view::npos ? text_.size() : nl + 1;
    ++number_;
    return true;
  }
  int number() const { return number_; }
  std::size_t position() const { return pos_; }  ///< byte offset just past the last line

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int number_ = 0;
};

// ----------------------------------------------------------------------------------------------
// Collecting a mesh while parsing. Every triangle remembers where it came from so that an index
// checked only at the end (OBJ may refer to vertices defined later) still names its line.

struct Source {
  int line = 0;     ///< 0 for binary data
  int element = 0;  ///< face / facet number in the file, 0-based
};

class MeshBuilder {
 public:
  // `index_base` is added to indices quoted in messages so that they read as the file wrote
  // them (OBJ counts from 1).
  MeshBuilder(const std::string& field, const char* face_word, int index_base)
      : field_(field), face_(face_word), index_base_(index_base) {}

  [[noreturn]] void fail(const Source& src, const std::string& message) const {
    throw InvalidInput(field_, where(src) + message);
  }
  [[noreturn]] void fail_line(int line, const std::string& message) const {
    throw InvalidInput(field_, line_prefix(line) + message);
  }

  void add_vertex(const std::array<double, 3>& p, int line) {
    const int v = num_vertices();
    for (double c : p) {
      if (!std::isfinite(c)) {
        const std::string what = std::isnan(c) ? "NaN" : "infinite";
        throw InvalidInput(field_, (line > 0 ? line_prefix(line) : std::string()) + "vertex " +
                                       std::to_string(v) + ": coordinate is " + what);
      }
    }
    x_.insert(x_.end(), p.begin(), p.end());
  }

  // Fan-triangulates a polygon of 0-based indices (range checked in finish()).
  void add_polygon(const std::vector<long long>& poly, const Source& src) {
    if (poly.size() < 3) {
      fail(src, face_ + " " + std::to_string(src.element) + " has " + std::to_string(poly.size()) +
                    " vertices (at least 3 needed)");
    }
    for (long long i : poly) {
      if (i < 0 || i > std::numeric_limits<int>::max()) {
        fail(src, face_ + " " + std::to_string(src.element) + ": vertex index " +
                      std::to_string(i + index_base_) + " is invalid");
      }
    }
    for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
      faces_.push_back(
          {static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1])});
      sources_.push_back(src);
    }
  }

  int num_vertices() const { return static_cast<int>(x_.size() / 3); }

  // Checks indices against the final vertex count.
  Mesh finish() {
    const int n = num_vertices();
    if (n == 0) throw InvalidInput(field_, "the mesh has no vertices");
    if (faces_.empty()) throw InvalidInput(field_, "the mesh has no faces");
    for (std::size_t f = 0; f < faces_.size(); ++f) {
      for (int v : faces_[f]) {
        if (v >= n) {
          const Source& src = sources_[f];
          fail(src, face_ + " " + std::to_string(src.element) + ": vertex index " +
                        std::to_string(static_cast<long long>(v) + index_base_) +
                        " out of range (mesh has " + std::to_string(n) + " vertices)");
        }
      }
    }
    Mesh mesh;
    mesh.x = Eigen::Map<const Eigen::VectorXd>(x_.data(), static_cast<Eigen::Index>(x_.size()));
    mesh.faces = std::move(faces_);
    return mesh;
  }

 private:
  std::string where(const Source& src) const {
    return src.line > 0 ? line_prefix(src.line) : std::string();
  }

  const std::string& field_;
  std::string face_;
  int index_base_;
  std::vector<double> x_;
  std::vector<Face> faces_;
  std::vector<Source> sources_;
};

// ----------------------------------------------------------------------------------------------
// OBJ: "v x y z [w | r g b]" and "f i[/t][/n] ..." (1-based, negative = relative); everything
// else (normals, texture coordinates, groups, materials, lines) carries nothing we use.

Mesh parse_obj(std::string_view text, const std::string& field) {
  MeshBuilder builder(field, "face", 1);
  Lines lines(text);
  std::string_view raw;
  std::string joined;  // a logical line continued with '\' over several physical lines
  std::vector<std::string_view> tok;
  std::vector<long long> poly;
  int face_number = 0;
  while (lines.next(raw)) {
    const int line = lines.number();
    std::string_view s = strip_comment(raw);
    if (ends_with_backslash(s)) {
      joined.clear();
      while (true) {
        const std::string_view part = trim(s);
        if (!ends_with_backslash(part)) {
          joined.append(part);
          break;
        }
        joined.append(part.substr(0, part.size() - 1)).push_back(' ');
        if (!lines.next(raw)) break;
        s = strip_comment(raw);
      }
      s = joined;
    }
    split(s, tok);
    if (tok.empty()) continue;
    if (tok[0] == "v") {
      if (tok.size() < 4) {
        builder.fail_line(
            line, "vertex " + std::to_string(builder.num_vertices()) + ": expected 3 coordinates");
      }
      std::array<double, 3> p;
      for (int k = 0; k < 3; ++k) {
        if (!parse_double(tok[1 + k], p[k])) {
          builder.fail_line(line, "vertex " + std::to_string(builder.num_vertices()) +
                                      ": cannot parse coordinate " + quoted(tok[1 + k]));
        }
      }
      builder.add_vertex(p, line);
    } else if (tok[0] == "f" || tok[0] == "fo") {
      poly.clear();
      for (std::size_t k = 1; k < tok.size(); ++k) {
        const std::string_view index_text = tok[k].substr(0, tok[k].find('/'));
        long long i = 0;
        if (!parse_int(index_text, i)) {
          builder.fail_line(line, "cannot parse face index " + quoted(tok[k]));
        }
        if (i == 0) builder.fail_line(line, "face index 0 is invalid (OBJ indices start at 1)");
        if (i < 0) {
          // Relative to the vertices defined so far.
          const long long resolved = builder.num_vertices() + i;
          if (resolved < 0) {
            builder.fail_line(line, "relative face index " + std::to_string(i) +
                                        " refers to no vertex (only " +
                                        std::to_string(builder.num_vertices()) + " so far)");
          }
          poly.push_back(resolved);
        } else {
          poly.push_back(i - 1);
        }
      }
      builder.add_polygon(poly, {line, face_number++});
    }
  }
  return builder.finish();
}

// ----------------------------------------------------------------------------------------------
// OFF: "[ST][C][N]OFF", then "nv nf ne", nv vertex lines "x y z [extra]", nf face lines
// "k i1 .. ik [colour]" (0-based). Line-based because colour components make token counts
// ambiguous; '#' starts a comment.

Mesh parse_off(std::string_view text, const std::string& field) {
  MeshBuilder builder(field, "face", 0);
  Lines lines(text);
  std::string_view raw;
  std::vector<std::string_view> tok;

  // Next line with content, split into tok; false at the end of the text.
  auto next_content = [&]() {
    while (lines.next(raw)) {
      split(strip_comment(raw), tok);
      if (!tok.empty()) return true;
    }
    return false;
  };

  if (!next_content()) throw InvalidInput(field, "empty OFF data");
  std::size_t first_count = 0;  // index in tok of the vertex count
  const std::string key(tok[0]);
  if (key.size() >= 3 && key.compare(key.size() - 3, 3, "OFF") == 0) {
    const std::string prefix = key.substr(0, key.size() - 3);
    if (prefix.find_first_of("4n") != std::string::npos) {
      builder.fail_line(lines.number(),
                        quoted(key) +
                            ": homogeneous (4OFF) and n-dimensional (nOFF) files are "
                            "not supported");
    }
    if (prefix.find_first_not_of("STCN") != std::string::npos) {
      builder.fail_line(lines.number(), "unknown OFF header keyword " + quoted(key));
    }
    if (tok.size() > 1 && tok[1] == "BINARY") {
      builder.fail_line(lines.number(), "binary OFF is not supported");
    }
    if (tok.size() > 1) {
      first_count = 1;  // "OFF nv nf ne" on one line
    } else if (!next_content()) {
      throw InvalidInput(field, "OFF data ends before the vertex and face counts");
    }
  }
  // The keyword is optional in Geomview's OFF; the counts then come first.
  const int count_line = lines.number();
  long long nv = 0, nf = 0;
  if (tok.size() < first_count + 2 || !parse_int(tok[first_count], nv) ||
      !parse_int(tok[first_count + 1], nf) || nv < 0 || nf < 0) {
    builder.fail_line(count_line, "expected the vertex and face counts 'nv nf ne'");
  }
  if (nv > std::numeric_limits<int>::max() / 3 || nf > std::numeric_limits<int>::max() / 3) {
    builder.fail_line(count_line, "vertex or face count too large");
  }

  for (long long v = 0; v < nv; ++v) {
    if (!next_content()) {
      throw InvalidInput(field, "OFF data ends after " + std::to_string(v) + " of " +
                                    std::to_string(nv) + " vertices");
    }
    if (tok.size() < 3) {
      builder.fail_line(lines.number(), "vertex " + std::to_string(v) + ": expected 3 coordinates");
    }
    std::array<double, 3> p;
    for (int k = 0; k < 3; ++k) {
      if (!parse_double(tok[k], p[k])) {
        builder.fail_line(lines.number(), "vertex " + std::to_string(v) +
                                              ": cannot parse coordinate " + quoted(tok[k]));
      }
    }
    builder.add_vertex(p, lines.number());
  }
  std::vector<long long> poly;
  for (long long f = 0; f < nf; ++f) {
    if (!next_content()) {
      throw InvalidInput(field, "OFF data ends after " + std::to_string(f) + " of " +
                                    std::to_string(nf) + " faces");
    }
    const int line = lines.number();
    long long k = 0;
    if (!parse_int(tok[0], k) || k < 0) {
      builder.fail_line(
          line, "face " + std::to_string(f) + ": cannot parse vertex count " + quoted(tok[0]));
    }
    if (static_cast<long long>(tok.size()) < k + 1) {
      builder.fail_line(line, "face " + std::to_string(f) + ": expected " + std::to_string(k) +
                                  " vertex indices");
    }
    poly.resize(static_cast<std::size_t>(k));
    for (long long j = 0; j < k; ++j) {
      if (!parse_int(tok[1 + j], poly[j])) {
        builder.fail_line(line, "face " + std::to_string(f) + ": cannot parse vertex index " +
                                    quoted(tok[1 + j]));
      }
    }
    builder.add_polygon(poly, {line, static_cast<int>(f)});
  }
  return builder.finish();
}

// ----------------------------------------------------------------------------------------------
// PLY: an ASCII header of elements and properties, then ASCII or binary (either byte order)
// data. We take x, y, z of "vertex" and the index list of "face"; other elements and properties
// are read past.

enum class PlyType { Int8, Uint8, Int16, Uint16, Int32, Uint32, Float32, Float64 };

std::optional<PlyType> ply_type(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::Int8;
  if (name == "uchar" || name == "uint8") return PlyType::Uint8;
  if (name == "short" || name == "int16") return PlyType::Int16;
  if (name == "ushort" || name == "uint16") return PlyType::Uint16;
  if (name == "int" || name == "int32") return PlyType::Int32;
  if (name == "uint" || name == "uint32") return PlyType::Uint32;
  if (name == "float" || name == "float32") return PlyType::Float32;
  if (name == "double" || name == "float64") return PlyType::Float64;
  return std::nullopt;
}

int ply_size(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::Uint8:
      return 1;
    case PlyType::Int16:
    case PlyType::Uint16:
      return 2;
    case PlyType::Int32:
    case PlyType::Uint32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 0;
}

bool ply_integral(PlyType t) {
  return t != PlyType::Float32 && t != PlyType::Float64;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;
  bool list = false;
  PlyType count_type = PlyType::Uint8;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyEncoding { Ascii, BinaryLittle, BinaryBig };

// Reads the values of the data section one at a time, as doubles (exact for every PLY type).
class PlyData {
 public:
  PlyData(std::string_view data, PlyEncoding encoding, int first_line)
      : data_(data), encoding_(encoding), lines_(data), line_(first_line - 1) {}

  // False at the end of the data or when an ASCII token is no number of type t.
  bool read(PlyType t, double& v) {
    if (encoding_ == PlyEncoding::Ascii) return read_ascii(t, v);
    const int size = ply_size(t);
    if (pos_ + size > data_.size()) {
      exhausted_ = true;
      return false;
    }
    // Assemble the bytes in the file's order so the host's byte order does not matter.
    std::uint64_t bits = 0;
    for (int i = 0; i < size; ++i) {
      const auto byte = static_cast<std::uint64_t>(static_cast<unsigned char>(data_[pos_ + i]));
      const int shift = encoding_ == PlyEncoding::BinaryLittle ? 8 * i : 8 * (size - 1 - i);
      bits |= byte << shift;
    }
    pos_ += size;
    v = decode(t, bits);
    return true;
  }
  bool ascii() const { return encoding_ == PlyEncoding::Ascii; }
  bool exhausted() const { return exhausted_; }  ///< the last read failed for lack of data
  int line() const { return line_; }
  std::string_view last_token() const { return last_token_; }

 private:
  static double decode(PlyType t, std::uint64_t bits) {
    switch (t) {
      case PlyType::Int8:
        return static_cast<std::int8_t>(bits);
      case PlyType::Uint8:
        return static_cast<std::uint8_t>(bits);
      case PlyType::Int16:
        return static_cast<std::int16_t>(bits);
      case PlyType::Uint16:
        return static_cast<std::uint16_t>(bits);
      case PlyType::Int32:
        return static_cast<std::int32_t>(bits);
      case PlyType::Uint32:
        return static_cast<std::uint32_t>(bits);
      case PlyType::Float32: {
        const auto b32 = static_cast<std::uint32_t>(bits);
        float f;
        std::memcpy(&f, &b32, sizeof f);
        return f;
      }
      case PlyType::Float64: {
        double d;
        std::memcpy(&d, &bits, sizeof d);
        return d;
      }
    }
    return 0.0;
  }

  bool read_ascii(PlyType t, double& v) {
    while (next_token_ >= tokens_.size()) {
      std::string_view raw;
      if (!lines_.next(raw)) {
        exhausted_ = true;
        return false;
      }
      ++line_;
      split(raw, tokens_);
      next_token_ = 0;
    }
    const std::string_view token = tokens_[next_token_++];
    last_token_ = token;
    if (ply_integral(t)) {
      long long i = 0;
      if (!parse_int(token, i)) return false;
      v = static_cast<double>(i);
      return true;
    }
    return parse_double(token, v);
  }

  std::string_view data_;
  PlyEncoding encoding_;
  std::size_t pos_ = 0;
  Lines lines_;
  std::vector<std::string_view> tokens_;
  std::size_t next_token_ = 0;
  int line_;
  std::string_view last_token_;  // into data_, for error messages
  bool exhausted_ = false;
};

Mesh parse_ply(std::string_view data, const std::string& field) {
  MeshBuilder builder(field, "face", 0);
  Lines lines(data);
  std::string_view raw;
  std::vector<std::string_view> tok;
  if (!lines.next(raw) || trim(raw) != "ply") {
    throw InvalidInput(field, "line 1: not a PLY file (expected 'ply')");
  }
  std::optional<PlyEncoding> encoding;
  std::vector<PlyElement> elements;
  bool header_done = false;
  while (!header_done && lines.next(raw)) {
    const int line = lines.number();
    split(raw, tok);
    if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "format") {
      if (tok.size() < 2) builder.fail_line(line, "format line names no format");
      if (tok[1] == "ascii") {
        encoding = PlyEncoding::Ascii;
      } else if (tok[1] == "binary_little_endian") {
        encoding = PlyEncoding::BinaryLittle;
      } else if (tok[1] == "binary_big_endian") {
        encoding = PlyEncoding::BinaryBig;
      } else {
        builder.fail_line(line, "unknown PLY format " + quoted(tok[1]));
      }
    } else if (tok[0] == "element") {
      long long count = 0;
      if (tok.size() != 3 || !parse_int(tok[2], count) || count < 0) {
        builder.fail_line(line, "expected 'element <name> <count>'");
      }
      elements.push_back({std::string(tok[1]), count, {}});
    } else if (tok[0] == "property") {
      if (elements.empty()) builder.fail_line(line, "property before any element");
      PlyProperty prop;
      if (tok.size() == 5 && tok[1] == "list") {
        const auto count_type = ply_type(tok[2]);
        const auto type = ply_type(tok[3]);
        if (!count_type || !type || !ply_integral(*count_type)) {
          builder.fail_line(
              line, "unknown or unusable list types " + quoted(tok[2]) + " " + quoted(tok[3]));
        }
        prop = {std::string(tok[4]), *type, true, *count_type};
      } else if (tok.size() == 3) {
        const auto type = ply_type(tok[1]);
        if (!type) builder.fail_line(line, "unknown property type " + quoted(tok[1]));
        prop = {std::string(tok[2]), *type, false, PlyType::Uint8};
      } else {
        builder.fail_line(line,
                          "expected 'property <type> <name>' or "
                          "'property list <count type> <type> <name>'");
      }
      elements.back().properties.push_back(std::move(prop));
    } else if (tok[0] == "end_header") {
      header_done = true;
    } else {
      builder.fail_line(line, "unexpected header line " + quoted(trim(raw)));
    }
  }
  if (!header_done) throw InvalidInput(field, "PLY header has no 'end_header'");
  if (!encoding) throw InvalidInput(field, "PLY header has no 'format' line");

  PlyData values(data.substr(lines.position()), *encoding, lines.number() + 1);
  std::vector<long long> poly;
  for (const PlyElement& element : elements) {
    const bool is_vertex = element.name == "vertex";
    const bool is_face = element.name == "face";
    std::array<int, 3> xyz = {-1, -1, -1};
    int index_list = -1;
    for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
      const PlyProperty& prop = element.properties[p];
      if (is_vertex && !prop.list) {
        if (prop.name == "x") xyz[0] = p;
        if (prop.name == "y") xyz[1] = p;
        if (prop.name == "z") xyz[2] = p;
      }
      if (is_face && prop.list && (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
        index_list = p;
      }
    }
    if (is_vertex && std::find(xyz.begin(), xyz.end(), -1) != xyz.end()) {
      throw InvalidInput(field, "PLY element 'vertex' lacks an x, y or z property");
    }
    if (is_face && index_list < 0) {
      throw InvalidInput(field, "PLY element 'face' has no list property 'vertex_indices'");
    }
    // An element without properties holds no data, however large its count.
    const long long instances = element.properties.empty() ? 0 : element.count;
    for (long long i = 0; i < instances; ++i) {
      auto fail = [&](const std::string& message) {
        builder.fail({values.ascii() ? values.line() : 0, static_cast<int>(i)},
                     element.name + " " + std::to_string(i) + ": " + message);
      };
      auto read = [&](PlyType t, double& v) {
        if (values.read(t, v)) return;
        if (values.exhausted()) fail("data ends early");
        fail("cannot parse " + quoted(values.last_token()));
      };
      std::array<double, 3> p = {0.0, 0.0, 0.0};
      int start_line = 0;
      for (int q = 0; q < static_cast<int>(element.properties.size()); ++q) {
        const PlyProperty& prop = element.properties[q];
        double v = 0.0;
        if (!prop.list) {
          read(prop.type, v);
          if (q == 0) start_line = values.line();
          for (int k = 0; k < 3; ++k)
            if (is_vertex && q == xyz[k]) p[k] = v;
          continue;
        }
        double count = 0.0;
        read(prop.count_type, count);
        if (q == 0) start_line = values.line();
        if (count < 0) fail("negative list length");
        if (count > static_cast<double>(data.size())) fail("list length exceeds the data");
        const bool keep = is_face && q == index_list;
        if (keep) poly.resize(static_cast<std::size_t>(count));
        for (long long j = 0; j < static_cast<long long>(count); ++j) {
          read(prop.type, v);
          if (keep) {
            // Also catches NaN, and keeps the cast below defined.
            if (!(v == std::floor(v) && v >= 0.0 && v <= std::numeric_limits<int>::max())) {
              fail("vertex index " + quoted(std::to_string(v)) + " is invalid");
            }
            poly[j] = static_cast<long long>(v);
          }
        }
      }
      if (is_vertex) builder.add_vertex(p, values.ascii() ? start_line : 0);
      if (is_face)
        builder.add_polygon(poly, {values.ascii() ? start_line : 0, static_cast<int>(i)});
    }
  }
  return builder.finish();
}

// ----------------------------------------------------------------------------------------------
// STL: a list of facets, each three corner points; binary (80-byte header, uint32 count, 50
// bytes per facet) or ASCII ("facet ... vertex x y z ... endfacet"). Corners with identical
// coordinates become one vertex; facets are kept even when degenerate so validation names them.

class StlMerger {
 public:
  explicit StlMerger(MeshBuilder& builder) : builder_(builder) {}

  // Index of the vertex at p, added on first sight. p must be finite.
  long long vertex(std::array<double, 3> p, int line) {
    for (double& c : p) c += 0.0;  // -0.0 -> +0.0, so equal points hash equally
    const auto [it, inserted] = index_.try_emplace(p, builder_.num_vertices());
    if (inserted) builder_.add_vertex(p, line);
    return it->second;
  }

 private:
  struct Hash {
    std::size_t operator()(const std::array<double, 3>& p) const {
      std::uint64_t h = 1469598103934665603ull;
      for (double c : p) {
        std::uint64_t bits;
        std::memcpy(&bits, &c, sizeof bits);
        h = (h ^ bits) * 1099511628211ull;
        h ^= h >> 29;
      }
      return static_cast<std::size_t>(h);
    }
  };
  MeshBuilder& builder_;
  std::unordered_map<std::array<double, 3>, int, Hash> index_;
};

std::uint32_t read_le32(const char* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<std::uint32_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

float read_le_float(const char* p) {
  const std::uint32_t bits = read_le32(p);
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

Mesh parse_stl_binary(std::string_view data, std::uint32_t count, const std::string& field) {
  MeshBuilder builder(field, "facet", 0);
  StlMerger merger(builder);
  std::vector<long long> tri(3);
  for (std::uint32_t f = 0; f < count; ++f) {
    const char* rec = data.data() + 84 + 50 * static_cast<std::size_t>(f);
    for (int c = 0; c < 3; ++c) {
      std::array<double, 3> p;
      for (int k = 0; k < 3; ++k) p[k] = read_le_float(rec + 12 + 12 * c + 4 * k);
      if (!std::isfinite(p[0] + p[1] + p[2])) {
        builder.fail({}, "facet " + std::to_string(f) + ": corner " + std::to_string(c) +
                             ": coordinate is not finite");
      }
      tri[c] = merger.vertex(p, 0);
    }
    builder.add_polygon(tri, {0, static_cast<int>(f)});
  }
  return builder.finish();
}

Mesh parse_stl_ascii(std::string_view text, const std::string& field) {
  MeshBuilder builder(field, "facet", 0);
  StlMerger merger(builder);
  Lines lines(text);
  std::string_view raw;
  std::vector<std::string_view> tok;
  std::vector<long long> corners;
  bool in_facet = false;
  int facet = 0, facet_line = 0;
  while (lines.next(raw)) {
    const int line = lines.number();
    split(raw, tok);
    if (tok.empty()) continue;
    if (tok[0] == "facet") {
      if (in_facet) builder.fail_line(line, "facet " + std::to_string(facet) + " has no endfacet");
      in_facet = true;
      facet_line = line;
      corners.clear();
    } else if (tok[0] == "vertex") {
      if (!in_facet) builder.fail_line(line, "vertex outside a facet");
      std::array<double, 3> p;
      if (tok.size() != 4) builder.fail_line(line, "expected 'vertex x y z'");
      for (int k = 0; k < 3; ++k) {
        if (!parse_double(tok[1 + k], p[k])) {
          builder.fail_line(line, "facet " + std::to_string(facet) + ": cannot parse coordinate " +
                                      quoted(tok[1 + k]));
        }
      }
      if (!std::isfinite(p[0] + p[1] + p[2])) {
        builder.fail_line(line, "facet " + std::to_string(facet) + ": coordinate is not finite");
      }
      corners.push_back(merger.vertex(p, line));
    } else if (tok[0] == "endfacet") {
      if (!in_facet) builder.fail_line(line, "endfacet without facet");
      if (corners.size() != 3) {
        builder.fail_line(facet_line, "facet " + std::to_string(facet) + " has " +
                                          std::to_string(corners.size()) +
                                          " vertices (STL facets are triangles)");
      }
      builder.add_polygon(corners, {facet_line, facet});
      in_facet = false;
      ++facet;
    } else if (tok[0] != "solid" && tok[0] != "endsolid" && tok[0] != "outer" &&
               tok[0] != "endloop") {
      builder.fail_line(line, "unexpected STL keyword " + quoted(tok[0]));
    }
  }
  if (in_facet) throw InvalidInput(field, "STL data ends inside facet " + std::to_string(facet));
  return builder.finish();
}

Mesh parse_stl(std::string_view data, const std::string& field) {
  // Many binary files also begin with "solid", so the size decides first.
  if (data.size() >= 84) {
    const std::uint32_t count = read_le32(data.data() + 80);
    if (84 + 50 * static_cast<std::uint64_t>(count) == data.size()) {
      return parse_stl_binary(data, count, field);
    }
  }
  if (trim(data.substr(0, 64)).substr(0, 5) == "solid") return parse_stl_ascii(data, field);
  if (data.size() >= 84) {
    throw InvalidInput(
        field, "binary STL header announces " + std::to_string(read_le32(data.data() + 80)) +
                   " facets but the data holds " + std::to_string(data.size()) + " bytes");
  }
  throw InvalidInput(field, "not an STL file (no 'solid' keyword and too short for binary STL)");
}

// ----------------------------------------------------------------------------------------------
// Writers. Text coordinates use the shortest decimal form that reads back to the same double.

void append_number(std::string& out, double v) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, ec == std::errc() ? end : buf);
}

void append_number(std::string& out, long long v) {
  char buf[24];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, ec == std::errc() ? end : buf);
}

void append_point(std::string& out, const Mesh& mesh, int v) {
  for (int k = 0; k < 3; ++k) {
    if (k > 0) out.push_back(' ');
    append_number(out, mesh.x[3 * v + k]);
  }
  out.push_back('\n');
}

void append_face(std::string& out, const Face& f, int base) {
  for (int k = 0; k < 3; ++k) {
    out.push_back(' ');
    append_number(out, static_cast<long long>(f[k]) + base);
  }
  out.push_back('\n');
}

void append_le32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}

void append_le_float(std::string& out, double v) {
  const float f = static_cast<float>(v);
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  append_le32(out, bits);
}

// A writer must not read positions out of range, whatever the caller hands it.
void check_writable(const Mesh& mesh) {
  if (mesh.x.size() % 3 != 0) {
    throw InvalidInput("mesh", "position array length " + std::to_string(mesh.x.size()) +
                                   " is not a multiple of 3");
  }
  const int n = mesh.num_vertices();
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int v : mesh.faces[f])
      if (v < 0 || v >= n) {
        throw InvalidInput("mesh", "face " + std::to_string(f) + ": vertex index " +
                                       std::to_string(v) + " out of range (mesh has " +
                                       std::to_string(n) + " vertices)");
      }
}

std::string write_obj(const Mesh& mesh) {
  std::string out = "# Plateau mesh: " + std::to_string(mesh.num_vertices()) + " vertices, " +
                    std::to_string(mesh.num_faces()) + " faces\n";
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    out += "v ";
    append_point(out, mesh, v);
  }
  for (const Face& f : mesh.faces) {
    out += 'f';
    append_face(out, f, 1);
  }
  return out;
}

std::string write_off(const Mesh& mesh) {
  std::string out = "OFF\n" + std::to_string(mesh.num_vertices()) + " " +
                    std::to_string(mesh.num_faces()) + " 0\n";
  for (int v = 0; v < mesh.num_vertices(); ++v) append_point(out, mesh, v);
  for (const Face& f : mesh.faces) {
    out += '3';
    append_face(out, f, 0);
  }
  return out;
}

std::string write_ply(const Mesh& mesh) {
  std::string out = "ply\nformat ascii 1.0\ncomment Plateau mesh\nelement vertex " +
                    std::to_string(mesh.num_vertices()) +
                    "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
                    std::to_string(mesh.num_faces()) +
                    "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int v = 0; v < mesh.num_vertices(); ++v) append_point(out, mesh, v);
  for (const Face& f : mesh.faces) {
    out += '3';
    append_face(out, f, 0);
  }
  return out;
}

std::string write_stl(const Mesh& mesh) {
  // The header must not start with "solid", or readers that sniff take it for ASCII.
  std::string out = "binary STL written by Plateau";
  out.resize(80, ' ');
  append_le32(out, static_cast<std::uint32_t>(mesh.num_faces()));
  out.reserve(out.size() + 50 * static_cast<std::size_t>(mesh.num_faces()));
  for (const Face& f : mesh.faces) {
    const Vec3 a = mesh.point(f[0]), b = mesh.point(f[1]), c = mesh.point(f[2]);
    const Vec3 cross = (b - a).cross(c - a);
    const double len = cross.norm();
    const Vec3 normal = len > 0.0 ? Vec3(cross / len) : Vec3::Zero();
    for (int k = 0; k < 3; ++k) append_le_float(out, normal[k]);
    for (const Vec3& p : {a, b, c})
      for (int k = 0; k < 3; ++k) append_le_float(out, p[k]);
    out.append(2, '\0');  // attribute byte count
  }
  return out;
}

// ----------------------------------------------------------------------------------------------
// Validation helpers.

std::string edge_name(int a, int b) {
  return "edge (" + std::to_string(a) + ", " + std::to_string(b) + ")";
}

// True if the face runs a -> b (rather than b -> a).
bool runs_forward(const Face& f, int a, int b) {
  for (int k = 0; k < 3; ++k)
    if (f[k] == a && f[(k + 1) % 3] == b) return true;
  return false;
}

int find_root(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

}  // namespace

MeshFormat parse_mesh_format(const std::string& name, const std::string& field) {
  const std::string n = lower(name);
  if (n == "obj") return MeshFormat::Obj;
  if (n == "off") return MeshFormat::Off;
  if (n == "ply") return MeshFormat::Ply;
  if (n == "stl") return MeshFormat::Stl;
  throw InvalidInput(field,
                     "unknown mesh format " + quoted(name) + " (expected obj, off, ply or stl)");
}

MeshFormat mesh_format_from_path(const std::string& path, const std::string& field) {
  const std::size_t slash = path.find_last_of("/\\");
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash) ||
      dot + 1 == path.size()) {
    throw InvalidInput(field, "file name " + quoted(path) +
                                  " has no extension (expected .obj, .off, .ply or .stl)");
  }
  const std::string ext = lower(path.substr(dot + 1));
  if (ext == "obj") return MeshFormat::Obj;
  if (ext == "off") return MeshFormat::Off;
  if (ext == "ply") return MeshFormat::Ply;
  if (ext == "stl") return MeshFormat::Stl;
  throw InvalidInput(field, "unknown mesh file extension " + quoted("." + ext) +
                                " (expected .obj, .off, .ply or .stl)");
}

Mesh read_mesh_string(const std::string& data, MeshFormat format, const std::string& field) {
  switch (format) {
    case MeshFormat::Obj:
      return parse_obj(data, field);
    case MeshFormat::Off:
      return parse_off(data, field);
    case MeshFormat::Ply:
      return parse_ply(data, field);
    case MeshFormat::Stl:
      return parse_stl(data, field);
  }
  throw InvalidInput(field, "unknown mesh format");
}

Mesh read_mesh_file(const std::string& path) {
  const MeshFormat format = mesh_format_from_path(path, path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InvalidInput(path, std::string("cannot open file: ") + std::strerror(errno));
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InvalidInput(path, std::string("cannot read file: ") + std::strerror(errno));
  return read_mesh_string(data, format, path);
}

std::string write_mesh_string(const Mesh& mesh, MeshFormat format) {
  check_writable(mesh);
  switch (format) {
    case MeshFormat::Obj:
      return write_obj(mesh);
    case MeshFormat::Off:
      return write_off(mesh);
    case MeshFormat::Ply:
      return write_ply(mesh);
    case MeshFormat::Stl:
      return write_stl(mesh);
  }
  throw Error("unknown mesh format");
}

void write_mesh_file(const Mesh& mesh, const std::string& path) {
  const std::string data = write_mesh_string(mesh, mesh_format_from_path(path, path));
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error("cannot write mesh file " + quoted(path) + ": " + std::strerror(errno));
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
  out.close();
  if (!out) throw Error("cannot write mesh file " + quoted(path) + ": " + std::strerror(errno));
}

void validate_surface_mesh(const Mesh& mesh, const std::string& field) {
  auto fail = [&](const std::string& message) { throw InvalidInput(field, message); };
  if (mesh.x.size() % 3 != 0) {
    fail("position array length " + std::to_string(mesh.x.size()) + " is not a multiple of 3");
  }
  const int n = mesh.num_vertices();
  const int m = mesh.num_faces();
  if (n == 0) fail("the mesh has no vertices");
  if (m == 0) fail("the mesh has no faces");
  for (int v = 0; v < n; ++v)
    for (int k = 0; k < 3; ++k) {
      const double c = mesh.x[3 * v + k];
      if (std::isnan(c)) fail("vertex " + std::to_string(v) + ": coordinate is NaN");
      if (std::isinf(c)) fail("vertex " + std::to_string(v) + ": coordinate is infinite");
    }

  std::vector<char> used(n, 0);
  for (int f = 0; f < m; ++f) {
    const Face& t = mesh.faces[f];
    for (int v : t) {
      if (v < 0 || v >= n) {
        fail("face " + std::to_string(f) + ": vertex index " + std::to_string(v) +
             " out of range (mesh has " + std::to_string(n) + " vertices)");
      }
      used[v] = 1;
    }
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) {
      fail("face " + std::to_string(f) + ": repeated vertex (" + std::to_string(t[0]) + ", " +
           std::to_string(t[1]) + ", " + std::to_string(t[2]) + ")");
    }
  }
  for (int v = 0; v < n; ++v)
    if (!used[v]) fail("vertex " + std::to_string(v) + ": used by no face");

  // Two faces on the same three vertices pass every edge and fan test when their orientations
  // are opposite (a flat pillow), so they are looked for directly.
  std::vector<std::pair<Face, int>> sorted(m);
  for (int f = 0; f < m; ++f) {
    Face t = mesh.faces[f];
    std::sort(t.begin(), t.end());
    sorted[f] = {t, f};
  }
  std::sort(sorted.begin(), sorted.end());
  for (int i = 1; i < m; ++i) {
    if (sorted[i].first == sorted[i - 1].first) {
      fail("face " + std::to_string(sorted[i].second) + ": same vertices as face " +
           std::to_string(sorted[i - 1].second) + " (duplicate face)");
    }
  }

  for (int f = 0; f < m; ++f) {
    const Face& t = mesh.faces[f];
    const Vec3 a = mesh.point(t[0]), b = mesh.point(t[1]), c = mesh.point(t[2]);
    const double longest2 =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    // Relative to the longest edge so the test does not depend on the mesh's units: 2A/l^2 is
    // about the smallest angle, and 1e-12 rad is rounding noise, not a thin triangle.
    if (!((b - a).cross(c - a).norm() > 1e-12 * longest2)) {
      fail("face " + std::to_string(f) + ": zero area (collinear or coincident vertices)");
    }
  }

  const Topology topo = build_topology(mesh);
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) > 2) {
      fail(edge_name(topo.edges[e][0], topo.edges[e][1]) + ": shared by " +
           std::to_string(topo.edge_valence(e)) + " faces (non-manifold)");
    }
  }

  // With every edge on at most two faces, a vertex is manifold when its faces form one chain
  // (open at a boundary) linked through the edges at the vertex.
  std::vector<int> parent;
  std::vector<std::pair<int, int>> spokes;  // (other vertex, local face) for the vertex's edges
  for (int v = 0; v < n; ++v) {
    const int begin = topo.vertex_face_offsets[v], end = topo.vertex_face_offsets[v + 1];
    const int deg = end - begin;
    parent.resize(deg);
    std::iota(parent.begin(), parent.end(), 0);
    spokes.clear();
    for (int i = 0; i < deg; ++i) {
      const auto [f, corner] = topo.vertex_face_list[begin + i];
      spokes.emplace_back(mesh.faces[f][(corner + 1) % 3], i);
      spokes.emplace_back(mesh.faces[f][(corner + 2) % 3], i);
    }
    std::sort(spokes.begin(), spokes.end());
    for (std::size_t s = 1; s < spokes.size(); ++s) {
      if (spokes[s].first == spokes[s - 1].first) {
        parent[find_root(parent, spokes[s].second)] = find_root(parent, spokes[s - 1].second);
      }
    }
    int fans = 0;
    for (int i = 0; i < deg; ++i) fans += find_root(parent, i) == i;
    if (fans > 1) {
      fail("vertex " + std::to_string(v) + ": faces do not form a single fan (non-manifold " +
           "vertex, " + std::to_string(fans) + " fans)");
    }
  }

  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) != 2) continue;
    const int f0 = topo.edge_face_list[topo.edge_face_offsets[e]];
    const int f1 = topo.edge_face_list[topo.edge_face_offsets[e] + 1];
    const auto [a, b] = topo.edges[e];
    if (runs_forward(mesh.faces[f0], a, b) == runs_forward(mesh.faces[f1], a, b)) {
      fail("face " + std::to_string(std::max(f0, f1)) +
           ": orientation disagrees with its neighbour face " + std::to_string(std::min(f0, f1)) +
           " across " + edge_name(a, b));
    }
  }
}

}  // namespace plateau::engine
