#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/map/map_file_localizer.h>
#include <wayfinder/place/vocabulary.h>
#include <opencv2/core.hpp>
#include <random>

namespace wm = wayfinder::map;
using wayfinder::SE3;

namespace {

// 600 points on two walls, each with a random descriptor; keyframes along x look at +z.
struct Scene {
  std::vector<Eigen::Vector3d> points;
  cv::Mat descriptors;  // one row per point
};

Scene makeScene() {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene s;
  s.descriptors.create(600, 32, CV_8U);
  cv::randu(s.descriptors, 0, 256);
  for (int i = 0; i < 600; ++i)
    s.points.emplace_back(3.0 * u(rng) + 1.5, 1.0 * u(rng), 4.0 + (i % 2) + 0.2 * u(rng));
  return s;
}

SE3 poseAt(double x, double yaw) {
  return SE3(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY())),
             Eigen::Vector3d(x, 0, 0));
}

// Projects the scene into a camera at T_world_cam; returns keypoints, descriptors, point ids.
void observe(const Scene& s, const SE3& T_world_cam, const wayfinder::PinholeCamera& cam,
             std::vector<cv::KeyPoint>* kps, cv::Mat* desc, std::vector<int64_t>* ids,
             std::mt19937* noise) {
  std::normal_distribution<double> px(0.0, 0.5);
  const SE3 T_cam_world = T_world_cam.inverse();
  for (size_t i = 0; i < s.points.size(); ++i) {
    const auto p = cam.project(T_cam_world * s.points[i]);
    if (!p || !cam.inImage(*p, 5)) continue;
    kps->emplace_back(static_cast<float>(p->x() + px(*noise)),
                      static_cast<float>(p->y() + px(*noise)), 31.f);
    desc->push_back(s.descriptors.row(static_cast<int>(i)));
    ids->push_back(static_cast<int64_t>(i));
  }
}

// The scene's points (ids offset by id_offset) that the map's keyframes observe.
void addPoints(const Scene& s, int64_t id_offset, wm::MapData* m) {
  for (size_t i = 0; i < s.points.size(); ++i) {
    wm::MapPointData p;
    p.id = static_cast<int64_t>(i) + id_offset;
    p.p_world = s.points[i];
    for (const auto& kf : m->keyframes)
      for (size_t j = 0; j < kf.point_ids.size(); ++j)
        if (kf.point_ids[j] == p.id) p.observations[kf.id] = static_cast<int>(j);
    if (!p.observations.empty()) m->points.push_back(p);
  }
}

// A small vocabulary trained on the keyframes' descriptors, and every keyframe as a place.
void addPlaceIndex(const std::vector<cv::Mat>& training, wm::MapData* m) {
  wayfinder::place::VocabularyParams vp;
  vp.branching = 8;
  vp.depth = 3;
  const auto voc = wayfinder::place::Vocabulary::train(training, vp);
  m->vocabulary = voc.serialize();
  for (const auto& kf : m->keyframes) m->places.push_back({kf.id, voc.transform(kf.descriptors)});
}

wm::MapData makeMap(const Scene& s, const wayfinder::PinholeCamera& cam) {
  wm::MapData m;
  m.cameras.push_back(cam);
  std::mt19937 noise(1);
  std::vector<cv::Mat> training;
  for (int k = 0; k < 4; ++k) {
    wm::MapKeyframe kf;
    kf.id = k;
    kf.T_world_cam = poseAt(1.0 * k, 0.0);
    std::vector<int64_t> ids;
    observe(s, kf.T_world_cam, cam, &kf.keypoints, &kf.descriptors, &ids, &noise);
    kf.point_ids = ids;
    training.push_back(kf.descriptors);
    m.keyframes.push_back(std::move(kf));
  }
  addPoints(s, 0, &m);
  for (int k = 0; k + 1 < 4; ++k) m.covisibility.push_back({k, k + 1, 100});
  addPlaceIndex(training, &m);
  return m;
}

}  // namespace

TEST(MapLocalizer, RecoversNovelPoseFromColdStart) {
  const Scene s = makeScene();
  const wayfinder::PinholeCamera cam;
  wm::MapData m = makeMap(s, cam);
  ASSERT_EQ(m.validate(), "");
  wm::MapLocalizer loc(m);
  std::mt19937 noise(9);
  for (double x : {0.3, 1.6, 2.4}) {
    const SE3 truth = poseAt(x, 0.1);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    std::vector<int64_t> ids;
    observe(s, truth, cam, &kps, &desc, &ids, &noise);
    const auto r = loc.localize(kps, desc, cam);
    ASSERT_TRUE(r.localized) << x;
    EXPECT_LT((r.T_world_cam.translation() - truth.translation()).norm(), 0.05) << x;
    EXPECT_GT(r.inliers, 50);
  }
}

TEST(MapLocalizer, SearchesWhenNothingMatches) {
  const Scene s = makeScene();
  const wayfinder::PinholeCamera cam;
  wm::MapLocalizer loc(makeMap(s, cam));
  cv::Mat junk(300, 32, CV_8U);
  cv::randu(junk, 0, 256);
  std::vector<cv::KeyPoint> kps(300, cv::KeyPoint(100.f, 100.f, 31.f));
  EXPECT_FALSE(loc.localize(kps, junk, cam).localized);
  EXPECT_FALSE(loc.localize({}, cv::Mat(), cam).localized);
}

TEST(MapLocalizer, NeedsAPlaceIndex) {
  const Scene s = makeScene();
  wm::MapData m = makeMap(s, wayfinder::PinholeCamera{});
  m.places.clear();
  EXPECT_THROW(wm::MapLocalizer{m}, wayfinder::InputError);
}

// With 2 px of keypoint noise, PnP alone puts the camera about 2 cm off; the frame's depth
// (exact, weighted by the sensor noise model: 2.7 cm at 4 m) takes a third of that off.
TEST(MapLocalizer, DepthRefinesThePose) {
  const Scene s = makeScene();
  const wayfinder::PinholeCamera cam;
  const wm::MapData m = makeMap(s, cam);
  const wayfinder::vision::OrbExtractorParams orb;
  double err_pnp = 0, err_depth = 0;
  int n = 0;
  for (double x : {0.4, 1.3, 2.2, 2.7}) {
    const SE3 truth = poseAt(x, 0.05);
    std::mt19937 noise(static_cast<unsigned>(100 * x));
    std::normal_distribution<double> px(0.0, 2.0);
    wayfinder::vision::Features f;
    const SE3 T_cam_world = truth.inverse();
    for (size_t i = 0; i < s.points.size(); ++i) {
      const Eigen::Vector3d pc = T_cam_world * s.points[i];
      const auto p = cam.project(pc);
      if (!p || !cam.inImage(*p, 5)) continue;
      cv::KeyPoint kp(static_cast<float>(p->x() + px(noise)),
                      static_cast<float>(p->y() + px(noise)), 31.f);
      kp.octave = 0;
      f.keypoints.push_back(kp);
      f.undist.emplace_back(kp.pt.x, kp.pt.y);
      f.depth.push_back(static_cast<float>(pc.z()));
      f.u_right.push_back(static_cast<float>(kp.pt.x - orb.baseline_fx / pc.z()));
      f.descriptors.push_back(s.descriptors.row(static_cast<int>(i)));
      f.dynamic.push_back(0);
    }
    wm::MapLocalizer pnp_only(m), with_depth(m);
    const auto a = pnp_only.localize(f.keypoints, f.descriptors, cam);
    const auto b = with_depth.localize(f, cam);
    ASSERT_TRUE(a.localized && b.localized) << x;
    err_pnp += (a.T_world_cam.translation() - truth.translation()).norm();
    err_depth += (b.T_world_cam.translation() - truth.translation()).norm();
    ++n;
  }
  err_pnp /= n;
  err_depth /= n;
  EXPECT_LT(err_depth, 0.02);
  EXPECT_LT(err_depth, 0.8 * err_pnp) << "PnP " << err_pnp << " m, with depth " << err_depth;
}

// A walker filling the view moves with the camera, so its features agree on a wrong pose. Two
// thirds of the frame's features here are seen from 0.8 m further on (the walker's "scene"),
// one third from the true pose: PnP follows the majority, unless a filter flagged it dynamic.
TEST(MapLocalizer, FeaturesFlaggedDynamicAreLeftOut) {
  const Scene s = makeScene();
  const wayfinder::PinholeCamera cam;
  const wm::MapData m = makeMap(s, cam);
  const SE3 truth = poseAt(1.2, 0.05), dragged = poseAt(2.0, 0.05);
  wayfinder::vision::Features f;
  for (size_t i = 0; i < s.points.size(); ++i) {
    const bool walker = i % 3 != 0;
    const auto p = cam.project((walker ? dragged : truth).inverse() * s.points[i]);
    if (!p || !cam.inImage(*p, 5)) continue;
    f.keypoints.emplace_back(static_cast<float>(p->x()), static_cast<float>(p->y()), 31.f);
    f.undist.emplace_back(p->x(), p->y());
    f.depth.push_back(0.f);
    f.u_right.push_back(-1.f);
    f.descriptors.push_back(s.descriptors.row(static_cast<int>(i)));
    f.dynamic.push_back(walker ? 1 : 0);
  }
  wayfinder::vision::Features unflagged = f;
  std::fill(unflagged.dynamic.begin(), unflagged.dynamic.end(), 0);
  wm::MapLocalizer a(m), b(m);
  const auto r_all = a.localize(unflagged, cam);
  const auto r_static = b.localize(f, cam);
  ASSERT_TRUE(r_all.localized && r_static.localized);
  EXPECT_GT((r_all.T_world_cam.translation() - truth.translation()).norm(), 0.5);
  EXPECT_LT((r_static.T_world_cam.translation() - truth.translation()).norm(), 0.02);
  EXPECT_LT(r_static.inliers, r_all.inliers);
}

namespace {

// Two places 10 m apart along x, each with its own points and descriptors, four keyframes each.
wm::MapData makeTwoPlaceMap(const Scene& a, const Scene& b, const wayfinder::PinholeCamera& cam) {
  wm::MapData m;
  m.cameras.push_back(cam);
  std::mt19937 noise(1);
  std::vector<cv::Mat> training;
  for (int k = 0; k < 8; ++k) {
    const Scene& s = k < 4 ? a : b;
    const int64_t offset = k < 4 ? 0 : 1000;
    wm::MapKeyframe kf;
    kf.id = k;
    kf.T_world_cam = poseAt(1.0 * (k % 4) + (k < 4 ? 0.0 : 10.0), 0.0);
    std::vector<int64_t> ids;
    observe(s, kf.T_world_cam, cam, &kf.keypoints, &kf.descriptors, &ids, &noise);
    for (auto& id : ids) id += offset;
    kf.point_ids = ids;
    training.push_back(kf.descriptors);
    m.keyframes.push_back(std::move(kf));
  }
  addPoints(a, 0, &m);
  addPoints(b, 1000, &m);
  for (int k = 0; k + 1 < 8; ++k)
    if (k != 3) m.covisibility.push_back({k, k + 1, 100});
  addPlaceIndex(training, &m);
  return m;
}

wayfinder::vision::Features featuresOf(const Scene& s, const SE3& T_world_cam,
                                       const wayfinder::PinholeCamera& cam) {
  wayfinder::vision::Features f;
  std::vector<int64_t> ids;
  std::mt19937 noise(5);
  observe(s, T_world_cam, cam, &f.keypoints, &f.descriptors, &ids, &noise);
  for (const auto& kp : f.keypoints) {
    f.undist.emplace_back(kp.pt.x, kp.pt.y);
    f.depth.push_back(0.f);
    f.u_right.push_back(-1.f);
    f.dynamic.push_back(0);
  }
  return f;
}

}  // namespace

// A frame 33 ms after a fix cannot be 10 m away: the fix there is refused (a look-alike place
// in a real building); the same view once the prior has expired, or without a time, is taken.
TEST(MapLocalizer, AFixFarFromTheLastOneIsRefusedUntilThePriorExpires) {
  Scene a = makeScene();
  Scene b = makeScene();
  cv::randu(b.descriptors, 0, 256);
  for (auto& p : b.points) p.x() += 10.0;
  const wayfinder::PinholeCamera cam;
  const wm::MapData m = makeTwoPlaceMap(a, b, cam);
  ASSERT_EQ(m.validate(), "");
  const int64_t ms = 1'000'000;
  wm::MapLocalizer loc(m);
  const auto r0 = loc.localize(featuresOf(a, poseAt(1.2, 0.05), cam), cam, 0);
  ASSERT_TRUE(r0.localized);
  EXPECT_LT((r0.T_world_cam.translation() - Eigen::Vector3d(1.2, 0, 0)).norm(), 0.05);
  const auto far = featuresOf(b, poseAt(11.2, 0.05), cam);
  const auto r1 = loc.localize(far, cam, 33 * ms);
  EXPECT_FALSE(r1.localized);
  EXPECT_GE(r1.gated, 1);
  const auto r2 = loc.localize(featuresOf(a, poseAt(1.25, 0.05), cam), cam, 66 * ms);
  ASSERT_TRUE(r2.localized);
  EXPECT_EQ(r2.gated, 0);
  EXPECT_LT((r2.T_world_cam.translation() - Eigen::Vector3d(1.25, 0, 0)).norm(), 0.05);
  const auto r3 = loc.localize(far, cam, 2000 * ms);  // the prior (1 s) has expired
  ASSERT_TRUE(r3.localized);
  EXPECT_LT((r3.T_world_cam.translation() - Eigen::Vector3d(11.2, 0, 0)).norm(), 0.05);
  wm::MapLocalizer untimed(m);
  ASSERT_TRUE(untimed.localize(featuresOf(a, poseAt(1.2, 0.05), cam), cam).localized);
  EXPECT_TRUE(untimed.localize(far, cam).localized);
}

// A cold start on a weak fix (few features: a look-alike seen through a crowd) must not hold
// the gate shut: a fix far away with many times its inliers is taken and becomes the prior.
TEST(MapLocalizer, AFarStrongerFixOverridesAWeakPrior) {
  Scene a = makeScene();
  Scene b = makeScene();
  cv::randu(b.descriptors, 0, 256);
  for (auto& p : b.points) p.x() += 10.0;
  const wayfinder::PinholeCamera cam;
  const wm::MapData m = makeTwoPlaceMap(a, b, cam);
  const int64_t ms = 1'000'000;
  wm::MapLocalizer loc(m);
  auto weak = featuresOf(a, poseAt(1.2, 0.05), cam);
  for (size_t i = 40; i < weak.size(); ++i) weak.dynamic[i] = 1;  // 40 features left
  const auto r0 = loc.localize(weak, cam, 0);
  ASSERT_TRUE(r0.localized);
  ASSERT_LT(r0.inliers, 41);
  const auto far = featuresOf(b, poseAt(11.2, 0.05), cam);
  const auto r1 = loc.localize(far, cam, 33 * ms);
  ASSERT_TRUE(r1.localized);
  EXPECT_GE(r1.gated, 1);
  EXPECT_GE(r1.inliers, 2 * r0.inliers);
  EXPECT_LT((r1.T_world_cam.translation() - Eigen::Vector3d(11.2, 0, 0)).norm(), 0.05);
  // It is the prior now: the weak view of the first place, 33 ms on, is refused.
  EXPECT_FALSE(loc.localize(weak, cam, 66 * ms).localized);
}
