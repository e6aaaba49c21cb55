// The nav-backed guide on a bundled floor plan: a simulated walker follows the planned
// route and the real instruction engine speaks; no HTTP here.
#include <gtest/gtest.h>

#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/wording.h>
#include <wayfinder/server/nav_guide.h>
#include <algorithm>
#include "wf_paths.h"

using namespace wayfinder;
using namespace wayfinder::server;

namespace {

std::shared_ptr<const map::FloorPlan> office() {
  return std::make_shared<const map::FloorPlan>(
      map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json"));
}

/// Ticks at 10 Hz of real time until the guide stops guiding (or limit_s passes).
/// The real time of the last tick goes to *end_ns when given.
std::vector<GuideEvent> runToEnd(SessionGuide& g, double limit_s = 600, TimeNs* end_ns = nullptr) {
  std::vector<GuideEvent> all;
  TimeNs t = 0;
  for (int i = 0; i < limit_s * 10; ++i) {
    t += 100'000'000;
    for (auto& e : g.tick(t)) all.push_back(e);
    if (!g.status().guiding) break;
  }
  if (end_ns) *end_ns = t;
  return all;
}

}  // namespace

TEST(NavGuide, WalksToRoomWithTurnsAndArrives) {
  NavGuideParams p;
  p.walker.time_scale = 5.0;
  NavGuideFactory factory(office(), p);
  ASSERT_FALSE(factory.destinations().empty());
  auto guide = factory.create(0);
  const RouteSummary r = guide->startRoute("305");
  EXPECT_EQ(r.destination_name, "Room 305");
  EXPECT_GT(r.length_m, 5.0);
  EXPECT_NE(r.preview.find("Room 305: "), std::string::npos);
  TimeNs end_ns = 0;
  const auto events = runToEnd(*guide, 600, &end_ns);
  ASSERT_GE(events.size(), 3u);
  EXPECT_EQ(events.front().kind, "preview");
  EXPECT_EQ(events.back().kind, "arrived");
  EXPECT_NE(events.back().text.find("arrived"), std::string::npos);
  EXPECT_EQ(events.back().vibrate, nav::hapticVibratePattern(nav::HapticCode::kStop));
  const auto st = guide->status();
  EXPECT_FALSE(st.guiding);
  EXPECT_TRUE(st.arrived);
  EXPECT_EQ(st.last_instruction, events.back().text);
  // Every event with a haptic code carries that code's pattern and tone.
  const std::vector<std::pair<std::string, nav::HapticCode>> codes = {
      {"left", nav::HapticCode::kLeft},
      {"right", nav::HapticCode::kRight},
      {"straight", nav::HapticCode::kStraight},
      {"stop", nav::HapticCode::kStop},
      {"tick", nav::HapticCode::kTick}};
  int turns = 0;
  for (const auto& e : events) {
    if (e.kind == "turn_now") ++turns;
    for (const auto& [name, code] : codes)
      if (e.haptic == name) {
        EXPECT_EQ(e.vibrate, nav::hapticVibratePattern(code)) << e.text;
        EXPECT_EQ(e.tone_hz, nav::hapticFrequencyHz(code)) << e.text;
      }
    EXPECT_TRUE(e.haptic.empty() || e.haptic == "left" || e.haptic == "right" ||
                e.haptic == "straight" || e.haptic == "stop" || e.haptic == "tick")
        << e.haptic;
  }
  EXPECT_EQ(turns, r.turns);
  // The walker, reacting to "You have arrived" (said InstructionParams::lead_s early), stands
  // at the destination a moment later and nothing more is said.
  for (TimeNs t = end_ns + 100'000'000; t <= end_ns + 1'000'000'000; t += 100'000'000)
    EXPECT_TRUE(guide->tick(t).empty());
  const auto after = guide->status();
  EXPECT_TRUE(after.arrived);
  EXPECT_NE(after.where.find("Room 305"), std::string::npos) << after.where;
  EXPECT_THROW(guide->startRoute("Room 999"), UnknownDestination);
}

TEST(NavGuide, ChangesFloorAndStops) {
  NavGuideParams p;
  p.walker.time_scale = 10.0;
  NavGuideFactory factory(office(), p);
  auto guide = factory.create(0);
  guide->startRoute("401");
  const auto events = runToEnd(*guide);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().kind, "arrived");
  EXPECT_TRUE(std::any_of(events.begin(), events.end(),
                          [](const GuideEvent& e) { return e.kind == "floor_change"; }));
  EXPECT_EQ(guide->status().floor, 1);

  // Stop mid-route: no more events.
  guide->startRoute("Exit");
  TimeNs t = 700'000'000'000;
  guide->tick(t);
  guide->stop();
  EXPECT_FALSE(guide->status().guiding);
  EXPECT_TRUE(guide->tick(t + 5'000'000'000).empty());
}

TEST(NavGuide, ResolvesNamesAndKindsThroughThePlanner) {
  const auto plan = office();
  NavGuideFactory factory(plan);
  auto guide = factory.create(0);
  const RouteSummary toilet = guide->startRoute("nearest toilet");
  const map::Destination* d = plan->findDestination(toilet.destination_id);
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->kind, map::DestinationKind::Toilet);
  EXPECT_EQ(d->floor, 0);  // the one on the user's floor, not the one upstairs
  EXPECT_EQ(guide->startRoute("help desk").destination_name, "Help desk");
  EXPECT_EQ(guide->startRoute("Room 412").destination_name, "Room 412");
  EXPECT_THROW(guide->startRoute("the moon"), UnknownDestination);
  EXPECT_THROW(NavGuideFactory(plan,
                               [] {
                                 NavGuideParams p;
                                 p.start = "no-such-place";
                                 return p;
                               }()),
               InputError);
}
