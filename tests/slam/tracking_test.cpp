// Tracking on a short rendered sequence: a textured room drawn by ray casting inside the test
// (the simulator's renderer is not used here, so this test needs no data files).
#include <gtest/gtest.h>
#include <wayfinder/core/error.h>
#include <wayfinder/slam/slam_system.h>

#include "synthetic_scene.h"

using namespace wayfinder;
using namespace wayfinder::slam;

namespace {

constexpr int kFrames = 60;
constexpr double kFps = 30.0;

struct Rendered {
  std::vector<cv::Mat> rgb, depth;
  std::vector<SE3> T_world_cam;
};

const Rendered& sequence() {
  static const Rendered r = [] {
    Rendered out;
    test::SyntheticScene scene;
    PinholeCamera cam;
    for (int i = 0; i < kFrames; ++i) {
      const SE3 T = test::SyntheticScene::pose(i / kFps);
      cv::Mat rgb, depth;
      scene.render(cam, T, &rgb, &depth);
      // Depth holes: a band with no reading and sparse dropouts, as real sensors have.
      depth(cv::Rect(500, 0, 60, 480)).setTo(0.0f);
      for (int y = 0; y < depth.rows; y += 7)
        for (int x = (y * 13) % 11; x < depth.cols; x += 11) depth.at<float>(y, x) = 0.0f;
      out.rgb.push_back(rgb);
      out.depth.push_back(depth);
      out.T_world_cam.push_back(T);
    }
    return out;
  }();
  return r;
}

FrameInput input(int i, const cv::Mat& rgb, const cv::Mat& depth) {
  FrameInput in;
  in.t_ns = static_cast<TimeNs>(1e9 + i * 1e9 / kFps);
  in.rgb = rgb;
  in.depth_m = depth;
  return in;
}

// Largest position error of the estimate against the truth expressed in the first camera.
double maxError(const io::Trajectory& est, const Rendered& r, size_t from = 0) {
  const SE3 T0_inv = r.T_world_cam.front().inverse();
  double worst = 0;
  for (size_t i = from; i < est.size(); ++i) {
    const Eigen::Vector3d truth = (T0_inv * r.T_world_cam[i]).translation();
    worst = std::max(worst, (est[i].T_world_body.translation() - truth).norm());
  }
  return worst;
}

}  // namespace

TEST(Tracking, FollowsRenderedSequenceWithoutLoss) {
  const auto& r = sequence();
  SlamParams p;
  std::vector<std::string> log;
  SlamSystem slam(p, PinholeCamera{}, [&](const std::string& s) { log.push_back(s); });
  for (int i = 0; i < kFrames; ++i) {
    const auto res = slam.process(input(i, r.rgb[i], r.depth[i]));
    EXPECT_TRUE(res.tracked) << "frame " << i;
    EXPECT_GT(res.features, 500);
  }
  slam.finish();
  const auto traj = slam.trajectory();
  ASSERT_EQ(traj.size(), static_cast<size_t>(kFrames));
  const double path =
      (r.T_world_cam.back().translation() - r.T_world_cam.front().translation()).norm();
  EXPECT_GT(path, 0.2);
  EXPECT_LT(maxError(traj, r), 0.015);  // path is ~0.45 m; typical error 2-4 mm
  if (std::getenv("WF_DEBUG_TRACK")) {
    const SE3 T0_inv = r.T_world_cam.front().inverse();
    for (size_t i = 0; i < traj.size(); i += 5) {
      const SE3 truth = T0_inv * r.T_world_cam[i];
      const Eigen::Vector3d e = traj[i].T_world_body.translation() - truth.translation();
      std::printf("frame %zu err %.4f %.4f %.4f rot %.4f deg\n", i, e.x(), e.y(), e.z(),
                  (traj[i].T_world_body.so3().inverse() * truth.so3()).angle() * 57.3);
    }
  }
  const auto s = slam.stats();
  EXPECT_EQ(s.frames_lost, 0);
  // The second keyframe comes once fewer than 40% of the first one's points are tracked;
  // with depth weighted by its noise model 42% (378 of 906) are still inliers at frame 54.
  EXPECT_GE(s.keyframes_made, 1);
  EXPECT_GT(s.mean_inliers, 200);
  EXPECT_GT(s.frames_refined, kFrames / 2);
  ASSERT_EQ(log.size(), 1u);  // only "not_initialized -> ok"
  EXPECT_NE(log[0].find("-> ok"), std::string::npos);
}

TEST(Tracking, SequentialModeIsDeterministic) {
  const auto& r = sequence();
  io::Trajectory runs[2];
  for (auto& run : runs) {
    SlamSystem slam(SlamParams{}, PinholeCamera{});
    for (int i = 0; i < 20; ++i) slam.process(input(i, r.rgb[i], r.depth[i]));
    slam.finish();
    run = slam.trajectory();
  }
  for (size_t i = 0; i < runs[0].size(); ++i)
    EXPECT_EQ(runs[0][i].T_world_body.matrix(), runs[1][i].T_world_body.matrix()) << i;
}

TEST(Tracking, ThreadedMappingTracksToo) {
  const auto& r = sequence();
  SlamParams p;
  p.threaded = true;
  SlamSystem slam(p, PinholeCamera{});
  for (int i = 0; i < kFrames; ++i) slam.process(input(i, r.rgb[i], r.depth[i]));
  slam.finish();
  EXPECT_EQ(slam.stats().frames_lost, 0);
  EXPECT_LT(maxError(slam.trajectory(), r), 0.02);
}

TEST(Tracking, BlackFramesLoseTrackingAndItRecovers) {
  const auto& r = sequence();
  std::vector<std::string> log;
  SlamSystem slam(SlamParams{}, PinholeCamera{}, [&](const std::string& s) { log.push_back(s); });
  const cv::Mat black(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Mat flat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  const cv::Mat no_depth(480, 640, CV_32FC1, cv::Scalar(0));
  std::vector<TrackingState> states;
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat rgb = r.rgb[i], depth = r.depth[i];
    if (i >= 30 && i < 36) rgb = black, depth = no_depth;  // lens covered
    if (i >= 36 && i < 40) rgb = flat;                     // textureless wall
    states.push_back(slam.process(input(i, rgb, depth)).state);
  }
  slam.finish();
  for (int i = 30; i < 40; ++i) EXPECT_EQ(states[i], TrackingState::kLost) << i;
  EXPECT_EQ(states.back(), TrackingState::kOk);
  EXPECT_EQ(slam.stats().frames_lost, 10);
  // ok -> lost -> relocalizing -> ok, each logged once.
  ASSERT_EQ(log.size(), 4u);
  EXPECT_NE(log[1].find("-> lost"), std::string::npos);
  EXPECT_NE(log[2].find("-> relocalizing"), std::string::npos);
  EXPECT_NE(log[3].find("-> ok"), std::string::npos);
  EXPECT_LT(maxError(slam.trajectory(), r, 45), 0.02);
}

TEST(Tracking, BackwardsTimestampIsAnInputError) {
  const auto& r = sequence();
  SlamSystem slam(SlamParams{}, PinholeCamera{});
  slam.process(input(5, r.rgb[0], r.depth[0]));
  EXPECT_THROW(slam.process(input(4, r.rgb[1], r.depth[1])), InputError);
  EXPECT_THROW(slam.process(input(5, r.rgb[1], r.depth[1])), InputError);
  EXPECT_NO_THROW(slam.process(input(6, r.rgb[1], r.depth[1])));
  EXPECT_THROW(slam.process(input(7, cv::Mat(100, 100, CV_8UC3), cv::Mat())), InputError);
}

TEST(Tracking, DynamicMaskKeepsFeaturesOutOfTheMap) {
  const auto& r = sequence();
  SlamSystem slam(SlamParams{}, PinholeCamera{}, {}, std::make_shared<MaskFeatureFilter>());
  cv::Mat mask(480, 640, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, 0, 320, 480)).setTo(255);  // left half "moving"
  for (int i = 0; i < 10; ++i) {
    FrameInput in = input(i, r.rgb[i], r.depth[i]);
    in.dynamic_mask = mask;
    EXPECT_TRUE(slam.process(in).tracked) << i;
  }
  slam.finish();
  auto lk = slam.map().lock();
  int left = 0, total = 0;
  for (KeyFrameId id : slam.map().keyFrameIds()) {
    const KeyFrame* kf = slam.map().keyFrame(id);
    for (size_t i = 0; i < kf->points.size(); ++i) {
      if (kf->points[i] == kNoId) continue;
      ++total;
      left += kf->features.keypoints[i].pt.x < 318;
    }
  }
  EXPECT_GT(total, 100);
  EXPECT_EQ(left, 0);
}
