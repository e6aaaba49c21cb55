// Scoring warnings against hazard ground truth: matching by position, lead time, step
// distance, false warnings, and the hazards.txt reader's errors.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <wayfinder/core/error.h>
#include <wayfinder/nav/hazard_eval.h>

namespace wn = wayfinder::nav;
using Eigen::Vector2d;

namespace {

// A walker along +x at 1 m/s from x = 0, looking ahead, 20 s at 10 Hz.
std::vector<wn::WalkerSample> straightWalk() {
  std::vector<wn::WalkerSample> w;
  for (int i = 0; i <= 200; ++i) w.push_back({i * 0.1, Vector2d(i * 0.1, 0.0), 0.0});
  return w;
}

wn::HazardTruth box(const std::string& id, double x0, double y0, double x1, double y1, double h) {
  return {
      id, "obstacle", h, {Vector2d(x0, y0), Vector2d(x1, y0), Vector2d(x1, y1), Vector2d(x0, y1)}};
}

}  // namespace

TEST(HazardEval, LeadTimeStepDistanceAndFalseWarnings) {
  const std::vector<wn::HazardTruth> truth = {
      box("sofa", 8, 0.4, 10, 1.2, 0.45),                          // 0.4 m left of the path
      box("mat", 12, -0.5, 13, 0.5, 0.02),                         // too low: not required
      {"step", "step", 0.15, {Vector2d(15, -2), Vector2d(15, 2)}}  // crossed at t = 15 s
  };
  std::vector<wn::SaidWarning> said = {
      {5.5, wn::HazardKind::kObstacle, 2.5, -5.0},  // at t 5.5 the walker is at 5.5: sofa at 8
      {7.0, wn::HazardKind::kObstacle, 1.0, 0.0},   // second warning of the sofa
      {13.5, wn::HazardKind::kStepDown, 1.5, 0.0},  // step found at 1.5 m: too late
      {3.0, wn::HazardKind::kObstacle, 2.0, 90.0},  // to the right, nothing there: false
      {4.0, wn::HazardKind::kPerson, 2.0, 0.0},     // people are not scored
  };
  const wn::HazardEvaluation ev = wn::evaluateHazardWarnings(truth, straightWalk(), said);
  ASSERT_EQ(ev.hazards.size(), 3u);
  const auto& sofa = ev.hazards[0];
  EXPECT_TRUE(sofa.required);
  EXPECT_NEAR(sofa.path_distance_m, 0.4, 1e-9);
  EXPECT_TRUE(sofa.warned);
  EXPECT_EQ(sofa.warnings, 2);
  EXPECT_NEAR(sofa.first_warning_t_s, 5.5, 1e-9);
  EXPECT_NEAR(sofa.first_true_distance_m, std::hypot(2.5, 0.4), 1e-9);
  // Reached when within 0.3 m of its closest approach (0.4 m): x = 8 - sqrt(0.7^2 - 0.4^2).
  EXPECT_NEAR(sofa.reach_t_s, 7.5, 0.11);
  EXPECT_NEAR(sofa.lead_s, 2.0, 0.11);
  EXPECT_TRUE(sofa.pass);
  EXPECT_FALSE(ev.hazards[1].required);
  EXPECT_TRUE(ev.hazards[1].pass);
  const auto& step = ev.hazards[2];
  EXPECT_TRUE(step.required);
  EXPECT_TRUE(step.warned);
  EXPECT_NEAR(step.first_true_distance_m, 1.5, 1e-9);
  EXPECT_FALSE(step.pass);  // found at 1.5 m, the target is 2 m
  EXPECT_EQ(ev.warnings, 5);
  EXPECT_EQ(ev.person_warnings, 1);
  EXPECT_EQ(ev.false_warnings, 1);
  EXPECT_NEAR(ev.falsePerMinute(), 3.0, 1e-9);  // one in 20 s
}

TEST(HazardEval, WarningAtTheWallAheadIsNotFalseButAtTheSideWallIs) {
  const std::vector<wn::HazardTruth> truth = {
      {"wall_0", "wall", 0, {Vector2d(20, -2), Vector2d(20, 2)}},   // the end wall, across
      {"wall_1", "wall", 0, {Vector2d(0, 1.1), Vector2d(20, 1.1)}}  // alongside, 1.1 m left
  };
  const std::vector<wn::SaidWarning> said = {
      {17.0, wn::HazardKind::kObstacle, 3.0, 0.0},   // the end wall, 3 m ahead: wall ahead
      {5.0, wn::HazardKind::kObstacle, 1.5, -47.0},  // the side wall to the left: false
      {8.0, wn::HazardKind::kStepDown, 3.0, 0.0},    // no step there: false
      {9.0, wn::HazardKind::kObstacle, 11.0, 0.0},   // the end wall from 11 m: on the way too
  };
  const wn::HazardEvaluation ev = wn::evaluateHazardWarnings(truth, straightWalk(), said);
  EXPECT_TRUE(ev.hazards.empty());  // walls are not hazards to be scored
  EXPECT_EQ(ev.wall_ahead_warnings, 2);
  EXPECT_EQ(ev.false_warnings, 2);
}

TEST(HazardEval, UnwarnedObstacleFailsAndReaderRejectsBadLines) {
  const std::vector<wn::HazardTruth> truth = {box("pillar", 6, -0.2, 6.4, 0.2, 2.8)};
  const wn::HazardEvaluation ev = wn::evaluateHazardWarnings(truth, straightWalk(), {});
  EXPECT_TRUE(ev.hazards[0].required);
  EXPECT_FALSE(ev.hazards[0].pass);
  const std::string file = (std::filesystem::temp_directory_path() / "wf_hazards_bad.txt").string();
  {
    std::ofstream f(file);
    f << "# comment\nsofa obstacle 0.45 4 0 0 1 0 1 1 0 1\nstep_0 step 0.15 3 0 0 1 1 2 2\n";
  }
  try {
    wn::readHazardTruth(file);
    ADD_FAILURE() << "accepted a 3-point step";
  } catch (const wayfinder::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(":3: a step edge has 2 points"), std::string::npos)
        << e.what();
  }
  {
    std::ofstream f(file);
    f << "sofa obstacle 0.45 4 0 0 1 0 1 1 0 1\n";
  }
  const auto ok = wn::readHazardTruth(file);
  ASSERT_EQ(ok.size(), 1u);
  EXPECT_EQ(ok[0].points.size(), 4u);
  EXPECT_DOUBLE_EQ(wn::hazardDistance(ok[0], Vector2d(0.5, 0.5)), 0.0);
  EXPECT_DOUBLE_EQ(wn::hazardDistance(ok[0], Vector2d(3.0, 0.5)), 2.0);
  std::filesystem::remove(file);
  EXPECT_THROW(wn::readHazardTruth(file), wayfinder::IoError);
}
