#include <gtest/gtest.h>

#include <cmath>
#include <wayfinder/nav/polar_map.h>

#include "nav/obstacle_scene.h"

namespace wayfinder::nav {
namespace {

struct Built {
  GroundPlane floor;
  std::vector<Hazard> hazards;
};

Built build(const test::Scene& s, PolarHeightMap* map = nullptr) {
  PinholeCamera cam;
  const cv::Mat depth = test::renderDepth(s, cam);
  GroundPlaneTracker tracker;
  Built out;
  out.floor = tracker.update(depth, cam);
  PolarHeightMap local;
  PolarHeightMap& m = map ? *map : local;
  m.build(depth, cam, out.floor);
  out.hazards = m.hazards();
  return out;
}

std::vector<Hazard> ofKind(const std::vector<Hazard>& hs, HazardKind k) {
  std::vector<Hazard> out;
  for (const auto& h : hs)
    if (h.kind == k) out.push_back(h);
  return out;
}

TEST(PolarMap, EmptyCorridorHasNoHazards) {
  test::Scene s;
  s.noise_per_m2 = 0.002;
  const Built b = build(s);
  ASSERT_TRUE(b.floor.valid);
  EXPECT_TRUE(b.hazards.empty()) << hazardKindName(b.hazards[0].kind) << " at "
                                 << b.hazards[0].distance_m;
}

TEST(PolarMap, BoxAheadAtItsDistanceAndBearing) {
  test::Scene s;
  s.noise_per_m2 = 0.002;
  s.pitch_down_deg = 25;                                 // sees the floor from 1.2 m
  s.boxes.push_back({{-0.3, 2.0, 0}, {0.3, 2.4, 0.4}});  // a low table 2 m ahead
  PolarHeightMap map;
  const Built b = build(s, &map);
  const auto obs = ofKind(b.hazards, HazardKind::kObstacle);
  ASSERT_EQ(obs.size(), 1u);
  EXPECT_NEAR(obs[0].distance_m, 2.0, 0.05);
  EXPECT_NEAR(obs[0].bearing_deg, 0.0, 1.5);
  EXPECT_NEAR(obs[0].height_m, 0.4, 0.05);
  EXPECT_NEAR(obs[0].width_deg, 2 * std::atan2(0.3, 2.0) * 180 / M_PI, 3.0);
  // The cell of the box front is an obstacle; the floor before it is free.
  const auto front = map.binOf({0.05, 2.1});
  ASSERT_TRUE(front);
  EXPECT_EQ(map.cell(front->first, front->second).state, CellState::kObstacle);
  const auto before = map.binOf({0.05, 1.3});
  EXPECT_EQ(map.cell(before->first, before->second).state, CellState::kFree);
}

TEST(PolarMap, PillarOffToTheSide) {
  test::Scene s;
  s.noise_per_m2 = 0.002;
  s.cylinders.push_back({{-0.8, 3.0}, 0.2, 0.0, 3.0});
  const auto obs = ofKind(build(s).hazards, HazardKind::kObstacle);
  ASSERT_EQ(obs.size(), 1u);
  const double d = Eigen::Vector2d(-0.8, 3.0).norm() - 0.2;
  EXPECT_NEAR(obs[0].distance_m, d, 0.1);  // nearest of noisy points: biased near by ~3 sigma
  EXPECT_NEAR(obs[0].bearing_deg, std::atan2(-0.8, 3.0) * 180 / M_PI, 1.5);
}

TEST(PolarMap, FifteenCentimetreThreshold) {
  for (double h : {0.10, 0.13, 0.18, 0.25}) {
    test::Scene s;
    s.noise_per_m2 = 0.002;
    s.boxes.push_back({{-0.4, 1.8, 0}, {0.4, 2.6, h}});
    const auto hz = build(s).hazards;
    const auto obs = ofKind(hz, HazardKind::kObstacle);
    if (h > 0.15) {
      ASSERT_EQ(obs.size(), 1u) << "height " << h;
      EXPECT_NEAR(obs[0].distance_m, 1.8, 0.06);
    } else {
      EXPECT_TRUE(obs.empty()) << "height " << h;
      // Below the obstacle threshold a raised floor is a step up (a trip hazard).
      const auto up = ofKind(hz, HazardKind::kStepUp);
      ASSERT_EQ(up.size(), 1u) << "height " << h;
      EXPECT_NEAR(up[0].distance_m, 1.8, 0.1);
      EXPECT_NEAR(up[0].height_m, h, 0.03);
    }
  }
}

TEST(PolarMap, StepDownFoundAtTwoMetres) {
  for (double step : {0.10, 0.15, 0.30}) {
    for (double cam_h : {1.2, 1.6}) {
      test::Scene s;
      s.camera_height = cam_h;
      s.pitch_down_deg = 25;  // a chest camera: the floor from about 1.2 m
      s.noise_per_m2 = 0.002;
      s.zones.push_back({2.0, -step});
      const auto hz = build(s).hazards;
      const auto down = ofKind(hz, HazardKind::kStepDown);
      ASSERT_EQ(down.size(), 1u) << "step " << step << " camera " << cam_h;
      EXPECT_NEAR(down[0].distance_m, 2.0, 0.1);
      EXPECT_NEAR(down[0].bearing_deg, 0.0, 3.0);
      EXPECT_NEAR(down[0].height_m, -step, 0.04);
      EXPECT_TRUE(ofKind(hz, HazardKind::kObstacle).empty());
    }
  }
}

// A step up as high as the obstacle threshold (or higher, up to 25 cm): its upper floor is
// a raised floor, found at 2 m, not an obstacle across the corridor (issue 9: the step up of
// the obstacle course was warned late or not at all).
TEST(PolarMap, StepUpAsHighAsTheObstacleThresholdIsAStep) {
  for (double step : {0.12, 0.15, 0.20}) {
    test::Scene s;
    s.pitch_down_deg = 25;
    s.noise_per_m2 = 0.002;
    s.zones.push_back({2.0, step});
    const auto hz = build(s).hazards;
    const auto up = ofKind(hz, HazardKind::kStepUp);
    ASSERT_EQ(up.size(), 1u) << "step " << step;
    EXPECT_NEAR(up[0].distance_m, 2.0, 0.15) << "step " << step;
    EXPECT_NEAR(up[0].bearing_deg, 0.0, 3.0);
    EXPECT_NEAR(up[0].height_m, step, 0.04) << "step " << step;
    for (const auto& o : ofKind(hz, HazardKind::kObstacle))
      ADD_FAILURE() << "step " << step << ": obstacle at " << o.distance_m << " m, "
                    << o.bearing_deg << " deg, " << o.height_m << " m high, " << o.width_deg
                    << " deg";
  }
}

TEST(PolarMap, DropOffWhereTheFloorDisappears) {
  test::Scene s;
  s.zones.push_back({2.5, -6.0});  // a stairwell: nothing comes back past 2.5 m
  s.max_depth = 6.0;
  const auto down = ofKind(build(s).hazards, HazardKind::kStepDown);
  ASSERT_EQ(down.size(), 1u);
  EXPECT_NEAR(down[0].distance_m, 2.5, 0.1);
}

TEST(PolarMap, PersonMaskedPointsAreNotObstacles) {
  PinholeCamera cam;
  test::Scene s;
  s.cylinders.push_back({{0.0, 2.5}, 0.25, 0.0, 1.7});
  const cv::Mat depth = test::renderDepth(s, cam);
  GroundPlaneTracker tracker;
  const GroundPlane g = tracker.update(depth, cam);
  // Mask every pixel whose point is above 15 cm: the "person".
  cv::Mat mask(depth.size(), CV_8U, cv::Scalar(0));
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const float z = depth.at<float>(v, u);
      if (z > 0 && g.height(cam.unproject({double(u), double(v)}, z)) > 0.1)
        mask.at<uint8_t>(v, u) = 255;
    }
  PolarHeightMap map;
  map.build(depth, cam, g, mask);
  EXPECT_TRUE(ofKind(map.hazards(), HazardKind::kObstacle).empty());
  const auto bin = map.binOf({0.0, 2.3});
  ASSERT_TRUE(bin);
  EXPECT_EQ(map.cell(bin->first, bin->second).state, CellState::kPerson);
}

TEST(PolarMap, NoFloorNoHazards) {
  PolarHeightMap map;
  PinholeCamera cam;
  map.build(cv::Mat(cam.height, cam.width, CV_32F, cv::Scalar(1.0f)), cam, GroundPlane{});
  EXPECT_FALSE(map.valid());
  EXPECT_TRUE(map.hazards().empty());
}

TEST(PolarMap, GridIsOneDegreeByHalfMetre) {
  PolarHeightMap map;
  EXPECT_EQ(map.bearingBins(), 180);
  EXPECT_EQ(map.rangeBins(), 16);
  const auto b = map.binOf({0.0, 1.2});
  ASSERT_TRUE(b);
  EXPECT_EQ(b->first, 90);
  EXPECT_EQ(b->second, 2);
  EXPECT_FALSE(map.binOf({0.0, -1.0}));
}

}  // namespace
}  // namespace wayfinder::nav
