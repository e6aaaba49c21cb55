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
