// A gyroscope prior in tracking (FrameInput::gyro_R_prev_cur): the camera stands, then turns
// abruptly at 9 deg per frame (a walker's 90 deg/s body turn at 10 Hz) and back. A loss in the
// middle of the turn (lens covered) ends from the gyro-turned prediction, in the same map,
// without a jump (resume_from_prediction).
// Rendered by the ray-casting test scene (no data files).
#include <gtest/gtest.h>
#include <wayfinder/slam/slam_system.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "synthetic_scene.h"

using namespace wayfinder;
using namespace wayfinder::slam;

namespace {

constexpr double kFps = 10.0;
constexpr int kFrames = 26;
constexpr double kStepDeg = 9.0;

// Turn angle (rad, toward the left wall) at frame i: still, 5 steps left, still, 5 steps back.
double turn(int i) {
  auto steps = [](int a, int b, int i) { return std::clamp(i - a, 0, b - a); };
  return kStepDeg * std::numbers::pi / 180.0 * (steps(8, 13, i) - steps(16, 21, i));
}

// Camera 2.5 m from the back wall (z = 3), 1.5 m from the left wall (x = -2), creeping forward.
SE3 pose(int i) {
  const Eigen::Vector3d t(-0.5, 0.0, 0.5 + 0.01 * i);
  return SE3(SO3::exp(Eigen::Vector3d(0, -turn(i), 0)), t);
}

struct Rendered {
  std::vector<cv::Mat> rgb, depth;
};

const Rendered& sequence() {
  static const Rendered r = [] {
    Rendered out;
    test::SyntheticScene scene;
    PinholeCamera cam;
    for (int i = 0; i < kFrames; ++i) {
      cv::Mat rgb, depth;
      scene.render(cam, pose(i), &rgb, &depth);
      // Turning frames are blurred along the motion, as by a 12 ms shutter at 90 deg/s.
      if (i > 0 && turn(i) != turn(i - 1)) cv::blur(rgb, rgb, cv::Size(11, 1));
      out.rgb.push_back(rgb);
      out.depth.push_back(depth);
    }
    return out;
  }();
  return r;
}

struct GyroRun {
  std::vector<FrameResult> results;
  io::Trajectory trajectory;
};

// covered: frames whose lens is covered (black, no depth).
GyroRun run(const SlamParams& p, bool gyro, int covered_from = -1, int covered_to = -1) {
  GyroRun out;
  SlamSystem slam(p, PinholeCamera{});
  const auto& r = sequence();
  const cv::Mat black(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Mat no_depth(480, 640, CV_32FC1, cv::Scalar(0));
  for (int i = 0; i < kFrames; ++i) {
    FrameInput in;
    in.t_ns = static_cast<TimeNs>(1e9 + i * 1e9 / kFps);
    const bool cover = i >= covered_from && i < covered_to;
    in.rgb = cover ? black : r.rgb[i];
    in.depth_m = cover ? no_depth : r.depth[i];
    // The gyro's reading, with a bias of 0.3 deg/s (0.03 deg per frame).
    if (gyro && i > 0)
      in.gyro_R_prev_cur = pose(i - 1).so3().inverse() * pose(i).so3() *
                           SO3::exp(Eigen::Vector3d(0, 0.3 * std::numbers::pi / 180 / kFps, 0));
    out.results.push_back(slam.process(in));
  }
  slam.finish();
  out.trajectory = slam.trajectory();
  return out;
}

// Heading error of frame i against the truth in the first camera's frame, deg.
double headingErrorDeg(const io::Trajectory& est, int i) {
  const SE3 truth = pose(0).inverse() * pose(i);
  return (est[i].T_world_body.so3().inverse() * truth.so3()).angle() * 180.0 / std::numbers::pi;
}

double positionError(const io::Trajectory& est, int i) {
  const SE3 truth = pose(0).inverse() * pose(i);
  return (est[i].T_world_body.translation() - truth.translation()).norm();
}

}  // namespace

TEST(GyroPrior, TracksAnAbruptTurnAndUseGyroOffIgnoresIt) {
  // (That the prior saves frames a constant-velocity model loses is shown on the simulator's
  // blurred frames, tests/sim/slam_gyro_test.cpp; this scene's texture is rich enough for the
  // reference-keyframe fallback.)
  const GyroRun out = run(SlamParams{}, /*gyro=*/true);
  for (int i = 0; i < kFrames; ++i) {
    EXPECT_TRUE(out.results[i].tracked) << i;
    EXPECT_LT(headingErrorDeg(out.trajectory, i), 0.5) << i;
    EXPECT_LT(positionError(out.trajectory, i), 0.03) << i;
  }
  SlamParams off;
  off.tracker.use_gyro = false;
  const GyroRun ignored = run(off, /*gyro=*/true);
  const GyroRun none = run(SlamParams{}, /*gyro=*/false);
  for (int i = 0; i < kFrames; ++i) {
    EXPECT_EQ(ignored.results[i].tracked, none.results[i].tracked) << i;
    EXPECT_EQ(ignored.trajectory[i].T_world_body.matrix(), none.trajectory[i].T_world_body.matrix())
        << i;
  }
}

TEST(GyroPrior, ALossInATurnResumesFromThePredictionWithoutAJump) {
  // Covered for frames 10-11 (the turn goes on): frame 12 is 18 deg and 2 steps past the last
  // tracked one.
  const GyroRun out = run(SlamParams{}, /*gyro=*/true, 10, 12);
  EXPECT_FALSE(out.results[10].tracked);
  EXPECT_FALSE(out.results[11].tracked);
  // The lost frames turn with the gyro.
  EXPECT_LT(headingErrorDeg(out.trajectory, 11), 0.5);
  ASSERT_TRUE(out.results[12].tracked);
  EXPECT_TRUE(out.results[12].resumed);
  EXPECT_FALSE(out.results[12].relocalized);
  for (int i = 12; i < kFrames; ++i) {
    EXPECT_TRUE(out.results[i].tracked) << i;
    EXPECT_FALSE(out.results[i].reinit) << i;
    EXPECT_LT(headingErrorDeg(out.trajectory, i), 0.5) << i;
    EXPECT_LT(positionError(out.trajectory, i), 0.03) << i;
  }
  // Without resumption the same loss ends by relocalization (or a new segment).
  SlamParams p;
  p.tracker.resume_from_prediction = false;
  const GyroRun reloc = run(p, /*gyro=*/true, 10, 12);
  bool resumed = false, relocalized = false;
  for (const auto& r : reloc.results) {
    resumed |= r.resumed;
    relocalized |= r.relocalized || r.reinit;
  }
  EXPECT_FALSE(resumed);
  EXPECT_TRUE(relocalized);
}
