#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <wayfinder/core/so3.h>
#include <wayfinder/slam/bundle_adjuster.h>
#include <wayfinder/slam/map.h>

using namespace wayfinder;
using namespace wayfinder::slam;

namespace {

// A map of `nkf` keyframes looking at `npts` points, with exact observations; keyframes after
// the first and all points are then perturbed. Returns the true poses and points.
struct Scene {
  std::vector<SE3> T_true;
  std::vector<Eigen::Vector3d> p_true;
  std::vector<PointId> pids;
  std::vector<KeyFrameId> kfs;
};

Scene buildMap(Map& map, int nkf, int npts, bool with_depth, uint64_t seed) {
  StereoIntrinsics K;
  cv::RNG rng(seed);
  Scene s;
  for (int k = 0; k < nkf; ++k)
    s.T_true.push_back(
        SE3(SO3::exp(Eigen::Vector3d(0, 0.03 * k, 0)), Eigen::Vector3d(-0.15 * k, 0.02 * k, 0)));
  for (int i = 0; i < npts; ++i)
    s.p_true.emplace_back(rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(2.0, 5.0));
  auto lk = map.lock();
  for (int k = 0; k < nkf; ++k) {
    KeyFrame kf;
    kf.T_cam_world = s.T_true[k];
    for (int i = 0; i < npts; ++i) {
      const Eigen::Vector3d pc = s.T_true[k] * s.p_true[i];
      const Eigen::Vector3d proj = projectStereo(K, pc);
      kf.features.keypoints.emplace_back(static_cast<float>(proj.x()), static_cast<float>(proj.y()),
                                         31.f);
      kf.features.keypoints.back().octave = 0;
      kf.features.undist.push_back(proj.head<2>());
      kf.features.depth.push_back(with_depth ? static_cast<float>(pc.z()) : 0.f);
      kf.features.u_right.push_back(with_depth ? static_cast<float>(proj.z()) : -1.f);
      kf.features.dynamic.push_back(0);
    }
    kf.features.descriptors = cv::Mat(npts, 32, CV_8U);
    rng.fill(kf.features.descriptors, cv::RNG::UNIFORM, 0, 256);
    kf.points.assign(npts, kNoId);
    s.kfs.push_back(map.addKeyFrame(std::move(kf)));
  }
  for (int i = 0; i < npts; ++i) {
    MapPoint mp;
    mp.p_world =
        s.p_true[i] + Eigen::Vector3d(rng.gaussian(0.01), rng.gaussian(0.01), rng.gaussian(0.01));
    mp.first_kf = s.kfs[0];
    mp.descriptor = cv::Mat::zeros(1, 32, CV_8U);
    const PointId p = map.addPoint(std::move(mp));
    s.pids.push_back(p);
    for (int k = 0; k < nkf; ++k) map.addObservation(p, s.kfs[k], i);
  }
  for (KeyFrameId id : s.kfs) map.updateConnections(id);
  for (int k = 1; k < nkf; ++k) {
    KeyFrame* kf = map.keyFrame(s.kfs[k]);
    kf->T_cam_world =
        SE3(SO3::exp(Eigen::Vector3d(0.01, -0.015, 0.01)), Eigen::Vector3d(0.02, -0.01, 0.015)) *
        kf->T_cam_world;
  }
  return s;
}

}  // namespace

TEST(LocalBundleAdjust, RecoversKnownPosesAndPoints) {
  for (bool depth : {true, false}) {
    Map map;
    const Scene s = buildMap(map, 4, 150, depth, depth ? 3 : 4);
    LocalMapperParams p;
    p.ba_iterations_first = 10;
    p.ba_iterations_second = 20;
    const auto rep = localBundleAdjust(map, s.kfs.back(), StereoIntrinsics{}, p,
                                       std::vector<double>(8, 1.0), 1.2);
    EXPECT_EQ(rep.keyframes, 4);
    EXPECT_EQ(rep.points, 150);
    EXPECT_EQ(rep.observations, 600);
    EXPECT_EQ(rep.outliers, 0);
    auto lk = map.lock();
    for (size_t k = 0; k < s.kfs.size(); ++k) {
      const SE3 err = map.keyFrame(s.kfs[k])->T_cam_world * s.T_true[k].inverse();
      EXPECT_LT(err.translation().norm(), depth ? 1e-4 : 2e-3)
          << "keyframe " << k << " depth " << depth;
      EXPECT_LT(err.so3().angle(), depth ? 1e-4 : 1e-3) << "keyframe " << k;
    }
    double worst = 0;
    for (size_t i = 0; i < s.pids.size(); ++i)
      worst = std::max(worst, (map.point(s.pids[i])->p_world - s.p_true[i]).norm());
    EXPECT_LT(worst, depth ? 1e-3 : 0.05);
  }
}

TEST(LocalBundleAdjust, RemovesOutlierObservations) {
  Map map;
  const Scene s = buildMap(map, 3, 120, true, 9);
  {
    auto lk = map.lock();
    KeyFrame* kf = map.keyFrame(s.kfs[2]);
    for (int i = 0; i < 10; ++i) kf->features.undist[i].x() += 40.0;  // gross mismatches
  }
  const auto rep = localBundleAdjust(map, s.kfs[2], StereoIntrinsics{}, LocalMapperParams{},
                                     std::vector<double>(8, 1.0), 1.2);
  EXPECT_GE(rep.outliers, 10);
  EXPECT_LE(rep.outliers, 14);
  auto lk = map.lock();
  for (int i = 0; i < 10; ++i) EXPECT_EQ(map.keyFrame(s.kfs[2])->points[i], kNoId);
  const SE3 err = map.keyFrame(s.kfs[2])->T_cam_world * s.T_true[2].inverse();
  EXPECT_LT(err.translation().norm(), 1e-3);
}

TEST(GlobalBundleAdjust, OptimizesEveryKeyFrameBeyondTheLocalWindow) {
  // 8 keyframes; a local BA at the last one with a window of 2 leaves the rest fixed, the
  // global BA moves them all back (the origin stays where it is). Depth weighted by a noise
  // model (disparity residual) here.
  StereoIntrinsics K;
  K.disparity_sigma_px = 0.068;
  Map local_map, global_map;
  const Scene sl = buildMap(local_map, 8, 150, true, 5);
  const Scene sg = buildMap(global_map, 8, 150, true, 5);
  LocalMapperParams p;
  p.ba_window = 2;
  const auto local =
      localBundleAdjust(local_map, sl.kfs.back(), K, p, std::vector<double>(8, 1.0), 1.2);
  EXPECT_EQ(local.keyframes, 3);
  const auto global = globalBundleAdjust(global_map, K, 20, std::vector<double>(8, 1.0), 1.2);
  EXPECT_EQ(global.keyframes, 8);
  EXPECT_EQ(global.points, 150);
  EXPECT_EQ(global.outliers, 0);
  auto lk = global_map.lock();
  auto lk2 = local_map.lock();
  EXPECT_LT(
      (global_map.keyFrame(sg.kfs[0])->T_cam_world * sg.T_true[0].inverse()).translation().norm(),
      1e-12);
  for (size_t k = 1; k < sg.kfs.size(); ++k) {
    const SE3 err = global_map.keyFrame(sg.kfs[k])->T_cam_world * sg.T_true[k].inverse();
    EXPECT_LT(err.translation().norm(), 1e-4) << "keyframe " << k;
    EXPECT_LT(err.so3().angle(), 1e-4) << "keyframe " << k;
  }
  // The local BA left the (at least 4) keyframes outside its window where they
  // were, ~2.7 cm off.
  int still_off = 0;
  for (size_t k = 1; k < sl.kfs.size(); ++k)
    still_off +=
        (local_map.keyFrame(sl.kfs[k])->T_cam_world * sl.T_true[k].inverse()).translation().norm() >
        0.01;
  EXPECT_GE(still_off, 4);
}
