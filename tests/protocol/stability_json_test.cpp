// The problem fields stability, units, sweep and at_branch_end; the report's stability, forces,
// pressure_pa and sweep objects; the _MODE frame attribute.
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "plateau/protocol/report_json.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/process.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>

using nlohmann::json;
using namespace plateau;

namespace {

std::string error_field(const std::string& text) {
  try {
    protocol::parse_problem_text(text);
  } catch (const engine::InvalidInput& e) {
    return e.field();
  }
  return "<accepted>";
}

const char* const kCircle =
    "\"boundaries\": [{\"type\": \"circle\", \"center\": [0, 0, 0], \"normal\": [0, 0, 1], \"radius\": 1}]";

std::string doc(const std::string& rest) { return std::string("{") + kCircle + ", " + rest + "}"; }

}  // namespace

TEST_CASE("protocol: stability, units and sweep reach the problem and round-trip") {
  const engine::Problem p = protocol::parse_problem_text(doc(
      "\"stability\": true, \"units\": {\"length\": \"mm\", \"tension\": 0.05}, "
      "\"sweep\": {\"control\": \"volume\", \"from\": 0.5, \"to\": 4, \"steps\": 14, "
      "\"at_branch_end\": \"continue\"}"));
  CHECK(p.stability);
  REQUIRE(p.units.has_value());
  CHECK(p.units->length == engine::Units::Length::Millimetre);
  CHECK(p.units->tension == 0.05);
  CHECK(p.units->metres() == 1e-3);
  REQUIRE(p.sweep.has_value());
  CHECK(p.sweep->control == engine::Sweep::Kind::Volume);
  CHECK(p.sweep->from == 0.5);
  CHECK(p.sweep->to == 4.0);
  CHECK(p.sweep->steps == 14);
  CHECK(p.sweep->at_branch_end == engine::AtBranchEnd::Continue);
  const engine::Problem back = protocol::parse_problem(protocol::problem_to_json(p));
  CHECK(back.stability);
  REQUIRE(back.units.has_value());
  CHECK(back.units->length == engine::Units::Length::Millimetre);
  CHECK(back.units->tension == 0.05);
  REQUIRE(back.sweep.has_value());
  CHECK(back.sweep->steps == 14);
  CHECK(back.sweep->at_branch_end == engine::AtBranchEnd::Continue);

  const engine::Problem d = protocol::parse_problem_text(doc("\"units\": {}"));
  CHECK_FALSE(d.stability);
  CHECK(d.units->length == engine::Units::Length::Metre);
  CHECK(d.units->tension == 1.0);
  const engine::Problem q = protocol::parse_problem_text(
      doc("\"process\": {\"to\": [{\"type\": \"circle\", \"center\": [0, 0, 1], \"normal\": [0, 0, 1], "
          "\"radius\": 1}], \"at_branch_end\": \"continue\"}"));
  CHECK(q.process->at_branch_end == engine::AtBranchEnd::Continue);
  CHECK(protocol::parse_problem(protocol::problem_to_json(q)).process->at_branch_end ==
        engine::AtBranchEnd::Continue);
}

TEST_CASE("protocol: malformed stability, units and sweep fields are named") {
  CHECK(error_field(doc("\"stability\": 1")) == "/stability");
  CHECK(error_field(doc("\"units\": 1")) == "/units");
  CHECK(error_field(doc("\"units\": {\"length\": \"km\"}")) == "/units/length");
  CHECK(error_field(doc("\"units\": {\"tension\": 0}")) == "/units/tension");
  CHECK(error_field(doc("\"units\": {\"tension\": -1}")) == "/units/tension");
  CHECK(error_field(doc("\"units\": {\"force\": 1}")) == "/units/force");
  CHECK(error_field(doc("\"sweep\": {\"from\": 0, \"to\": 1, \"steps\": 2}")) == "/sweep/control");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"area\", \"from\": 0, \"to\": 1, \"steps\": 2}")) ==
        "/sweep/control");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"t\", \"from\": \"a\", \"to\": 1, \"steps\": 2}")) ==
        "/sweep/from");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"t\", \"from\": 1, \"to\": 1, \"steps\": 2}")) ==
        "/sweep/to");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"t\", \"from\": 0, \"to\": 1, \"steps\": 0}")) ==
        "/sweep/steps");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"volume\", \"from\": -1, \"to\": 1, \"steps\": 2}")) ==
        "/sweep/from");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"t\", \"from\": 0, \"to\": 1, \"steps\": 2, "
                        "\"at_branch_end\": \"pause\"}")) == "/sweep/at_branch_end");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"t\", \"from\": 0, \"to\": 1, \"steps\": 2, \"x\": 1}")) ==
        "/sweep/x");
  CHECK(error_field(doc("\"sweep\": {\"control\": \"t\", \"from\": 0, \"to\": 1, \"steps\": 2}, "
                        "\"process\": {\"to\": [{\"type\": \"circle\", \"center\": [0, 0, 1], "
                        "\"normal\": [0, 0, 1], \"radius\": 1}]}")) == "/sweep");
  CHECK(error_field(doc("\"process\": {\"to\": [{\"type\": \"circle\", \"center\": [0, 0, 1], "
                        "\"normal\": [0, 0, 1], \"radius\": 1}], \"at_branch_end\": 1}")) ==
        "/process/at_branch_end");
}

TEST_CASE("report: a small sweep carries stability, forces in units and the branch fields") {
  engine::Problem p = protocol::parse_problem_text(doc(
      "\"vertices\": 300, \"units\": {\"length\": \"mm\", \"tension\": 0.07}, "
      "\"sweep\": {\"control\": \"volume\", \"from\": 0.8, \"to\": 1.2, \"steps\": 2}"));
  const engine::ProcessResult r = engine::solve_sweep(engine::build_initial_model(p), p, {});
  const json report = protocol::make_sweep_report(r, *p.sweep);
  REQUIRE(report.contains("sweep"));
  CHECK(report["sweep"]["control"] == "volume");
  CHECK(report["sweep"]["per_step"].size() == 3);
  CHECK(report["sweep"]["branch_end"] == false);
  CHECK(report["sweep"]["per_step"][1]["parameter"].get<double>() == doctest::Approx(1.0));
  CHECK(report["sweep"]["per_step"][1]["stability"]["stable"] == true);
  REQUIRE(report.contains("stability"));
  CHECK(report["stability"]["fixed_volume"]["index"] == 0);
  CHECK(report["stability"]["fixed_pressure"]["lowest"].size() >= 1);
  REQUIRE(report.contains("forces"));
  CHECK(report["forces"]["units"]["length"] == "mm");
  CHECK(report["forces"]["units"]["physical"] == true);
  CHECK(report["forces"]["boundaries"].size() == 1);
  CHECK(report["forces"]["boundaries"][0]["kind"] == "curve");
  // p = 2H in 1/mm times T in N/m: Pa = p * 0.07 / 1e-3.
  CHECK(report["pressure_pa"].get<double>() ==
        doctest::Approx(r.result.pressure_measured * 0.07 / 1e-3).epsilon(1e-9));
  // The film leaves the ring upward and inward (the cap bulges toward +z): the pull on it is
  // axial force is T times the perimeter times sin of the contact angle, well below 2 pi T.
  const double fz = report["forces"]["boundaries"][0]["force"][2].get<double>();
  CHECK(std::abs(fz) < 2 * 3.1416 * 0.07 * 1e-3);
  CHECK(std::abs(fz) > 0.0);

  // The lowest mode goes along as _MODE, in both frame formats.
  const std::vector<float> mode = protocol::mode_attribute(r.result);
  REQUIRE(mode.size() == static_cast<std::size_t>(r.result.model.mesh.num_vertices()));
  for (protocol::FrameFormat format : {protocol::FrameFormat::Draco, protocol::FrameFormat::Glb}) {
    protocol::FrameOptions options;
    options.format = format;
    const std::string glb = protocol::encode_mesh_glb(r.result.model.mesh, options, json::object(), &mode);
    const protocol::DecodedFrame f = protocol::decode_frame_glb(glb);
    REQUIRE(f.mode.size() == f.positions.size() / 3);
    float top = 0.0f;
    for (float m : f.mode) top = std::max(top, std::abs(m));
    CHECK(top == doctest::Approx(1.0).epsilon(2e-3));
    const protocol::DecodedFrame none = protocol::decode_frame_glb(protocol::encode_mesh_glb(r.result.model.mesh, options));
    CHECK(none.mode.empty());
  }
  const std::vector<float> wrong(3, 0.0f);
  CHECK_THROWS_AS(protocol::encode_mesh_glb(r.result.model.mesh, {}, json::object(), &wrong),
                  engine::InvalidInput);
}
