// The real `plateau` binary: usage, exit codes, one-line field errors, a small solve with its
// outputs, and a clean stop on SIGINT.
#include "plateau/engine/io.hpp"
#include "support/temp_dir.hpp"
#include "plateau/protocol/frame.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fs = std::filesystem;
using plateau::test::read_file;
using plateau::test::TempDir;
using nlohmann::json;

struct Run {
  int code = -1;
  std::string out;
  std::string err;
};

// Runs `plateau ARGS` in `dir` with stdout and stderr captured to files.
Run run_plateau(const TempDir& dir, const std::string& args) {
  const std::string command = "cd '" + dir.path().string() + "' && '" PLATEAU_BINARY "' " + args +
                              " >stdout.txt 2>stderr.txt";
  const int status = std::system(command.c_str());
  Run run;
  run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.out = read_file(dir / "stdout.txt");
  run.err = read_file(dir / "stderr.txt");
  return run;
}

int count_lines(const std::string& text) {
  int lines = 0;
  for (char c : text) lines += c == '\n';
  return lines;
}

const char* const kRequiredReportKeys[] = {"vertices",
                                           "faces",
                                           "components",
                                           "area",
                                           "volume",
                                           "t",
                                           "pressure",
                                           "ecvt_energy",
                                           "grad_norm",
                                           "iterations",
                                           "rounds",
                                           "flips",
                                           "seconds",
                                           "converged",
                                           "stop_reason",
                                           "message",
                                           "min_angle_deg",
                                           "max_angle_deg",
                                           "frac_min_angle_below_30",
                                           "valence_histogram",
                                           "mean_curvature_mean",
                                           "mean_curvature_std"};

// A spherical cap on the unit circle small enough to solve in a moment.
const char* const kSmallCap = R"({
  "boundaries": [{"type": "circle", "center": [0, 0, 0], "normal": [0, 0, 1], "radius": 1}],
  "vertices": 200, "control": {"volume": 1.0}, "max_iterations": 400, "time_limit": 60
})";

}  // namespace

TEST_CASE("cli: --help and --version exit 0 on stdout") {
  TempDir dir("plateau-cli");
  Run help = run_plateau(dir, "--help");
  CHECK(help.code == 0);
  CHECK(help.out.find("solve") != std::string::npos);
  CHECK(help.err.empty());

  Run solve_help = run_plateau(dir, "solve --help");
  CHECK(solve_help.code == 0);
  CHECK(solve_help.out.find("--report") != std::string::npos);

  Run version = run_plateau(dir, "--version");
  CHECK(version.code == 0);
  CHECK(version.out == "plateau 0.1.0\n");
}

TEST_CASE("cli: usage errors exit 2 with the usage text") {
  TempDir dir("plateau-cli");
  dir.write("p.json", "{}");
  for (const char* args :
       {"", "frobnicate", "--frobnicate", "solve", "solve p.json", "solve p.json -o",
        "solve p.json -o out.obj --bogus", "solve p.json -o out.obj --seed -3",
        "solve p.json -o out.obj --seed x", "solve p.json q.json -o out.obj"}) {
    CAPTURE(args);
    const Run run = run_plateau(dir, args);
    CHECK(run.code == 2);
    CHECK(run.err.find("Usage: plateau") != std::string::npos);
    CHECK(run.out.empty());
  }
}

TEST_CASE("cli: a missing problem file or a bad output name exits 2 with one line") {
  TempDir dir("plateau-cli");
  Run missing = run_plateau(dir, "solve missing.json -o out.obj");
  CHECK(missing.code == 2);
  CHECK(missing.err.rfind("plateau: missing.json: cannot open", 0) == 0);
  CHECK(count_lines(missing.err) == 1);

  dir.write("p.json", "{}");
  Run bad_format = run_plateau(dir, "solve p.json -o out.xyz");
  CHECK(bad_format.code == 2);
  CHECK(bad_format.err.rfind("plateau: -o: ", 0) == 0);
  CHECK(count_lines(bad_format.err) == 1);

  Run bad_dir = run_plateau(dir, "solve p.json -o no/such/dir/out.obj");
  CHECK(bad_dir.code == 2);
  CHECK(bad_dir.err.rfind("plateau: -o: ", 0) == 0);
  CHECK(!fs::exists(dir / "out.obj"));
}

TEST_CASE("cli: each malformed problem field exits 2 with one line naming the field") {
  struct Case {
    const char* text;
    const char* prefix;  // what stderr must start with
  };
  const std::vector<Case> cases = {
      {R"({"control": {"volume": -1}})", "plateau: /control/volume: expected a positive number"},
      {R"({"vertices": 5})", "plateau: /vertices: "},
      {R"({"foo": 1})", "plateau: /foo: unknown field"},
      {R"({"boundaries": [{"type": "circle", "center": [0, 0, 0], "normal": [0, 0, 1],
           "radius": 0}]})",
       "plateau: /boundaries/0/radius: "},
      {R"({"boundaries": [{"type": "polyline", "points": [[0, 0, 0], [1, 0, 0], [1, "a", 0]]}]})",
       "plateau: /boundaries/0/points/2: "},
      {R"({"boundaries": [{"type": "polyline", "points": []}]})",
       "plateau: /boundaries/0/points: "},
      {R"({"initial": {"type": "mesh", "format": "obj", "data": "v 0 0 0\nf 1 2 3\n"}})",
       "plateau: /initial/data"},
      {R"({"boundary_mode": "glide"})", "plateau: /boundary_mode: "},
      {R"({"tolerance": 0})", "plateau: /tolerance: "},
      {R"({"seed": -4})", "plateau: /seed: "},
      {R"({"vertices": 100,)", "plateau: malformed JSON at byte "},
      {"", "plateau: malformed JSON at byte "},
  };
  TempDir dir("plateau-cli");
  for (const Case& c : cases) {
    CAPTURE(c.text);
    dir.write("bad.json", c.text);
    const Run run = run_plateau(dir, "solve bad.json -o out.obj --report report.json");
    CHECK(run.code == 2);
    CHECK(run.err.rfind(c.prefix, 0) == 0);
    CHECK(count_lines(run.err) == 1);
    CHECK(!fs::exists(dir / "out.obj"));
    CHECK(!fs::exists(dir / "report.json"));
  }
}

TEST_CASE("cli: a small solve writes a readable mesh and a complete report") {
  TempDir dir("plateau-cli");
  dir.write("cap.json", kSmallCap);
  const Run run = run_plateau(dir, "solve cap.json -o out.obj --report report.json --seed 7");
  CAPTURE(run.err);
  CHECK((run.code == 0 || run.code == 3));
  CHECK(run.out.empty());
  // The last stderr line is the summary, after the progress line is ended with a newline.
  REQUIRE(!run.err.empty());
  CHECK(run.err.back() == '\n');
  const std::string last = run.err.substr(run.err.rfind('\n', run.err.size() - 2) + 1);
  CHECK(last.rfind("plateau: ", 0) == 0);

  const plateau::engine::Mesh mesh = plateau::engine::read_mesh_file((dir / "out.obj").string());
  CHECK(mesh.num_vertices() >= 20);
  CHECK(mesh.num_faces() > 0);

  const json report = json::parse(read_file(dir / "report.json"));
  for (const char* key : kRequiredReportKeys) {
    CAPTURE(key);
    CHECK(report.contains(key));
  }
  CHECK(report["vertices"] == mesh.num_vertices());
  CHECK(report["faces"] == mesh.num_faces());
  CHECK(report["components"] == 1);
  CHECK(report["converged"] == (run.code == 0));
  CHECK(report["volume"].get<double>() > 0.0);
  CHECK(report["area"].get<double>() > 3.14);  // at least the flat disk
  CHECK(!report.contains("vertex_mean_curvature"));
  // No partial files are left behind by the write-then-rename.
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    CHECK(entry.path().filename().string().find(".partial") == std::string::npos);
  }
}

TEST_CASE("cli: --quiet drops the progress line and --vertex-curvature adds H per vertex") {
  TempDir dir("plateau-cli");
  dir.write("cap.json", kSmallCap);
  const Run run =
      run_plateau(dir, "solve cap.json --quiet -o out.off --report report.json --vertex-curvature");
  CAPTURE(run.err);
  CHECK((run.code == 0 || run.code == 3));
  CHECK(run.err.find('\r') == std::string::npos);
  CHECK(count_lines(run.err) == 1);
  const json report = json::parse(read_file(dir / "report.json"));
  REQUIRE(report.contains("vertex_mean_curvature"));
  CHECK(report["vertex_mean_curvature"].size() == report["vertices"].get<std::size_t>());
  CHECK(plateau::engine::read_mesh_file((dir / "out.off").string()).num_faces() ==
        report["faces"].get<int>());
}

TEST_CASE("cli: SIGINT stops the solve cleanly, exit 3, last state written") {
  TempDir dir("plateau-cli");
  // Large enough and strict enough that it is still iterating when the signal arrives.
  dir.write("big.json", R"({
    "boundaries": [
      {"type": "circle", "center": [0, 0, 0.6], "normal": [0, 0, 1], "radius": 1.1854652182},
      {"type": "circle", "center": [0, 0, -0.6], "normal": [0, 0, 1], "radius": 1.1854652182}],
    "vertices": 20000, "tolerance": 1e-14, "max_iterations": 1000000, "time_limit": 120
  })");
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec.
    if (chdir(dir.path().c_str()) != 0) _exit(127);
    const int out = open("stdout.txt", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open("stderr.txt", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out < 0 || err < 0 || dup2(out, 1) < 0 || dup2(err, 2) < 0) _exit(127);
    execl(PLATEAU_BINARY, PLATEAU_BINARY, "solve", "big.json", "-o", "out.obj", "--report",
          "report.json", static_cast<char*>(nullptr));
    _exit(127);
  }
  // The progress line appears only once the solver iterates, by which time the handler is in.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  bool iterating = false;
  int status = 0;
  bool exited = false;
  while (std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    if (read_file(dir / "stderr.txt").find("iter ") != std::string::npos) {
      iterating = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (!exited) {
    kill(pid, iterating ? SIGINT : SIGKILL);
    REQUIRE(waitpid(pid, &status, 0) == pid);
  }
  CAPTURE(read_file(dir / "stderr.txt"));
  REQUIRE(iterating);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 3);
  const json report = json::parse(read_file(dir / "report.json"));
  CHECK(report["stop_reason"] == "cancelled");
  CHECK(plateau::engine::read_mesh_file((dir / "out.obj").string()).num_vertices() ==
        report["vertices"].get<int>());
}

TEST_CASE("cli: -o OUT.glb writes a Draco frame that decodes to the solved mesh") {
  TempDir dir("plateau-cli");
  dir.write("cap.json", kSmallCap);
  const Run run = run_plateau(dir, "solve cap.json --quiet -o out.glb --report report.json");
  CAPTURE(run.err);
  CHECK((run.code == 0 || run.code == 3));
  const plateau::protocol::DecodedFrame frame =
      plateau::protocol::decode_frame_glb(read_file(dir / "out.glb"));
  const json report = json::parse(read_file(dir / "report.json"));
  CHECK(frame.draco);
  CHECK(frame.positions.size() == 3 * report["vertices"].get<std::size_t>());
  CHECK(frame.indices.size() == 3 * report["faces"].get<std::size_t>());
  CHECK(frame.curvature.size() == report["vertices"].get<std::size_t>());
  CHECK(frame.extras["area"].get<double>() == doctest::Approx(report["area"].get<double>()));
}
