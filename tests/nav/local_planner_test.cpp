#include <gtest/gtest.h>

#include <wayfinder/nav/local_planner.h>

#include "nav/obstacle_scene.h"

namespace wayfinder::nav {
namespace {

PolarHeightMap mapOf(const test::Scene& s) {
  PinholeCamera cam;
  const cv::Mat depth = test::renderDepth(s, cam);
  GroundPlaneTracker tracker;
  const GroundPlane g = tracker.update(depth, cam);
  EXPECT_TRUE(g.valid);
  PolarHeightMap map;
  map.build(depth, cam, g);
  return map;
}

double distanceToBox(const Eigen::Vector2d& p, const test::SceneBox& b) {
  const double dx = std::max({b.lo.x() - p.x(), 0.0, p.x() - b.hi.x()});
  const double dy = std::max({b.lo.y() - p.y(), 0.0, p.y() - b.hi.y()});
  return std::hypot(dx, dy);
}

TEST(LocalPlanner, ClearCorridorGoesStraight) {
  test::Scene s;
  s.pitch_down_deg = 25;
  const PolarHeightMap map = mapOf(s);
  LocalPlanner planner;
  const LocalPlan plan = planner.plan(map, 0.0);
  ASSERT_TRUE(plan.found);
  ASSERT_TRUE(plan.subgoal);
  EXPECT_GT(plan.subgoal->y(), 3.0);
  EXPECT_LT(std::abs(plan.heading_deg), 10.0);
  EXPECT_EQ(plan.cue, LocalCue::kStraight);
  EXPECT_FALSE(plan.frontiers.empty());
}

TEST(LocalPlanner, RrtPathAvoidsABoxAhead) {
  test::Scene s;
  s.pitch_down_deg = 25;
  const test::SceneBox box{{-0.5, 1.8, 0}, {0.5, 2.4, 0.8}};
  s.boxes.push_back(box);
  const PolarHeightMap map = mapOf(s);
  LocalPlannerParams params;
  params.solve_time_s = 0.1;
  LocalPlanner planner(params);
  const LocalPlan plan = planner.plan(map, 0.0);
  ASSERT_TRUE(plan.found);
  ASSERT_GE(plan.path.size(), 3u);    // not the straight line through the box
  EXPECT_GT(plan.subgoal->y(), 2.4);  // the goal lies beyond the box
  // Every point along the path keeps clear of the box by the user's radius (minus one
  // grid cell of rasterization).
  for (size_t k = 1; k < plan.path.size(); ++k) {
    EXPECT_TRUE(planner.segmentFree(plan.path[k - 1], plan.path[k]));
    for (int j = 0; j <= 20; ++j) {
      const Eigen::Vector2d q = plan.path[k - 1] + (plan.path[k] - plan.path[k - 1]) * (j / 20.0);
      EXPECT_GT(distanceToBox(q, box), params.user_radius_m - params.grid_resolution_m);
    }
  }
  EXPECT_NE(plan.cue, LocalCue::kStraight);
  EXPECT_NE(plan.cue, LocalCue::kStop);
  // The next call on the same map keeps the path instead of replanning.
  const LocalPlan again = planner.plan(map, 0.0);
  EXPECT_TRUE(again.found);
  EXPECT_FALSE(again.replanned);
}

TEST(LocalPlanner, SubgoalFollowsTheRouteDirection) {
  test::Scene s;
  s.pitch_down_deg = 25;
  const PolarHeightMap map = mapOf(s);
  LocalPlanner planner;
  const LocalPlan right = planner.plan(map, 40.0);
  ASSERT_TRUE(right.found);
  LocalPlanner planner2;
  const LocalPlan left = planner2.plan(map, -40.0);
  ASSERT_TRUE(left.found);
  EXPECT_GT(right.subgoal->x(), left.subgoal->x() + 0.5);
}

TEST(LocalPlanner, NeverThroughAWallAndStopsWithoutFloor) {
  test::Scene s;
  s.pitch_down_deg = 25;
  s.boxes.push_back({{-6, 2.0, 0}, {6, 2.3, 2.5}});  // a wall across the corridor
  const PolarHeightMap map = mapOf(s);
  LocalPlanner planner;
  const LocalPlan plan = planner.plan(map, 0.0);
  for (const auto& q : plan.path) EXPECT_LT(q.y(), 2.0 - 0.25);
  PolarHeightMap none;
  const LocalPlan stop = planner.plan(none, 0.0);
  EXPECT_FALSE(stop.found);
  EXPECT_EQ(stop.cue, LocalCue::kStop);
}

// Scan mode (trials): a remembered obstacle beside the user, nearer than the clearance. The
// old rule stops (the start is not free); keep-clearance heads along it or away, never into it.
TEST(LocalPlanner, KeepClearanceLeadsAwayFromAnObstacleBeside) {
  test::Scene s;
  s.pitch_down_deg = 25;
  const PolarHeightMap map = mapOf(s);
  std::vector<Eigen::Vector2d> beside;
  for (double y = -0.4; y <= 0.4; y += 0.05) beside.emplace_back(0.3, y);  // 0.3 m right
  LocalPlannerParams p;
  p.scan_first = true;
  p.unknown_is_free = true;
  p.user_radius_m = 0.4;
  p.blind_range_m = 1.5;
  LocalPlanner old(p);
  EXPECT_FALSE(old.plan(map, 30.0, beside).found);  // the route lies to the right
  p.scan_keep_clearance = true;
  LocalPlanner keep(p);
  const LocalPlan plan = keep.plan(map, 30.0, beside);
  ASSERT_TRUE(plan.found);
  // Not the route's +30 deg (across it): along it, no closer than now (0.3 m) within a cell.
  EXPECT_LE(plan.heading_deg, 10.0);
  EXPECT_GE(plan.heading_deg, -10.0);
  const double h = plan.heading_deg * M_PI / 180.0;
  double closest = 1e9;
  for (double t = 0.0; t <= 2.5; t += 0.05)
    for (const auto& q : beside)
      closest = std::min(closest, (t * Eigen::Vector2d(std::sin(h), std::cos(h)) - q).norm());
  EXPECT_GT(closest, 0.2);
  // Nothing remembered: the route's direction is free.
  const LocalPlan free = keep.plan(map, 30.0, {});
  ASSERT_TRUE(free.found);
  EXPECT_NEAR(free.heading_deg, 30.0, 1e-9);
}

// Lane mode (trials): a pillar whose edge is 0.2 m right of the walker's line, 2.5 m ahead.
// The heading scan asks for a turn toward where the route lies (or none); lanes ask for a
// small shift to the left, planned from where the walker will be in ~1 s, whose lane
// clears the pillar by the clearance, and say nothing once the line is clear.
TEST(LocalPlanner, LanesShiftAwayFromAPillarNearTheLine) {
  test::Scene s;
  s.pitch_down_deg = 25;
  s.cylinders.push_back({{0.45, 2.5}, 0.25, 0.0, 2.5});  // edge at x = 0.2
  const PolarHeightMap map = mapOf(s);
  LocalPlannerParams p;
  p.scan_first = true;
  p.unknown_is_free = true;
  p.user_radius_m = 0.4;
  p.blind_range_m = 1.5;
  p.scan_lanes = true;
  LocalPlanner lanes(p);
  const LocalPlan plan = lanes.plan(map, 10.0);  // the route a little to the right
  ASSERT_TRUE(plan.found);
  ASSERT_TRUE(plan.lane_shift_m);
  EXPECT_EQ(plan.cue, LocalCue::kKeepLeft);
  EXPECT_LT(*plan.lane_shift_m, -0.05);
  EXPECT_GE(*plan.lane_shift_m, -0.6);  // the smallest shift that clears: 0.4 - 0.2 + a cell
  // The lane (after the shift) passes the pillar's surface at the clearance or more.
  const double lane_x = *plan.lane_shift_m;
  EXPECT_GT(std::abs(lane_x - 0.45) - 0.25, p.user_radius_m - p.grid_resolution_m);
  // The pillar well off the line (edge 0.6 m right): straight on, no cue, though the route
  // lies 10 deg to the right.
  test::Scene far = s;
  far.cylinders[0].centre.x() = 0.85;
  LocalPlanner lanes2(p);
  const LocalPlan clear = lanes2.plan(mapOf(far), 10.0);
  ASSERT_TRUE(clear.lane_shift_m);
  EXPECT_EQ(*clear.lane_shift_m, 0.0);
  EXPECT_EQ(clear.cue, LocalCue::kStraight);
  // A wall across the way: no lane is free, the heading scan decides (not a keep cue).
  test::Scene wall = s;
  wall.cylinders.clear();
  wall.boxes.push_back({{-6, 2.5, 0}, {6, 2.8, 2.5}});
  LocalPlanner lanes3(p);
  const LocalPlan blocked = lanes3.plan(mapOf(wall), 0.0);
  EXPECT_FALSE(blocked.lane_shift_m);
  EXPECT_NE(blocked.cue, LocalCue::kKeepLeft);
  EXPECT_NE(blocked.cue, LocalCue::kKeepRight);
}

}  // namespace
}  // namespace wayfinder::nav
