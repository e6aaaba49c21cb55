// Crowd rejection: motion consistency on two synthetic frames (OpenCV warps + depth) and the
// fusion rules of DynamicFeatureFilter (moving person flagged, still person kept).
#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <random>
#include <wayfinder/core/error.h>
#include <wayfinder/slam/dynamic_filter.h>

namespace wayfinder::slam {
namespace {

constexpr double kTx = 0.06;                // camera translation along x, m
const cv::Rect kPatch(380, 160, 120, 160);  // the moving object in frame 0, px
constexpr double kPatchDepth = 2.0;         // m
constexpr int kPatchDy = 7;                 // its extra motion, down, px (off-epipolar)

PinholeCamera camera() { return PinholeCamera{}; }

cv::Mat texture(unsigned seed) {
  std::mt19937 rng(seed);
  cv::Mat small(60, 80, CV_8U);
  for (int y = 0; y < small.rows; ++y)
    for (int x = 0; x < small.cols; ++x) small.at<uint8_t>(y, x) = rng() % 256;
  cv::Mat big;
  cv::resize(small, big, cv::Size(640, 480), 0, 0, cv::INTER_CUBIC);
  cv::GaussianBlur(big, big, cv::Size(3, 3), 0);
  return big;
}

/// Background depth: a slanted wall 3..6 m left to right, or (flat) a wall facing the camera
/// at the patch's depth.
cv::Mat backgroundDepth(bool flat = false) {
  cv::Mat d(480, 640, CV_32F);
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x)
      d.at<float>(y, x) =
          flat ? static_cast<float>(kPatchDepth) : 3.0f + 3.0f * x / 639.0f + 0.5f * y / 479.f;
  return d;
}

struct Pair {
  cv::Mat grey0, grey1, depth0, depth1;
};

/// Frame 1's background after the camera moves kTx to the right: x1 = x0 - fx * tx / z
/// (backward map via the depth at the target).
void warpBackground(const cv::Mat& bg, const cv::Mat& bgd, Pair* p) {
  const PinholeCamera c = camera();
  cv::Mat mx(480, 640, CV_32F), my(480, 640, CV_32F);
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      mx.at<float>(y, x) = static_cast<float>(x + c.fx * kTx / bgd.at<float>(y, x));
      my.at<float>(y, x) = static_cast<float>(y);
    }
  cv::remap(bg, p->grey1, mx, my, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  cv::remap(bgd, p->depth1, mx, my, cv::INTER_NEAREST, cv::BORDER_REFLECT);
}

/// Frame 1 seen after the camera moves kTx to the right; the patch also moves down.
Pair makePair(bool patch_moves, bool flat_wall = false) {
  const PinholeCamera c = camera();
  const cv::Mat bg = texture(1), obj = texture(2);
  const cv::Mat bgd = backgroundDepth(flat_wall);
  Pair p;
  p.grey0 = bg.clone();
  p.depth0 = bgd.clone();
  obj(kPatch).copyTo(p.grey0(kPatch));
  p.depth0(kPatch).setTo(kPatchDepth);
  warpBackground(bg, bgd, &p);
  const int dx = -static_cast<int>(std::lround(c.fx * kTx / kPatchDepth));
  const cv::Rect r1 = kPatch + cv::Point(dx, patch_moves ? kPatchDy : 0);
  obj(kPatch).copyTo(p.grey1(r1));
  p.depth1(r1).setTo(kPatchDepth);
  return p;
}

TEST(MotionConsistency, FlagsMovingPatchNotStaticBackground) {
  const Pair p = makePair(true);
  MotionConsistency mc(MotionConsistencyParams{}, camera());
  EXPECT_FALSE(mc.update(p.grey0, p.depth0).valid);
  const MotionResult r = mc.update(p.grey1, p.depth1);
  ASSERT_TRUE(r.valid);
  const cv::Rect r1 = kPatch + cv::Point(-16, kPatchDy);
  int in = 0, in_moving = 0, out = 0, out_moving = 0;
  for (size_t i = 0; i < r.points.size(); ++i) {
    const cv::Point q(cvRound(r.points[i].x), cvRound(r.points[i].y));
    // Ignore a 6 px band around the patch border (tracks straddling the edge).
    const cv::Rect inner(r1.x + 6, r1.y + 6, r1.width - 12, r1.height - 12);
    const cv::Rect outer(r1.x - 6, r1.y - 6, r1.width + 12, r1.height + 12);
    if (inner.contains(q)) {
      ++in;
      in_moving += r.moving[i];
    } else if (!outer.contains(q)) {
      ++out;
      out_moving += r.moving[i];
    }
  }
  ASSERT_GE(in, 10);
  ASSERT_GE(out, 50);
  EXPECT_GE(in_moving, 0.8 * in);
  EXPECT_LE(out_moving, 0.05 * out);
  // Region growing covers most of the object and little of the background.
  const double covered = cv::countNonZero(r.moving_mask(r1)) / static_cast<double>(r1.area());
  EXPECT_GT(covered, 0.8);
  const double spill =
      (cv::countNonZero(r.moving_mask) - cv::countNonZero(r.moving_mask(r1))) / (640.0 * 480.0);
  EXPECT_LT(spill, 0.03);
}

TEST(MotionConsistency, StaticPatchIsConsistent) {
  const Pair p = makePair(false);
  MotionConsistency mc(MotionConsistencyParams{}, camera());
  mc.update(p.grey0, p.depth0);
  const MotionResult r = mc.update(p.grey1, p.depth1);
  ASSERT_TRUE(r.valid);
  int moving = 0;
  for (uint8_t m : r.moving) moving += m;
  EXPECT_LE(moving, 0.05 * r.points.size());
  // Only slivers at the occlusion edges (disoccluded background) may be marked.
  EXPECT_LT(cv::countNonZero(r.moving_mask), 0.04 * 640 * 480);
}

/// A detector that reports one person at a fixed box (the patch's place in frame `k`).
class FixedDetector : public vision::PersonDetector {
 public:
  explicit FixedDetector(std::vector<cv::Rect> boxes) : boxes_(std::move(boxes)) {}
  std::vector<vision::PersonDetection> detect(const cv::Mat&, const cv::Mat&,
                                              const PinholeCamera&) override {
    vision::PersonDetection d;
    d.box = boxes_.at(std::min(k_++, boxes_.size() - 1));
    return {d};
  }
  std::string name() const override { return "fixed"; }

 private:
  std::vector<cv::Rect> boxes_;
  size_t k_ = 0;
};

/// Keypoints on a grid; returns the count flagged inside and outside `box`.
std::pair<int, int> runFilter(DynamicFeatureFilter* f, const Pair& p, const cv::Rect& box1,
                              bool patch_moves) {
  for (int k = 0; k < 2; ++k) {
    FrameInput in;
    in.t_ns = k + 1;
    in.rgb = k == 0 ? p.grey0 : p.grey1;
    in.depth_m = k == 0 ? p.depth0 : p.depth1;
    vision::Features feats;
    for (int y = 20; y < 480; y += 20)
      for (int x = 20; x < 640; x += 20) feats.keypoints.emplace_back(cv::Point2f(x, y), 7.f);
    feats.dynamic.assign(feats.keypoints.size(), 0);
    f->flagDynamic(in, &feats);
    if (k == 0) continue;
    int inside = 0, outside = 0;
    const cv::Rect inner(box1.x + 8, box1.y + 8, box1.width - 16, box1.height - 16);
    const cv::Rect outer(box1.x - 12, box1.y - 12, box1.width + 24, box1.height + 24);
    for (size_t i = 0; i < feats.size(); ++i) {
      const cv::Point q(feats.keypoints[i].pt);
      if (inner.contains(q))
        inside += feats.dynamic[i];
      else if (!outer.contains(q))
        outside += feats.dynamic[i];
    }
    (void)patch_moves;
    return {inside, outside};
  }
  return {0, 0};
}

TEST(DynamicFeatureFilter, MovingPersonFlaggedStillPersonKept) {
  const cv::Rect b1_moving = kPatch + cv::Point(-16, kPatchDy);
  const cv::Rect b1_still = kPatch + cv::Point(-16, 0);
  const int person_kps = (kPatch.width - 16) / 20 * ((kPatch.height - 16) / 20);
  {
    DynamicFilterParams prm;
    prm.mode = DynamicMode::kBoth;
    DynamicFeatureFilter f(prm, camera());
    f.setDetector(std::make_unique<FixedDetector>(std::vector<cv::Rect>{kPatch, b1_moving}));
    const auto [in, out] = runFilter(&f, makePair(true), b1_moving, true);
    EXPECT_GE(in, person_kps * 0.9) << "moving person must be rejected";
    EXPECT_LE(out, 22);  // 3% of the grid: occlusion-edge slivers
  }
  {
    DynamicFilterParams prm;
    prm.mode = DynamicMode::kBoth;
    DynamicFeatureFilter f(prm, camera());
    f.setDetector(std::make_unique<FixedDetector>(std::vector<cv::Rect>{kPatch, b1_still}));
    const auto [in, out] = runFilter(&f, makePair(false), b1_still, false);
    EXPECT_EQ(in, 0) << "a person who stays still and consistent keeps features";
    EXPECT_LE(out, 22);  // 3% of the grid: occlusion-edge slivers
  }
  {
    DynamicFilterParams prm;
    prm.mode = DynamicMode::kDetect;  // no motion evidence: every person is dynamic
    DynamicFeatureFilter f(prm, camera());
    f.setDetector(std::make_unique<FixedDetector>(std::vector<cv::Rect>{kPatch, b1_still}));
    const auto [in, out] = runFilter(&f, makePair(false), b1_still, false);
    EXPECT_GE(in, person_kps * 0.9);
    EXPECT_EQ(out, 0);
  }
  {
    DynamicFilterParams prm;
    prm.mode = DynamicMode::kGeometry;
    DynamicFeatureFilter f(prm, camera());
    const auto [in, out] = runFilter(&f, makePair(true), b1_moving, true);
    EXPECT_GE(in, person_kps * 0.8);
    EXPECT_LE(out, 22);  // 3% of the grid: occlusion-edge slivers
    EXPECT_EQ(f.stats().size(), 2u);
  }
}

TEST(DynamicFeatureFilter, ParsesModesAndValidates) {
  EXPECT_EQ(parseDynamicMode("both"), DynamicMode::kBoth);
  EXPECT_EQ(parseDynamicMode("off"), DynamicMode::kOff);
  EXPECT_THROW(parseDynamicMode("maybe"), InputError);
  DynamicFilterParams off;
  off.mode = DynamicMode::kOff;
  EXPECT_EQ(makeDynamicFilter(off, camera()), nullptr);
  DynamicFilterParams set;
  setDynamicParam(&set, "carry_frames=20");
  setDynamicParam(&set, "region_moving_fraction=0.25");
  EXPECT_EQ(set.motion.carry_frames, 20);
  EXPECT_DOUBLE_EQ(set.motion.region_moving_fraction, 0.25);
  EXPECT_THROW(setDynamicParam(&set, "carry_frames=2.5"), InputError);
  EXPECT_THROW(setDynamicParam(&set, "carry_frames="), InputError);
  EXPECT_THROW(setDynamicParam(&set, "no_such_thing=1"), InputError);
  EXPECT_THROW(setDynamicParam(&set, "carry_frames"), InputError);
  EXPECT_THROW(setDynamicParam(&set, "dilate_px=4px"), InputError);
  DynamicFilterParams bad;
  bad.motion.epipolar_px = 0;
  EXPECT_THROW(DynamicFeatureFilter(bad, camera()), InputError);
}

TEST(MotionConsistency, PersonWhoStopsStaysMovingForCarryFrames) {
  // Frames 0 -> 1: the patch moves (fresh evidence). Then the camera and the patch stop:
  // frame 1 repeated. The region is carried over for carry_frames frames, then released.
  const Pair p = makePair(true);
  MotionConsistencyParams prm;
  prm.carry_frames = 3;
  MotionConsistency mc(prm, camera());
  mc.update(p.grey0, p.depth0);
  const cv::Rect r1 = kPatch + cv::Point(-16, kPatchDy);
  auto covered = [&](const MotionResult& r) {
    return cv::countNonZero(r.moving_mask(r1)) / static_cast<double>(r1.area());
  };
  const MotionResult m1 = mc.update(p.grey1, p.depth1);
  ASSERT_TRUE(m1.valid);
  EXPECT_GT(covered(m1), 0.8);
  for (int k = 1; k <= prm.carry_frames; ++k) {
    const MotionResult r = mc.update(p.grey1, p.depth1);
    ASSERT_TRUE(r.valid);
    EXPECT_EQ(std::count(r.moving.begin(), r.moving.end(), 1), 0) << "nothing moves now";
    EXPECT_GT(covered(r), 0.8) << "stopped person still rejected after " << k << " frames";
  }
  const MotionResult last = mc.update(p.grey1, p.depth1);
  EXPECT_LT(covered(last), 0.05) << "released after carry_frames without evidence";
}

TEST(MotionConsistency, ACarriedRegionDoesNotSpreadOverAWallAtItsDepth) {
  // The patch moves once in front of a wall at its own depth, then nothing moves (frame 1
  // repeated). The carried region follows the patch; it must not regrow carry_radius_m around
  // its tracks frame after frame over the wall (it covered a whole close wall that way).
  const Pair p = makePair(true, /*flat_wall=*/true);
  auto areas = [&](int slack) {
    MotionConsistencyParams prm;
    prm.carry_slack_px = slack;
    MotionConsistency mc(prm, camera());
    mc.update(p.grey0, p.depth0);
    std::vector<int> a;
    for (int k = 0; k <= 5; ++k) {
      const MotionResult r = mc.update(p.grey1, p.depth1);
      EXPECT_TRUE(r.valid);
      a.push_back(cv::countNonZero(r.moving_mask));
    }
    return a;
  };
  const std::vector<int> bounded = areas(MotionConsistencyParams{}.carry_slack_px);
  ASSERT_GT(bounded[0], kPatch.area() / 2) << "the moving patch is found";
  for (size_t k = 1; k < bounded.size(); ++k)
    EXPECT_LE(bounded[k], bounded[0] * 1.1) << "carried " << k << " frames";
  const std::vector<int> unbounded = areas(-1);
  EXPECT_GT(unbounded.back(), bounded[0] * 1.5) << "without the bound it spreads";
}

TEST(MotionConsistency, AppearedSurfaceMarksMovingObjectNotStaticOne) {
  // An untextured object (corners only on its outline) in front of the wall: the dense check
  // (surface in front of what the previous frame saw) fires where it moved, and not at all
  // when it stays put while the camera moves (parallax alone never puts a surface in front).
  for (const bool moves : {true, false}) {
    Pair p = makePair(moves);
    const cv::Rect r1 = kPatch + cv::Point(-16, moves ? kPatchDy : 0);
    p.grey0(kPatch).setTo(128);
    p.grey1(r1).setTo(128);
    MotionConsistency mc(MotionConsistencyParams{}, camera());
    mc.update(p.grey0, p.depth0);
    const MotionResult r = mc.update(p.grey1, p.depth1);
    ASSERT_TRUE(r.valid);
    if (moves) {
      // The bottom band the patch moved into: kPatchDy rows of it at half resolution.
      EXPECT_GE(r.appeared_px, kPatch.width / 2 * kPatchDy / 2 / 2);
      EXPECT_GT(cv::countNonZero(r.moving_mask(r1)) / static_cast<double>(r1.area()), 0.8);
    } else {
      // (Tracks on its outline straddle the depth edge and may still be judged moving.)
      EXPECT_LT(r.appeared_px, 20);
    }
  }
}

TEST(MotionConsistency, KeptPyramidTracksLikeAFreshOne) {
  // The LK pyramid of each frame is kept for the next one: a checker with history must track
  // exactly the points a fresh checker finds on the same pair of frames.
  const Pair p = makePair(true);
  MotionConsistency with_history(MotionConsistencyParams{}, camera());
  with_history.update(p.grey1, p.depth1);
  with_history.update(p.grey0, p.depth0);
  const MotionResult a = with_history.update(p.grey1, p.depth1);
  MotionConsistency fresh(MotionConsistencyParams{}, camera());
  fresh.update(p.grey0, p.depth0);
  const MotionResult b = fresh.update(p.grey1, p.depth1);
  ASSERT_GE(b.points.size(), 100u);
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    EXPECT_FLOAT_EQ(a.points[i].x, b.points[i].x) << i;
    EXPECT_FLOAT_EQ(a.points[i].y, b.points[i].y) << i;
  }
}

TEST(MotionConsistency, TexturedPersonHoldingMostCornersIsNotTakenForTheScene) {
  // A near, finely textured object holds most of the corners with depth (the background is
  // dull, and beyond the depth range right of x = 420 px); it turns in the image plane while
  // the camera moves right. The largest PnP consensus is the object; the scene's, with the
  // tracks without depth on its epipolar lines, spreads over far more of the image and wins.
  const PinholeCamera c = camera();
  const cv::Rect box(200, 110, 260, 250);
  constexpr double kDepth = 1.5;
  cv::Mat bg = texture(1), obj = texture(2);
  bg.convertTo(bg, CV_8U, 0.5, 64);  // lower contrast: weaker corners than the object's
  const cv::Mat bgd = backgroundDepth();
  Pair p;
  p.grey0 = bg.clone();
  p.depth0 = bgd.clone();
  const cv::Rect far(420, 0, 220, 480);
  p.depth0(far).setTo(0);
  obj(box).copyTo(p.grey0(box));
  p.depth0(box).setTo(kDepth);
  warpBackground(bg, bgd, &p);
  p.depth1(far).setTo(0);
  const cv::Rect box1 = box + cv::Point(-static_cast<int>(std::lround(c.fx * kTx / kDepth)), 0);
  cv::Mat turned;
  const cv::Point2f centre(box.x + box.width / 2.f, box.y + box.height / 2.f);
  cv::warpAffine(obj, turned, cv::getRotationMatrix2D(centre, 6.0, 1.0), obj.size());
  turned(box).copyTo(p.grey1(box1));
  p.depth1(box1).setTo(kDepth);
  // Its rim is left out (the corners of the turned square leave the box).
  const cv::Rect inner(box1.x + 30, box1.y + 30, box1.width - 60, box1.height - 60);
  const cv::Rect outer(box1.x - 8, box1.y - 8, box1.width + 16, box1.height + 16);
  auto run = [&](int spread_cells, double* in_share, double* out_share) {
    MotionConsistencyParams prm;
    prm.spread_cells = spread_cells;
    MotionConsistency mc(prm, c);
    mc.update(p.grey0, p.depth0);
    const MotionResult r = mc.update(p.grey1, p.depth1);
    ASSERT_TRUE(r.valid);
    int in = 0, in_moving = 0, out = 0, out_moving = 0;
    for (size_t i = 0; i < r.points.size(); ++i) {
      const cv::Point q(cvRound(r.points[i].x), cvRound(r.points[i].y));
      if (inner.contains(q)) {
        ++in;
        in_moving += r.moving[i];
      } else if (!outer.contains(q)) {
        ++out;
        out_moving += r.moving[i];
      }
    }
    ASSERT_GT(in, out) << "the object must hold most of the tracks for this test";
    ASSERT_GE(out, 30);
    *in_share = static_cast<double>(in_moving) / in;
    *out_share = static_cast<double>(out_moving) / out;
  };
  double in_share = 0, out_share = 0;
  run(8, &in_share, &out_share);
  EXPECT_GT(in_share, 0.8) << "the object moves";
  EXPECT_LT(out_share, 0.1) << "the scene does not";
  run(0, &in_share, &out_share);  // the largest consensus alone: the object is the "scene"
  EXPECT_LT(in_share, 0.2);
  EXPECT_GT(out_share, 0.5);
}

}  // namespace
}  // namespace wayfinder::slam
