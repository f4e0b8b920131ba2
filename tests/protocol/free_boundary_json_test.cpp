// The free-boundary, cable, cluster and process problem fields (on_surface boundaries, cables and
// open polylines, bodies, support, process) and report fields (bodies, cables, contacts,
// orientable, events, process): what they parse into, the JSON pointer of every error, round trips,
// and the translation of engine fields to document pointers.
#include "plateau/protocol/job_json.hpp"
#include "plateau/protocol/messages.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "plateau/protocol/report_json.hpp"

#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

namespace {

using nlohmann::json;
using plateau::engine::BodyControl;
using plateau::engine::Curve;
using plateau::engine::InvalidInput;
using plateau::engine::Problem;
using plateau::engine::Surface;
using plateau::engine::Vec3;
namespace pp = plateau::protocol;

const json kPlane = {{"type", "plane"}, {"point", {0, 0, 0}}, {"normal", {0, 0, 2}}};

json on_surface(const json& surface = kPlane) {
  return {{"type", "on_surface"}, {"surface", surface}, {"center", {0, 0, 0}}, {"radius", 1.3}};
}

// The square frame of examples/cable_frame.json: three sides open, the fourth a cable.
json open_sides() {
  return {{"type", "polyline"}, {"closed", false}, {"points", {{0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {1, 1, 0}}}};
}
json cable(const json& from = {1, 1, 0}, const json& to = {0, 1, 0}, double length = 1.2) {
  return {{"type", "cable"}, {"from", from}, {"to", to}, {"length", length}};
}

json circle(double z, double radius = 1.0, const json& normal = {0, 0, 1}) {
  return {{"type", "circle"}, {"center", {0, 0, z}}, {"normal", normal}, {"radius", radius}};
}

json body(double x, double volume) { return {{"center", {x, 0, 0}}, {"volume", volume}}; }

std::string error_field(const json& doc) {
  try {
    pp::parse_problem(doc);
  } catch (const InvalidInput& e) {
    return e.field();
  }
  return "<accepted>";
}

std::string error_message(const json& doc) {
  try {
    pp::parse_problem(doc);
  } catch (const pp::ProblemError& e) {
    return e.message();
  }
  return "<accepted>";
}

}  // namespace

TEST_CASE("protocol free boundaries: an on_surface boundary parses into a SurfaceBoundary") {
  pp::BoundarySources sources;
  const Problem p = pp::parse_problem(
      json{{"boundaries", {on_surface()}}, {"control", {{"volume", 2.0943951024}}}}, sources);
  CHECK(p.boundaries.empty());
  CHECK(p.cables.empty());
  REQUIRE(p.surface_boundaries.size() == 1);
  const plateau::engine::SurfaceBoundary& b = p.surface_boundaries[0];
  CHECK(b.surface.kind() == Surface::Kind::Plane);
  CHECK(b.surface.axis() == Vec3(0, 0, 1));  // normalised
  CHECK(b.center == Vec3::Zero());
  CHECK(b.radius == 1.3);
  CHECK(sources.surfaces == std::vector<int>{0});

  const json sphere = {{"type", "sphere"}, {"center", {0, 0, -2}}, {"radius", 2}};
  const json cylinder = {{"type", "cylinder"}, {"point", {0, 0, 0}}, {"axis", {0, 3, 0}}, {"radius", 0.5}};
  const Problem ps = pp::parse_problem(json{{"boundaries", {on_surface(sphere)}}});
  CHECK(ps.surface_boundaries[0].surface.kind() == Surface::Kind::Sphere);
  CHECK(ps.surface_boundaries[0].surface.point() == Vec3(0, 0, -2));
  CHECK(ps.surface_boundaries[0].surface.radius() == 2.0);
  const Problem pc = pp::parse_problem(json{{"boundaries", {on_surface(cylinder)}}});
  CHECK(pc.surface_boundaries[0].surface.kind() == Surface::Kind::Cylinder);
  CHECK(pc.surface_boundaries[0].surface.axis() == Vec3(0, 1, 0));
  CHECK(pc.surface_boundaries[0].surface.radius() == 0.5);
}

TEST_CASE("protocol free boundaries: open polylines and cables parse into one loop") {
  pp::BoundarySources sources;
  // The cable first: the document order is free, the engine vectors are split by kind.
  const Problem p = pp::parse_problem(json{{"boundaries", {cable(), open_sides()}}}, sources);
  REQUIRE(p.boundaries.size() == 1);
  CHECK_FALSE(p.boundaries[0].closed());
  CHECK(p.boundaries[0].points().size() == 4);
  REQUIRE(p.cables.size() == 1);
  CHECK(p.cables[0].from == Vec3(1, 1, 0));
  CHECK(p.cables[0].to == Vec3(0, 1, 0));
  CHECK(p.cables[0].length == 1.2);
  CHECK(sources.curves == std::vector<int>{1});
  CHECK(sources.cables == std::vector<int>{0});

  // Two cables and two open polylines, pieces travelled in either direction.
  const json left = {{"type", "polyline"}, {"closed", false}, {"points", {{0, 0, 0}, {0, 1, 0}}}};
  const json right = {{"type", "polyline"}, {"closed", false}, {"points", {{1, 1, 0}, {1, 0, 0}}}};
  const Problem two = pp::parse_problem(
      json{{"boundaries", {left, cable({0, 1, 0}, {1, 1, 0}, 1.1), right, cable({0, 0, 0}, {1, 0, 0}, 1.1)}}});
  CHECK(two.boundaries.size() == 2);
  CHECK(two.cables.size() == 2);
  // Cables alone may close a loop too (a lens between two pinned points).
  CHECK(pp::parse_problem(json{{"boundaries", {cable({0, 0, 0}, {1, 0, 0}, 1.5), cable({1, 0, 0}, {0, 0, 0}, 1.5)}}})
            .cables.size() == 2);
  // "closed": true is the default spelled out.
  const json closed = {{"type", "polyline"}, {"closed", true}, {"points", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}}};
  CHECK(pp::parse_problem(json{{"boundaries", {closed}}}).boundaries[0].closed());
}

TEST_CASE("protocol free boundaries: bodies, support and process parse as the format says") {
  const Problem p = pp::parse_problem(json{
      {"bodies",
       {body(-0.4, 1.0), {{"center", {0.4, 0, 0}}, {"volume", 0.5}, {"radius", 0.6}},
        {{"center", {0, 1, 0}}, {"pressure", 3.0}, {"radius", 0.7}}, {{"center", {0, 2, 0}}, {"volume", 2}, {"radius", 0}}}},
      {"support", kPlane}});
  REQUIRE(p.bodies.size() == 4);
  CHECK(p.bodies[0].center == Vec3(-0.4, 0, 0));
  CHECK(p.bodies[0].control.kind == BodyControl::Kind::Volume);
  CHECK(p.bodies[0].control.value == 1.0);
  CHECK(p.bodies[0].radius == 0.0);  // from the volume
  CHECK(p.bodies[1].radius == 0.6);
  CHECK(p.bodies[2].control.kind == BodyControl::Kind::Pressure);
  CHECK(p.bodies[2].control.value == 3.0);
  CHECK(p.bodies[2].radius == 0.7);
  CHECK(p.bodies[3].radius == 0.0);  // 0 spelled out: from the volume
  REQUIRE(p.support);
  CHECK(p.support->kind() == Surface::Kind::Plane);

  const Problem q = pp::parse_problem(json{{"boundaries", {circle(0.4), circle(-0.4)}},
                                           {"process", {{"to", {circle(0.6), circle(-0.6, 1.2)}}}}});
  REQUIRE(q.process);
  CHECK(q.process->steps == 10);  // the default
  REQUIRE(q.process->to.size() == 2);
  CHECK(q.process->to[1].center() == Vec3(0, 0, -0.6));
  CHECK(q.process->to[1].radius() == 1.2);
  const Problem r = pp::parse_problem(json{{"boundaries", {circle(0.4)}},
                                           {"process", {{"to", {circle(0.6)}}, {"steps", 3}}}});
  CHECK(r.process->steps == 3);
}

TEST_CASE("protocol free boundaries: every bad new field is reported at its JSON pointer") {
  struct Case {
    json doc;
    std::string field;
  };
  json no_points = open_sides();
  no_points["points"] = {{0, 1, 0}};
  json same_ends = open_sides();
  same_ends["points"] = {{0, 1, 0}, {0, 0, 0}, {0, 1, 0}};
  json bad_closed = open_sides();
  bad_closed["closed"] = "no";
  json no_surface = on_surface();
  no_surface.erase("surface");
  json zero_normal = on_surface({{"type", "plane"}, {"point", {0, 0, 0}}, {"normal", {0, 0, 0}}});
  json bad_surface = on_surface({{"type", "torus"}});
  json sphere_extra = on_surface({{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}, {"normal", {0, 0, 1}}});
  json cyl_radius = on_surface({{"type", "cylinder"}, {"point", {0, 0, 0}}, {"axis", {0, 0, 1}}, {"radius", -1}});
  json on_radius = on_surface();
  on_radius["radius"] = 0;
  json long_text = cable();
  long_text["length"] = "long";
  json cable_extra = cable();
  cable_extra["tension"] = 1;
  const json left = {{"type", "polyline"}, {"closed", false}, {"points", {{0, 0, 0}, {0, 1, 0}}}};
  const json far_left = {{"type", "polyline"}, {"closed", false}, {"points", {{5, 0, 0}, {5, 1, 0}}}};
  const json sphere_end = {{"type", "on_surface"},
                           {"surface", {{"type", "sphere"}, {"center", {0, 0, -1}}, {"radius", 1}}}};
  const std::vector<Case> cases = {
      {{{"boundaries", {no_points, cable()}}}, "/boundaries/0/points"},
      {{{"boundaries", {same_ends, cable()}}}, "/boundaries/0/points/2"},
      {{{"boundaries", {bad_closed, cable()}}}, "/boundaries/0/closed"},
      {{{"boundaries", {open_sides()}}}, "/boundaries/0/closed"},  // no cable closes it
      {{{"boundaries", {{{"type", "cable"}}}}}, "/boundaries/0/from"},
      {{{"boundaries", {open_sides(), cable({1, 1, 0}, {0, 1, 0}, 1.0)}}}, "/boundaries/1/length"},  // = chord
      {{{"boundaries", {open_sides(), cable({1, 1, 0}, {0, 1, 0}, 0.5)}}}, "/boundaries/1/length"},
      {{{"boundaries", {open_sides(), cable({1, 1, 0}, {1, 1, 0}, 1.0)}}}, "/boundaries/1/to"},
      {{{"boundaries", {open_sides(), long_text}}}, "/boundaries/1/length"},
      {{{"boundaries", {open_sides(), cable_extra}}}, "/boundaries/1/tension"},
      // The cable's far end meets nothing, and so the polyline's first point meets nothing: the
      // chaining walks from the first piece and names the end it cannot continue from.
      {{{"boundaries", {open_sides(), cable({1, 1, 0}, {0, 2, 0}, 2.0)}}}, "/boundaries/0/points/0"},
      // Two separate loops.
      {{{"boundaries", {left, cable({0, 0, 0}, {0, 1, 0}, 1.5), far_left, cable({5, 0, 0}, {5, 1, 0}, 1.5)}}},
       "/boundaries"},
      // Three ends at one point.
      {{{"boundaries", {open_sides(), cable(), cable({1, 1, 0}, {0, 1, 0}, 1.3)}}}, "/boundaries/0/points/0"},
      {{{"boundaries", {open_sides(), cable(), circle(0)}}}, "/boundaries/2"},  // a closed curve beside
      {{{"boundaries", {open_sides(), cable()}}, {"initial", {{"type", "disk"}}}}, "/initial/type"},
      {{{"boundaries", {no_surface}}}, "/boundaries/0/surface"},
      {{{"boundaries", {zero_normal}}}, "/boundaries/0/surface/normal"},
      {{{"boundaries", {bad_surface}}}, "/boundaries/0/surface/type"},
      {{{"boundaries", {sphere_extra}}}, "/boundaries/0/surface/normal"},
      {{{"boundaries", {cyl_radius}}}, "/boundaries/0/surface/radius"},
      {{{"boundaries", {on_radius}}}, "/boundaries/0/radius"},
      {{{"boundaries", {circle(1), on_surface(), on_surface()}}}, "/boundaries"},  // three loops
      {{{"boundaries", {on_surface(), cable()}}}, "/boundaries/1"},  // a cable beside a contact line
      {{{"boundaries", {on_surface()}}, {"initial", {{"type", "disk"}}}}, "/initial/type"},
      {{{"boundaries", {{{"type", "spline"}}}}}, "/boundaries/0/type"},
      {{{"bodies", json::object()}}, "/bodies"},
      {{{"bodies", {5}}}, "/bodies/0"},
      {{{"bodies", {{{"volume", 1}}}}}, "/bodies/0/center"},
      {{{"bodies", {{{"center", {0, 0, 0}}}}}}, "/bodies/0"},
      {{{"bodies", {{{"center", {0, 0, 0}}, {"volume", 1}, {"pressure", 1}, {"radius", 1}}}}}, "/bodies/0"},
      {{{"bodies", {body(0, 1), body(1, 0)}}}, "/bodies/1/volume"},
      {{{"bodies", {body(0, 1), body(1, -1)}}}, "/bodies/1/volume"},
      {{{"bodies", {body(0, 1), body(1, 1e30)}}}, "/bodies/1/volume"},
      {{{"bodies", {body(0, 1), {{"center", {0, 0, 0}}, {"pressure", 2}}}}}, "/bodies/1/radius"},
      {{{"bodies", {body(0, 1), {{"center", {0, 0, 0}}, {"pressure", -2}, {"radius", 1}}}}}, "/bodies/1/pressure"},
      {{{"bodies", {body(0, 1), {{"center", {0, 0, 0}}, {"volume", 1}, {"radius", -1}}}}}, "/bodies/1/radius"},
      {{{"bodies", {body(0, 1), {{"center", {0, 0, 0}}, {"volume", 1}, {"colour", "red"}}}}}, "/bodies/1/colour"},
      {{{"bodies", {body(0, 1)}}, {"boundaries", {circle(0)}}}, "/boundaries"},
      {{{"bodies", {body(0, 1)}}, {"control", {{"volume", 1}}}}, "/control"},
      {{{"bodies", {body(0, 1)}}, {"initial", {{"type", "sphere"}}}}, "/initial/type"},
      {{{"support", kPlane}}, "/support"},  // no bodies
      {{{"bodies", {body(0, 1)}}, {"support", {{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}}}},
       "/support/type"},
      {{{"bodies", {body(0, 1)}}, {"support", {{"type", "plane"}, {"point", {0, 0, 0}}}}}, "/support/normal"},
      {{{"bodies", {body(0, 1)}}, {"support", "table"}}, "/support"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {circle(1)}}, {"steps", 0}}}}, "/process/steps"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {circle(1)}}, {"steps", 10001}}}}, "/process/steps"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {circle(1)}}, {"steps", 2.5}}}}, "/process/steps"},
      {{{"boundaries", {circle(0)}}, {"process", {{"steps", 2}}}}, "/process/to"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {circle(1)}}, {"speed", 2}}}}, "/process/speed"},
      {{{"boundaries", {circle(0), circle(1)}}, {"process", {{"to", {circle(1)}}}}}, "/process/to"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {{{"type", "polyline"}, {"points", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}}}}}}}},
       "/process/to/0/type"},
      {{{"boundaries", {{{"type", "polyline"}, {"points", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}}}}},
        {"process", {{"to", {{{"type", "polyline"}, {"points", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}}}}}}}},
       "/process/to/0/points"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {circle(1, 1.0, {0, 0, -1})}}}}}, "/process/to/0/normal"},
      {{{"boundaries", {circle(0)}}, {"process", {{"to", {on_surface()}}}}}, "/process/to/0/type"},
      {{{"boundaries", {open_sides(), cable()}}, {"process", {{"to", {circle(1), circle(2)}}}}}, "/process"},
      {{{"boundaries", {on_surface()}}, {"process", {{"to", {circle(1)}}}}}, "/process/to/0/type"},
      {{{"boundaries", {on_surface()}}, {"process", {{"to", {on_surface()}}}}}, "/process/to/0/center"},
      {{{"boundaries", {on_surface()}}, {"process", {{"to", {sphere_end}}}}}, "/process/to/0/surface/type"},
      {{{"process", {{"to", json::array()}}}}, "/process"},  // nothing to move
      {{{"bodies", {body(0, 1)}}, {"process", {{"to", json::array()}}}}, "/process"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.doc.dump());
    CHECK(error_field(c.doc) == c.field);
  }
  // The messages say what was expected.
  CHECK(error_message(json{{"boundaries", {open_sides()}}}).find("cables") != std::string::npos);
  CHECK(error_message(json{{"boundaries", {open_sides(), cable({1, 1, 0}, {0, 1, 0}, 0.5)}}})
            .find("greater than the distance") != std::string::npos);
  CHECK(error_message(json{{"bodies", {body(0, 1)}}, {"control", {{"t", 0}}}}).find("each body") !=
        std::string::npos);
}

TEST_CASE("protocol free boundaries: a start message carries the new fields and their sources") {
  // Refused: three loops have no automatic initial surface.
  const json problem = {{"boundaries", {circle(1.0), on_surface(), on_surface()}}};
  const json start = {{"protocol", 1}, {"type", "start"}, {"problem", problem}};
  try {
    pp::parse_client_message_json(start);
    FAIL("accepted three loops with on_surface boundaries");
  } catch (const pp::ProblemError& e) {
    CHECK(e.field() == "/problem/boundaries");
  }
  const json bubble = {{"protocol", 1}, {"type", "start"},
                       {"problem", {{"boundaries", {on_surface()}}, {"control", {{"volume", 2.0}}}}}};
  const auto m = std::get<pp::StartMessage>(pp::parse_client_message_json(bubble));
  CHECK(m.problem.surface_boundaries.size() == 1);
  CHECK(m.sources.surfaces == std::vector<int>{0});
  // Written and read again, the same document.
  const json again = pp::to_json(pp::ClientMessage{m});
  CHECK(pp::to_json(pp::parse_client_message_json(again)) == again);
  const json process = {{"protocol", 1}, {"type", "start"},
                        {"problem", {{"boundaries", {circle(0.4), circle(-0.4)}},
                                     {"process", {{"to", {circle(0.6), circle(-0.6)}}, {"steps", 3}}}}}};
  const auto p = std::get<pp::StartMessage>(pp::parse_client_message_json(process));
  REQUIRE(p.problem.process);
  CHECK(p.problem.process->steps == 3);
}

TEST_CASE("protocol free boundaries: set_boundaries and process.to take fixed closed curves only") {
  CHECK_THROWS_WITH_AS(pp::parse_boundaries(json::array({on_surface()}), "/boundaries"),
                       doctest::Contains("/boundaries/0/type"), pp::ProblemError);
  CHECK_THROWS_WITH_AS(pp::parse_boundaries(json::array({cable()}), "/boundaries"),
                       doctest::Contains("/boundaries/0/type"), pp::ProblemError);
  CHECK_THROWS_WITH_AS(pp::parse_boundaries(json::array({open_sides()}), "/boundaries"),
                       doctest::Contains("/boundaries/0/closed"), pp::ProblemError);
  const json message = {{"protocol", 1}, {"type", "set_boundaries"}, {"boundaries", {circle(0), cable()}}};
  try {
    pp::parse_client_message_json(message);
    FAIL("accepted a cable in set_boundaries");
  } catch (const pp::ProblemError& e) {
    CHECK(e.field() == "/boundaries/1/type");
  }
}

TEST_CASE("protocol free boundaries: new problems round-trip through problem_to_json") {
  const std::vector<json> docs = {
      json{{"boundaries", {on_surface()}}, {"control", {{"volume", 2.0943951024}}}, {"vertices", 1500}},
      json{{"boundaries", {on_surface({{"type", "cylinder"}, {"point", {1, 2, 3}}, {"axis", {1, 1, 0}}, {"radius", 0.5}})}}},
      json{{"boundaries", {on_surface({{"type", "sphere"}, {"center", {0, 0, -1}}, {"radius", 1}})}}},
      json{{"boundaries", {cable(), open_sides()}}, {"boundary_mode", "pin"}},
      json{{"bodies", {body(-0.4, 1), {{"center", {0.4, 0, 0}}, {"pressure", 3}, {"radius", 0.7}}}}, {"support", kPlane}},
      json{{"boundaries", {circle(0.4), circle(-0.4)}}, {"initial", {{"type", "tube"}}},
           {"process", {{"to", {circle(0.6), circle(-0.6)}}, {"steps", 3}}}},
  };
  for (const json& d : docs) {
    CAPTURE(d.dump());
    const Problem a = pp::parse_problem(d);
    const json written = pp::problem_to_json(a);
    pp::BoundarySources sources;
    const Problem b = pp::parse_problem(written, sources);
    // Written again, the document is a fixed point (canonical boundary order).
    CHECK(pp::problem_to_json(b) == written);
    CHECK(sources.curves == pp::BoundarySources::canonical(b).curves);
    CHECK(sources.surfaces == pp::BoundarySources::canonical(b).surfaces);
    CHECK(sources.cables == pp::BoundarySources::canonical(b).cables);
    REQUIRE(a.surface_boundaries.size() == b.surface_boundaries.size());
    for (std::size_t i = 0; i < a.surface_boundaries.size(); ++i) {
      CHECK(a.surface_boundaries[i].surface.kind() == b.surface_boundaries[i].surface.kind());
      CHECK((a.surface_boundaries[i].surface.axis() - b.surface_boundaries[i].surface.axis()).norm() < 1e-15);
      CHECK(a.surface_boundaries[i].surface.point() == b.surface_boundaries[i].surface.point());
      CHECK(a.surface_boundaries[i].surface.radius() == b.surface_boundaries[i].surface.radius());
      CHECK(a.surface_boundaries[i].radius == b.surface_boundaries[i].radius);
    }
    REQUIRE(a.cables.size() == b.cables.size());
    for (std::size_t i = 0; i < a.cables.size(); ++i) {
      CHECK(a.cables[i].from == b.cables[i].from);
      CHECK(a.cables[i].to == b.cables[i].to);
      CHECK(a.cables[i].length == b.cables[i].length);
    }
    REQUIRE(a.boundaries.size() == b.boundaries.size());
    for (std::size_t i = 0; i < a.boundaries.size(); ++i) CHECK(a.boundaries[i].closed() == b.boundaries[i].closed());
    REQUIRE(a.bodies.size() == b.bodies.size());
    for (std::size_t i = 0; i < a.bodies.size(); ++i) {
      CHECK(a.bodies[i].center == b.bodies[i].center);
      CHECK(a.bodies[i].radius == b.bodies[i].radius);
      CHECK(a.bodies[i].control.kind == b.bodies[i].control.kind);
      CHECK(a.bodies[i].control.value == b.bodies[i].control.value);
    }
    CHECK(a.support.has_value() == b.support.has_value());
    REQUIRE(a.process.has_value() == b.process.has_value());
    if (a.process) {
      CHECK(a.process->steps == b.process->steps);
      REQUIRE(a.process->to.size() == b.process->to.size());
      for (std::size_t i = 0; i < a.process->to.size(); ++i) {
        CHECK(a.process->to[i].center() == b.process->to[i].center());
      }
    }
  }
  // A cluster's document carries no control (the parser would refuse one).
  const json cluster = pp::problem_to_json(pp::parse_problem(docs[4]));
  CHECK_FALSE(cluster.contains("control"));
  CHECK(cluster["boundaries"] == json::array());
}

TEST_CASE("protocol free boundaries: engine fields are translated to the document's pointers") {
  // Document: 0 cable, 1 open polyline, 2 cable.
  const json left = {{"type", "polyline"}, {"closed", false}, {"points", {{0, 0, 0}, {0, 1, 0}}}};
  const json doc = {{"boundaries", {cable({1, 0, 0}, {0, 0, 0}, 1.5), left, cable({0, 1, 0}, {1, 0, 0}, 2.0)}}};
  pp::BoundarySources sources;
  pp::parse_problem(doc, sources);
  CHECK(sources.curves == std::vector<int>{1});
  CHECK(sources.cables == std::vector<int>{0, 2});
  CHECK(pp::document_pointer("/cables/1/length", sources) == "/boundaries/2/length");
  CHECK(pp::document_pointer("/cables/0", sources) == "/boundaries/0");
  CHECK(pp::document_pointer("/boundaries/0/points/1", sources) == "/boundaries/1/points/1");
  CHECK(pp::document_pointer("/boundaries", sources) == "/boundaries");
  CHECK(pp::document_pointer("/cables/7", sources) == "/cables/7");  // not covered: unchanged
  CHECK(pp::document_pointer("/cables/1x", sources) == "/cables/1x");
  CHECK(pp::document_pointer("/bodies/1/volume", sources) == "/bodies/1/volume");
  CHECK(pp::document_pointer("/process/to/0", sources) == "/process/to/0");
  CHECK(pp::document_pointer("vertex 12", sources) == "vertex 12");

  // An on_surface boundary after nothing: "/boundaries/0" and "/surface_boundaries/0" are it.
  pp::BoundarySources one;
  pp::parse_problem(json{{"boundaries", {on_surface()}}}, one);
  CHECK(pp::document_pointer("/surface_boundaries/0/radius", one) == "/boundaries/0/radius");
  CHECK(pp::document_pointer("/boundaries/0/radius", one) == "/boundaries/0/radius");

  const InvalidInput moved = pp::in_document(InvalidInput("/cables/1/length", "too short"), sources);
  CHECK(moved.field() == "/boundaries/2/length");
  CHECK(std::string(moved.what()) == "/boundaries/2/length: too short");
  // A ProblemError keeps its message without the old field.
  const InvalidInput from_problem = pp::in_document(pp::ProblemError("/cables/0", "bad"), sources);
  CHECK(std::string(from_problem.what()) == "/boundaries/0: bad");
  const pp::ErrorMessage e = pp::make_error(moved);
  CHECK(e.pointer == "/boundaries/2/length");
}

TEST_CASE("protocol free boundaries: reports carry bodies, cables, contacts, orientable and events") {
  plateau::engine::SolveResult result;
  result.model = plateau::test::free_model(plateau::test::icosphere(1, 1.0));
  result.status.orientable = false;
  result.reason = plateau::engine::StopReason::Converged;
  result.bodies = {{1.0000001, 1.0, 4.2}, {0.5, 0.5, std::nan("")}};
  result.cables = {{1.2, 1.2, 0.61}};
  result.contacts = {{0, 90.2, 88.9, 91.4}};
  result.events = {{120, "the film became two-sided (orientable)",
                    plateau::engine::SolverEvent::Kind::Topology, 500, 500},
                   {300, "density", plateau::engine::SolverEvent::Kind::VertexCount, 500, 540}};
  const json r = pp::make_report(result);
  CHECK(r["orientable"] == false);
  REQUIRE(r["bodies"].size() == 2);
  CHECK(r["bodies"][0] == json{{"volume", 1.0000001}, {"target", 1.0}, {"pressure", 4.2}});
  CHECK(r["bodies"][1]["pressure"].is_null());
  CHECK(r["cables"] == json::array({{{"length", 1.2}, {"target", 1.2}, {"tension", 0.61}}}));
  CHECK(r["contacts"] ==
        json::array({{{"surface", 0}, {"mean_deg", 90.2}, {"min_deg", 88.9}, {"max_deg", 91.4},
                      {"std_deg", 0.0}, {"count", 0}, {"center", {0.0, 0.0, 0.0}}, {"radius", 0.0}}}));
  REQUIRE(r["events"].size() == 2);
  CHECK(r["events"][0] == json{{"iteration", 120},
                               {"kind", "topology"},
                               {"description", "the film became two-sided (orientable)"},
                               {"vertices_before", 500},
                               {"vertices_after", 500}});
  CHECK(r["events"][1]["kind"] == "vertex_count");
  CHECK_FALSE(r.contains("process"));
  // Without any, the arrays are there and empty.
  plateau::engine::SolveResult nothing;
  nothing.model = result.model;
  const json plain = pp::make_report(nothing);
  CHECK(plain["bodies"] == json::array());
  CHECK(plain["cables"] == json::array());
  CHECK(plain["contacts"] == json::array());
  CHECK(plain["events"] == json::array());
  CHECK(plain["orientable"] == true);

  plateau::engine::ProcessResult process;
  process.result = result;
  process.steps_done = 2;
  process.per_step.resize(3);
  process.per_step[0].iteration = 400;
  process.per_step[0].orientable = false;
  process.per_step[2].area = 8.5;
  process.step_of_event = {1, 2};
  const json pr = pp::make_report(process, 3);
  REQUIRE(pr.contains("process"));
  CHECK(pr["process"]["steps"] == 3);
  CHECK(pr["process"]["steps_done"] == 2);
  REQUIRE(pr["process"]["per_step"].size() == 3);
  CHECK(pr["process"]["per_step"][0]["step"] == 0);
  CHECK(pr["process"]["per_step"][0]["iteration"] == 400);
  CHECK(pr["process"]["per_step"][0]["orientable"] == false);
  CHECK(pr["process"]["per_step"][2]["area"] == 8.5);
  CHECK(pr["events"][0]["step"] == 1);
  CHECK(pr["events"][1]["step"] == 2);
}

TEST_CASE("protocol free boundaries: status messages and job records carry orientable and the step") {
  pp::StatusMessage s;
  s.orientable = false;
  s.step = 4;
  const json doc = pp::to_json(pp::ServerMessage{s});
  CHECK(doc["orientable"] == false);
  CHECK(doc["step"] == 4);
  const auto back = std::get<pp::StatusMessage>(pp::parse_server_message_json(doc));
  CHECK_FALSE(back.orientable);
  CHECK(back.step == 4);
  // Outside a process there is no step; an old status without orientable reads as two-sided.
  json plain = pp::to_json(pp::ServerMessage{pp::StatusMessage{}});
  CHECK_FALSE(plain.contains("step"));
  plain.erase("orientable");
  const auto old = std::get<pp::StatusMessage>(pp::parse_server_message_json(plain));
  CHECK(old.orientable);
  CHECK(old.step == -1);
  json bad = doc;
  bad["step"] = -1;
  CHECK_THROWS_WITH_AS(pp::parse_server_message_json(bad), doctest::Contains("/step"), pp::ProblemError);

  pp::JobRecord job;
  job.id = "abc";
  job.state = pp::JobState::Running;
  job.status = plateau::engine::IterationStatus{};
  job.status->orientable = false;
  job.step = 2;
  const json record = pp::job_record_json(job);
  CHECK(record["status"]["orientable"] == false);
  CHECK(record["status"]["step"] == 2);
  const pp::JobRecord again = pp::parse_job_record(record);
  REQUIRE(again.step);
  CHECK(*again.step == 2);
  CHECK_FALSE(again.status->orientable);
  job.step.reset();
  CHECK_FALSE(pp::job_record_json(job)["status"].contains("step"));
}

TEST_CASE("protocol: contact lines combine with curves and each other, and their supports move in a process") {
  const json lower = {{"type", "plane"}, {"point", {0, 0, -0.5}}, {"normal", {0, 0, 1}}};
  const json upper = {{"type", "plane"}, {"point", {0, 0, 0.5}}, {"normal", {0, 0, -1}}};
  const json upper_far = {{"type", "plane"}, {"point", {0, 0, 2}}, {"normal", {0, 0, -1}}};
  // A bridge between two plates, the circles by default: no center, no radius.
  const json bare_lower = {{"type", "on_surface"}, {"surface", lower}};
  const json bare_upper = {{"type", "on_surface"}, {"surface", upper}};
  const json doc = {{"boundaries", {bare_lower, bare_upper}},
                    {"control", {{"volume", 2}}},
                    {"process", {{"to", {{{"type", "on_surface"}, {"surface", lower}},
                                         {{"type", "on_surface"}, {"surface", upper_far}}}},
                                 {"steps", 4}}}};
  pp::BoundarySources sources;
  const Problem p = pp::parse_problem(doc, sources);
  REQUIRE(p.surface_boundaries.size() == 2);
  CHECK_FALSE(p.surface_boundaries[0].center.has_value());
  CHECK_FALSE(p.surface_boundaries[1].radius.has_value());
  REQUIRE(p.process);
  REQUIRE(p.process->supports_to.size() == 2);
  CHECK(p.process->supports_to[1].point() == Vec3(0, 0, 2));
  CHECK(p.process->to.empty());
  // The document round-trips, defaults left out.
  const json back = pp::problem_to_json(p);
  CHECK_FALSE(back["boundaries"][0].contains("center"));
  CHECK_FALSE(back["boundaries"][0].contains("radius"));
  const Problem q = pp::parse_problem(back);
  REQUIRE(q.process);
  CHECK(q.process->supports_to.size() == 2);
  CHECK(q.process->supports_to[1].point() == Vec3(0, 0, 2));
  // A ring over a table.
  const Problem ring = pp::parse_problem(json{{"boundaries", {circle(0.6, 1.185465), bare_lower}}});
  CHECK(ring.boundaries.size() == 1);
  CHECK(ring.surface_boundaries.size() == 1);
  // Engine errors about contact line k map to its document item.
  CHECK(pp::document_pointer("/surface_boundaries/0/radius", sources) == "/boundaries/0/radius");
  pp::BoundarySources mixed;
  pp::parse_problem(json{{"boundaries", {bare_lower, circle(0.6)}}}, mixed);
  CHECK(pp::document_pointer("/surface_boundaries/0/surface", mixed) == "/boundaries/0/surface");
  CHECK(pp::document_pointer("/boundaries/0", mixed) == "/boundaries/1");
}
