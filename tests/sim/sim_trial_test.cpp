// Closed-loop trials: a walker that follows the guidance arrives; one that ignores it does not.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <numbers>
#include <wayfinder/core/error.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/trial.h>
#include <wayfinder/sim/walker.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;
namespace nav = wayfinder::nav;

namespace {

wayfinder::map::FloorPlan office() {
  return wayfinder::map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                                       "/data/buildings/office.json");
}

nav::GuidanceEvent event(nav::EventKind kind, const std::string& text) {
  nav::GuidanceEvent e;
  e.kind = kind;
  e.text = text;
  return e;
}

}  // namespace

TEST(Walker, TurnsOnlyOnActions) {
  using K = nav::EventKind;
  constexpr double kPi = std::numbers::pi;
  EXPECT_DOUBLE_EQ(*ws::spokenTurn(event(K::kTurnNow, "Turn left now.")), kPi / 2);
  EXPECT_DOUBLE_EQ(*ws::spokenTurn(event(K::kTurnNow, "Slight right now.")), -kPi / 4);
  EXPECT_DOUBLE_EQ(*ws::spokenTurn(event(K::kOffRoute, "Off route. Turn around.")), kPi);
  EXPECT_DOUBLE_EQ(*ws::spokenTurn(event(K::kLeg, "Sharp right, then go straight 9 metres.")),
                   -0.75 * kPi);
  // Announcements are not actions, nor is the part after "then".
  EXPECT_FALSE(ws::spokenTurn(event(K::kTurnAhead, "In 6 metres, turn left.")));
  EXPECT_DOUBLE_EQ(
      *ws::spokenTurn(event(K::kTurnAhead, "Turn right, then in 2 metres, turn left.")), -kPi / 2);
  EXPECT_FALSE(ws::spokenTurn(event(K::kPoi, "Room 305 is on your left.")));
  EXPECT_FALSE(ws::spokenTurn(event(K::kOffRoute, "Off route. The route is ahead.")));
  // Heading corrections name a clock position: 30 deg per hour.
  EXPECT_NEAR(*ws::spokenTurn(event(K::kHeading, "Bear left, 11 o'clock.")), kPi / 6, 1e-12);
  EXPECT_NEAR(*ws::spokenTurn(event(K::kHeading, "Bear right, 2 o'clock.")), -kPi / 3, 1e-12);
  EXPECT_FALSE(ws::spokenTurn(event(K::kPoi, "Room 305 at 2 o'clock.")));
}

TEST(Walker, DoesNotFreezeBetweenABenchAndAWall) {
  // The office bench (x 10.5-13, y 10.55-11) stands 0.55 m off the core wall (y = 10): a
  // walker shorelining west along the wall into that gap used to freeze at its corner (the
  // cane checked only its tip; the step then refused). It must keep moving.
  const auto plan = office();
  nav::PlanPose start;
  start.p = {14.0, 10.5};
  start.yaw = std::numbers::pi + 0.3;  // west, a little toward the wall
  ws::InstructionFollower w(plan, 0, start, ws::WalkerParams{}, 5);
  w.hear(event(nav::EventKind::kLeg, "Go straight 10 metres."), 0.0);
  double moved_last_5s = 0;
  Eigen::Vector2d prev = w.pose().p;
  for (int k = 1; k <= 200; ++k) {
    w.step(k * 0.1, 0.1);
    if (k > 150) moved_last_5s += (w.pose().p - prev).norm();
    prev = w.pose().p;
  }
  EXPECT_GT(moved_last_5s, 2.0);
}

TEST(Trial, GroundTruthBatchMostlyArrives) {
  // Guidance and walker alone (true pose): 5 random trials per building with people, 20 in
  // all. Before the lead-timed cues, heading corrections, indoor off-route threshold and
  // predictive arrival 5 of these 20 arrived (17 after); with the turn to a destination
  // passed wide and turn words from the user's heading 20 do; at least 19 must (issue
  // target: 95 %).
  int ok = 0;
  std::string failed;
  for (const char* b : {"office", "library", "station", "corridor_repetitive"}) {
    const auto plan = wayfinder::map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                                                    "/data/buildings/" + b + ".json");
    const auto ends = ws::randomTrialEnds(plan, 5, 1, 8.0, 30.0);
    for (int i = 0; i < 5; ++i) {
      ws::TrialParams p;
      p.from = ends[i].from;
      p.to = ends[i].to;
      p.seed = 1 + i;
      p.people = 5;
      p.localize = "gt";
      const ws::TrialResult r = ws::runTrial(plan, p);
      ok += r.success;
      if (!r.success) failed += nlohmann::json(ws::toJson(r)).dump() + "\n";
    }
  }
  EXPECT_GE(ok, 19) << failed;
}

TEST(Walker, StaysInsideWalls) {
  const auto plan = office();
  nav::PlanPose start;
  start.p = {5.0, 5.0};  // south-west corner of the corridor loop, facing east
  ws::WalkerParams wp;
  wp.veer_deg = 15.0;  // a lot of veer: the cane must keep it in the corridor
  ws::InstructionFollower w(plan, 0, start, wp, 3);
  w.hear(event(nav::EventKind::kLeg, "Go straight 20 metres."), 0.0);
  for (int k = 1; k <= 150; ++k) {
    w.step(k * 0.1, 0.1);
    ASSERT_GT(plan.distanceToWall(0, w.pose().p), 0.2) << "at step " << k;
    ASSERT_GT(w.pose().p.y(), 4.0);
    ASSERT_LT(w.pose().p.y(), 6.0);  // never into a room through a side door
  }
  EXPECT_GT(w.pose().p.x(), 15.0);  // and it got along
  EXPECT_FALSE(w.stopped());
}

TEST(Trial, FollowerArrivesWithTruePose) {
  const auto plan = office();
  ws::TrialParams p;
  p.from = "exit";
  p.to = "305";
  p.localize = "gt";
  p.people = 3;
  const ws::TrialResult r = ws::runTrial(plan, p);
  EXPECT_TRUE(r.success) << nlohmann::json(ws::toJson(r)).dump();
  EXPECT_LT(r.final_distance_m, 1.0);
  EXPECT_NEAR(r.optimal_m, 26.9, 0.5);
  EXPECT_LT(r.path_m, 1.3 * r.optimal_m);
  EXPECT_GE(r.instructions, 4);
  const auto j = ws::toJson(r);
  for (const char* key : {"success", "time_s", "path_m", "optimal_m", "near_collisions"})
    EXPECT_TRUE(j.contains(key)) << key;
}

TEST(Trial, WalkerIgnoringInstructionsFails) {
  const auto plan = office();
  ws::TrialParams p;
  p.from = "exit";
  p.to = "305";
  p.localize = "gt";
  p.walker.follow = false;
  p.max_time_s = 30;
  const ws::TrialResult r = ws::runTrial(plan, p);
  EXPECT_FALSE(r.success);
  EXPECT_FALSE(r.stopped);
  EXPECT_GT(r.final_distance_m, 5.0);
  EXPECT_NEAR(r.time_s, 30.0, 0.2);
}

TEST(Trial, ClosedLoopOnRenderedFrames) {
  // The whole loop: rendered RGB-D -> SLAM -> plan particle filter + door signs -> Kalman ->
  // instructions -> walker. A short route (7 m) at 10 frames/s keeps it affordable.
  const auto plan = office();
  ws::TrialParams p;
  p.from = "exit";
  p.to = "room_301";
  p.people = 0;
  p.fps = 10;
  p.sign_every = 3;
  const ws::TrialResult r = ws::runTrial(plan, p);
  EXPECT_TRUE(r.success) << nlohmann::json(ws::toJson(r)).dump();
  EXPECT_GT(r.frames, 60);
  EXPECT_LT(r.locRmse(), 1.0);
  EXPECT_LT(r.lost_frames, r.frames / 4);
}

TEST(Trial, BadInputIsAClearError) {
  const auto plan = office();
  ws::TrialParams p;
  p.from = "exit";
  p.to = "no such room";
  EXPECT_THROW(ws::runTrial(plan, p), wayfinder::InputError);
  p.to = "405";  // another floor
  EXPECT_THROW(ws::runTrial(plan, p), wayfinder::InputError);
  p.to = "305";
  p.fps = 0;
  EXPECT_THROW(ws::runTrial(plan, p), wayfinder::InputError);
  p.fps = 10;
  p.slam_dynamic = "sometimes";
  EXPECT_NE(p.validate().find("slam_dynamic"), std::string::npos);
  EXPECT_THROW(ws::runTrial(plan, p), wayfinder::InputError);
  p.slam_dynamic = "both";
  EXPECT_EQ(p.validate(), "");
}

TEST(Trial, RandomEndsAreDeterministicAndInRange) {
  const auto plan = office();
  const auto a = ws::randomTrialEnds(plan, 5, 7, 8.0, 30.0);
  const auto b = ws::randomTrialEnds(plan, 5, 7, 8.0, 30.0);
  ASSERT_EQ(a.size(), 5u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].from, b[i].from);
    EXPECT_EQ(a[i].to, b[i].to);
    EXPECT_NE(a[i].from, a[i].to);
  }
  EXPECT_THROW(ws::randomTrialEnds(plan, 5, 7, 500.0, 600.0), wayfinder::InputError);
}
