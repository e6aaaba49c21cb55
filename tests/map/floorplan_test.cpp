// Floor-plan loading, queries and the validator's messages for each kind of bad plan.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <wayfinder/core/error.h>
#include <wayfinder/map/floorplan.h>
#include "wf_paths.h"

namespace wm = wayfinder::map;
using nlohmann::json;

namespace {

std::string buildingPath(const std::string& name) {
  return std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/" + name + ".json";
}

json officeJson() {
  std::ifstream in(buildingPath("office"));
  return json::parse(in);
}

// The InputError message for a plan, or "" if it loads.
std::string loadError(const json& j) {
  try {
    wm::FloorPlan::fromJson(j.dump(), "test");
  } catch (const wayfinder::InputError& e) {
    return e.what();
  }
  return {};
}

json& findById(json& list, const std::string& id) {
  for (json& e : list)
    if (e.value("id", "") == id) return e;
  throw std::runtime_error("no element " + id);
}

}  // namespace

TEST(FloorPlan, BundledBuildingsLoad) {
  for (const char* name : {"office", "library", "station", "corridor_repetitive"}) {
    SCOPED_TRACE(name);
    const wm::FloorPlan plan = wm::loadFloorPlan(buildingPath(name));
    EXPECT_EQ(plan.validate(), "");
    EXPECT_EQ(plan.componentCount(), 1);
    EXPECT_GT(plan.destinations().size(), 5u);
    EXPECT_GT(plan.edges().size(), plan.nodes().size() - 1);
  }
}

TEST(FloorPlan, OfficeContents) {
  const wm::FloorPlan plan = wm::loadFloorPlan(buildingPath("office"));
  ASSERT_EQ(plan.floors().size(), 2u);
  EXPECT_EQ(plan.floors()[1].elevation_m, 3.5);
  int rooms = 0;
  for (const auto& d : plan.destinations())
    if (d.kind == wm::DestinationKind::Room && d.floor == 0) ++rooms;
  EXPECT_EQ(rooms, 12);
  const wm::Destination* r305 = plan.findDestination("305");
  ASSERT_NE(r305, nullptr);
  EXPECT_EQ(r305->name, "Room 305");
  ASSERT_NE(plan.findDestination("room 305"), nullptr);
  ASSERT_NE(plan.findDestination("help desk"), nullptr);
  EXPECT_EQ(plan.destinationsOfKind(wm::DestinationKind::Elevator).size(), 2u);
  EXPECT_EQ(plan.findDestination("999"), nullptr);
  // The door of room 305 faces the corridor (north, +y): its node is 0.6 m in front.
  const auto& node = plan.nodes()[r305->node];
  EXPECT_NEAR(node.position.y(), 4.6, 1e-9);
  const auto near = plan.doorsNear(0, {25.0, 4.2}, 1.0);
  ASSERT_FALSE(near.empty());
  EXPECT_EQ(plan.floors()[0].doors[near[0]].sign_text, "305");
  EXPECT_NEAR(plan.floors()[0].doors[near[0]].facing_rad, M_PI / 2, 1e-9);
  EXPECT_EQ(plan.nearestNode(0, {5.1, 5.1}), plan.nodeIndex("f3_j_sw"));
  EXPECT_EQ(plan.floors()[0].areas[plan.areaAt(0, {15.0, 5.0})].kind, wm::AreaKind::Corridor);
  EXPECT_NEAR(plan.distanceToWall(0, {15.0, 5.0}), 1.0, 1e-9);
  EXPECT_FALSE(plan.lineOfSight(0, {15.0, 5.0}, {15.0, 2.0}));  // through the corridor wall
  EXPECT_TRUE(plan.lineOfSight(0, {7.0, 5.0}, {23.0, 5.0}));
  EXPECT_FALSE(plan.lineOfSight(0, {25.0, 5.0}, {25.0, 3.0}));       // door 305 is closed
  EXPECT_TRUE(plan.lineOfSight(0, {25.0, 5.0}, {25.0, 3.0}, true));  // but walkable
  // Derived edges: lengths are planar distances, no edge crosses a wall.
  EXPECT_TRUE(plan.graphDerived());
  for (const auto& e : plan.edges()) {
    if (e.kind != wm::EdgeKind::Walk) continue;
    const auto& A = plan.nodes()[e.a];
    const auto& B = plan.nodes()[e.b];
    EXPECT_NEAR(e.length_m, (A.position - B.position).norm(), 1e-9);
    EXPECT_TRUE(plan.lineOfSight(A.floor, A.position, B.position, true)) << A.id << " - " << B.id;
  }
  // Elevator and stairs links join the floors.
  ASSERT_EQ(plan.links().size(), 2u);
  EXPECT_NE(plan.nodes()[plan.links()[0].nodes[0]].floor,
            plan.nodes()[plan.links()[0].nodes[1]].floor);
}

TEST(FloorPlan, ExplicitEdgesAreKeptWithGivenLengths) {
  json j = json::parse(R"({"name": "tiny", "floors": [{"id": "1",
    "walls": [{"id": "w", "points": [[0,0],[10,0],[10,3],[0,3]], "closed": true}],
    "doors": [{"id": "d1", "position": [5, 0], "sign": "101", "facing_rad": 1.5707963}]}],
    "graph": {"nodes": [{"id": "a", "position": [1, 1.5]}, {"id": "b", "position": [9, 1.5]}],
              "edges": [{"a": "a", "b": "b", "length_m": 8.5}, {"a": "a", "b": "n_d1"},
                        {"a": "n_d1", "b": "b"}]},
    "destinations": [{"id": "r101", "number": "101", "door": "d1"},
                     {"id": "end", "kind": "exit", "node": "b"}]})");
  const wm::FloorPlan plan = wm::FloorPlan::fromJson(j.dump());
  EXPECT_FALSE(plan.graphDerived());
  ASSERT_EQ(plan.edges().size(), 3u);
  EXPECT_DOUBLE_EQ(plan.edges()[0].length_m, 8.5);
  EXPECT_NEAR(plan.edges()[1].length_m, std::hypot(4.0, 0.9), 1e-6);
  EXPECT_EQ(plan.findDestination("101")->node, plan.nodeIndex("n_d1"));
}

TEST(FloorPlanValidator, PolygonNotClosed) {
  json j = officeJson();
  json& area = findById(j["floors"][0]["areas"], "f3_r305");
  area["polygon"].erase(area["polygon"].size() - 1);
  const std::string e = loadError(j);
  EXPECT_NE(e.find("area 'f3_r305': polygon not closed"), std::string::npos) << e;
}

TEST(FloorPlanValidator, DoorNotOnWall) {
  json j = officeJson();
  findById(j["floors"][0]["doors"], "f3_d305")["position"] = {25.0, 4.42};
  const std::string e = loadError(j);
  EXPECT_NE(e.find("door 'f3_d305': not on any wall (nearest 0.42 m"), std::string::npos) << e;
}

TEST(FloorPlanValidator, EdgeToUnknownNode) {
  json j = officeJson();
  j["graph"]["edges"] = json::array({{{"a", "f3_j_sw"}, {"b", "nowhere"}}});
  const std::string e = loadError(j);
  EXPECT_NE(e.find("edge 'f3_j_sw' - 'nowhere': unknown node 'nowhere'"), std::string::npos) << e;
}

TEST(FloorPlanValidator, DuplicateRoomNumber) {
  json j = officeJson();
  findById(j["floors"][0]["areas"], "f3_r304")["number"] = "305";
  const std::string e = loadError(j);
  EXPECT_NE(e.find("duplicate room number '305'"), std::string::npos) << e;
  EXPECT_NE(e.find("f3_r304"), std::string::npos) << e;
}

TEST(FloorPlanValidator, UnreachableDestination) {
  json j = officeJson();
  // A help point behind the outer wall, outside the building: no edge can reach it.
  j["graph"]["nodes"].push_back({{"id", "outside"}, {"floor", "3"}, {"position", {15.0, -3.0}}});
  j["destinations"].push_back({{"id", "bus_stop"}, {"kind", "exit"}, {"node", "outside"}});
  const std::string e = loadError(j);
  EXPECT_NE(e.find("destination 'bus_stop' (node 'outside'): unreachable"), std::string::npos) << e;
}

TEST(FloorPlanValidator, OtherMistakesNameTheElement) {
  {
    json j = officeJson();
    j["destinations"].push_back({{"id", "x"}, {"node", "ghost"}});
    EXPECT_NE(loadError(j).find("destination 'x': unknown node 'ghost'"), std::string::npos);
  }
  {
    json j = officeJson();
    findById(j["floors"][0]["obstacles"], "f3_desk")["kind"] = "sofa";
    EXPECT_NE(loadError(j).find("obstacle 'f3_desk': unknown kind 'sofa'"), std::string::npos);
  }
  {
    json j = officeJson();
    findById(j["floors"][0]["doors"], "f3_d305")["wall"] = "f3_nope";
    EXPECT_NE(loadError(j).find("door 'f3_d305': unknown wall 'f3_nope'"), std::string::npos);
  }
  EXPECT_NE(loadError(json::parse("{\"floors\": []}")).find("at least one floor"),
            std::string::npos);
  EXPECT_THROW(wm::loadFloorPlan("/nonexistent/plan.json"), wayfinder::IoError);
  EXPECT_THROW(wm::FloorPlan::fromJson("{not json"), wayfinder::InputError);
}

TEST(FloorPlanGeometry, Helpers) {
  const wm::Polygon2 sq = {{0, 0}, {2, 0}, {2, 2}, {0, 2}};
  EXPECT_TRUE(wm::pointInPolygon({1, 1}, sq));
  EXPECT_FALSE(wm::pointInPolygon({3, 1}, sq));
  EXPECT_DOUBLE_EQ(wm::polygonArea(sq), 4.0);
  EXPECT_TRUE(wm::segmentsIntersect({0, 0}, {2, 2}, {0, 2}, {2, 0}));
  EXPECT_FALSE(wm::segmentsIntersect({0, 0}, {1, 0}, {0, 1}, {1, 1}));
  wm::Vec2 c;
  EXPECT_DOUBLE_EQ(wm::pointSegmentDistance({1, 1}, {0, 0}, {2, 0}, &c), 1.0);
  EXPECT_DOUBLE_EQ(c.x(), 1.0);
}

TEST(FloorPlan, AreaFloorOffsetGivesTheLevelAtAPoint) {
  const wm::FloorPlan plan = wm::loadFloorPlan(buildingPath("obstacle_course"));
  const int f = 0;
  // The corridor is level 0; the far end is a 15 cm step down.
  EXPECT_DOUBLE_EQ(plan.floorOffsetAt(f, wm::Vec2(3.0, 1.5)), 0.0);
  EXPECT_NEAR(plan.floorOffsetAt(f, wm::Vec2(20.0, 1.5)), -0.15, 1e-12);
  EXPECT_DOUBLE_EQ(plan.floorOffsetAt(f, wm::Vec2(-5.0, 1.5)), 0.0);  // outside every area
  json j = officeJson();
  j["floors"][0]["areas"][0]["floor_offset_m"] = 1.5;
  EXPECT_NE(loadError(j).find("floor_offset_m"), std::string::npos) << loadError(j);
}
