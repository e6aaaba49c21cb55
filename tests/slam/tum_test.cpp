// End to end on the real TUM clip (sequential mode); skipped when the data is absent.
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/slam_runner.h>

#include "wf_test_data.h"

using namespace wayfinder;

namespace {
// ATE RMSE after rigid alignment (Umeyama, no scale), ground truth matched within 20 ms.
double ateRmse(const io::Trajectory& gt, const io::Trajectory& est, int* pairs) {
  std::vector<TimeNs> tg, te;
  for (const auto& p : gt) tg.push_back(p.t_ns);
  for (const auto& p : est) te.push_back(p.t_ns);
  const auto assoc = io::associateStamps(te, tg, 20'000'000);
  Eigen::Matrix3Xd A(3, assoc.size()), B(3, assoc.size());
  for (size_t k = 0; k < assoc.size(); ++k) {
    A.col(k) = est[assoc[k].first].T_world_body.translation();
    B.col(k) = gt[assoc[k].second].T_world_body.translation();
  }
  *pairs = static_cast<int>(assoc.size());
  const Eigen::Matrix4d T = Eigen::umeyama(A, B, false);
  const Eigen::Matrix3Xd E = (T.topLeftCorner<3, 3>() * A).colwise() + T.topRightCorner<3, 1>() - B;
  return std::sqrt(E.colwise().squaredNorm().mean());
}
}  // namespace

TEST(TumClip, TracksEveryFrameWithCentimetreAccuracy) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  const auto ds = io::TumDataset::open(data_path);
  slam::RunOptions o;
  o.progress = false;
  const auto run = slam::runSlam(ds, slam::SlamParams{}, o);
  ASSERT_EQ(run.trajectory.size(), ds.frames().size());
  EXPECT_EQ(run.stats.frames_lost, 0);
  int pairs = 0;
  const double ate =
      ateRmse(io::readTumTrajectory(data_path + "/groundtruth.txt"), run.trajectory, &pairs);
  EXPECT_GE(pairs, 140);
  // A camera that never moves scores 0.0206 m here; ORB-SLAM2 0.0117 m.
  EXPECT_LT(ate, 0.0125);
  EXPECT_GE(run.stats.keyframes_in_map, 2);
  EXPECT_GT(run.stats.mean_inliers, 150);
  EXPECT_GT(run.stats.frames_refined, 120);  // every tracked non-keyframe frame, nearly
}

// While the map is young (sync_keyframes, 8 by default) tracking waits for each keyframe's
// mapping, so a threaded run's first keyframes are the sequential run's, pose for pose: the
// clip's first 45 frames make 7 keyframes (0, 1, 2, 4, 7, 12, 22; 8 before the map's first
// keyframe took every depth point, not only those within close_depth_m).
TEST(TumClip, ThreadedRunMapsItsYoungMapLikeTheSequentialRun) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  const auto ds = io::TumDataset::open(data_path);
  slam::RunOptions o;
  o.progress = false;
  o.max_frames = 45;
  slam::SlamParams p;
  const auto sequential = slam::runSlam(ds, p, o);
  p.threaded = true;
  const auto threaded = slam::runSlam(ds, p, o);
  EXPECT_EQ(threaded.stats.keyframes_made, 7);
  ASSERT_EQ(threaded.stats.keyframes_made, sequential.stats.keyframes_made);
  ASSERT_EQ(threaded.trajectory.size(), sequential.trajectory.size());
  for (size_t i = 0; i < threaded.trajectory.size(); ++i)
    EXPECT_LT((threaded.trajectory[i].T_world_body.matrix() -
               sequential.trajectory[i].T_world_body.matrix())
                  .norm(),
              1e-9)
        << i;
}

TEST(TumClip, RefiningFramesAgainstTheFinalMapKeepsKeyFramesAndAccuracy) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  const auto ds = io::TumDataset::open(data_path);
  const auto gt = io::readTumTrajectory(data_path + "/groundtruth.txt");
  slam::RunOptions o;
  o.progress = false;
  o.max_frames = 80;
  slam::SlamParams p;
  p.refine_trajectory = false;
  const auto tracked = slam::runSlam(ds, p, o);
  p.refine_trajectory = true;
  const auto refined = slam::runSlam(ds, p, o);
  EXPECT_EQ(tracked.stats.frames_refined, 0);
  EXPECT_GT(refined.stats.frames_refined, 60);
  int pairs = 0;
  const double before = ateRmse(gt, tracked.trajectory, &pairs);
  const double after = ateRmse(gt, refined.trajectory, &pairs);
  // Keyframe poses are the same (refinement only touches the frames between them).
  ASSERT_EQ(tracked.keyframes.size(), refined.keyframes.size());
  for (size_t i = 0; i < tracked.keyframes.size(); ++i)
    EXPECT_LT((tracked.keyframes[i].T_world_body.translation() -
               refined.keyframes[i].T_world_body.translation())
                  .norm(),
              1e-9);
  // On this cut both are 8.4 mm (the whole clip: 11.0 -> 9.2 mm without the depth noise
  // model); a wrong composition of refined poses would add centimetres.
  EXPECT_LT(after, before + 0.001);
}
