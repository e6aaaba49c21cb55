// Obstacle cues in closed-loop trials (issue 9): the walker reacts only to what it hears;
// a short corridor with a pillar on the route: without cues its body hits the pillar, with
// the obstacle pipeline's cues it does not. Collisions and unwarned steps are scored.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <string>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/route_planner.h>
#include <wayfinder/sim/camera_path.h>
#include <wayfinder/sim/trial.h>
#include <wayfinder/sim/trial_obstacles.h>
#include <wayfinder/sim/walker_hazards.h>

#include "nav/obstacle_scene.h"

namespace ws = wayfinder::sim;
namespace nav = wayfinder::nav;
namespace wm = wayfinder::map;

namespace {

// A 10 m x 3 m corridor walked along y = 1.5 from x = 0.8 to 9.2; a pillar (0.5 m square)
// centred on the route at x = 5 when `pillar` (moved up by pillar_dy m); a 15 cm step down at
// x = 8 when `step`.
wm::FloorPlan pillarCorridor(bool step, bool pillar = true, double pillar_dy = 0.0) {
  const std::string lower =
      step
          ? R"(,{"id":"lower","kind":"corridor","name":"Lower","polygon":[[8,0],[10,0],[10,3],[8,3],[8,0]],"floor_offset_m":-0.15})"
          : "";
  const double upper_end = step ? 8.0 : 10.0;
  const std::string ue = std::to_string(upper_end);
  const std::string lo = std::to_string(1.25 + pillar_dy), hi = std::to_string(1.75 + pillar_dy);
  const std::string json =
      R"({"format":"wayfinder-floorplan","version":1,"name":"pillar_corridor",
   "floors":[{"id":"1","name":"Ground","elevation_m":0,"ceiling_height_m":2.8,
   "walls":[{"id":"outer","points":[[0,0],[10,0],[10,3],[0,3]],"closed":true,"material":"plaster"}],
   "areas":[{"id":"upper","kind":"corridor","name":"Corridor","polygon":[[0,0],[)" +
      ue + R"(,0],[)" + ue + R"(,3],[0,3],[0,0]]})" + lower + R"(],
   "doors":[],"corners":[],
   "obstacles":[)" +
      (pillar ? R"({"id":"pillar","kind":"pillar","footprint":[[4.75,)" + lo + R"(],[5.25,)" + lo +
                    R"(],[5.25,)" + hi + R"(],[4.75,)" + hi + R"(],[4.75,)" + lo +
                    R"(]],"height_m":2.8,"material":"plaster"})"
              : std::string()) +
      R"(]}],
   "graph":{"nodes":[{"id":"a","floor":"1","position":[0.8,1.5],"kind":"destination"},
                     {"id":"b","floor":"1","position":[9.2,1.5],"kind":"destination"}],
            "edges":[{"a":"a","b":"b"}]},
   "destinations":[{"id":"west","name":"West end","kind":"entrance","node":"a"},
                   {"id":"east","name":"East end","kind":"exit","node":"b"}]})";
  return wm::FloorPlan::fromJson(json, "pillar_corridor");
}

ws::TrialParams corridorTrial(bool obstacles, uint64_t seed) {
  ws::TrialParams p;
  p.from = "west";
  p.to = "east";
  p.localize = "gt";
  p.people = 0;
  p.seed = seed;
  p.start_yaw_sd_deg = 0.0;
  p.walker.veer_deg = 2.0;  // nearly straight: the pillar is right on the way
  p.obstacles.enabled = obstacles;
  // The default walker (its cane probes the walking line alone) on the graph's straight
  // route (the defaults): the cues alone keep it off the pillar.
  return p;
}

nav::GuidanceEvent hazard(const std::string& text) {
  nav::GuidanceEvent e;
  e.kind = nav::EventKind::kHazard;
  e.text = text;
  return e;
}

}  // namespace

TEST(WalkerHazards, ParsesCuesFromWords) {
  EXPECT_EQ(ws::parseHazardCue("Stop."), ws::HazardCue::kStop);
  EXPECT_EQ(ws::parseHazardCue("Veer left."), ws::HazardCue::kVeerLeft);
  EXPECT_EQ(ws::parseHazardCue("Veer right."), ws::HazardCue::kVeerRight);
  bool slight = true;
  EXPECT_EQ(ws::parseHazardCue("Veer left.", &slight), ws::HazardCue::kVeerLeft);
  EXPECT_FALSE(slight);
  EXPECT_EQ(ws::parseHazardCue("Veer slightly right.", &slight), ws::HazardCue::kVeerRight);
  EXPECT_TRUE(slight);
  EXPECT_EQ(ws::parseHazardCue("Go ahead."), ws::HazardCue::kGoAhead);
  EXPECT_EQ(ws::parseHazardCue("Step down ahead, 3 metres"), ws::HazardCue::kStep);
  EXPECT_EQ(ws::parseHazardCue("Obstacle ahead, 1.5 metres"), ws::HazardCue::kObstacle);
  EXPECT_EQ(ws::parseHazardCue("Person ahead, slightly right, 2 metres"), ws::HazardCue::kObstacle);
  EXPECT_EQ(ws::parseHazardCue("Turn left now."), ws::HazardCue::kNone);
  EXPECT_EQ(ws::parseHazardCue("Keep left."), ws::HazardCue::kKeepLeft);
  EXPECT_EQ(ws::parseHazardCue("Keep right."), ws::HazardCue::kKeepRight);
}

// "Keep left": the walker edges left at about 30 deg while walking east (yaw 0) and, once it
// has moved its 0.5 +- 0.15 m sideways, turns back to where it was going (not exactly).
TEST(WalkerHazards, KeepLeftEdgesSidewaysThenWalksOnAsBefore) {
  ws::HazardReaction r;
  std::mt19937_64 rng(3);
  const auto yaw = r.act(hazard("Keep left."), 0.05, 0.0, rng, {0.0, 0.0}, 0.0);
  ASSERT_TRUE(yaw);
  EXPECT_GT(*yaw, 10.0 * std::numbers::pi / 180);  // left of the intended 0, not of the body
  EXPECT_LT(*yaw, 60.0 * std::numbers::pi / 180);
  EXPECT_TRUE(r.keeping());
  EXPECT_FALSE(r.keepDone({0.5, 0.1}, rng));   // 0.1 m sideways: not yet
  EXPECT_FALSE(r.keepDone({0.5, -0.3}, rng));  // the other side does not count
  Eigen::Vector2d p(0.5, 0.1);
  std::optional<double> back;
  for (int i = 0; i < 40 && !back; ++i) back = r.keepDone(p += Eigen::Vector2d(0.1, 0.05), rng);
  ASSERT_TRUE(back);
  EXPECT_GT(p.y(), 0.15);
  EXPECT_LT(p.y(), 1.2);
  EXPECT_LT(std::abs(*back), 25.0 * std::numbers::pi / 180);  // where it was going, give or take
  EXPECT_FALSE(r.keeping());
  EXPECT_EQ(r.keeps(), 1);
  // A veer or a turn replaces a shift under way.
  r.act(hazard("Keep right."), 0.0, 0.0, rng, {0.0, 0.0}, 0.0);
  r.cancelKeep();
  EXPECT_FALSE(r.keepDone({0.0, -2.0}, rng));
  // Over many draws the sideways target is 0.5 m on average.
  double sum = 0;
  for (int i = 0; i < 200; ++i) {
    r.act(hazard("Keep right."), 0.0, 0.0, rng, {0.0, 0.0}, 0.0);
    double y = 0;
    while (!r.keepDone({0.0, y}, rng)) y -= 0.01;
    sum += -y;
  }
  EXPECT_NEAR(sum / 200, 0.5, 0.05);
}

TEST(WalkerHazards, StopHoldsVeerTurnsStepSlows) {
  ws::HazardReaction r;
  std::mt19937_64 rng(1);
  EXPECT_FALSE(r.act(hazard("Stop."), 0.0, 0.0, rng));
  EXPECT_TRUE(r.holding());
  const auto yaw = r.act(hazard("Veer left."), 0.0, 0.0, rng);
  ASSERT_TRUE(yaw);
  EXPECT_GT(*yaw, 5.0 * std::numbers::pi / 180);  // left is + (CCW)
  EXPECT_LT(*yaw, 40.0 * std::numbers::pi / 180);
  EXPECT_FALSE(r.holding());  // a veer cue sets it going again
  // "Slightly": about half the turn (12 +- 4 deg against 25 +- 6), over many draws.
  double slight_sum = 0, full_sum = 0;
  for (int i = 0; i < 200; ++i) {
    slight_sum += *r.act(hazard("Veer slightly left."), 0.0, 0.0, rng);
    full_sum += *r.act(hazard("Veer left."), 0.0, 0.0, rng);
  }
  EXPECT_NEAR(slight_sum / 200 * 180 / std::numbers::pi, 12.0, 1.5);
  EXPECT_NEAR(full_sum / 200 * 180 / std::numbers::pi, 25.0, 1.5);
  EXPECT_TRUE(std::isinf(r.speedCap(1.0)));
  r.act(hazard("Step down ahead, 3 metres"), 0.0, 10.0, rng);
  EXPECT_TRUE(r.careful(12.0));
  EXPECT_LE(r.speedCap(12.0), 0.5);
  EXPECT_FALSE(r.careful(20.0));  // careful only for the next metres
}

TEST(CollisionMonitor, BodyTouchAndUnwarnedStep) {
  const wm::FloorPlan plan = pillarCorridor(true);
  ws::CollisionMonitor m(plan, 0, 0.25, 0.1);
  m.update(0.0, {4.0, 1.5}, false);  // 0.75 m from the pillar
  EXPECT_EQ(m.bodyCollisions(), 0);
  m.update(0.1, {4.55, 1.5}, false);  // 0.2 m: the body touches
  m.update(0.2, {4.6, 1.5}, false);   // same encounter
  EXPECT_EQ(m.bodyCollisions(), 1);
  m.update(1.0, {7.9, 1.5}, false);
  m.update(1.1, {8.1, 1.5}, true);  // warned: stepped down carefully
  EXPECT_EQ(m.stepFalls(), 0);
  m.update(1.2, {7.9, 1.5}, false);  // back up, unwarned: counted
  EXPECT_EQ(m.stepFalls(), 1);
  EXPECT_EQ(m.log().size(), 2u);
}

TEST(TrialObstacles, CuesKeepTheWalkerOffAPillarOnTheRoute) {
  const wm::FloorPlan plan = pillarCorridor(false);
  const ws::TrialResult without = ws::runTrial(plan, corridorTrial(false, 1));
  EXPECT_GE(without.body_collisions, 1) << nlohmann::json(ws::toJson(without)).dump();
  const ws::TrialResult with = ws::runTrial(plan, corridorTrial(true, 1));
  EXPECT_EQ(with.collisions, 0) << nlohmann::json(ws::toJson(with)).dump();
  // It gets past the pillar to the far end (arrival precision is the guidance's business).
  EXPECT_LT(with.final_distance_m, 1.5) << nlohmann::json(ws::toJson(with)).dump();
  EXPECT_GE(with.hazard_warnings, 1);
  EXPECT_GE(with.walker_veers + with.walker_stops, 1);
}

// The cane's sweep (two-point touch: a little wider than the shoulders, ahead of the feet)
// finds a pillar whose edge is 0.18 m from the walking line, and the walker steps round it;
// a cane probing the line alone passes it and the body (0.25 m) brushes it. No cues, no
// route bend: the walker alone.
TEST(TrialObstacles, TheCanesSweepFindsAPillarBesideTheWalkingLine) {
  const wm::FloorPlan plan = pillarCorridor(false, true, 0.43);  // edge at y = 1.68
  int narrow_body = 0, sweep_body = 0, sweep_cane = 0;
  for (uint64_t seed : {1, 2, 3}) {
    ws::TrialParams p = corridorTrial(false, seed);
    p.walker.veer_deg = 0.0;
    p.walker.follow = false;  // straight ahead from the start, facing along the route
    p.max_time_s = 12.0;
    narrow_body += ws::runTrial(plan, p).body_collisions;
    p.walker.sweep_half_width_m = 0.30;
    const ws::TrialResult r = ws::runTrial(plan, p);
    sweep_body += r.body_collisions;
    sweep_cane += r.obstacle_collisions;
    EXPECT_GT(r.path_m, 7.0) << nlohmann::json(ws::toJson(r)).dump();  // it got past
  }
  EXPECT_EQ(narrow_body, 3);
  EXPECT_EQ(sweep_body, 0);
  EXPECT_EQ(sweep_cane, 3);
}

// A stop at the pillar 3 m before a step: the step warnings repeat while the walker stands
// there. The way on ("Go ahead" / a veer) used to rank below them, went stale in the queue
// and the walker stood at the pillar for good (this seed: 4.7 m walked in 51 s, failed);
// now it ranks with "Stop" and is offered again until said.
TEST(TrialObstacles, TheWayOnAfterAStopIsNotLostBehindStepWarnings) {
  const wm::FloorPlan plan = pillarCorridor(true, true);
  ws::TrialParams p;  // as `sim trial --localize gt --obstacles on --people 0 --veer 2 --seed 6`
  p.from = "west";
  p.to = "east";
  p.localize = "gt";
  p.people = 0;
  p.seed = 6;
  p.walker.veer_deg = 2.0;
  p.obstacles.enabled = true;
  const ws::TrialResult r = ws::runTrial(plan, p);
  EXPECT_GE(r.walker_stops, 1) << nlohmann::json(ws::toJson(r)).dump();
  EXPECT_GT(r.path_m, 7.0) << nlohmann::json(ws::toJson(r)).dump();
  EXPECT_LT(r.final_distance_m, 1.5) << nlohmann::json(ws::toJson(r)).dump();
}

TEST(TrialObstacles, StepDownWarnedAndSteppedCarefully) {
  const wm::FloorPlan plan = pillarCorridor(true, false);
  const ws::TrialResult without = ws::runTrial(plan, corridorTrial(false, 2));
  EXPECT_EQ(without.step_falls, 1) << nlohmann::json(ws::toJson(without)).dump();
  const ws::TrialResult with = ws::runTrial(plan, corridorTrial(true, 2));
  EXPECT_EQ(with.collisions, 0) << nlohmann::json(ws::toJson(with)).dump();
}

namespace {

// A walker standing 2 m before a 15 cm step down (the chest camera sees it), everything
// pushed into the engine in the first 1.5 s cut off (as a "Stop" supersedes a waiting step
// warning): the step released in the next 2.5 s, or nothing.
int stepWarningsHeardAfterTheyWereCut(double step_memory_s) {
  namespace wn = wayfinder::nav;
  const wm::FloorPlan plan = pillarCorridor(true, false);
  wn::PlanPose pose;
  pose.p = {6.0, 1.5};
  pose.yaw = 0.0;
  pose.floor = 0;
  const wn::RoutePlanner planner(plan);
  wn::InstructionEngine engine(planner.planTo(pose, *plan.findDestination("east")));
  ws::TrialObstacleParams p;
  p.enabled = true;
  p.step_memory_s = step_memory_s;
  ws::ObstacleCues cues(p);
  wayfinder::PinholeCamera cam;
  wayfinder::test::Scene scene;
  scene.camera_height = p.eye_height_m;
  scene.pitch_down_deg = 25.0;
  scene.noise_per_m2 = 0.002;
  scene.zones = {{-10.0, 0.0}, {2.0, -0.15}};  // the step 2 m ahead (x = 8)
  const cv::Mat depth = wayfinder::test::renderDepth(scene, cam);
  const wayfinder::SE3 T_world_cam(ws::lookRotation(0.0, p.pitch_rad, 0.0),
                                   Eigen::Vector3d(6.0, 1.5, p.eye_height_m));
  int heard = 0;
  for (int k = 0; k < 40; ++k) {
    const double t_s = 0.1 * k;
    const wayfinder::TimeNs t = wayfinder::secondsToNs(t_s);
    cues.frame(t, depth, cam, T_world_cam, 0.0, engine, 3.2);
    if (t_s < 1.5) engine.stopSpeech(t);
    for (const auto& e : engine.update(pose, t, 0.0)) {
      cues.released(e);
      if (e.kind == wn::EventKind::kHazard && e.text.rfind("Step down", 0) == 0) ++heard;
    }
  }
  return heard;
}

}  // namespace

// A step is a hazard while standing too: a step warning the user never heard (cut off by
// a "Stop", dropped by the engine) is told again while the step is ahead, not only once the
// walker has come 1 m closer (the warner's rule, which a walker stopped beside a wall never
// met: it crossed the step unwarned, docs/obstacles.md round 9).
TEST(TrialObstacles, AStepWarningNotHeardIsToldAgainWhileStanding) {
  EXPECT_EQ(stepWarningsHeardAfterTheyWereCut(0.0), 0);  // before: said once, cut, never again
  EXPECT_GE(stepWarningsHeardAfterTheyWereCut(30.0), 1);
}
