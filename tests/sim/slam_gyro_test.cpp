// SLAM with the phone's gyroscope as the rotation prior (slam::FrameInput::gyro_R_prev_cur) on
// the simulator's frames: a walker in the office corridor turns on the spot at its 90 deg/s
// (9 deg per frame at 10 Hz, motion blur and sensor noise as in the trials). Without the prior
// the constant-velocity model has no turn at the turn's first frame; with it every frame is
// tracked.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/camera_path.h>
#include <wayfinder/sim/sensor.h>
#include <wayfinder/sim/sequence.h>
#include <wayfinder/slam/slam_system.h>
#include "wf_paths.h"

using namespace wayfinder;
namespace ws = wayfinder::sim;

namespace {

constexpr double kFps = 10.0;
constexpr int kFrames = 28;
constexpr double kPitch = -0.08;

// Heading at frame i: east, then left at 9 deg per frame to north, then back to east.
double yaw(int i) {
  auto steps = [](int a, int b, int i) { return std::clamp(i - a, 0, b - a); };
  return 9.0 * std::numbers::pi / 180.0 * (steps(6, 16, i) - steps(20, 25, i));
}

struct Frames {
  std::vector<slam::FrameInput> in;
  std::vector<SE3> T_world_cam;
};

const Frames& frames() {
  static const Frames f = [] {
    const auto plan =
        map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json");
    ws::PlannedPath pp;
    pp.path = ws::makeWalkPath({{20.0, 5.0}, {24.0, 5.0}}, 0.0, ws::WalkParams{}, 1);
    ws::SequenceParams sp;
    sp.fps = kFps;
    sp.people = 0;
    sp.seed = 1;
    sp.imu = false;
    auto world = ws::SimWorld::make(plan, pp, sp);
    const ws::SensorModel sensor(sp.camera, sp.depth_noise, sp.image_noise, 1);
    Frames out;
    for (int i = 0; i < kFrames; ++i) {
      const double t = i / kFps;
      const SE3 T(ws::lookRotation(yaw(i), kPitch, 0.0), Eigen::Vector3d(21.0, 5.0, 1.6));
      const auto& fb = world->renderAt(t, T);
      const double rate = i > 0 ? (yaw(i) - yaw(i - 1)) * kFps : 0.0;
      slam::FrameInput in;
      in.t_ns = secondsToNs(t);
      in.rgb = sensor.colorImage(fb, i, t, Eigen::Vector2d(sp.camera.fx * rate, 0.0));
      sensor.depthImage(fb, i).convertTo(in.depth_m, CV_32F, 1.0 / sp.depth_noise.depth_scale);
      out.in.push_back(in);
      out.T_world_cam.push_back(T);
    }
    return out;
  }();
  return f;
}

struct TurnRun {
  int lost = 0;
  double worst_heading_deg = 0;
};

TurnRun track(bool gyro) {
  const Frames& f = frames();
  slam::SlamSystem slam(slam::SlamParams{}, ws::SequenceParams{}.camera);
  TurnRun out;
  for (int i = 0; i < kFrames; ++i) {
    slam::FrameInput in = f.in[i];
    // The gyro: the true turn with a 0.3 deg/s bias about the camera's vertical axis.
    if (gyro && i > 0)
      in.gyro_R_prev_cur = f.T_world_cam[i - 1].so3().inverse() * f.T_world_cam[i].so3() *
                           SO3::exp(Eigen::Vector3d(0, -0.3 * std::numbers::pi / 180 / kFps, 0));
    const auto r = slam.process(in);
    out.lost += !r.tracked;
    if (r.tracked) {
      const SO3 est = r.T_cam_world.so3().inverse();  // R_first_cam
      const SO3 truth = f.T_world_cam[0].so3().inverse() * f.T_world_cam[i].so3();
      out.worst_heading_deg =
          std::max(out.worst_heading_deg, (est.inverse() * truth).angle() * 180 / std::numbers::pi);
    }
  }
  return out;
}

}  // namespace

TEST(SlamGyro, AWalkersTurnOnTheSpotIsTrackedWithTheGyroPrior) {
  const TurnRun without = track(false);
  const TurnRun with = track(true);
  EXPECT_GE(without.lost, 1);  // the loss the prior is for
  EXPECT_EQ(with.lost, 0);
  EXPECT_LT(with.worst_heading_deg, 1.0);
}
