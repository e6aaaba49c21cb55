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

// A view whose depth all lies beyond close_depth_m (a station's floor 3.6-5 m ahead): the
// map's first keyframe maps every keypoint with depth, as a new segment's first does; it took
// only the closest min_depth_points (100) before, and a walk leaves those first.
TEST(Tracking, FirstKeyFrameMapsEveryDepthPointBeyondCloseDepth) {
  const auto& r = sequence();
  SlamParams p;
  p.tracker.close_depth_m = 0.5;  // nearer than anything in the box room
  SlamSystem slam(p, PinholeCamera{});
  const FrameResult first = slam.process(input(0, r.rgb[0], r.depth[0]));
  ASSERT_TRUE(first.tracked);
  EXPECT_GT(first.depth_features, 2 * p.mapper.min_depth_points);
  EXPECT_EQ(first.inliers, first.depth_features);
  // Later keyframes still take the closest min_depth_points beyond close depth.
  for (int i = 1; i < 30; ++i) {
    const FrameResult f = slam.process(input(i, r.rgb[i], r.depth[i]));
    ASSERT_TRUE(f.tracked) << i;
  }
  EXPECT_LE(slam.stats().mapper.points_from_depth,
            first.inliers + p.mapper.min_depth_points * (slam.stats().keyframes_made - 1));
}

namespace {

// From the second frame on, the left third of the image is "a person passing in front": the
// filter's mask keeps extraction off it, so nothing there can be found.
class PassingPersonFilter : public FeatureFilter {
 public:
  cv::Mat dynamicMask(const FrameInput& input) override {
    cv::Mat mask(input.rgb.rows, input.rgb.cols, CV_8UC1, cv::Scalar(0));
    if (calls_++ > 0) mask(cv::Rect(0, 0, input.rgb.cols / 3, input.rgb.rows)).setTo(255);
    return mask;
  }
  void flagDynamic(const FrameInput& input, vision::Features* features) override {
    (void)input;
    (void)features;
  }

 private:
  int calls_ = 0;
};

struct Occluded {
  int behind = 0;          // first keyframe's points that end up behind the mask
  int max_visible = 0;     // their largest `visible` count at the end
  int max_found = 0;       // ... and `found` count
  int others_visible = 0;  // largest `visible` count of the first keyframe's other points
};

// `person`: a flat grey figure 0.6 m from the camera fills the masked third of the image; false:
// the mask covers the static scene itself (nothing in front of its points).
Occluded runBehindPassingPerson(bool occlusion_aware, bool person, int frames) {
  const auto& r = sequence();
  SlamParams p;
  p.tracker.occlusion_aware = occlusion_aware;
  SlamSystem slam(p, PinholeCamera{}, {}, std::make_shared<PassingPersonFilter>());
  for (int i = 0; i < frames; ++i) {
    cv::Mat rgb = r.rgb[i].clone(), depth = r.depth[i].clone();
    if (person && i > 0) {
      const cv::Rect third(0, 0, rgb.cols / 3, rgb.rows);
      rgb(third).setTo(cv::Scalar(128, 128, 128));
      depth(third).setTo(0.6f);
    }
    EXPECT_TRUE(slam.process(input(i, rgb, depth)).tracked) << i;
  }
  slam.finish();
  const io::Trajectory est = slam.trajectory();
  auto lk = slam.map().lock();
  const KeyFrame* kf = slam.map().keyFrame(slam.map().keyFrameIds().front());
  // Where each of its points projects in the masked frames (the camera moves).
  const PinholeCamera cam;
  const double edge = cam.width / 3.0;
  Occluded out;
  for (PointId id : kf->points) {
    const MapPoint* mp = id == kNoId ? nullptr : slam.map().point(id);
    if (!mp) continue;
    double u_min = 1e9, u_max = -1e9;
    for (size_t i = 1; i < est.size(); ++i) {
      const Eigen::Vector3d pc = est[i].T_world_body.inverse() * mp->p_world;
      const double u = pc.z() > 0 ? cam.fx * pc.x() / pc.z() + cam.cx : -1e9;
      u_min = std::min(u_min, u);
      u_max = std::max(u_max, u);
    }
    if (u_min > 0 && u_max < edge - 10) {  // behind the mask in every masked frame
      ++out.behind;
      out.max_visible = std::max(out.max_visible, mp->visible);
      out.max_found = std::max(out.max_found, mp->found);
    } else if (u_min > edge + 10 && u_max < cam.width) {
      out.others_visible = std::max(out.others_visible, mp->visible);
    }
  }
  return out;
}

}  // namespace

// Static map points hidden behind a moving person (on the filter's mask, behind the person's
// depth) are occluded, not missing: they are not counted as visible unless found, so they
// do not lose their found/visible ratio, by which young points are culled. Counted as
// visible (the old behaviour), every hidden frame counts against them. Points on the masked
// surface itself (nothing nearer in front of them) still count as visible and missed.
TEST(Tracking, PointsBehindAMovingPersonAreNotCountedVisible) {
  constexpr int kRun = 12;
  const Occluded aware = runBehindPassingPerson(true, true, kRun);
  const Occluded naive = runBehindPassingPerson(false, true, kRun);
  const Occluded uncovered = runBehindPassingPerson(true, false, kRun);
  ASSERT_GT(aware.behind, 50);
  EXPECT_EQ(aware.behind, naive.behind);
  EXPECT_EQ(aware.max_visible, 1);  // as created: never predicted visible behind the person
  EXPECT_EQ(aware.max_found, 1);    // and never matched there
  EXPECT_GE(naive.max_visible, kRun - 2);
  EXPECT_EQ(naive.max_found, 1);
  EXPECT_GE(uncovered.max_visible, kRun - 2);
  EXPECT_EQ(uncovered.max_found, 1);
  // The visible points of the same keyframe are still counted as before.
  EXPECT_GE(aware.others_visible, 2);
}
