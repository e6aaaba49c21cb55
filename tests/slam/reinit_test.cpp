// Re-initialization after a loss in unmapped space: the camera slides along a textured wall,
// the lens is covered while it moves on into a part of the wall no keyframe has seen, so
// relocalization cannot succeed; tracking must start a new map segment at the predicted
// pose and keep going. Rendered by the ray-casting test scene (no data files).
#include <gtest/gtest.h>
#include <wayfinder/slam/slam_system.h>

#include "synthetic_scene.h"

using namespace wayfinder;
using namespace wayfinder::slam;

namespace {

constexpr double kFps = 30.0;
constexpr int kFrames = 90;
constexpr int kGapBegin = 30, kGapEnd = 57;  // covered lens: [begin, end)

// 1 m in front of the back wall (z = 3), sliding sideways at 1.2 m/s: the view is 1.2 m wide,
// so the 0.9 s gap carries it past everything seen before.
SE3 pose(int i) {
  const double s = i / kFps;
  const Eigen::Vector3d t(-0.6 + 1.2 * s, 0.05 * std::sin(2.0 * s), 2.0 + 0.05 * std::sin(1.5 * s));
  const Eigen::Vector3d w(0.02 * std::sin(1.1 * s), 0.03 * std::sin(0.9 * s), 0.0);
  return SE3(SO3::exp(w), t);
}

struct Rendered {
  std::vector<cv::Mat> rgb, depth;
};

// The wall with the lens covered (black, no depth) from kGapBegin to cover_end; a frame i
// after it shows pose(i - back), so `back` > 0 cuts the sequence back to an earlier place.
Rendered renderCovered(int cover_end, int back) {
  Rendered out;
  test::SyntheticScene scene;
  PinholeCamera cam;
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat rgb, depth;
    if (i >= kGapBegin && i < cover_end) {
      rgb = cv::Mat(cam.height, cam.width, CV_8UC3, cv::Scalar(0, 0, 0));
      depth = cv::Mat(cam.height, cam.width, CV_32FC1, cv::Scalar(0));
    } else {
      scene.render(cam, pose(i < cover_end ? i : i - back), &rgb, &depth);
    }
    out.rgb.push_back(rgb);
    out.depth.push_back(depth);
  }
  return out;
}

const Rendered& sequence() {
  static const Rendered r = renderCovered(kGapEnd, 0);
  return r;
}

struct SlamRun {
  std::vector<FrameResult> results;
  io::Trajectory trajectory;
  SlamStats stats;
  std::vector<std::string> log;
};

// `move`, when given, moves the whole map (keyframes and points: new world = move * old
// world) after frame kGapBegin - 1, as a loop closure just before the loss would.
SlamRun runSlam(const SlamParams& p, const SE3* move = nullptr, const Rendered* seq = nullptr) {
  SlamRun out;
  SlamSystem slam(p, PinholeCamera{}, [&](const std::string& s) { out.log.push_back(s); });
  const auto& r = seq ? *seq : sequence();
  for (int i = 0; i < kFrames; ++i) {
    FrameInput in;
    in.t_ns = static_cast<TimeNs>(1e9 + i * 1e9 / kFps);
    in.rgb = r.rgb[i];
    in.depth_m = r.depth[i];
    out.results.push_back(slam.process(in));
    if (move && i == kGapBegin - 1) {
      Map& map = const_cast<Map&>(slam.map());  // sequential: no other thread touches it
      auto lk = map.lock();
      for (KeyFrameId id : map.keyFrameIds())
        map.keyFrame(id)->T_cam_world = map.keyFrame(id)->T_cam_world * move->inverse();
      for (const auto& [pid, mp] : map.points()) {
        (void)mp;
        map.point(pid)->p_world = *move * map.point(pid)->p_world;
      }
    }
  }
  slam.finish();
  out.trajectory = slam.trajectory();
  out.stats = slam.stats();
  return out;
}

// Position error of frame i against the truth in the first camera's frame.
double error(const io::Trajectory& est, int i) {
  const SE3 truth = pose(0).inverse() * pose(i);
  return (est[i].T_world_body.translation() - truth.translation()).norm();
}

}  // namespace

TEST(Reinit, NewSegmentAfterLossInUnmappedSpace) {
  const SlamRun out = runSlam(SlamParams{});
  ASSERT_EQ(out.trajectory.size(), static_cast<size_t>(kFrames));
  for (int i = 0; i < kGapBegin; ++i) EXPECT_TRUE(out.results[i].tracked) << i;
  for (int i = kGapBegin; i < kGapEnd; ++i) EXPECT_FALSE(out.results[i].tracked) << i;
  int reinit_at = -1;
  for (int i = 0; i < kFrames; ++i)
    if (out.results[i].reinit) reinit_at = i;
  // Relocalization is tried on the first 4 frames with texture, the 5th starts a segment.
  EXPECT_EQ(reinit_at, kGapEnd + 4);
  EXPECT_EQ(out.stats.reinitializations, 1);
  EXPECT_EQ(out.stats.relocalizations, 0);
  EXPECT_EQ(out.stats.segments_in_map, 2);
  EXPECT_EQ(out.results.back().segment, 1);
  EXPECT_EQ(out.stats.longest_loss, reinit_at - kGapBegin + 1);
  // Every frame after the new segment's first is tracked.
  for (int i = reinit_at + 1; i < kFrames; ++i) EXPECT_TRUE(out.results[i].tracked) << i;
  EXPECT_EQ(out.stats.frames_tracked, kFrames - (reinit_at - kGapBegin + 1));
  // The state changes are logged: init, lost, re-initialized (ok).
  ASSERT_EQ(out.log.size(), 3u);
  EXPECT_NE(out.log[1].find("-> lost"), std::string::npos);
  EXPECT_NE(out.log[2].find("re-initialized"), std::string::npos);
  EXPECT_NE(out.log[2].find("lost -> ok"), std::string::npos);
  // Before the gap: the usual accuracy. The segment starts from the constant-velocity
  // prediction (mean velocity of the last 10 tracked frames, held 1 s after the last of
  // them: 2 frames here, 8 cm), and moves with the truth.
  for (int i = 0; i < kGapBegin; ++i) EXPECT_LT(error(out.trajectory, i), 0.015) << i;
  EXPECT_LT(error(out.trajectory, reinit_at), 0.16);
  const SE3 truth0 = pose(reinit_at), est0 = out.trajectory[reinit_at].T_world_body;
  for (int i = reinit_at; i < kFrames; ++i) {
    const Eigen::Vector3d d_true = (truth0.inverse() * pose(i)).translation();
    const Eigen::Vector3d d_est = (est0.inverse() * out.trajectory[i].T_world_body).translation();
    EXPECT_LT((d_true - d_est).norm(), 0.02) << i;
    EXPECT_LT(error(out.trajectory, i), 0.18) << i;
    if (std::getenv("WF_DEBUG_REINIT"))
      std::printf("frame %d error %.4f m, relative %.4f m\n", i, error(out.trajectory, i),
                  (d_true - d_est).norm());
  }
  // Lost frames carry the prediction: frame kGapBegin + 10 moved on with the camera.
  EXPECT_LT(error(out.trajectory, kGapBegin + 10), 0.05);
  if (std::getenv("WF_DEBUG_REINIT"))
    for (int i = kGapBegin; i < reinit_at; ++i)
      std::printf("lost frame %d error %.4f m\n", i, error(out.trajectory, i));
}

TEST(Reinit, WithoutItTrackingStaysLost) {
  SlamParams p;
  p.tracker.reinit = false;
  const SlamRun out = runSlam(p);
  EXPECT_EQ(out.stats.reinitializations, 0);
  EXPECT_EQ(out.stats.segments_in_map, 1);
  for (int i = kGapBegin; i < kFrames; ++i) EXPECT_FALSE(out.results[i].tracked) << i;
}

// A loop closure moved the map by 1 m and 10 deg just before the loss: the segment restarted
// after it must start at the prediction in the moved map (the recent poses follow the
// reference keyframe), not where the unmoved poses before the loss would put it.
TEST(Reinit, TheRestartFollowsAMapMovedJustBeforeTheLoss) {
  const SE3 move(SO3::exp(Eigen::Vector3d(0, 0.17, 0)), Eigen::Vector3d(1.0, 0, 0.3));
  auto restartError = [&](bool follow) {
    SlamParams p;
    p.tracker.history_follows_map = follow;
    const SlamRun out = runSlam(p, &move);
    int reinit_at = -1;
    for (int i = 0; i < kFrames; ++i)
      if (out.results[i].reinit) reinit_at = i;
    EXPECT_GT(reinit_at, kGapEnd) << follow;
    if (reinit_at < 0) return 1e9;
    // The restart relative to the last frame before the loss, against the truth.
    const SE3 est = out.trajectory[kGapBegin - 1].T_world_body.inverse() *
                    out.trajectory[reinit_at].T_world_body;
    const SE3 truth = pose(kGapBegin - 1).inverse() * pose(reinit_at);
    return (est.translation() - truth.translation()).norm();
  };
  EXPECT_LT(restartError(true), 0.16);  // as without a move (NewSegmentAfterLoss...)
  EXPECT_GT(restartError(false), 0.5);  // the unmoved prediction: ~1 m off
}

namespace {

// The same wall, but after the covered lens (frames kGapBegin to kJumpEnd) the sequence cuts
// back to its start, 1.2 m from the last tracked pose: the place is mapped, so relocalization
// finds it, but no camera moves 1.2 m in 0.33 s (a look-alike place in a real building).
constexpr int kJumpEnd = 39;

const Rendered& jumpSequence() {
  static const Rendered r = renderCovered(kJumpEnd, kJumpEnd);
  return r;
}

}  // namespace

TEST(RelocGate, ARelocalizationFartherThanTheCameraCouldMoveIsRefused) {
  SlamParams off;  // default: every relocalization is taken
  const SlamRun taken = runSlam(off, nullptr, &jumpSequence());
  EXPECT_EQ(taken.stats.relocalizations, 1);
  EXPECT_EQ(taken.stats.relocalizations_refused, 0);
  EXPECT_TRUE(taken.results[kJumpEnd].relocalized);

  SlamParams gate;
  gate.tracker.reloc_gate_m = 0.2;
  gate.tracker.reloc_gate_speed_mps = 0.5;  // bound 0.37-0.45 m over the frames tried
  const SlamRun refused = runSlam(gate, nullptr, &jumpSequence());
  EXPECT_EQ(refused.stats.relocalizations, 0);
  EXPECT_GE(refused.stats.relocalizations_refused, 1);
  EXPECT_FALSE(refused.results[kJumpEnd].tracked);
  EXPECT_EQ(refused.stats.reinitializations, 1);  // a new segment starts instead
  bool logged = false;
  for (const auto& line : refused.log) logged |= line.find("refused") != std::string::npos;
  EXPECT_TRUE(logged);

  // A loss longer than the gate's window relocalizes anywhere.
  gate.tracker.reloc_gate_s = 0.2;
  const SlamRun late = runSlam(gate, nullptr, &jumpSequence());
  EXPECT_EQ(late.stats.relocalizations, 1);
  EXPECT_EQ(late.stats.relocalizations_refused, 0);
}
