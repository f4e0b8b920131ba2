// Frame benchmark: bytes and encode time per frame at 1k, 10k and 100k vertices,
// Draco-compressed .glb against the uncompressed .glb, on catenoid meshes as a session streams
// them (the initial Poisson-disk mesh, and after a few hundred solver iterations).
// Prints markdown tables.
//
//   build/bench/plateau_bench_frame [--quick]
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"
#include "plateau/protocol/frame.hpp"
#include "support/solver_cases.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

using namespace plateau;

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

engine::Problem catenoid(int vertices, int iterations) {
  engine::Problem p = test::catenoid_problem(0.6, vertices);
  p.max_iterations = iterations;
  return p;
}

struct Sample {
  std::size_t bytes = 0;
  double median_ms = 0.0;
  double min_ms = 0.0;
};

// Median and minimum over repeated encodes: the machine is shared, the minimum is the cost
// without interference, the median what a session sees.
Sample time_encode(const engine::Mesh& mesh, const protocol::FrameOptions& options,
                   const nlohmann::json& extras, int reps) {
  std::vector<double> ms;
  Sample s;
  for (int k = 0; k < reps; ++k) {
    const auto t0 = Clock::now();
    const std::string glb = protocol::encode_mesh_glb(mesh, options, extras);
    ms.push_back(ms_since(t0));
    s.bytes = glb.size();
  }
  std::sort(ms.begin(), ms.end());
  s.median_ms = ms[ms.size() / 2];
  s.min_ms = ms.front();
  return s;
}

// Time of the per-frame geometry work alone (topology, cotangent curvature, normals), which
// both formats pay.
double time_attributes(const engine::Mesh& mesh, int reps) {
  std::vector<double> ms;
  for (int k = 0; k < reps; ++k) {
    const auto t0 = Clock::now();
    const std::vector<float> n = protocol::vertex_normals(mesh);
    const std::vector<float> h = protocol::frame_curvature(mesh);
    ms.push_back(ms_since(t0));
    if (n.empty() || h.empty()) std::printf("?");
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

struct Config {
  std::string name;
  protocol::FrameOptions options;
};

std::string config_label(const protocol::FrameOptions& o) {
  if (o.format == protocol::FrameFormat::Glb) {
    return o.normals ? "plain glb with normals" : "plain glb";
  }
  const std::string pos = o.position_bits == 0 ? "auto" : std::to_string(o.position_bits);
  if (!o.curvature) return "draco positions only (" + pos + " bits, s" + std::to_string(o.encoder_speed) + ")";
  return "draco " + pos + "/" + (o.normals ? std::to_string(o.normal_bits) : "-") + "/" +
         std::to_string(o.generic_bits) + " s" + std::to_string(o.encoder_speed);
}

std::vector<Config> configs() {
  const protocol::FrameOptions draco;  // the defaults
  std::vector<Config> out = {{config_label(draco) + " (default)", draco}};
  for (int speed : {5, 6, 8, 10}) {
    protocol::FrameOptions o = draco;
    o.encoder_speed = speed;
    out.push_back({config_label(o), o});
  }
  protocol::FrameOptions h10 = draco;
  h10.generic_bits = 10;
  out.push_back({config_label(h10), h10});
  protocol::FrameOptions old = draco;  // the encoder before: normals, 14-bit positions, speed 5
  old.normals = true;
  old.position_bits = 14;
  old.generic_bits = 10;
  old.encoder_speed = 5;
  out.push_back({config_label(old) + " (previous default)", old});
  protocol::FrameOptions positions = draco;
  positions.curvature = false;
  out.push_back({config_label(positions), positions});
  protocol::FrameOptions plain;
  plain.format = protocol::FrameFormat::Glb;
  plain.normals = true;
  out.push_back({config_label(plain), plain});
  plain.normals = false;
  out.push_back({config_label(plain), plain});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const std::vector<int> sizes = quick ? std::vector<int>{1000, 10000}
                                       : std::vector<int>{1000, 10000, 100000};
  const int relax_iterations = quick ? 50 : 300;

  std::printf("## Frame encoding (catenoid between rings at z = +-0.6)\n\n");
  std::printf("Draco columns: position/normal/curvature quantisation bits (auto: from the mesh's "
              "extent and mean edge, protocol/frame.hpp; -: no normals), encoder speed. Times: "
              "median (min) of repeated encodes, including the curvature (and normals when "
              "sent). 'vs plain' is against the plain glb with normals (what a client without "
              "Draco got before).\n\n");
  std::printf("| mesh | vertices | faces | format | bytes | bytes/vertex | encode ms | "
              "vs plain |\n");
  std::printf("|---|---:|---:|---|---:|---:|---:|---:|\n");
  for (int n : sizes) {
    for (int stage = 0; stage < 2; ++stage) {
      // Relaxing 100k vertices takes minutes; the initial mesh stands for it.
      if (stage == 1 && n > 10000) continue;
      engine::Model model = engine::build_initial_model(catenoid(n, relax_iterations));
      engine::IterationStatus status;
      if (stage == 1) {
        engine::Solver solver(model, catenoid(n, relax_iterations));
        const engine::SolveResult result = solver.run();
        model = result.model;
        status = result.status;
      }
      const engine::Mesh& mesh = model.mesh;
      status.vertices = mesh.num_vertices();
      status.faces = mesh.num_faces();
      const nlohmann::json extras = protocol::frame_extras(status);
      const int reps = n >= 100000 ? 5 : n >= 10000 ? 15 : 50;
      const char* label = stage == 0 ? "initial" : "relaxed";
      std::vector<std::pair<std::string, Sample>> rows;
      std::size_t plain_bytes = 1;
      std::vector<Config> all = configs();
      protocol::FrameOptions coarser;  // one bit below auto: a step of 1/8 of the mean edge
      coarser.position_bits = protocol::auto_position_bits(mesh) - 1;
      all.push_back({config_label(coarser) + " (auto - 1)", coarser});
      for (const Config& c : all) {
        const Sample s = time_encode(mesh, c.options, extras, reps);
        if (c.options.format == protocol::FrameFormat::Glb && c.options.normals) {
          plain_bytes = s.bytes;
        }
        rows.emplace_back(c.name, s);
      }
      for (const auto& [name, s] : rows) {
        std::printf("| %s | %d | %d | %s | %zu | %.2f | %.2f (%.2f) | %.1f%% |\n", label,
                    mesh.num_vertices(), mesh.num_faces(), name.c_str(), s.bytes,
                    static_cast<double>(s.bytes) / mesh.num_vertices(), s.median_ms, s.min_ms,
                    100.0 * static_cast<double>(s.bytes) / static_cast<double>(plain_bytes));
      }
      std::printf("| %s | %d | %d | (normals + curvature alone) | | | %.2f | |\n", label,
                  mesh.num_vertices(), mesh.num_faces(), time_attributes(mesh, reps));
      std::printf("| %s | %d | %d | (auto position bits: %d) | | | | |\n", label,
                  mesh.num_vertices(), mesh.num_faces(), protocol::auto_position_bits(mesh));
    }
  }
  return 0;
}
