#include <gtest/gtest.h>

#include <wayfinder/nav/obstacle.h>

#include "nav/obstacle_scene.h"

namespace wayfinder::nav {
namespace {

constexpr TimeNs kFrame = 33'333'333;

// Walks the camera along y at 1 m/s through a scene; returns every warning.
std::vector<HazardWarning> walk(test::Scene s, double metres, ObstaclePipeline* pipe) {
  PinholeCamera cam;
  std::vector<HazardWarning> all;
  const int frames = static_cast<int>(metres * 30);
  for (int i = 0; i < frames; i += 3) {  // 10 Hz processing
    s.camera_y = i / 30.0;
    s.seed = i;
    const ObstacleFrame f = pipe->process(i * kFrame, test::renderDepth(s, cam), cam);
    for (const auto& w : f.warnings) all.push_back(w);
  }
  return all;
}

test::Scene walkingScene() {
  test::Scene s;
  s.pitch_down_deg = 25;
  s.noise_per_m2 = 0.002;
  return s;
}

TEST(ObstaclePipeline, EmptyCorridorIsSilent) {
  ObstacleParams p;
  p.plan = false;
  ObstaclePipeline pipe(p);
  EXPECT_TRUE(walk(walkingScene(), 4.0, &pipe).empty());
}

TEST(ObstaclePipeline, WarnsOfABoxAndAStepBeforeReachingThem) {
  test::Scene s = walkingScene();
  s.boxes.push_back({{-0.3, 3.5, 0}, {0.3, 3.9, 0.5}});
  ObstacleParams p;
  p.plan = false;
  ObstaclePipeline pipe(p);
  const auto ws = walk(s, 2.5, &pipe);
  ASSERT_FALSE(ws.empty());
  EXPECT_EQ(ws[0].kind, HazardKind::kObstacle);
  EXPECT_EQ(ws[0].clock, 12);
  // First said at least 1 s (1 m at walking speed) before reaching it.
  EXPECT_GE(ws[0].distance_m, 1.0);
  EXPECT_LE(ws[0].distance_m, 3.1);
  const double reached_at = 3.5;  // user at y = 3.5 m would touch it
  EXPECT_LE(nsToSeconds(ws[0].t_ns), reached_at - 1.0);

  test::Scene st = walkingScene();
  st.zones.push_back({3.5, -0.15});
  ObstaclePipeline pipe2(p);
  const auto ws2 = walk(st, 2.5, &pipe2);
  ASSERT_FALSE(ws2.empty());
  EXPECT_EQ(ws2[0].kind, HazardKind::kStepDown);
  EXPECT_GE(ws2[0].distance_m, 1.8);
  EXPECT_EQ(ws2[0].text.rfind("Step down ahead", 0), 0u) << ws2[0].text;
}

TEST(ObstaclePipeline, PersonDetectionBecomesATrackedPersonWarning) {
  PinholeCamera cam;
  test::Scene s = walkingScene();
  s.cylinders.push_back({{0.4, 2.5}, 0.25, 0.0, 1.75});
  std::vector<Eigen::Vector3d> corners;
  for (double dx : {-0.35, 0.35})
    for (double z : {0.0, 1.85}) corners.emplace_back(0.4 + dx, 2.3, z);
  const cv::Rect person_box = test::projectBox(s, cam, corners);
  ObstacleParams p;
  p.plan = false;
  ObstaclePipeline pipe(p);
  std::vector<HazardWarning> ws;
  for (int i = 0; i < 10; ++i) {
    const cv::Mat depth = test::renderDepth(s, cam);
    // A detector box around the person, refined by depth as the vision layer does.
    vision::PersonDetection det;
    det.box = person_box;
    vision::refinePersonMask(depth, cam, {}, &det);
    ASSERT_TRUE(det.has_depth);
    const ObstacleFrame f = pipe.process(i * kFrame, depth, cam, {det});
    for (const auto& w : f.warnings) ws.push_back(w);
    for (const auto& h : f.hazards) EXPECT_NE(h.kind, HazardKind::kObstacle);
  }
  ASSERT_EQ(ws.size(), 1u);
  EXPECT_EQ(ws[0].kind, HazardKind::kPerson);
  EXPECT_NEAR(ws[0].distance_m, std::hypot(0.4, 2.5), 0.3);
  EXPECT_NEAR(ws[0].bearing_deg, std::atan2(0.4, 2.5) * 180 / M_PI, 4.0);
}

TEST(ObstaclePipeline, NoFloorIsSilentAndStops) {
  PinholeCamera cam;
  ObstaclePipeline pipe;
  const cv::Mat nothing(cam.height, cam.width, CV_32F, cv::Scalar(0));
  for (int i = 0; i < 5; ++i) {
    const ObstacleFrame f = pipe.process(i * kFrame, nothing, cam);
    EXPECT_FALSE(f.floor.valid);
    EXPECT_TRUE(f.warnings.empty());
    EXPECT_EQ(f.plan.cue, LocalCue::kStop);
  }
  const cv::Mat img = drawObstacleFrame(pipe.map(), pipe.process(5 * kFrame, nothing, cam));
  EXPECT_FALSE(img.empty());
}

// The obstacle memory: a box passed on the right leaves the chest camera's view; with camera
// poses its points, carried by the ego motion, still block the plan beside the user.
TEST(ObstaclePipeline, MemoryKeepsAnObstacleBesideTheUser) {
  test::Scene s = walkingScene();
  s.boxes.push_back({{0.5, 2.0, 0}, {0.8, 2.4, 0.5}});
  PinholeCamera cam;
  auto run = [&](double memory_s) {
    ObstacleParams p;
    p.memory_s = memory_s;
    p.planner.scan_first = true;
    p.planner.unknown_is_free = true;
    p.planner.user_radius_m = 0.4;
    p.planner.blind_range_m = 1.5;
    p.planner.scan_keep_clearance = true;
    ObstaclePipeline pipe(p);
    ObstacleFrame f;
    Eigen::Vector3d xc, yc, zc;
    test::cameraAxes(s, &xc, &yc, &zc);
    Eigen::Matrix3d R;
    R << xc, yc, zc;
    for (int i = 0; i <= 66; i += 3) {  // y = 0 .. 2.2 m at 1 m/s, 10 Hz
      s.camera_y = i / 30.0;
      s.seed = i;
      const SE3 T_world_cam(SO3(R), Eigen::Vector3d(s.camera_x, s.camera_y, s.camera_height));
      f = pipe.process(i * kFrame, test::renderDepth(s, cam), cam, {}, 40.0, std::nullopt,
                       T_world_cam);
    }
    return f;
  };
  const ObstacleFrame off = run(0.0), on = run(4.0);
  EXPECT_TRUE(off.remembered.empty());
  ASSERT_FALSE(on.remembered.empty());
  for (const auto& q : on.remembered) {  // the box, now beside: x 0.5..0.8, y -0.2..0.2
    EXPECT_GT(q.x(), 0.4);
    EXPECT_LT(q.x(), 0.9);
    EXPECT_LT(std::abs(q.y()), 0.6);
  }
  ASSERT_TRUE(off.plan.found);
  EXPECT_GE(off.plan.heading_deg, 35.0);  // it no longer sees the box: straight to the route
  ASSERT_TRUE(on.plan.found);
  EXPECT_LE(on.plan.heading_deg, 25.0);  // it remembers: not across the box's corner
}

}  // namespace
}  // namespace wayfinder::nav
