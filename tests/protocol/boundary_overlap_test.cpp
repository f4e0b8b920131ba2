// Boundaries that coincide, touch or cross are refused at parse time with the pointer of the
// later one (protocol/src/boundary_overlap.cpp): closest approach below 1e-4 of the shorter
// curve's length. Problems whose curves are merely close, the examples, the Moebius band's double
// loop (one boundary) and cable loops (pieces meeting end to end) still parse. End to end: the
// CLI exits 2 and POST /api/v1/jobs answers 400 with the pointer.
#include "plateau/protocol/messages.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "server/server_harness.hpp"
#include "support/temp_dir.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace protocol = plateau::protocol;
constexpr double kPi = 3.14159265358979323846;

json ring(double z, double radius = 1.0, json normal = {0, 0, 1}, json center = nullptr) {
  return {{"type", "circle"},
          {"center", center.is_null() ? json{0, 0, z} : center},
          {"normal", normal},
          {"radius", radius}};
}

json two_rings(const json& a, const json& b) {
  return {{"boundaries", {a, b}}, {"initial", {{"type", "tube"}}}, {"vertices", 200}};
}

// The ProblemError of parsing `doc`; fails the test when it parses.
protocol::ProblemError refusal(const json& doc) {
  try {
    protocol::parse_problem(doc);
  } catch (const protocol::ProblemError& e) {
    return e;
  }
  FAIL("parsed, expected a refusal: " << doc.dump());
  return protocol::ProblemError("", "");
}

}  // namespace

TEST_CASE("boundary overlap: two coincident rings are refused at the second ring") {
  const protocol::ProblemError e = refusal(two_rings(ring(0.3), ring(0.3)));
  CHECK(e.field() == "/boundaries/1");
  CHECK(e.message().find("coincides with /boundaries/0") != std::string::npos);
  // The same ring run the other way (opposite normal) is the same curve.
  const protocol::ProblemError flipped = refusal(two_rings(ring(0.3), ring(0.3, 1.0, {0, 0, -1})));
  CHECK(flipped.field() == "/boundaries/1");
  CHECK(flipped.message().find("coincides") != std::string::npos);
  // Rings 1e-6 apart (1.6e-7 of their length) are as good as coincident.
  const protocol::ProblemError close = refusal(two_rings(ring(0.3), ring(0.3 + 1e-6)));
  CHECK(close.field() == "/boundaries/1");
}

TEST_CASE("boundary overlap: crossing rings are refused, steep or shallow, and a polyline through a ring") {
  // Unit circles through (+-1, 0, 0): in the xy and xz planes (crossing at 90 degrees) and
  // tilted by 2 degrees about the x axis (a shallow crossing the coarse samples alone miss).
  const protocol::ProblemError steep = refusal(two_rings(ring(0.0), ring(0.0, 1.0, {0, 1, 0})));
  CHECK(steep.field() == "/boundaries/1");
  CHECK(steep.message().find("touches or crosses /boundaries/0") != std::string::npos);
  const double a = 2.0 * kPi / 180.0;
  const protocol::ProblemError shallow =
      refusal(two_rings(ring(0.0), ring(0.0, 1.0, {0, -std::sin(a), std::cos(a)})));
  CHECK(shallow.field() == "/boundaries/1");
  CHECK(shallow.message().find("touches or crosses") != std::string::npos);
  // A square frame in the xz plane through the unit ring at (+-1, 0, 0), second in the array.
  json square = {{"type", "polyline"},
                 {"points", {{1, 0, -0.5}, {1, 0, 0.5}, {-1, 0, 0.5}, {-1, 0, -0.5}}}};
  const protocol::ProblemError poly = refusal(two_rings(ring(0.0), square));
  CHECK(poly.field() == "/boundaries/1");
  // Two rings that touch at one point (tangent circles in one plane).
  const protocol::ProblemError touching =
      refusal(two_rings(ring(0.0), ring(0.0, 1.0, {0, 0, 1}, {2, 0, 0})));
  CHECK(touching.field() == "/boundaries/1");
}

TEST_CASE("boundary overlap: close but separate curves, the examples and cable loops still parse") {
  // Coaxial rings 0.01 apart (1.6e-3 of their length, above the 1e-4 bound).
  CHECK_NOTHROW(protocol::parse_problem(two_rings(ring(0.0), ring(0.01))));
  // Concentric rings in one plane, radii 1 and 1.001 (gap 1.6e-4 of the shorter length).
  CHECK_NOTHROW(protocol::parse_problem(two_rings(ring(0.0), ring(0.0, 1.001))));
  // Crossing planes but apart: a ring through the hole of another (linked rings).
  CHECK_NOTHROW(protocol::parse_problem(two_rings(ring(0.0), ring(0.0, 1.0, {0, 1, 0}, {1, 0, 0}))));
  int examples = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(std::filesystem::path(PLATEAU_SOURCE_DIR) / "examples")) {
    if (entry.path().extension() != ".json") continue;  // scripts live there too
    CAPTURE(entry.path().string());
    CHECK_NOTHROW(protocol::parse_problem_text(read_file(entry.path())));
    ++examples;
  }
  CHECK(examples >= 10);
}

TEST_CASE("boundary overlap: a process target and a set_boundaries message with coincident rings are refused") {
  json doc = two_rings(ring(0.3), ring(-0.3));
  doc["process"] = {{"to", {ring(0.5), ring(0.5)}}, {"steps", 4}};
  const protocol::ProblemError e = refusal(doc);
  CHECK(e.field() == "/process/to/1");
  try {
    protocol::parse_client_message(
        json{{"protocol", 1}, {"type", "set_boundaries"}, {"boundaries", {ring(0.2), ring(0.2)}}}
            .dump());
    FAIL("set_boundaries with coincident rings parsed");
  } catch (const plateau::engine::InvalidInput& err) {
    CHECK(err.field() == "/boundaries/1");
  }
}

TEST_CASE("boundary overlap: two coincident rings give CLI exit 2 and HTTP 400 naming /boundaries/1") {
  TempDir dir;
  const json doc = two_rings(ring(0.3), ring(0.3));
  dir.write("rings.json", doc.dump());
  const std::string command = "cd '" + dir.path().string() + "' && '" PLATEAU_BINARY
                              "' solve rings.json -o out.obj --quiet >stdout.txt 2>stderr.txt";
  const int status = std::system(command.c_str());
  const std::string err = read_file(dir / "stderr.txt");
  INFO(err);
  CHECK((WIFEXITED(status) ? WEXITSTATUS(status) : -1) == 2);
  CHECK(err.find("/boundaries/1") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(dir / "out.obj"));

  TestServer server(test_config(dir / "data"));
  const HttpResult r = http_request(server.http_port(), "POST", "/api/v1/jobs", doc.dump());
  INFO(r.body);
  CHECK(r.status == 400);
  CHECK(r.json()["pointer"] == "/boundaries/1");
  CHECK(r.json()["code"] == "invalid_input");
}

TEST_CASE("boundary overlap: a message with 1000 concentric rings costs no pairwise work") {
  // 1000 rings 0.001 apart (none within the bound of another): compared pairwise they took 22 s
  // of CPU under ASan; more than 16 closed curves are refused for their count elsewhere.
  json rings = json::array();
  for (int i = 0; i < 1000; ++i) rings.push_back(ring(0.0, 1.0 + 0.001 * i));
  const auto start = std::chrono::steady_clock::now();
  const protocol::ClientMessage m = protocol::parse_client_message(
      json{{"protocol", 1}, {"type", "set_boundaries"}, {"boundaries", rings}}.dump());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  CHECK(std::get<protocol::SetBoundariesMessage>(m).boundaries.size() == 1000);
  CHECK(seconds < 2.0);
}
