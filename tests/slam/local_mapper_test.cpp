#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <wayfinder/slam/local_mapper.h>
#include <wayfinder/slam/map.h>

using namespace wayfinder;
using namespace wayfinder::slam;

namespace {

// Two keyframes 0.1 m apart sideways sharing 40 points with depth on a wall 3 m ahead, and two
// keypoints without depth matched between them: one whose rays meet 4 m ahead (a far point a
// depth camera cannot read) and one whose rays meet 0.35 m ahead (what a mismatch near the
// camera triangulates to). Returns the second keyframe, which triangulation runs from.
KeyFrameId buildPair(Map& map) {
  const StereoIntrinsics K;
  cv::RNG rng(11);
  const SE3 T[2] = {SE3(), SE3(SO3(), Eigen::Vector3d(-0.1, 0, 0))};  // world -> camera
  std::vector<Eigen::Vector3d> wall;
  for (int i = 0; i < 40; ++i)
    wall.emplace_back(rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), 3.0);
  const Eigen::Vector3d mono[2] = {{0.6, -0.3, 4.0}, {-0.05, 0.02, 0.35}};
  cv::Mat mono_desc(2, 32, CV_8U);
  rng.fill(mono_desc, cv::RNG::UNIFORM, 0, 256);
  auto lk = map.lock();
  KeyFrameId ids[2];
  for (int k = 0; k < 2; ++k) {
    KeyFrame kf;
    kf.T_cam_world = T[k];
    auto add = [&](const Eigen::Vector3d& p, bool depth) {
      const Eigen::Vector3d pc = T[k] * p;
      const Eigen::Vector3d proj = projectStereo(K, pc);
      kf.features.keypoints.emplace_back(static_cast<float>(proj.x()), static_cast<float>(proj.y()),
                                         31.f);
      kf.features.keypoints.back().octave = 0;
      kf.features.undist.push_back(proj.head<2>());
      kf.features.depth.push_back(depth ? static_cast<float>(pc.z()) : 0.f);
      kf.features.u_right.push_back(depth ? static_cast<float>(proj.z()) : -1.f);
      kf.features.dynamic.push_back(0);
    };
    for (const auto& p : wall) add(p, true);
    for (const auto& p : mono) add(p, false);
    kf.features.descriptors = cv::Mat(42, 32, CV_8U);
    rng.fill(kf.features.descriptors, cv::RNG::UNIFORM, 0, 256);
    mono_desc.copyTo(kf.features.descriptors.rowRange(40, 42));
    kf.grid = vision::FeatureGrid(kf.features, K.width, K.height);
    kf.points.assign(42, kNoId);
    ids[k] = map.addKeyFrame(std::move(kf));
  }
  for (size_t i = 0; i < wall.size(); ++i) {
    MapPoint mp;
    mp.p_world = wall[i];
    mp.first_kf = ids[0];
    const PointId p = map.addPoint(std::move(mp));
    for (KeyFrameId id : ids) map.addObservation(p, id, static_cast<int>(i));
    map.updatePointAppearance(p, 1.2, 8);
  }
  for (KeyFrameId id : ids) map.updateConnections(id);
  return ids[1];
}

// Depths (in the second keyframe) of the points triangulated by mapping its keyframe.
std::vector<double> triangulatedDepths(double min_depth_m) {
  Map map;
  const KeyFrameId kf = buildPair(map);
  SlamParams p;
  p.mapper.min_triangulation_depth_m = min_depth_m;
  p.mapper.fuse = false;
  LocalMapper mapper(map, p, StereoIntrinsics{}, std::vector<double>(8, 1.0));
  mapper.process(kf);
  std::vector<double> z;
  auto lk = map.lock();
  const KeyFrame* k = map.keyFrame(kf);
  for (int i = 40; i < 42; ++i)
    if (const MapPoint* mp = map.point(k->points[i]))
      z.push_back((k->T_cam_world * mp->p_world).z());
  return z;
}

}  // namespace

TEST(LocalMapper, PointsTriangulatedNearerThanADepthCameraReadsAreDropped) {
  // Without the bound both pairs become points, the mismatch 0.35 m in front of the camera.
  const auto all = triangulatedDepths(0.0);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_NEAR(std::max(all[0], all[1]), 4.0, 0.05);
  EXPECT_NEAR(std::min(all[0], all[1]), 0.35, 0.01);
  // With the default bound (0.5 m) only the far point is made.
  const auto kept = triangulatedDepths(SlamParams{}.mapper.min_triangulation_depth_m);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_NEAR(kept[0], 4.0, 0.05);
}
