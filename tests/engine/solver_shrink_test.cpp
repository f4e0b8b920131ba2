// A surface that shrinks away stops with StopReason::NoFilm and says so, instead of
// "converging" to a point: a closed surface under t = 0 has no film to converge to (at fixed
// t the sphere settles at R = 3t / (16 pi sigma rho), solver_test.cpp, so R -> 0 as t -> 0).
#include "plateau/engine/solver.hpp"

#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <string>

using namespace plateau::engine;
using namespace plateau::test;

TEST_CASE("solver shrink: a closed sphere under t = 0 stops with no_film, a finite state and a message") {
  Problem problem;
  problem.control = {Control::Kind::T, 0.0};
  problem.max_iterations = 100000;
  problem.tolerance = 1e-7;
  const Mesh start = icosphere(2, 1.0);
  Solver solver(free_model(start), problem);
  const SolveResult r = solver.run();
  MESSAGE(r.message);
  CHECK(r.reason == StopReason::NoFilm);
  CHECK(std::string(to_string(r.reason)) == "no_film");
  CHECK_FALSE(r.converged());
  CHECK(r.message.find("no film") != std::string::npos);
  CHECK(r.model.mesh.x.allFinite());
  // It stopped because the area fell below the bound (4 pi for the unit sphere), not at a limit.
  CHECK(r.status.area < kNoFilmAreaFraction * 4.0 * 3.14159265358979323846);
  CHECK(r.status.iteration < problem.max_iterations);
}

TEST_CASE("solver shrink: a sphere at t > 0 keeps its film and converges (the check does not fire)") {
  Problem problem;
  problem.control = {Control::Kind::T, 2.0};
  problem.tolerance = 1e-6;
  Solver solver(free_model(icosphere(2, 1.0)), problem);
  const SolveResult r = solver.run();
  MESSAGE(r.message);
  CHECK(r.reason == StopReason::Converged);
  CHECK(r.message.find("no film") == std::string::npos);
}
