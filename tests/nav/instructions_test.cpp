#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <wayfinder/core/error.h>
#include <wayfinder/nav/instructions.h>

using namespace wayfinder;
using namespace wayfinder::nav;

namespace {

RouteWaypoint wp(double x, double y, int floor = 0, std::string transition = "") {
  RouteWaypoint w;
  w.p = {x, y};
  w.floor = floor;
  w.transition = std::move(transition);
  return w;
}

RouteLandmark lm(std::string name, std::string kind, double x, double y, int floor = 0) {
  RouteLandmark l;
  l.id = name;
  l.name = std::move(name);
  l.kind = std::move(kind);
  l.p = {x, y};
  l.floor = floor;
  return l;
}

// East 20 m, then left (north) 15 m to Room 310; Room 305 beside the first leg.
Route lRoute() {
  Route r;
  r.waypoints = {wp(0, 0), wp(20, 0), wp(20, 15)};
  r.landmarks = {lm("Room 305", "room", 10, 1.5), lm("Room 310", "room", 21, 15)};
  r.destination_name = "Room 310";
  r.finalize();
  return r;
}

struct Logged {
  double t;
  std::string kind, text, haptic;
  bool interrupt = false;
};

// Walks the route at speed (m/s), sampling every dt (s), facing along the route.
std::vector<Logged> walk(InstructionEngine& engine, double speed, double dt = 0.1,
                         double t_max = 120) {
  std::vector<Logged> log;
  const Route& r = engine.route();
  double arrived_at = -1;
  for (int i = 0; i * dt <= t_max; ++i) {
    if (engine.arrived() && arrived_at < 0) arrived_at = i * dt;
    if (arrived_at >= 0 && i * dt > arrived_at + 10) break;
    const double t = i * dt;
    const double s = std::min(speed * t, r.length());
    PlanPose pose;
    int floor = 0;
    pose.p = r.pointAt(s, &floor);
    pose.floor = floor;
    const Eigen::Vector2d ahead = r.pointAt(std::min(s + 0.05, r.length()));
    const Eigen::Vector2d d = ahead - pose.p;
    pose.yaw = d.norm() > 1e-9 ? std::atan2(d.y(), d.x()) : 0.0;
    for (const auto& e : engine.update(pose, secondsToNs(t)))
      log.push_back({std::round(nsToSeconds(e.t_ns) * 10) / 10, eventKindName(e.kind), e.text,
                     hapticName(e.haptic), e.interrupt});
  }
  return log;
}

std::string dump(const std::vector<Logged>& log) {
  std::string s;
  for (const auto& l : log)
    s += std::to_string(l.t) + " " + l.kind + " [" + l.haptic + "] " + l.text + "\n";
  return s;
}

}  // namespace

TEST(Route, ProjectionAndArcLength) {
  Route r = lRoute();
  EXPECT_DOUBLE_EQ(r.length(), 35.0);
  ASSERT_EQ(r.landmarks.size(), 2u);
  EXPECT_NEAR(r.landmarks[0].s, 10.0, 1e-9);
  PlanPose pose;
  pose.p = {21.0, 5.0};
  auto proj = r.project(pose);
  ASSERT_TRUE(proj);
  EXPECT_NEAR(proj->s, 25.0, 1e-9);
  EXPECT_NEAR(proj->lateral, 1.0, 1e-9);
  EXPECT_EQ(proj->segment, 1);
  pose.floor = 3;
  EXPECT_FALSE(r.project(pose));
}

TEST(InstructionEngine, ScriptedWalkGivesExactSequence) {
  InstructionEngine engine(lRoute());
  const auto log = walk(engine, 1.0);
  const std::vector<Logged> expected = {
      {0.0, "preview", "1 turn, about 35 metres, past Room 305.", "none"},
      {3.7, "leg", "Go straight 15 metres.", "straight"},
      {8.5, "poi", "Room 305 is on your left.", "none"},
      {14.0, "turn_ahead", "In 6 metres, turn left.", "none"},
      {19.1, "turn_now", "Turn left now.", "left"},  // ~1 s ahead at 1 m/s
      {20.0, "align", "", "tick"},
      {21.1, "leg", "Go straight 15 metres.", "straight"},
      {29.0, "approach", "Room 310 in 6 metres.", "none"},
      // 1 m before it: a user reacting in 1 s stops at the door (not 0.5 m short of it)
      {34.0, "arrived", "You have arrived. Room 310 is on your right.", "stop"},
  };
  ASSERT_EQ(log.size(), expected.size()) << dump(log);
  for (size_t i = 0; i < log.size(); ++i) {
    EXPECT_NEAR(log[i].t, expected[i].t, 0.051) << i << "\n" << dump(log);
    EXPECT_EQ(log[i].kind, expected[i].kind) << i;
    EXPECT_EQ(log[i].text, expected[i].text) << i;
    EXPECT_EQ(log[i].haptic, expected[i].haptic) << i;
  }
  EXPECT_EQ(engine.droppedCount(), 0);
}

TEST(InstructionEngine, OffRouteDeclaredAt5mReplanAt6mAndRateLimited) {
  InstructionParams p;
  p.preview = false;
  p.off_route_m = 5.0;  // an outdoor-sized threshold; the indoor default is 2 m
  p.replan_m = 6.0;
  p.back_on_route_m = 3.0;
  InstructionEngine engine(lRoute(), p);
  std::vector<std::pair<double, GuidanceEvent>> log;
  // Walk 5 m along, then step sideways (south, facing south) away from the route at 0.5 m/s.
  for (int i = 0; i <= 400; ++i) {
    const double t = i * 0.1;
    PlanPose pose;
    if (t <= 5.0) {
      pose.p = {t, 0.0};
      pose.yaw = 0.0;
    } else {
      pose.p = {5.0, -0.5 * (t - 5.0)};
      pose.yaw = -std::numbers::pi / 2;
    }
    for (auto& e : engine.update(pose, secondsToNs(t))) log.push_back({-pose.p.y(), e});
  }
  std::vector<std::pair<double, GuidanceEvent>> off, replan;
  for (auto& [d, e] : log) {
    if (e.kind == EventKind::kOffRoute) off.push_back({d, e});
    if (e.kind == EventKind::kReplan) replan.push_back({d, e});
  }
  ASSERT_GE(off.size(), 2u);
  EXPECT_NEAR(off[0].first, 5.0, 0.06);
  EXPECT_EQ(off[0].second.text, "Off route. Turn around.");
  EXPECT_EQ(off[0].second.haptic, HapticCode::kStop);
  // Repeated no more often than every 10 s.
  for (size_t i = 1; i < off.size(); ++i)
    EXPECT_GE(nsToSeconds(off[i].second.t_ns - off[i - 1].second.t_ns), 10.0 - 1e-9);
  ASSERT_EQ(replan.size(), 1u);
  EXPECT_NEAR(replan[0].first, 6.0, 0.06 + 0.5 * 2.1);  // requested at 6 m, spoken after
  EXPECT_TRUE(engine.replanRequested());

  // A new route from here clears the request and starts a fresh leg with orientation.
  Route r;
  r.waypoints = {wp(5, -17.5), wp(5, 0), wp(20, 0)};
  r.destination_name = "Room 305";
  r.finalize();
  engine.setRoute(r);
  EXPECT_FALSE(engine.replanRequested());
  PlanPose pose;
  pose.p = {5, -17.5};
  pose.yaw = -std::numbers::pi / 2;
  std::vector<GuidanceEvent> ev;
  for (int i = 0; i < 60 && ev.empty(); ++i) ev = engine.update(pose, secondsToNs(41 + i * 0.1));
  ASSERT_FALSE(ev.empty());
  EXPECT_EQ(ev[0].kind, EventKind::kLeg);
  EXPECT_EQ(ev[0].text, "Turn around, then go straight 20 metres.");
}

TEST(InstructionEngine, LandmarksRateLimited) {
  Route r;
  r.waypoints = {wp(0, 0), wp(60, 0)};
  // Three rooms 4 m apart: the first is said, the next two fall within 20 s.
  r.landmarks = {lm("Room 301", "room", 10, -1.5), lm("Room 302", "room", 14, -1.5),
                 lm("Room 303", "room", 18, 1.5), lm("Elevator", "elevator", 40, 1.5)};
  r.destination_name = "Exit";
  r.finalize();
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(r, p);
  const auto log = walk(engine, 1.0);
  std::vector<Logged> pois;
  for (const auto& l : log)
    if (l.kind == "poi") pois.push_back(l);
  ASSERT_EQ(pois.size(), 2u) << dump(log);
  EXPECT_EQ(pois[0].text, "Room 301 is on your right.");
  EXPECT_EQ(pois[1].text, "Elevator on your left.");
  EXPECT_GE(pois[1].t - pois[0].t, 20.0);
}

TEST(InstructionEngine, SameLandmarkNotRepeatedWithin60s) {
  Route r;
  r.waypoints = {wp(0, 0), wp(100, 0)};
  r.landmarks = {lm("Room 301", "room", 10, 1.5)};
  r.finalize();
  InstructionParams p;
  p.preview = false;
  p.clock_positions = true;
  InstructionEngine engine(r, p);
  // Stand beside the room for 100 s: said at once, then again only after 60 s.
  std::vector<double> said;
  for (int i = 0; i <= 1000; ++i) {
    PlanPose pose;
    pose.p = {10, 0};
    for (const auto& e : engine.update(pose, secondsToNs(i * 0.1)))
      if (e.kind == EventKind::kPoi) {
        said.push_back(i * 0.1);
        EXPECT_EQ(e.text, "Room 301 at 9 o'clock.");
      }
  }
  ASSERT_EQ(said.size(), 2u);
  EXPECT_NEAR(said[1] - said[0], 60.0, 0.15);
}

TEST(InstructionEngine, HazardJumpsQueueAndStaleTurnIsDropped) {
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(lRoute(), p);
  PlanPose pose;
  // Start: "Go straight 20 metres." occupies the channel for ~1.7 s.
  auto ev = engine.update(pose, 0);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].text, "Go straight 20 metres.");
  // A reassurance-level message would wait; a hazard goes first when the channel frees.
  engine.pushHazard("Person ahead, 2 metres.", secondsToNs(0.5), 0.0, 2.0);
  pose.p = {1.0, 0};
  ev = engine.update(pose, secondsToNs(1.0));
  EXPECT_TRUE(ev.empty());
  ev = engine.update(pose, secondsToNs(2.0));  // "Go straight 20 metres." lasts 2.1 s
  EXPECT_TRUE(ev.empty());
  ev = engine.update(pose, secondsToNs(2.2));
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, EventKind::kHazard);
  EXPECT_EQ(ev[0].priority, kPriorityHazard);
  // A hazard older than hazard_stale_s is dropped instead of read late.
  engine.pushHazard("Step down ahead.", secondsToNs(2.3));
  int dropped = engine.droppedCount();
  ev = engine.update(pose, secondsToNs(5.5));
  EXPECT_TRUE(ev.empty() || ev[0].kind != EventKind::kHazard);
  EXPECT_EQ(engine.droppedCount(), dropped + 1);
}

// Issue 9: perception pushes a new hazard as soon as the last one is spoken while the user
// stands at the start; the first route instruction must still be said (it used to be
// starved or knocked out of the single waiting slot, and the user never set off).
TEST(InstructionEngine, BackToBackHazardsAtTheStartDoNotStarveTheFirstLeg) {
  for (bool preview : {true, false}) {
    InstructionParams p;
    p.preview = preview;
    InstructionEngine engine(lRoute(), p);
    const PlanPose pose;  // standing at the start
    bool outstanding = false;
    int hazards = 0;
    double leg_t = -1;
    for (int i = 0; i <= 200 && leg_t < 0; ++i) {
      const TimeNs t = secondsToNs(0.1 * i);
      if (!outstanding) {  // from the first frame, as in a trial
        engine.pushHazard(
            i % 2 ? "Obstacle ahead, 2 metres." : "Person ahead, slightly left, 3 metres.", t, 0.0,
            2.0, HapticCode::kNone);
        outstanding = true;
      }
      for (const auto& e : engine.update(pose, t)) {
        if (e.kind == EventKind::kHazard) outstanding = false, ++hazards;
        if (e.kind == EventKind::kLeg) {
          EXPECT_EQ(e.text, "Go straight 20 metres.");
          leg_t = 0.1 * i;
        }
      }
    }
    ASSERT_GE(leg_t, 0) << "first leg never said (preview " << preview << ")";
    EXPECT_LE(hazards, preview ? 2 : 1) << "the leg waits behind at most one hazard";
  }
}

// Walking the route with a hazard pushed 0.5 s after the last one was released (a cluttered
// corridor): the turn and the arrival are still said, each in time.
TEST(InstructionEngine, BackToBackHazardsDoNotStarveTheTurnOrTheArrival) {
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(lRoute(), p);
  const Route& r = engine.route();
  bool outstanding = false;
  double turn_s = -1, arrived_s = -1, released_t = -1;
  for (int i = 0; i <= 600 && arrived_s < 0; ++i) {
    const double t = 0.1 * i, s = std::min(1.0 * t, r.length());
    PlanPose pose;
    pose.p = r.pointAt(s);
    const Eigen::Vector2d d = r.pointAt(std::min(s + 0.05, r.length())) - pose.p;
    pose.yaw = d.norm() > 1e-9 ? std::atan2(d.y(), d.x()) : 0.0;
    if (!outstanding && i > 0 && t >= released_t + 0.5) {
      engine.pushHazard("Obstacle ahead, 2 metres.", secondsToNs(t), 0.0, 2.0, HapticCode::kNone);
      outstanding = true;
    }
    for (const auto& e : engine.update(pose, secondsToNs(t))) {
      if (e.kind == EventKind::kHazard) outstanding = false, released_t = t;
      if (e.kind == EventKind::kTurnNow) turn_s = s;
      if (e.kind == EventKind::kArrived) arrived_s = s;
    }
  }
  ASSERT_GE(turn_s, 0) << "the turn was never said";
  // At the latest when the warning being spoken as it fell due ends (a turn does not cut
  // a warning off): within the engine's pass distance (1 m) of the corner at 20 m.
  EXPECT_LE(turn_s, 20.0 + p.pass_m + 1e-6);
  ASSERT_GE(arrived_s, 0) << "the arrival was never said";
  EXPECT_GE(arrived_s, 33.0);
}

TEST(InstructionEngine, FastWalkerGetsTurnNowNotLateAnnouncement) {
  InstructionParams p;
  p.preview = false;
  p.words_per_s = 1.0;  // a slow voice: messages pile up
  InstructionEngine engine(lRoute(), p);
  const auto log = walk(engine, 1.5);
  int ahead = 0, now = 0;
  double last_t = -1e9, last_end = -1e9;
  for (const auto& l : log) {
    if (l.kind == "turn_ahead") ++ahead;
    if (l.kind == "turn_now") ++now;
    if (!l.text.empty()) {
      if (!l.interrupt) {  // a turn or arrival due now may cut off a remark
        EXPECT_GE(l.t + 1e-6, last_end) << "talked over the previous message\n" << dump(log);
      }
      last_t = l.t;
      int words = 0;
      for (size_t i = 0; i < l.text.size(); ++i)
        if (l.text[i] != ' ' && (i == 0 || l.text[i - 1] == ' ')) ++words;
      last_end = last_t + words / p.words_per_s + p.speech_gap_s - 0.11;
    }
  }
  EXPECT_EQ(now, 1) << dump(log);
  EXPECT_LE(ahead, 1);
  EXPECT_EQ(log.back().kind, "arrived");
}

TEST(InstructionEngine, MultiFloorRouteThroughElevator) {
  Route r;
  r.waypoints = {wp(0, 0), wp(10, 0), wp(10, 0, 2, "elevator"), wp(10, 12, 2)};
  r.destination_name = "Room 305";
  r.finalize();
  InstructionParams p;
  p.preview = true;
  InstructionEngine engine(r, p);
  EXPECT_EQ(engine.preview(), "No turns, about 20 metres, taking the elevator to floor 2.");
  std::vector<GuidanceEvent> log;
  auto step = [&](PlanPose pose, double t) {
    for (auto& e : engine.update(pose, secondsToNs(t))) log.push_back(e);
  };
  double t = 0;
  for (double x = 0; x <= 10.0 + 1e-9; x += 0.1, t += 0.1) {
    PlanPose pose;
    pose.p = {x, 0};
    step(pose, t);
  }
  // Ride for 20 s: still floor 0, nothing more is said.
  const size_t before_ride = log.size();
  for (int i = 0; i < 100; ++i, t += 0.1) {
    PlanPose pose;
    pose.p = {10, 0};
    step(pose, t);
  }
  EXPECT_EQ(log.size(), before_ride);
  for (double y = 0; y <= 12.0 + 1e-9; y += 0.1, t += 0.1) {
    PlanPose pose;
    pose.p = {10, y};
    pose.floor = 2;
    pose.yaw = std::numbers::pi / 2;
    step(pose, t);
  }
  std::vector<std::string> kinds;
  for (const auto& e : log) kinds.push_back(eventKindName(e.kind));
  const std::vector<std::string> expected = {
      "preview", "turn_ahead", "floor_change", "floor_reached", "leg", "approach", "arrived"};
  EXPECT_EQ(kinds, expected);
  ASSERT_EQ(log.size(), expected.size());
  EXPECT_EQ(log[1].text, "In 5 metres, take the elevator to floor 2.");  // after the preview
  EXPECT_EQ(log[2].text, "Take the elevator to floor 2.");
  EXPECT_EQ(log[2].haptic, HapticCode::kStop);
  EXPECT_EQ(log[3].text, "Floor 2.");
  EXPECT_EQ(log[4].text, "Go straight 10 metres.");
  EXPECT_EQ(log[6].text, "You have arrived at Room 305.");
}

TEST(InstructionEngine, WrongWayAfterHoldingTwoSeconds) {
  Route r;
  r.waypoints = {wp(0, 0), wp(50, 0)};
  r.finalize();
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(r, p);
  std::vector<double> wrong;
  for (int i = 0; i <= 300; ++i) {
    PlanPose pose;
    // 5 s forward, then back along the route.
    const double t = i * 0.1;
    pose.p = {t <= 5 ? 20.0 + t : 25.0 - (t - 5.0), 0};
    pose.yaw = t <= 5 ? 0.0 : std::numbers::pi;
    for (const auto& e : engine.update(pose, secondsToNs(i * 0.1)))
      if (e.kind == EventKind::kWrongWay) wrong.push_back(i * 0.1);
  }
  ASSERT_EQ(wrong.size(), 3u);  // 2 s after turning back, then every 10 s
  EXPECT_NEAR(wrong[0], 7.1, 0.15);
  EXPECT_NEAR(wrong[1] - wrong[0], 10.0, 0.15);
}

TEST(InstructionEngine, MinimalVerbositySaysOnlyTurnsAndArrival) {
  InstructionParams p;
  p.preview = false;
  p.verbosity = Verbosity::kMinimal;
  InstructionEngine engine(lRoute(), p);
  const auto log = walk(engine, 1.0);
  std::vector<std::string> kinds;
  for (const auto& l : log) kinds.push_back(l.kind);
  const std::vector<std::string> expected = {"turn_ahead", "turn_now", "align", "approach",
                                             "arrived"};
  EXPECT_EQ(kinds, expected) << dump(log);
}

TEST(InstructionEngine, RepeatAndStopAndUncertainty) {
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(lRoute(), p);
  EXPECT_FALSE(engine.repeatLast(0));
  PlanPose pose;
  auto ev = engine.update(pose, 0, 2.0);  // sigma 2 m: uncertain
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].text, "Position uncertain.");
  engine.stopSpeech(secondsToNs(0.2));
  ev = engine.update(pose, secondsToNs(0.3), 2.0);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].text, "Go straight about 20 metres.");
  auto rep = engine.repeatLast(secondsToNs(5));
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->text, ev[0].text);
  EXPECT_EQ(rep->t_ns, secondsToNs(5));
}

TEST(InstructionEngine, EventJson) {
  GuidanceEvent e;
  e.kind = EventKind::kTurnNow;
  e.text = "Turn left now.";
  e.haptic = HapticCode::kLeft;
  e.priority = kPriorityUrgent;
  e.t_ns = 1500000000;
  e.bearing_rad = std::numbers::pi / 2;
  e.distance_m = 1.234;
  const auto j = toJson(e);
  EXPECT_EQ(j["kind"], "turn_now");
  EXPECT_EQ(j["haptic"], "left");
  EXPECT_EQ(j["haptic_hz"], 300);
  EXPECT_EQ(j["vibrate_ms"], nlohmann::json({200, 100, 200}));
  EXPECT_EQ(j["t_ns"], 1500000000);
  EXPECT_DOUBLE_EQ(j["bearing_deg"].get<double>(), 90.0);
  EXPECT_EQ(j["clock"], 9);
  EXPECT_DOUBLE_EQ(j["distance_m"].get<double>(), 1.23);
}

TEST(InstructionEngine, RejectsBadParams) {
  InstructionParams p;
  p.now_m = 8;  // beyond announce_m
  EXPECT_THROW(InstructionEngine(lRoute(), p), InputError);
}

namespace {

// Events of a walk along a straight east-west leg with a given heading offset (rad) and
// lateral offset (m) after x = x_off, at 1 m/s.
std::vector<GuidanceEvent> offsetWalk(InstructionEngine& engine, double x_off, double yaw_off,
                                      double t_max) {
  std::vector<GuidanceEvent> out;
  PlanPose pose;
  for (int i = 0; i * 0.1 <= t_max; ++i) {
    const double t = i * 0.1;
    pose.yaw = pose.p.x() < x_off ? 0.0 : yaw_off;
    for (auto& e : engine.update(pose, secondsToNs(t))) out.push_back(e);
    pose.p += 0.1 * Eigen::Vector2d(std::cos(pose.yaw), std::sin(pose.yaw));
  }
  return out;
}

}  // namespace

TEST(InstructionEngine, TurnNowLeadsByReactionTimeAtTheWalkersSpeed) {
  // "Turn left now" is said lead_s (1 s) before the turn at the measured speed, capped at
  // now_m (2 m) and floored at min_now_m: slow walkers hear it closer to the corner.
  for (const double speed : {0.5, 1.0, 1.5, 3.0}) {
    InstructionEngine engine(lRoute());
    double at = -1;
    for (int i = 0; i * 0.1 < 40.0 / speed && at < 0; ++i) {
      const double t = i * 0.1;
      PlanPose pose;
      pose.p = {std::min(20.0, speed * t), 0.0};
      for (const auto& e : engine.update(pose, secondsToNs(t)))
        if (e.kind == EventKind::kTurnNow) at = 20.0 - pose.p.x();
    }
    EXPECT_NEAR(at, std::min(2.0, speed * 1.0), 0.1 * speed + 0.16) << "speed " << speed;
  }
}

TEST(InstructionEngine, EnteringARoomTheRouteDoesNotUseIsOffRoute) {
  Route r = lRoute();
  RouteArea room;
  room.id = "r302";
  room.name = "Room 302";
  room.polygon = {{8, -4}, {12, -4}, {12, -1}, {8, -1}};
  r.foreign_areas = {room};
  r.finalize();
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(r, p);
  std::vector<std::pair<double, GuidanceEvent>> log;
  PlanPose pose;
  for (int i = 0; i <= 200; ++i) {  // east to x = 10, then south through the room's door
    const double t = i * 0.1;
    pose.p = t <= 10 ? Eigen::Vector2d(t, 0) : Eigen::Vector2d(10, -(t - 10) * 0.5);
    pose.yaw = t <= 10 ? 0.0 : -std::numbers::pi / 2;
    for (auto& e : engine.update(pose, secondsToNs(t))) log.push_back({pose.p.y(), e});
    if (pose.p.y() < -1.1) {
      EXPECT_TRUE(engine.replanRequested()) << pose.p.y();
    }
    if (pose.p.y() < -2.5) break;
  }
  EXPECT_EQ(r.foreignAreaAt(pose), &r.foreign_areas[0]);
  // Said inside the room (1 m from the route: far within the 2 m lateral threshold), as
  // soon as the message before it is finished.
  const auto off = std::find_if(
      log.begin(), log.end(), [](const auto& l) { return l.second.kind == EventKind::kOffRoute; });
  ASSERT_NE(off, log.end());
  EXPECT_LT(off->first, -1.0);
  EXPECT_GT(off->first, -2.0);
  EXPECT_EQ(off->second.text, "Off route, you are in Room 302. Turn around.");
}

TEST(InstructionEngine, IndoorOffRouteAt2mAndHeadingCorrections) {
  InstructionParams p;
  p.preview = false;
  {
    // Drifting 40 deg to the right: a correction toward the route before it is 1 m off,
    // as a clock position; repeated at most every correct_every_s.
    Route r;
    r.waypoints = {wp(0, 0), wp(40, 0)};
    r.finalize();
    InstructionEngine engine(r, p);
    const auto ev = offsetWalk(engine, 5.0, -40.0 * std::numbers::pi / 180, 12.0);
    std::vector<GuidanceEvent> corr;
    for (const auto& e : ev)
      if (e.kind == EventKind::kHeading) corr.push_back(e);
    ASSERT_FALSE(corr.empty());
    ASSERT_TRUE(corr[0].bearing_rad);
    EXPECT_EQ(corr[0].text,
              "Bear left, " + std::to_string(clockHour(*corr[0].bearing_rad)) + " o'clock.");
    EXPECT_GT(*corr[0].bearing_rad, 40.0 * std::numbers::pi / 180);  // toward the route
    EXPECT_LT(nsToSeconds(corr[0].t_ns), 6.6);  // 1 s after the drift began, < 1 m off
    EXPECT_EQ(corr[0].haptic, HapticCode::kLeft);
    for (size_t i = 1; i < corr.size(); ++i)
      EXPECT_GE(nsToSeconds(corr[i].t_ns - corr[i - 1].t_ns), p.correct_every_s - 1e-9);
  }
  {
    // Walking parallel 1.5 m beside the route is not yet off route; 2 m is.
    Route r;
    r.waypoints = {wp(0, 0), wp(40, 0)};
    r.finalize();
    InstructionEngine engine(r, p);
    std::optional<double> off_at;
    PlanPose pose;
    for (int i = 0; i <= 300 && !off_at; ++i) {
      const double t = i * 0.1;
      pose.p = {t, std::min(t, 10.0) * 0.25};  // lateral grows to 2.5 m by x = 10
      for (const auto& e : engine.update(pose, secondsToNs(t)))
        if (e.kind == EventKind::kOffRoute) off_at = pose.p.y();
    }
    ASSERT_TRUE(off_at);
    EXPECT_NEAR(*off_at, 2.0, 0.06);
  }
}

TEST(InstructionEngine, ArrivesOnlyNearTheDestination) {
  // Level with the end of the route but 1.8 m beside it (not yet off route): no arrival.
  Route r;
  r.waypoints = {wp(0, 0), wp(10, 0)};
  r.destination_name = "Room 305";
  r.finalize();
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(r, p);
  PlanPose pose;
  for (int i = 0; i <= 150; ++i) {
    pose.p = {std::min(10.0, i * 0.1), std::min(1.8, i * 0.1 * 0.18)};
    engine.update(pose, secondsToNs(i * 0.1));
  }
  EXPECT_FALSE(engine.arrived());
  // Stepping over to the door: arrived.
  pose.yaw = -std::numbers::pi / 2;
  for (int i = 0; i <= 20 && !engine.arrived(); ++i) {
    pose.p.y() = std::max(0.0, 1.8 - 0.05 * i);
    engine.update(pose, secondsToNs(15.1 + i * 0.1));
  }
  EXPECT_TRUE(engine.arrived());
  EXPECT_LT(pose.p.y(), 1.8);
}

TEST(InstructionEngine, WidePassOfTheDoorTurnsTheUserToIt) {
  // The destination node is on the door side of a 2 m corridor (y = 0); the user walks east
  // along the far side (y = 0.9) and reacts to each cue 1 s after it. Passing 0.9 m wide, the
  // stop point never comes within arrive_pass_m: no "You have arrived" (the user would stop
  // ~1 m off), but "Turn right now." toward the door, then the arrival on the way in.
  Route r;
  r.waypoints = {wp(0, 0), wp(10, 0)};
  r.destination_name = "Room 305";
  r.landmarks = {lm("Room 305", "room", 10, -0.6)};
  r.finalize();
  InstructionParams p;
  p.preview = false;
  p.home_m = p.home_min_m = 0;  // no homing corrections before: the turn at the end is tested
  InstructionEngine engine(r, p);
  PlanPose pose;
  pose.p = {0, 0.9};
  double yaw_target = 0, v = 1.0;
  std::vector<std::pair<double, GuidanceEvent>> heard;
  std::vector<GuidanceEvent> all;
  bool stopped = false;
  constexpr double kDt = 0.1, kReact = 1.0;
  for (int i = 0; i <= 400 && !stopped; ++i) {
    const double t = i * kDt;
    while (!heard.empty() && heard.front().first <= t) {
      const GuidanceEvent e = heard.front().second;
      heard.erase(heard.begin());
      if (e.kind == EventKind::kArrived) stopped = true;
      if (e.kind == EventKind::kTurnNow && e.bearing_rad) yaw_target = pose.yaw + *e.bearing_rad;
    }
    if (stopped) break;
    const double dyaw = std::clamp(wrapAngle(yaw_target - pose.yaw), -0.157, 0.157);  // 90 deg/s
    pose.yaw = wrapAngle(pose.yaw + dyaw);
    pose.p += v * kDt * std::max(0.2, std::cos(wrapAngle(yaw_target - pose.yaw))) *
              Eigen::Vector2d(std::cos(pose.yaw), std::sin(pose.yaw));
    for (const auto& e : engine.update(pose, secondsToNs(t))) {
      all.push_back(e);
      heard.push_back({t + kReact, e});
    }
  }
  std::string log;
  for (const auto& e : all) log += std::string(eventKindName(e.kind)) + ": " + e.text + "\n";
  ASSERT_TRUE(stopped) << log;
  const auto turn = std::find_if(
      all.begin(), all.end(), [](const GuidanceEvent& e) { return e.kind == EventKind::kTurnNow; });
  ASSERT_NE(turn, all.end()) << log;
  EXPECT_EQ(turn->text, "Turn right now.") << log;
  EXPECT_LT((pose.p - Eigen::Vector2d(10, 0)).norm(), 0.8) << log;
  EXPECT_LT(pose.p.y(), 0.6) << log;  // came over to the door's side
}

TEST(InstructionEngine, QueuedOffRouteSaysTheTurnFromWhereTheUserFacesWhenSpoken) {
  // Off route while a message is still being spoken: the queued "Off route. ..." names the
  // turn from the pose at the moment it is spoken, not from where the user faced when it
  // was queued (a user still turning would otherwise be sent round in a circle).
  Route r;
  r.waypoints = {wp(0, 0), wp(30, 0)};
  r.finalize();
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(r, p);
  PlanPose pose;
  double t = 0;
  for (; t < 5.0; t += 0.1) {
    pose.p = {t, 0};
    engine.update(pose, secondsToNs(t));
  }
  ASSERT_TRUE(engine.repeatLast(secondsToNs(t)));  // the channel is busy for a while
  pose.p = {5.0, 2.2};
  pose.yaw = std::numbers::pi / 2;  // facing away from the route: "turn around" now
  auto ev = engine.update(pose, secondsToNs(t + 0.1));
  EXPECT_TRUE(ev.empty());           // queued behind the repeat
  pose.yaw = -std::numbers::pi / 2;  // the user turns to face the route meanwhile
  std::optional<GuidanceEvent> off;
  for (int i = 2; i < 80 && !off; ++i)
    for (const auto& e : engine.update(pose, secondsToNs(t + 0.1 * i)))
      if (e.kind == EventKind::kOffRoute) off = e;
  ASSERT_TRUE(off);
  EXPECT_EQ(off->text, "Off route. The route is ahead.");
  ASSERT_TRUE(off->bearing_rad);
  EXPECT_NEAR(*off->bearing_rad, 0.0, 0.05);
}

namespace {

// East 10 m to Room 305.
Route straightTo305() {
  Route r;
  r.waypoints = {wp(0, 0), wp(10, 0)};
  r.destination_name = "Room 305";
  r.finalize();
  return r;
}

// A user walking east along y = y0 toward Room 305 at (10, 0) who acts on each cue after
// `react` s and stops dead on the arrival; speed v, slowed to v_turn at x = slow_x and
// speeding up again at accel. Returns where the user stopped (or the last pose).
Eigen::Vector2d walkToArrival(double y0, double v, double react, double slow_x = -1,
                              double v_turn = 0, double accel = 0.8,
                              std::vector<GuidanceEvent>* events = nullptr) {
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(straightTo305(), p);
  PlanPose pose;
  pose.p = {0, y0};
  std::optional<double> stop_at;
  double speed = v;
  constexpr double kDt = 0.1;
  for (int i = 0; i <= 300; ++i) {
    const double t = i * kDt;
    if (stop_at && t >= *stop_at) break;
    if (slow_x > 0 && pose.p.x() >= slow_x && pose.p.x() < slow_x + speed * kDt) speed = v_turn;
    speed = std::min(v, speed + accel * kDt);
    pose.p.x() += speed * kDt;
    for (const auto& e : engine.update(pose, secondsToNs(t))) {
      if (events) events->push_back(e);
      if (e.kind == EventKind::kArrived && !stop_at) stop_at = t + react;
    }
  }
  return pose.p;
}

}  // namespace

TEST(InstructionEngine, ArrivalAimsTheStopAtTheDestination) {
  // Walking straight at the door, a user who reacts in the middle of the 0.6-1.4 s spread
  // stops within 0.2 m of it (the old rule, "stop point within 0.6 m", put them ~0.6 m
  // short), and both ends of the spread stay within 0.7 m at 0.8 and 1.3 m/s (the old rule:
  // up to 1.1 m short at 1.3 m/s).
  for (double v : {0.8, 1.3}) {
    EXPECT_NEAR(walkToArrival(0, v, 1.0).x(), 10.0, 0.2) << v;
    for (double react : {0.6, 1.4}) EXPECT_NEAR(walkToArrival(0, v, react).x(), 10.0, 0.7) << v;
  }
}

TEST(InstructionEngine, ArrivalForeseesSpeedingUpAgain) {
  // Slowed to 0.3 m/s 2.5 m before the door (a turn, a person in the way) and speeding up
  // at 0.8 m/s^2: the smoothed speed lags the walk; the stop is predicted from the
  // walking speed regained, and the user stops within 0.4 m of the door.
  EXPECT_NEAR(walkToArrival(0, 1.1, 1.0, 7.5, 0.3).x(), 10.0, 0.4);
}

TEST(InstructionEngine, HomingTurnsADriftedUserToTheDestinationBeforeTheEnd) {
  // On the far side of the corridor (1.1 m off the destination's line), the last metres get a
  // clock correction toward the destination while there is room to walk to it.
  std::vector<GuidanceEvent> ev;
  walkToArrival(1.1, 1.0, 1.0, -1, 0, 0.8, &ev);
  const auto it = std::find_if(
      ev.begin(), ev.end(), [](const GuidanceEvent& e) { return e.kind == EventKind::kHeading; });
  ASSERT_NE(it, ev.end());
  EXPECT_EQ(it->text.rfind("Bear right", 0), 0u) << it->text;
  ASSERT_TRUE(it->bearing_rad);
  EXPECT_LT(*it->bearing_rad, -20.0 * std::numbers::pi / 180.0);
}

TEST(InstructionEngine, ArrivalCutsOffAnOffRouteMessageNearTheDestination) {
  // Declared off route 3.2 m beside the end of the route (beyond approach_m: within it no
  // off route is declared), the user walks back toward the destination; the off-route state
  // ends near it, and "You have arrived" is said at once (cutting off what is being spoken)
  // rather than after the user has walked past.
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(straightTo305(), p);
  PlanPose pose;
  pose.p = {10.0, 3.2};
  pose.yaw = -std::numbers::pi / 2;  // facing the destination, south
  std::vector<std::pair<double, GuidanceEvent>> ev;
  for (int i = 0; i <= 30; ++i) {
    const double t = i * 0.1;
    if (i > 0) pose.p.y() -= 0.1;  // walking at 1 m/s toward (10, 0)
    for (const auto& e : engine.update(pose, secondsToNs(t))) ev.push_back({t, e});
  }
  std::string log;
  for (const auto& [t, e] : ev) log += std::to_string(t) + " " + e.text + "\n";
  ASSERT_FALSE(ev.empty());
  EXPECT_EQ(ev.front().second.kind, EventKind::kOffRoute) << log;
  const auto arr = std::find_if(
      ev.begin(), ev.end(), [](const auto& te) { return te.second.kind == EventKind::kArrived; });
  ASSERT_NE(arr, ev.end()) << log;
  // Said while the off-route message would still be spoken (it lasts ~2.5 s), with the
  // user's stop point at the destination: about 1 m before it.
  EXPECT_LT(arr->first, 2.5) << log;
  EXPECT_TRUE(arr->second.interrupt) << log;
}

TEST(InstructionEngine, ALegStartsWithWhereToFaceWhenTheUserDoesNotFaceAlongIt) {
  // Past the turn the user walks up the new leg (north) but faces 50 deg left of it (an
  // over-rotated turn, a shelf end followed): the leg's message first says where to face.
  // Facing along it, the same walk gets the plain leg.
  for (double off_deg : {50.0, 0.0}) {
    InstructionParams p;
    p.preview = false;
    InstructionEngine engine(lRoute(), p);
    std::optional<GuidanceEvent> leg;
    for (int i = 0; i <= 260 && !leg; ++i) {
      const double t = i * 0.1, s = std::min(i * 0.1, 25.0);
      PlanPose pose;
      pose.p = s <= 20 ? Eigen::Vector2d(s, 0) : Eigen::Vector2d(20, s - 20);
      pose.yaw = s <= 20.5 ? 0.0 : (90.0 + off_deg) * std::numbers::pi / 180.0;
      for (const auto& e : engine.update(pose, secondsToNs(t)))
        if (e.kind == EventKind::kLeg && t > 5) leg = e;
    }
    ASSERT_TRUE(leg) << off_deg;
    if (off_deg > 0)
      EXPECT_EQ(leg->text.rfind("Slight right, then go straight", 0), 0u) << leg->text;
    else
      EXPECT_EQ(leg->text.rfind("Go straight", 0), 0u) << leg->text;
  }
}

TEST(InstructionEngine, ArrivalCutsOffTheTurnTowardTheDestination) {
  // Passing Room 305 1 m wide, the user gets "Turn right now." toward the door, turns at once
  // (0.3 s) and walks in: "You have arrived" is said as soon as they are there, cutting off the
  // turn message still being spoken (~1.7 s), not after it, when they would have walked past.
  InstructionParams p;
  p.preview = false;
  p.home_m = p.home_min_m = 0;  // no homing before: the turn at the end is tested
  InstructionEngine engine(straightTo305(), p);
  PlanPose pose;
  pose.p = {0, 1.0};
  double yaw_target = 0;
  std::vector<std::pair<double, GuidanceEvent>> heard, all;
  constexpr double kDt = 0.1, kReact = 0.3;
  for (int i = 0; i <= 300; ++i) {
    const double t = i * kDt;
    while (!heard.empty() && heard.front().first <= t) {
      const GuidanceEvent e = heard.front().second;
      heard.erase(heard.begin());
      if (e.kind == EventKind::kTurnNow && e.bearing_rad) yaw_target = pose.yaw + *e.bearing_rad;
    }
    if (std::any_of(all.begin(), all.end(),
                    [](const auto& te) { return te.second.kind == EventKind::kArrived; }))
      break;
    pose.yaw = wrapAngle(pose.yaw + std::clamp(wrapAngle(yaw_target - pose.yaw), -0.157, 0.157));
    pose.p += 1.0 * kDt * std::max(0.2, std::cos(wrapAngle(yaw_target - pose.yaw))) *
              Eigen::Vector2d(std::cos(pose.yaw), std::sin(pose.yaw));
    for (const auto& e : engine.update(pose, secondsToNs(t))) {
      all.push_back({t, e});
      heard.push_back({t + kReact, e});
    }
  }
  std::string log;
  for (const auto& [t, e] : all) log += std::to_string(t) + " " + e.text + "\n";
  const auto turn = std::find_if(
      all.begin(), all.end(), [](const auto& te) { return te.second.kind == EventKind::kTurnNow; });
  const auto arr = std::find_if(
      all.begin(), all.end(), [](const auto& te) { return te.second.kind == EventKind::kArrived; });
  ASSERT_NE(turn, all.end()) << log;
  ASSERT_NE(arr, all.end()) << log;
  EXPECT_LT(arr->first - turn->first, 1.6) << log;  // "Turn right now." lasts 1.7 s
  EXPECT_TRUE(arr->second.interrupt) << log;
  EXPECT_LT((pose.p - Eigen::Vector2d(10, 0)).norm(), 1.2) << log;
}

TEST(InstructionEngine, NoOffRouteWithinApproachOfTheDestination) {
  // 2.2 m beside the end of the route (more than off_route_m) but within approach_m of the
  // destination: not "Off route" (a replan from there says nothing new) but the turn to it.
  InstructionParams p;
  p.preview = false;
  InstructionEngine engine(straightTo305(), p);
  PlanPose pose;
  pose.p = {9.0, 2.2};
  pose.yaw = 0;  // east, up to the door's line (the user does not act on the cues here)
  std::vector<GuidanceEvent> ev;
  for (int i = 0; i < 10; ++i) {
    pose.p.x() += 0.1;
    for (const auto& e : engine.update(pose, secondsToNs(i * 0.1))) ev.push_back(e);
  }
  std::string log;
  for (const auto& e : ev) log += std::string(eventKindName(e.kind)) + ": " + e.text + "\n";
  EXPECT_TRUE(std::none_of(ev.begin(), ev.end(), [](const GuidanceEvent& e) {
    return e.kind == EventKind::kOffRoute || e.kind == EventKind::kReplan;
  })) << log;
  EXPECT_TRUE(std::any_of(ev.begin(), ev.end(), [](const GuidanceEvent& e) {
    return e.kind == EventKind::kTurnNow && e.text == "Turn right now.";
  })) << log;
}
