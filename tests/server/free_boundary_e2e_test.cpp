// Free boundaries, cables, clusters and processes end to end, through the real `plateau` binary, a
// REST job and live sessions: a bubble on a table, a square frame with a cable, double and triple
// bubbles, a cluster on a table and the Moebius process, from the problem files in examples/.
//
#include "server/server_harness.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;

json example(const std::string& name) {
  return json::parse(read_file(fs::path(PLATEAU_SOURCE_DIR) / "examples" / name));
}

struct Run {
  int code = -1;
  std::string err;
  json report;
};

// Solves `problem` with `plateau solve` into out.obj and r.json in `dir`.
Run solve(const TempDir& dir, const json& problem) {
  dir.write("p.json", problem.dump());
  const std::string command = "cd '" + dir.path().string() + "' && '" PLATEAU_BINARY
                              "' solve p.json -o out.obj --report r.json -q >stdout.txt 2>stderr.txt";
  const int status = std::system(command.c_str());
  Run run;
  run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.err = read_file(dir / "stderr.txt");
  const std::string report = read_file(dir / "r.json");
  if (!report.empty()) run.report = json::parse(report);
  return run;
}

// An OBJ as written by the engine (v and f lines); read by hand because a cluster's mesh is not
// a manifold surface (three sheets meet at each Plateau border).
struct Obj {
  std::vector<Vec3> v;
  std::vector<std::array<int, 3>> f;
};
Obj read_obj(const fs::path& path) {
  Obj obj;
  std::istringstream in(read_file(path));
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      Vec3 p;
      ls >> p.x() >> p.y() >> p.z();
      obj.v.push_back(p);
    } else if (tag == "f") {
      std::array<int, 3> face{};
      for (int& k : face) {
        std::string token;
        ls >> token;
        k = std::stoi(token.substr(0, token.find('/'))) - 1;
      }
      obj.f.push_back(face);
    }
  }
  return obj;
}

// Edges and the third vertex of each face on them.
std::map<std::pair<int, int>, std::vector<int>> edge_faces(const Obj& m) {
  std::map<std::pair<int, int>, std::vector<int>> out;
  for (const auto& f : m.f) {
    for (int k = 0; k < 3; ++k) {
      const int a = f[k], b = f[(k + 1) % 3];
      out[{std::min(a, b), std::max(a, b)}].push_back(f[(k + 2) % 3]);
    }
  }
  return out;
}

// Mean |angle - 120 deg| between the sheets at the Plateau borders (edges with three faces),
// each sheet's direction taken in its face at the edge, perpendicular to it. That is a first-order
// measure: a face tilts from the sheet's tangent plane by about h kappa / 2 (h the edge length,
// kappa the sheet's curvature), about 2 degrees at h = 0.05 on a sphere of radius 0.6, so this
// check allows 3 degrees; the engine's own tests measure the angle to 1 degree with a fit.
double mean_border_angle_error_deg(const Obj& m, int* borders) {
  double sum = 0.0;
  int count = 0;
  *borders = 0;
  for (const auto& [edge, third] : edge_faces(m)) {
    if (third.size() != 3) continue;
    ++*borders;
    const Vec3 a = m.v[edge.first];
    const Vec3 e = (m.v[edge.second] - a).normalized();
    std::array<Vec3, 3> w;
    for (int k = 0; k < 3; ++k) {
      Vec3 d = m.v[third[k]] - a;
      w[k] = (d - d.dot(e) * e).normalized();
    }
    for (int i = 0; i < 3; ++i) {
      for (int j = i + 1; j < 3; ++j) {
        const double deg = std::acos(std::clamp(w[i].dot(w[j]), -1.0, 1.0)) * 180.0 / kPi;
        sum += std::abs(deg - 120.0);
        ++count;
      }
    }
  }
  return count > 0 ? sum / count : 1e9;
}

// The standard double bubble (docs/METHOD.md section 8) for volumes v1 >= v2: spheres of radii r1,
// r2 whose centres are d apart with d^2 = r1^2 + r2^2 - r1 r2 (their normals meet at 60 degrees,
// so the three sheets meet at 120), and the wall, a cap of radius r3 = r1 r2 / (r1 - r2) bulging
// into the larger bubble through the junction circle. The shape for a radius ratio q = r2 / r1
// is similar in r1: bisection on q for the volume ratio, then scaling. Returns the total area.
double double_bubble_area(double v1, double v2) {
  struct Shape {
    double v1, v2, area;
  };
  const auto shape = [](double r1, double r2) {
    const double d = std::sqrt(r1 * r1 + r2 * r2 - r1 * r2);
    const double x0 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);  // junction plane, from centre 1
    const double rho2 = r1 * r1 - x0 * x0;                      // junction radius squared
    const double h1 = r1 + x0, h2 = r2 + d - x0;                // caps of spheres 1 and 2
    const auto cap_volume = [](double r, double h) { return kPi * h * h * (3.0 * r - h) / 3.0; };
    double wall_volume = 0.0, wall_area = kPi * rho2;  // flat wall for equal radii
    if (r1 - r2 > 1e-12 * r1) {
      const double r3 = r1 * r2 / (r1 - r2);
      const double h3 = r3 - std::sqrt(r3 * r3 - rho2);
      wall_volume = cap_volume(r3, h3);
      wall_area = 2.0 * kPi * r3 * h3;
    }
    return Shape{cap_volume(r1, h1) - wall_volume, cap_volume(r2, h2) + wall_volume,
                 2.0 * kPi * r1 * h1 + 2.0 * kPi * r2 * h2 + wall_area};
  };
  double lo = 1e-3, hi = 1.0;  // volume ratio v2 / v1 grows with q
  for (int i = 0; i < 200; ++i) {
    const double q = 0.5 * (lo + hi);
    const Shape s = shape(1.0, q);
    (s.v2 / s.v1 < v2 / v1 ? lo : hi) = q;
  }
  const Shape unit = shape(1.0, 0.5 * (lo + hi));
  const double scale = std::cbrt(v1 / unit.v1);
  return unit.area * scale * scale;
}

// The radius of a circular arc of length L on a chord c: L = R theta, c = 2 R sin(theta / 2),
// so sin(u) / u = c / L with u = theta / 2 (bisection on (0, pi), where sin(u) / u falls).
double arc_radius(double length, double chord) {
  double lo = 1e-9, hi = kPi;
  for (int i = 0; i < 200; ++i) {
    const double u = 0.5 * (lo + hi);
    (std::sin(u) / u > chord / length ? lo : hi) = u;
  }
  return length / (2.0 * 0.5 * (lo + hi));
}

// Least-squares circle through planar points (Kasa fit: x^2 + y^2 + D x + E y + F = 0).
double fit_circle_radius(const std::vector<Vec3>& points) {
  Eigen::MatrixXd A(points.size(), 3);
  Eigen::VectorXd b(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    A(i, 0) = points[i].x();
    A(i, 1) = points[i].y();
    A(i, 2) = 1.0;
    b(i) = -(points[i].x() * points[i].x() + points[i].y() * points[i].y());
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  return std::sqrt(0.25 * (s(0) * s(0) + s(1) * s(1)) - s(2));
}

void check_volumes(const json& report, const std::vector<double>& targets) {
  REQUIRE(report["bodies"].size() == targets.size());
  for (std::size_t i = 0; i < targets.size(); ++i) {
    CAPTURE(i);
    const json& b = report["bodies"][i];
    CHECK(b["target"].get<double>() == doctest::Approx(targets[i]).epsilon(1e-12));
    CHECK(std::abs(b["volume"].get<double>() - targets[i]) <= 1e-6 * targets[i]);
    CHECK(b["pressure"].get<double>() > 0.0);  // every bubble pushes out
  }
}

}  // namespace

TEST_SUITE("free_boundary_e2e") {

TEST_CASE("free boundaries e2e: the reference numbers these tests compare with") {
  // Equal volumes 1 and 1: r1 = r2 = r, d = r, the flat wall has radius r sqrt(3) / 2; each body
  // is a cap of height 1.5 r: 1.125 pi r^3 = 1, r = 0.682784; area 6 pi r^2 + 0.75 pi r^2.
  const double r = std::cbrt(1.0 / (1.125 * kPi));
  CHECK(double_bubble_area(1.0, 1.0) == doctest::Approx(6.75 * kPi * r * r).epsilon(1e-9));
  // Any double bubble has less area than its two separate spheres (36 pi V^2)^(1/3) each, more
  // than one sphere of the total volume.
  const auto sphere = [](double v) { return std::cbrt(36.0 * kPi * v * v); };
  CHECK(double_bubble_area(1.0, 0.5) < sphere(1.0) + sphere(0.5));
  CHECK(double_bubble_area(1.0, 0.5) > sphere(1.5));
  // A semicircle: length pi / 2 on the chord 1 has radius 1/2.
  CHECK(arc_radius(kPi / 2, 1.0) == doctest::Approx(0.5).epsilon(1e-9));
}

TEST_CASE("free boundaries e2e: a bubble of volume 2 pi / 3 on a table becomes the unit hemisphere") {
  TempDir dir("plateau-free");
  const Run run = solve(dir, example("bubble_on_table.json"));
  INFO("stderr: " << run.err);
  REQUIRE(run.code == 0);
  const json& r = run.report;
  // The hemisphere of radius 1: area 2 pi within 0.3 %, contact angle 90 within 1 degree.
  CHECK(std::abs(r["area"].get<double>() - 2 * kPi) <= 0.003 * 2 * kPi);
  // Held by the volume control (the cone from the contact line's centre closes it exactly on a
  // plane); nothing finer is asked of this one, so 1e-4.
  CHECK(r["volume"].get<double>() == doctest::Approx(2 * kPi / 3).epsilon(1e-4));
  REQUIRE(r["contacts"].size() == 1);
  CHECK(r["contacts"][0]["surface"] == 0);
  CHECK(std::abs(r["contacts"][0]["mean_deg"].get<double>() - 90.0) <= 1.0);
  CHECK(r["orientable"] == true);
  CHECK(r["cables"] == json::array());
  CHECK(r["bodies"] == json::array());
}

TEST_CASE("free boundaries e2e: a square frame with a cable of length 1.2 holds it on a circular arc") {
  TempDir dir("plateau-free");
  const Run run = solve(dir, example("cable_frame.json"));
  INFO("stderr: " << run.err);
  REQUIRE(run.code == 0);
  const json& r = run.report;
  REQUIRE(r["cables"].size() == 1);
  const json& cable = r["cables"][0];
  CHECK(cable["target"] == 1.2);
  CHECK(std::abs(cable["length"].get<double>() - 1.2) <= 1e-6 * 1.2);
  // Arc of length 1.2 on the unit chord: R = 0.6 / u with sin(u) / u = 1 / 1.2, R = 0.5878.
  const double R = arc_radius(1.2, 1.0);
  CHECK(cable["tension"].get<double>() == doctest::Approx(R).epsilon(0.01));
  // The cable's vertices: boundary vertices off the three fixed sides x = 0, y = 0, x = 1.
  const Obj mesh = read_obj(dir / "out.obj");
  std::vector<Vec3> arc;
  for (const auto& [edge, third] : edge_faces(mesh)) {
    if (third.size() != 1) continue;
    for (int v : {edge.first, edge.second}) {
      const Vec3& p = mesh.v[v];
      const bool fixed = std::abs(p.x()) < 1e-9 || std::abs(p.y()) < 1e-9 || std::abs(p.x() - 1.0) < 1e-9;
      if (!fixed) arc.push_back(p);
    }
  }
  std::sort(arc.begin(), arc.end(), [](const Vec3& a, const Vec3& b) { return a.x() < b.x(); });
  arc.erase(std::unique(arc.begin(), arc.end()), arc.end());
  REQUIRE(arc.size() >= 10);
  CHECK(fit_circle_radius(arc) == doctest::Approx(R).epsilon(0.01));
  // The film pulls the cable into the frame: the arc sags below y = 1.
  for (const Vec3& p : arc) CHECK(p.y() < 1.0);
}

TEST_CASE("free boundaries e2e: double bubbles with volumes 1 and 1, and 1 and 0.5 (a REST job and the CLI)") {
  // Equal volumes through a REST job; the result mesh fetched as OBJ.
  {
    LogCapture log;
    TempDir dir;
    TestServer server(test_config(dir.path()));
    const int port = server.http_port();
    const HttpResult submitted =
        http_request(port, "POST", "/api/v1/jobs", example("double_bubble.json").dump());
    INFO("body: " << submitted.body);
    REQUIRE(submitted.status == 202);
    const std::string id = submitted.json()["id"];
    json last;
    REQUIRE(wait_until(
        [&] {
          last = http_get(port, "/api/v1/jobs/" + id).json();
          return last["state"] != "queued" && last["state"] != "running";
        },
        std::chrono::minutes(10), std::chrono::milliseconds(200)));
    INFO("record: " << last.dump().substr(0, 800));
    REQUIRE(last["state"] == "done");
    const json& r = last["report"];
    check_volumes(r, {1.0, 1.0});
    CHECK(std::abs(r["area"].get<double>() - double_bubble_area(1.0, 1.0)) <=
          0.003 * double_bubble_area(1.0, 1.0));
    // Equal bubbles have equal pressures (the wall is flat).
    CHECK(r["bodies"][0]["pressure"].get<double>() ==
          doctest::Approx(r["bodies"][1]["pressure"].get<double>()).epsilon(0.01));
    const HttpResult obj = http_get(port, "/api/v1/jobs/" + id + "/result?format=obj");
    REQUIRE(obj.status == 200);
    write_file(dir / "out.obj", obj.body);
    int borders = 0;
    CHECK(mean_border_angle_error_deg(read_obj(dir / "out.obj"), &borders) <= 3.0);
    CHECK(borders >= 20);
  }
  // Volumes 1 and 0.5 through the CLI.
  TempDir dir("plateau-free");
  const Run run = solve(dir, example("double_bubble_unequal.json"));
  INFO("stderr: " << run.err);
  REQUIRE(run.code == 0);
  check_volumes(run.report, {1.0, 0.5});
  const double area = double_bubble_area(1.0, 0.5);
  CHECK(std::abs(run.report["area"].get<double>() - area) <= 0.003 * area);
  // The smaller bubble has the higher pressure: p2 - p1 = 2 / r3 > 0.
  CHECK(run.report["bodies"][1]["pressure"].get<double>() >
        run.report["bodies"][0]["pressure"].get<double>());
  int borders = 0;
  CHECK(mean_border_angle_error_deg(read_obj(dir / "out.obj"), &borders) <= 3.0);
  CHECK(borders >= 20);
}

TEST_CASE("free boundaries e2e: a triple bubble chain and a cluster of three on a table hold their volumes") {
  TempDir dir("plateau-free");
  const Run chain = solve(dir, example("triple_bubble.json"));
  INFO("stderr: " << chain.err);
  REQUIRE(chain.code == 0);
  check_volumes(chain.report, {1.0, 1.0, 1.0});
  int borders = 0;
  CHECK(mean_border_angle_error_deg(read_obj(dir / "out.obj"), &borders) <= 3.0);
  CHECK(borders >= 20);

  TempDir table("plateau-free");
  const Run cluster = solve(table, example("cluster_on_table.json"));
  INFO("stderr: " << cluster.err);
  REQUIRE(cluster.code == 0);
  check_volumes(cluster.report, {1.0, 1.0, 1.0});
  // The sheets meet the table at right angles (the table mirrors the cluster).
  REQUIRE(cluster.report["contacts"].size() == 1);
  CHECK(std::abs(cluster.report["contacts"][0]["mean_deg"].get<double>() - 90.0) <= 2.0);
  // Nothing of the cluster lies below the table (z = 0).
  for (const Vec3& p : read_obj(table / "out.obj").v) CHECK(p.z() >= -1e-9);
}

TEST_CASE("free boundaries e2e: the Moebius process ends two-sided and the report shows the change") {
  TempDir dir("plateau-free");
  const Run run = solve(dir, example("moebius_process.json"));
  INFO("stderr: " << run.err);
  REQUIRE(run.code == 0);
  const json& r = run.report;
  INFO("report: " << r.dump().substr(0, 2000));
  REQUIRE(r.contains("process"));
  CHECK(r["process"]["steps_done"] == 10);
  REQUIRE(r["process"]["per_step"].size() == 11);
  CHECK(r["process"]["per_step"][0]["orientable"] == false);  // the Moebius band
  CHECK(r["process"]["per_step"][10]["orientable"] == true);
  CHECK(r["orientable"] == true);
  bool changed = false;
  for (const json& e : r["events"]) {
    if (e["kind"] == "topology" &&
        e["description"].get<std::string>().find("two-sided") != std::string::npos) {
      changed = true;
      CHECK(e["step"].get<int>() >= 1);
    }
  }
  CHECK(changed);
}

TEST_CASE("free boundaries e2e: sessions refuse what cannot work on cable and cluster problems") {
  LogCapture log;
  TempDir dir;
  TestServer server(test_config(dir.path()));
  {
    SessionClient c(server.ws_url());
    json frame = example("cable_frame.json");
    frame["polish"] = false;
    c.start(frame);
    REQUIRE(c.wait_type("done"));
    c.send(msg("set_boundaries", {{"boundaries", catenoid_rings()}, {"warm_start", true}}));
    const std::optional<WsMessage> e = c.wait_type("error");
    REQUIRE(e);
    CHECK(e->doc["code"] == "invalid_input");
    CHECK(e->doc["pointer"] == "/boundaries");
    CHECK(e->doc["message"].get<std::string>().find("cables") != std::string::npos);
  }
  {
    SessionClient c(server.ws_url());
    json cluster = example("double_bubble.json");
    cluster["polish"] = false;
    cluster["vertices"] = 600;
    c.start(cluster);
    const std::optional<WsMessage> done = c.wait_type("done");
    REQUIRE(done);
    CHECK(done->doc["report"]["bodies"].size() == 2);
    c.send(msg("set_boundaries", {{"boundaries", catenoid_rings()}}));
    const std::optional<WsMessage> e = c.wait_type("error");
    REQUIRE(e);
    CHECK(e->doc["pointer"] == "/boundaries");
    c.send(msg("set_control", {{"control", {{"volume", 2}}}}));
    const std::optional<WsMessage> e2 = c.wait_type("error");
    REQUIRE(e2);
    CHECK(e2->doc["code"] == "invalid_input");
    CHECK(e2->doc["pointer"] == "/control");
  }
}

}  // TEST_SUITE("free_boundary_e2e")
