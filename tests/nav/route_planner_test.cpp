#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/nav/instructions.h>
#include <wayfinder/nav/route_planner.h>
#include "wf_paths.h"

using namespace wayfinder;
using namespace wayfinder::nav;

namespace {

const map::FloorPlan& office() {
  static const map::FloorPlan plan =
      map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json");
  return plan;
}

PlanPose at(double x, double y, int floor = 0) {
  PlanPose p;
  p.p = {x, y};
  p.floor = floor;
  return p;
}

}  // namespace

TEST(RoutePlanner, ResolvesNumbersNamesAndKinds) {
  RoutePlanner planner(office());
  ASSERT_EQ(planner.resolve("305").size(), 1u);
  EXPECT_EQ(planner.resolve("305")[0]->name, "Room 305");
  EXPECT_EQ(planner.resolve("Room 305")[0]->name, "Room 305");
  EXPECT_EQ(planner.resolve("room 405")[0]->name, "Room 405");
  EXPECT_EQ(planner.resolve("help desk")[0]->id, "help_desk");
  EXPECT_EQ(planner.resolve("nearest toilet").size(), 2u);
  EXPECT_EQ(planner.resolve("elevator")[0]->kind, map::DestinationKind::Elevator);
  EXPECT_TRUE(planner.resolve("cafeteria").empty());
  EXPECT_THROW(planner.plan(at(5, 8), "cafeteria"), InputError);
}

TEST(RoutePlanner, ShortestRouteAlongCorridorWithLandmarks) {
  RoutePlanner planner(office());
  // From the west corridor to Room 305 (south corridor).
  const Route r = planner.plan(at(5, 8), "305");
  EXPECT_EQ(r.destination_name, "Room 305");
  ASSERT_GE(r.waypoints.size(), 2u);
  for (const auto& w : r.waypoints) EXPECT_EQ(w.floor, 0);
  const auto* dest = office().findDestination("305");
  EXPECT_LT((r.waypoints.back().p - office().nodes()[dest->node].position).norm(), 1e-9);
  // Every leg is walkable.
  for (size_t i = 0; i + 1 < r.waypoints.size(); ++i)
    EXPECT_TRUE(office().lineOfSight(0, r.waypoints[i].p, r.waypoints[i + 1].p)) << i;
  // Straight-line lower bound, and not a detour round the loop (the loop is ~56 m).
  const double direct = (r.waypoints.back().p - r.waypoints.front().p).norm();
  EXPECT_GE(r.length(), direct - 1e-9);
  EXPECT_LT(r.length(), 25.0);
  bool has_dest = false, has_301 = false;
  for (const auto& lm : r.landmarks) {
    has_dest |= lm.name == "Room 305";
    has_301 |= lm.name == "Room 301";
  }
  EXPECT_TRUE(has_dest);
  EXPECT_TRUE(has_301);  // passed at the south-west corner
}

TEST(RoutePlanner, NearestToiletPicksTheOneOnThisFloor) {
  RoutePlanner planner(office());
  const Route r = planner.plan(at(20, 5), "nearest toilet");
  EXPECT_EQ(r.destination_name, "Toilets");
  const Route r4 = planner.plan(at(20, 5, 1), "nearest toilet");
  EXPECT_EQ(r4.destination_name, "Toilets (floor 4)");
}

TEST(RoutePlanner, MultiFloorRouteUsesElevatorAndSaysSo) {
  RoutePlanner planner(office());
  const Route r = planner.plan(at(5, 8), "Room 405");
  int changes = 0;
  std::string transition;
  for (size_t i = 0; i + 1 < r.waypoints.size(); ++i)
    if (r.isFloorChange(i)) {
      ++changes;
      transition = r.waypoints[i + 1].transition;
    }
  EXPECT_EQ(changes, 1);
  EXPECT_EQ(r.waypoints.back().floor, 1);
  EXPECT_EQ(transition, "elevator");  // the elevator is nearer than the stairs from here
  InstructionEngine engine(r);
  EXPECT_NE(engine.preview().find("to floor 4"), std::string::npos) << engine.preview();

  RoutePlannerParams no_stairs;
  no_stairs.avoid_stairs = true;
  const Route r2 = RoutePlanner(office(), no_stairs).plan(at(5, 8), "Room 405");
  for (size_t i = 0; i + 1 < r2.waypoints.size(); ++i)
    if (r2.isFloorChange(i)) {
      EXPECT_EQ(r2.waypoints[i + 1].transition, "elevator");
    }
}

TEST(RoutePlanner, TheDestinationsOwnRoomIsNotForeign) {
  // Walking into the destination's room (through its door) is arriving, not leaving the
  // route; the neighbouring rooms stay foreign.
  RoutePlanner planner(office());
  const Route r = planner.plan(at(5, 8), "307");
  bool own = false, neighbour = false;
  for (const auto& a : r.foreign_areas) {
    own |= a.name == "Room 307";
    neighbour |= a.name == "Room 306" || a.name == "Room 308";
  }
  EXPECT_FALSE(own);
  EXPECT_TRUE(neighbour);
}

namespace {

// Smallest distance of the route's segments on `floor` to the plan's walls / obstacles
// (sampled every 5 cm), leaving out `skip_m` at each waypoint that is a graph node.
double routeClearance(const map::FloorPlan& plan, const Route& r, bool obstacles, double skip_m) {
  double best = 1e9;
  for (size_t i = 0; i + 1 < r.waypoints.size(); ++i) {
    const auto& a = r.waypoints[i];
    const auto& b = r.waypoints[i + 1];
    if (a.floor != b.floor) continue;
    const double len = (b.p - a.p).norm();
    for (double s = 0; s <= len; s += 0.05) {
      if ((!a.node_id.empty() || i == 0) && s < skip_m) continue;
      if ((!b.node_id.empty()) && s > len - skip_m) continue;
      const Eigen::Vector2d q = a.p + (b.p - a.p) * (s / std::max(len, 1e-9));
      best = std::min(
          best, obstacles ? plan.distanceToObstacle(a.floor, q) : plan.distanceToWall(a.floor, q));
    }
  }
  return best;
}

double sharpestBendDeg(const Route& r) {
  double worst = 0;
  for (size_t i = 1; i + 1 < r.waypoints.size(); ++i) {
    if (!r.waypoints[i].node_id.empty()) continue;  // a turn of the graph, not a bend
    const Eigen::Vector2d u = r.waypoints[i].p - r.waypoints[i - 1].p;
    const Eigen::Vector2d v = r.waypoints[i + 1].p - r.waypoints[i].p;
    const double a = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
    worst = std::max(worst, std::abs(a) * 180.0 / 3.14159265358979323846);
  }
  return worst;
}

}  // namespace

TEST(RoutePlanner, KeepsClearOfThePlansObstaclesWhereTheCorridorAllows) {
  // The obstacle course: one straight graph edge along y = 1.5 m of a 3 m corridor, passing
  // 0.27 m from both pillars, 0.30 m from the box, 0.40 m from the low table, 0.45 m from
  // the sofa. Bent for clearance it keeps ~0.5 m from each (the box and the table are 1.7 m
  // apart on opposite sides: the bend limit shares the room between them) and 1.1 m from
  // the walls, with bends below the 22.5 deg a turn is spoken from.
  const auto plan = map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                                       "/data/buildings/obstacle_course.json");
  RoutePlannerParams straight, clear;
  clear.clearance_m = 0.6;
  EXPECT_EQ(straight.clearance_m, 0.0);  // off by default
  for (const bool forward : {true, false}) {
    const PlanPose from = forward ? at(0.8, 1.5) : at(23.2, 1.5);
    const char* to = forward ? "End" : "Start";
    const Route graph = RoutePlanner(plan, straight).plan(from, to);
    const Route r = RoutePlanner(plan, clear).plan(from, to);
    EXPECT_EQ(graph.waypoints.size(), 2u);
    EXPECT_LT(routeClearance(plan, graph, true, 0.6), 0.28);
    EXPECT_GE(routeClearance(plan, r, true, 0.6), 0.45) << to;
    EXPECT_GE(routeClearance(plan, r, false, 0.6), 0.6) << to;
    EXPECT_LE(sharpestBendDeg(r), 20.5) << to;
    EXPECT_LT(r.length(), graph.length() * 1.02);
    EXPECT_EQ(r.waypoints.front().p, graph.waypoints.front().p);
    EXPECT_EQ(r.waypoints.back().p, graph.waypoints.back().p);
    EXPECT_EQ(r.waypoints.back().node_id, forward ? "end" : "start");
  }
  RoutePlannerParams bad = clear;
  bad.clearance_min_m = 0.7;
  EXPECT_THROW(RoutePlanner(plan, bad), InputError);
}

TEST(RoutePlanner, BentRoutesCrossNoWallAndKeepTheirTurns) {
  // Every route between the office's places: a bent edge never crosses a wall outside a
  // doorway, the route keeps its graph nodes in order, and its length grows by < 1 %.
  RoutePlannerParams straight, clear;
  clear.clearance_m = 0.6;
  const RoutePlanner p0(office(), straight), p1(office(), clear);
  int routes = 0, bent = 0;
  for (const auto& a : office().destinations())
    for (const auto& d : office().destinations()) {
      if (&a == &d || a.floor != d.floor) continue;
      PlanPose from;
      from.p = a.position;
      from.floor = a.floor;
      const Route r0 = p0.planTo(from, d), r1 = p1.planTo(from, d);
      ++routes;
      bent += r1.waypoints.size() > r0.waypoints.size();
      std::vector<std::string> n0, n1;
      for (const auto& w : r0.waypoints) n0.push_back(w.node_id);
      for (const auto& w : r1.waypoints)
        if (!w.node_id.empty() || &w == &r1.waypoints.front()) n1.push_back(w.node_id);
      EXPECT_EQ(n0, n1) << a.id << " -> " << d.id;
      EXPECT_LT(r1.length(), r0.length() * 1.01 + 0.05);
      for (size_t i = 0; i + 1 < r1.waypoints.size(); ++i) {
        if (r1.waypoints[i].floor != r1.waypoints[i + 1].floor) continue;
        EXPECT_TRUE(office().lineOfSight(r1.waypoints[i].floor, r1.waypoints[i].p,
                                         r1.waypoints[i + 1].p, true))
            << a.id << " -> " << d.id << " segment " << i;
      }
    }
  EXPECT_GT(routes, 100);
  EXPECT_GT(bent, 0);
}
