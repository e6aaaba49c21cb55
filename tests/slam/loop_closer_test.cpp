// Loop closing on a synthetic ring: a camera at 2 m from the centre of a round room looks
// outward at landmarks on the wall (radius 5 m) and makes 36 keyframes, one every 10 deg, with
// drift growing along the lap; keyframe 36 is back at the start. The wall's pattern repeats
// every 120 deg (like identical doors), so keyframe 12 looks exactly like keyframe 0.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <opencv2/core.hpp>
#include <random>
#include <set>
#include <wayfinder/core/so3.h>
#include <wayfinder/slam/loop_closer.h>

namespace wayfinder::slam {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kLap = 36;

struct Ring {
  std::vector<Eigen::Vector3d> landmarks;
  std::vector<cv::Mat> descriptors;  // one per landmark, periodic over 120 deg
  StereoIntrinsics K;

  Ring() {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> ang(0, 2 * kPi / 3), z(-1.2, 1.2);
    const int per_period = 1000;
    std::vector<std::pair<double, double>> pattern;
    std::vector<cv::Mat> pattern_desc;
    for (int i = 0; i < per_period; ++i) {
      pattern.emplace_back(ang(rng), z(rng));
      cv::Mat d(1, 32, CV_8U);
      for (int b = 0; b < 32; ++b) d.at<uint8_t>(0, b) = static_cast<uint8_t>(rng() & 0xff);
      pattern_desc.push_back(d);
    }
    for (int period = 0; period < 3; ++period)
      for (int i = 0; i < per_period; ++i) {
        const double a = pattern[i].first + period * 2 * kPi / 3;
        landmarks.emplace_back(5.0 * std::cos(a), 5.0 * std::sin(a), pattern[i].second);
        descriptors.push_back(pattern_desc[i]);
      }
  }

  static SE3 truePose(int i) {  // T_world_cam
    const double th = i * 2 * kPi / kLap;
    Eigen::Matrix3d R;
    R.col(0) = Eigen::Vector3d(std::sin(th), -std::cos(th), 0);
    R.col(1) = Eigen::Vector3d(0, 0, -1);
    R.col(2) = Eigen::Vector3d(std::cos(th), std::sin(th), 0);
    return SE3(SO3(Eigen::Quaterniond(R)), Eigen::Vector3d(2 * std::cos(th), 2 * std::sin(th), 0));
  }

  /// Drift of keyframe i's estimate: a slow yaw and a sideways creep (old world -> estimate).
  static SE3 drift(int i) {
    const double s = i / static_cast<double>(kLap);
    return SE3(SO3::exp(Eigen::Vector3d(0, 0, 0.08 * s)), Eigen::Vector3d(0.3 * s, 0.25 * s, 0));
  }

  /// Adds keyframe i with the features it sees and points made from depth (in the drifted
  /// estimate); features whose landmark was seen by keyframe `link` (and is in `lm_point`)
  /// observe that point, as tracking would associate them.
  /// `jump` moves the estimate further (a re-initialized segment's prediction error).
  KeyFrameId addKeyFrame(Map& map, int i, std::vector<PointId>* lm_point, bool link,
                         const SE3& jump = SE3()) const {
    const SE3 T_world_cam = truePose(i);
    const SE3 T_cam_world = T_world_cam.inverse();
    KeyFrame kf;
    kf.frame_index = i;
    kf.t_ns = (i + 1) * 1000000000LL;
    kf.T_cam_world = (jump * drift(i) * T_world_cam).inverse();
    std::vector<int> lm_of;
    std::mt19937 rng(100 + i);
    std::normal_distribution<double> px(0, 0.5);
    for (size_t l = 0; l < landmarks.size(); ++l) {
      const Eigen::Vector3d pc = T_cam_world * landmarks[l];
      if (pc.z() < 0.5) continue;
      const Eigen::Vector3d proj = projectStereo(K, pc);
      if (proj.x() < 5 || proj.y() < 5 || proj.x() > K.width - 5 || proj.y() > K.height - 5)
        continue;
      cv::KeyPoint kp(static_cast<float>(proj.x() + px(rng)),
                      static_cast<float>(proj.y() + px(rng)), 31.f);
      kp.octave = 0;
      kf.features.keypoints.push_back(kp);
      kf.features.undist.emplace_back(kp.pt.x, kp.pt.y);
      kf.features.depth.push_back(static_cast<float>(pc.z()));
      kf.features.u_right.push_back(static_cast<float>(kp.pt.x - K.bf / pc.z()));
      cv::Mat d = descriptors[l].clone();
      d.at<uint8_t>(0, (i * 7 + static_cast<int>(l)) % 32) ^= 0x11;  // a little noise
      kf.features.descriptors.push_back(d);
      kf.features.dynamic.push_back(0);
      lm_of.push_back(static_cast<int>(l));
    }
    kf.grid = vision::FeatureGrid(kf.features, K.width, K.height);
    kf.points.assign(kf.features.size(), kNoId);
    const KeyFrameId id = map.addKeyFrame(std::move(kf));
    const SE3 T_world_est = map.keyFrame(id)->T_cam_world.inverse();
    for (size_t f = 0; f < lm_of.size(); ++f) {
      const int l = lm_of[f];
      if (link && (*lm_point)[l] != kNoId && map.point((*lm_point)[l])) {
        map.addObservation((*lm_point)[l], id, static_cast<int>(f));
        continue;
      }
      const KeyFrame* k = map.keyFrame(id);
      const double zd = k->features.depth[f];
      const Eigen::Vector3d pc((k->features.undist[f].x() - K.cx) * zd / K.fx,
                               (k->features.undist[f].y() - K.cy) * zd / K.fy, zd);
      MapPoint mp;
      mp.p_world = T_world_est * pc;
      mp.first_kf = id;
      const PointId pid = map.addPoint(std::move(mp));
      map.addObservation(pid, id, static_cast<int>(f));
      map.updatePointAppearance(pid, 1.2, 8);
      (*lm_point)[l] = pid;
    }
    map.updateConnections(id);
    return id;
  }
};

/// Returns one fixed candidate for one keyframe.
class FixedDetector : public LoopDetector {
 public:
  FixedDetector(KeyFrameId at, KeyFrameId candidate) : at_(at), candidate_(candidate) {}
  std::vector<KeyFrameId> detect(const Map&, KeyFrameId kf) override {
    if (kf == at_) return {candidate_};
    return {};
  }

 private:
  KeyFrameId at_, candidate_;
};

/// Returns the same candidates, in order, for one keyframe.
class ListDetector : public LoopDetector {
 public:
  ListDetector(KeyFrameId at, std::vector<KeyFrameId> candidates)
      : at_(at), candidates_(std::move(candidates)) {}
  std::vector<KeyFrameId> detect(const Map&, KeyFrameId kf) override {
    return kf == at_ ? candidates_ : std::vector<KeyFrameId>{};
  }

 private:
  KeyFrameId at_;
  std::vector<KeyFrameId> candidates_;
};

double rmsError(const Map& map, int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) {
    const SE3 est = map.keyFrame(i)->T_cam_world.inverse();
    s += (est.translation() - Ring::truePose(i).translation()).squaredNorm();
  }
  return std::sqrt(s / n);
}

class LoopCloserTest : public ::testing::Test {
 protected:
  /// With segment_from > 0, tracking is lost before keyframe segment_from: it starts map
  /// segment 1 (no shared points, its parent the previous keyframe) with its pose off by
  /// `jump` (a 40 deg turn about the ring's centre), and the rest of the lap follows it.
  void build(int segment_from = -1, const SE3& jump = SE3()) {
    // Each keyframe is linked only to the points of the previous one, as tracking would; so
    // nothing ties the end of the lap to keyframe 0's points yet (the loop is unknown).
    std::vector<PointId> lm_point(ring_.landmarks.size(), kNoId);
    for (int i = 0; i <= kLap; ++i) {
      if (segment_from > 0 && i >= segment_from) {
        std::vector<PointId> prev_only(ring_.landmarks.size(), kNoId);
        if (i > segment_from) {
          const KeyFrame* prev = map_.keyFrame(i - 1);
          std::set<PointId> seen(prev->points.begin(), prev->points.end());
          for (size_t l = 0; l < lm_point.size(); ++l)
            if (seen.count(lm_point[l])) prev_only[l] = lm_point[l];
        }
        const KeyFrameId id = ring_.addKeyFrame(map_, i, &prev_only, i > segment_from, jump);
        KeyFrame* k = map_.keyFrame(id);
        k->segment = 1;
        if (i == segment_from) {
          k->segment_start = true;
          k->parent = i - 1;
        }
        for (size_t l = 0; l < lm_point.size(); ++l)
          if (prev_only[l] != kNoId) lm_point[l] = prev_only[l];
        continue;
      }
      std::vector<PointId> prev_only(ring_.landmarks.size(), kNoId);
      if (i > 0) {
        const KeyFrame* prev = map_.keyFrame(i - 1);
        std::set<PointId> seen(prev->points.begin(), prev->points.end());
        for (size_t l = 0; l < lm_point.size(); ++l)
          if (seen.count(lm_point[l])) prev_only[l] = lm_point[l];
      }
      ring_.addKeyFrame(map_, i, &prev_only, i > 0);
      for (size_t l = 0; l < lm_point.size(); ++l)
        if (prev_only[l] != kNoId) lm_point[l] = prev_only[l];
    }
    last_ = kLap;
  }
  LoopCloser closer(KeyFrameId candidate) {
    SlamParams params;
    return LoopCloser(map_, params, ring_.K, std::vector<double>(8, 1.0),
                      std::make_shared<FixedDetector>(last_, candidate));
  }
  Ring ring_;
  Map map_;
  KeyFrameId last_ = kNoId;
};

TEST_F(LoopCloserTest, TrueLoopIsClosedAndHalvesTheError) {
  build();
  const double before = rmsError(map_, kLap + 1);
  const double end_before =
      (map_.keyFrame(last_)->centre() - Ring::truePose(kLap).translation()).norm();
  ASSERT_GT(end_before, 0.3);  // the drift is real
  LoopCloser lc = closer(0);
  ASSERT_TRUE(lc.process(last_));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 1);
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_EQ(st.loops[0].candidate, 0);
  EXPECT_GE(st.loops[0].inliers, 100);
  EXPECT_GT(st.loops[0].points_fused, 100);
  EXPECT_NEAR(st.loops[0].correction_m, end_before, 0.1);
  const double after = rmsError(map_, kLap + 1);
  EXPECT_LT(after, 0.5 * before) << "before " << before << " after " << after;
  const double end_after =
      (map_.keyFrame(last_)->centre() - Ring::truePose(kLap).translation()).norm();
  EXPECT_LT(end_after, 0.05);
  // Fusion linked the two ends of the loop.
  EXPECT_GT(map_.keyFrame(last_)->covisibility.count(0), 0u);
}

TEST_F(LoopCloserTest, CandidateThatLooksDifferentFailsVerification) {
  build();
  const SE3 before = map_.keyFrame(last_)->T_cam_world;
  LoopCloser lc = closer(6);  // 60 deg away: nothing in common
  EXPECT_FALSE(lc.process(last_));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 0);
  EXPECT_EQ(st.rejected_geometry, 1);
  EXPECT_LT((map_.keyFrame(last_)->T_cam_world.translation() - before.translation()).norm(), 1e-12);
}

TEST_F(LoopCloserTest, RepeatedPlaceIsRejectedByTheCorrectionCheck) {
  build();
  {
    auto lk = map_.lock();
    // The geometry alone accepts the look-alike keyframe 120 deg away ...
    const auto v = closer(12).verify(last_, 12);
    EXPECT_TRUE(v.ok);
  }
  // ... but it would move the keyframe by 3.5 m and 120 deg after a path of 8 m.
  LoopCloser lc = closer(12);
  EXPECT_FALSE(lc.process(last_));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 0);
  EXPECT_EQ(st.rejected_correction, 1);
}

// After the loop 36 -> 0 is closed, keyframe 37 (back at keyframe 1's place) is 24 keyframes
// (8.4 m) from keyframe 13 along the trajectory but only ~4.9 m through the closed loop.
// Keyframe 13 looks exactly like keyframe 1; with a generous correction bound (50% of the way,
// any rotation) the trajectory alone would allow its 3.5 m jump, the way through the loop
// does not. The true revisit (keyframe 1) is still accepted.
class SecondLoopTest : public LoopCloserTest {
 protected:
  bool secondLoop(KeyFrameId candidate, LoopStats* st, double* drift_path) {
    build();
    EXPECT_TRUE(closer(0).process(last_));
    std::vector<PointId> none(ring_.landmarks.size(), kNoId);
    const KeyFrameId k37 = ring_.addKeyFrame(map_, kLap + 1, &none, false);
    map_.keyFrame(k37)->parent = last_;
    SlamParams params;
    params.loop.max_correction_ratio = 0.5;
    params.loop.max_correction_deg = 180;
    // Keyframe 37 is not tracked from the corrected keyframe 36 (it keeps the lap's drift), so
    // the keyframes before it would not agree on one correction: the drift path alone here.
    params.loop.confirm_keyframes = 0;
    LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                  std::make_shared<FixedDetector>(k37, candidate));
    {
      auto lk = map_.lock();
      *drift_path = lc.driftPath(candidate, k37);
    }
    const bool closed = lc.process(k37);
    *st = lc.stats();
    return closed;
  }
};

TEST_F(SecondLoopTest, LookAlikeContradictingTheFirstLoopIsRejected) {
  LoopStats st;
  double drift_path = 0;
  EXPECT_FALSE(secondLoop(13, &st, &drift_path));
  EXPECT_NEAR(drift_path, 14 * 0.349, 0.5);
  EXPECT_EQ(st.rejected_correction, 1);
  EXPECT_EQ(st.accepted, 0);
}

TEST_F(SecondLoopTest, TrueRevisitAfterTheFirstLoopIsAccepted) {
  LoopStats st;
  double drift_path = 0;
  EXPECT_TRUE(secondLoop(1, &st, &drift_path));
  EXPECT_LT(drift_path, 1.5);  // 37 -> 36 -> (loop) 0 -> 1
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_LT(st.loops[0].correction_m, 1.0);
}

// Keyframe 3 sees what keyframe 0 saw, but tracking did not associate it (fresh points). The
// geometry fits and the correction is tiny, yet the way along the trajectory (1.05 m) is no
// longer than the distance between the two (1.04 m): nothing went away and came back.
TEST_F(LoopCloserTest, CandidateAheadOnAShortWayIsNoLoop) {
  std::vector<PointId> lm_point(ring_.landmarks.size(), kNoId);
  for (int i = 0; i < 3; ++i) ring_.addKeyFrame(map_, i, &lm_point, i > 0);
  std::vector<PointId> none(ring_.landmarks.size(), kNoId);
  last_ = ring_.addKeyFrame(map_, 3, &none, false);
  map_.keyFrame(last_)->parent = 2;
  {
    auto lk = map_.lock();
    const auto v = closer(0).verify(last_, 0);
    ASSERT_TRUE(v.ok);  // the geometry alone accepts it
  }
  SlamParams params;
  params.loop.min_turn_deg = 0;       // the way's length alone
  params.loop.confirm_keyframes = 0;  // its predecessors are the candidate's own place
  LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                std::make_shared<FixedDetector>(last_, 0));
  EXPECT_FALSE(lc.process(last_));
  LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 0);
  EXPECT_EQ(st.rejected_no_loop, 1);
  EXPECT_EQ(st.rejected_correction, 0);  // the correction check alone would have closed it
  ASSERT_EQ(st.no_loops.size(), 1u);
  EXPECT_NEAR(st.no_loops[0].separation_m, 1.04, 0.1);
  EXPECT_LT(st.no_loops[0].correction_m, 0.1);
  // With the check off, the same candidate closes.
  params.loop.min_path_to_separation = 0;
  LoopCloser off(map_, params, ring_.K, std::vector<double>(8, 1.0),
                 std::make_shared<FixedDetector>(last_, 0));
  EXPECT_TRUE(off.process(last_));
}

// A repeated corridor whose tracking slipped back by one door: the estimate goes forward and
// back (keyframes 0, 1, 2, then keyframe 3 back at keyframe 0's place, unassociated), so the
// way (1.4 m) is long for the distance (0), but the camera turned only 40 deg on it: to face a
// place again after leaving it, a walker turns round. No loop.
TEST_F(LoopCloserTest, CandidateReachedWithoutTurningRoundIsNoLoop) {
  std::vector<PointId> lm_point(ring_.landmarks.size(), kNoId);
  for (int i = 0; i < 3; ++i) ring_.addKeyFrame(map_, i, &lm_point, i > 0);
  std::vector<PointId> none(ring_.landmarks.size(), kNoId);
  ring_.addKeyFrame(map_, 1, &none, false);  // on the way back
  last_ = ring_.addKeyFrame(map_, 0, &none, false);
  LoopCloser lc = closer(0);
  EXPECT_FALSE(lc.process(last_));
  LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 0);
  EXPECT_EQ(st.rejected_no_loop, 1);
  ASSERT_EQ(st.no_loops.size(), 1u);
  EXPECT_GT(st.no_loops[0].path_m, 3 * st.no_loops[0].separation_m);  // the length passes
  EXPECT_NEAR(st.no_loops[0].turn_deg, 20.0, 3.0);                    // the farthest it faced away
  EXPECT_NEAR(st.no_loops[0].turn_sum_deg, 40.0, 3.0);                // keyframe to keyframe
  SlamParams params;
  params.loop.min_turn_deg = 0;
  params.loop.confirm_keyframes = 0;  // its predecessors are the candidate's own place
  LoopCloser off(map_, params, ring_.K, std::vector<double>(8, 1.0),
                 std::make_shared<FixedDetector>(last_, 0));
  EXPECT_TRUE(off.process(last_));
}

// Sway adds up: the estimate swings 10 deg to and fro ten times (like a walker's head on a
// straight corridor whose tracking slipped back), 100 deg summed keyframe to keyframe, but it
// never faced more than 20 deg away from the candidate. A sum of rotations would call it a
// turn; the largest rotation away does not.
TEST_F(LoopCloserTest, SwayingDoesNotAddUpToATurn) {
  std::vector<PointId> lm_point(ring_.landmarks.size(), kNoId);
  for (int i = 0; i < 3; ++i) ring_.addKeyFrame(map_, i, &lm_point, i > 0);
  std::vector<PointId> none(ring_.landmarks.size(), kNoId);
  for (int i : {1, 2, 1, 2, 1, 2, 1, 2, 1}) ring_.addKeyFrame(map_, i, &none, false);
  last_ = ring_.addKeyFrame(map_, 0, &none, false);
  LoopCloser lc = closer(0);
  EXPECT_FALSE(lc.process(last_));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.rejected_no_loop, 1);
  ASSERT_EQ(st.no_loops.size(), 1u);
  EXPECT_GT(st.no_loops[0].turn_sum_deg, 95.0);  // would pass a 90 deg bound on the sum
  EXPECT_LT(st.no_loops[0].turn_deg, 25.0);
}

// One keyframe that matches a place its predecessors never saw: the walker's estimate went
// half a lap (keyframes 0..20), then keyframe 21 alone sees keyframe 0's place (a look-alike
// seen once, or a stray match). It passes the geometry, the way, the turn and the correction,
// but the two keyframes before it face the other side of the room: they cannot verify that
// place, so with confirm_keyframes = 2 it is refused as inconsistent. The true loop at the end
// of the lap, whose predecessors see the same place, is confirmed by both.
TEST_F(LoopCloserTest, ALoopSeenByOneKeyframeOnlyIsNotConfirmed) {
  std::vector<PointId> lm_point(ring_.landmarks.size(), kNoId);
  for (int i = 0; i <= 20; ++i) ring_.addKeyFrame(map_, i, &lm_point, i > 0);
  std::vector<PointId> none(ring_.landmarks.size(), kNoId);
  last_ = ring_.addKeyFrame(map_, 0, &none, false);
  SlamParams params;
  params.loop.confirm_keyframes = 2;
  LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                std::make_shared<FixedDetector>(last_, 0));
  EXPECT_FALSE(lc.process(last_));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.rejected_inconsistent, 1);
  ASSERT_EQ(st.inconsistent.size(), 1u);
  EXPECT_EQ(st.inconsistent[0].confirmed_by, 0);
  params.loop.confirm_keyframes = 0;
  LoopCloser off(map_, params, ring_.K, std::vector<double>(8, 1.0),
                 std::make_shared<FixedDetector>(last_, 0));
  EXPECT_TRUE(off.process(last_));  // without the check it closes
}

TEST_F(LoopCloserTest, ATrueLoopIsConfirmedByTheKeyframesBeforeIt) {
  build();
  SlamParams params;
  params.loop.confirm_keyframes = 2;
  LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                std::make_shared<FixedDetector>(last_, 0));
  ASSERT_TRUE(lc.process(last_));
  const LoopStats st = lc.stats();
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_EQ(st.loops[0].confirmed_by, 2);
  EXPECT_EQ(st.rejected_inconsistent, 0);
}

TEST_F(LoopCloserTest, LoopBetweenSegmentsMovesTheNewSegmentAndMergesIt) {
  const SE3 jump(SO3::exp(Eigen::Vector3d(0, 0, 40.0 * kPi / 180.0)), Eigen::Vector3d::Zero());
  build(20, jump);
  EXPECT_EQ(map_.numSegments(), 2);
  EXPECT_TRUE(map_.isAnchor(20));
  const double before = rmsError(map_, kLap + 1);
  ASSERT_GT(before, 0.8);
  LoopCloser lc = closer(0);
  ASSERT_TRUE(lc.process(last_));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 1);
  EXPECT_EQ(st.segments_merged, 1);
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_TRUE(st.loops[0].merged_segments);
  EXPECT_GT(st.loops[0].correction_deg, 35.0);  // beyond the 30 deg allowed within a segment
  EXPECT_EQ(map_.numSegments(), 1);
  // The new segment moved as a whole (its weak link to the old one gave way): every keyframe
  // is back within the ordinary drift, the old segment barely changed.
  const double after = rmsError(map_, kLap + 1);
  EXPECT_LT(after, 0.25 * before) << "before " << before << " after " << after;
  EXPECT_LT((map_.keyFrame(last_)->centre() - Ring::truePose(kLap).translation()).norm(), 0.05);
  for (int i = 20; i <= kLap; ++i)
    EXPECT_LT((map_.keyFrame(i)->centre() - Ring::truePose(i).translation()).norm(), 0.4) << i;
}

TEST_F(LoopCloserTest, AMergeIsConfirmedByTheSegmentsKeyframesBeforeIt) {
  const SE3 jump(SO3::exp(Eigen::Vector3d(0, 0, 40.0 * kPi / 180.0)), Eigen::Vector3d::Zero());
  build(20, jump);
  SlamParams params;
  params.loop.merge_confirm_keyframes = 3;
  LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                std::make_shared<FixedDetector>(last_, 0));
  ASSERT_TRUE(lc.process(last_));
  const LoopStats st = lc.stats();
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_TRUE(st.loops[0].merged_segments);
  EXPECT_EQ(st.loops[0].confirmed_by, 3);
  EXPECT_EQ(map_.numSegments(), 1);
}

// Tracking was lost before keyframe 20 and segment 1 started at a predicted pose 20 deg off.
// Its first keyframes still see what keyframe 19 (the last before the loss) saw. The detector
// never proposes keyframes that recent; with bridge_keyframes they are tried anyway, and once
// a keyframe of the new segment and the one before it agree (merge_confirm_keyframes = 1; the
// ring's keyframes are 10 deg apart, so a third would no longer see keyframe 19's wall) the
// segments merge.
TEST_F(LoopCloserTest, AYoungSegmentIsBridgedToTheKeyframesBeforeItsLoss) {
  const SE3 jump(SO3::exp(Eigen::Vector3d(0, 0, 20.0 * kPi / 180.0)), Eigen::Vector3d::Zero());
  build(20, jump);
  const double before = rmsError(map_, kLap + 1);
  ASSERT_GT(before, 0.5);
  SlamParams params;
  params.loop.merge_confirm_keyframes = 1;
  params.loop.bridge_keyframes = 0;
  LoopCloser off(map_, params, ring_.K, std::vector<double>(8, 1.0),
                 std::make_shared<FixedDetector>(-1, 0));
  for (KeyFrameId kf = 20; kf <= 24; ++kf) EXPECT_FALSE(off.process(kf));
  EXPECT_EQ(map_.numSegments(), 2);  // the detector alone never bridges the loss
  params.loop.bridge_keyframes = 10;
  LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                std::make_shared<FixedDetector>(-1, 0));
  KeyFrameId merged_at = kNoId;
  for (KeyFrameId kf = 20; kf <= 24 && merged_at == kNoId; ++kf)
    if (lc.process(kf)) merged_at = kf;
  const LoopStats st = lc.stats();
  EXPECT_EQ(merged_at, 21) << st.candidates << " cand, geo " << st.rejected_geometry << " corr "
                           << st.rejected_correction << " noloop " << st.rejected_no_loop
                           << " incons " << st.rejected_inconsistent << " amb "
                           << st.rejected_ambiguous;
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_TRUE(st.loops[0].bridge);
  EXPECT_TRUE(st.loops[0].merged_segments);
  EXPECT_EQ(map_.numSegments(), 1);
  EXPECT_LT(rmsError(map_, kLap + 1), 0.5 * before);
}

TEST_F(LoopCloserTest, LoopBetweenSegmentsStillHasACorrectionBound) {
  // A 90 deg error is more than a prediction across a loss explains (30 + 30 deg).
  const SE3 jump(SO3::exp(Eigen::Vector3d(0, 0, 90.0 * kPi / 180.0)), Eigen::Vector3d::Zero());
  build(20, jump);
  LoopCloser lc = closer(0);
  EXPECT_FALSE(lc.process(last_));
  EXPECT_EQ(lc.stats().rejected_correction, 1);
  EXPECT_EQ(map_.numSegments(), 2);
}

// The true revisit (keyframe 0) and its look-alike 120 deg on (keyframe 12) both pass every
// check when the correction bound is wide (100% of the way, any rotation); they put the
// keyframe 3.5 m and 120 deg apart, so nothing says which one is true: neither is closed.
// Two candidates of the same place (keyframes 0 and 1) agree and the loop closes.
TEST_F(LoopCloserTest, CandidatesPuttingTheKeyframeInTwoPlacesAreAmbiguous) {
  build();
  SlamParams params;
  params.loop.max_correction_ratio = 1.0;
  params.loop.max_correction_deg = 180.0;
  LoopCloser lc(map_, params, ring_.K, std::vector<double>(8, 1.0),
                std::make_shared<ListDetector>(last_, std::vector<KeyFrameId>{12, 0}));
  const SE3 before = map_.keyFrame(last_)->T_cam_world;
  EXPECT_FALSE(lc.process(last_));
  LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 0);
  EXPECT_EQ(st.rejected_ambiguous, 2);
  ASSERT_EQ(st.ambiguous.size(), 2u);
  // The two would have moved the keyframe by ~0.5 m (the lap's drift) and ~3.5 m.
  const double c0 = st.ambiguous[0].correction_m, c1 = st.ambiguous[1].correction_m;
  EXPECT_GT(std::max(c0, c1), 3.0);
  EXPECT_LT(std::min(c0, c1), 1.0);
  EXPECT_LT((map_.keyFrame(last_)->T_cam_world.translation() - before.translation()).norm(), 1e-12);
  LoopCloser agree(map_, params, ring_.K, std::vector<double>(8, 1.0),
                   std::make_shared<ListDetector>(last_, std::vector<KeyFrameId>{0, 1}));
  EXPECT_TRUE(agree.process(last_));
  st = agree.stats();
  EXPECT_EQ(st.rejected_ambiguous, 0);
  ASSERT_EQ(st.loops.size(), 1u);
  EXPECT_EQ(st.loops[0].candidate, 0);
}

/// Candidates per keyframe.
class MapDetector : public LoopDetector {
 public:
  explicit MapDetector(std::map<KeyFrameId, std::vector<KeyFrameId>> c) : c_(std::move(c)) {}
  std::vector<KeyFrameId> detect(const Map&, KeyFrameId kf) override {
    auto it = c_.find(kf);
    return it == c_.end() ? std::vector<KeyFrameId>{} : it->second;
  }

 private:
  std::map<KeyFrameId, std::vector<KeyFrameId>> c_;
};

// Segment 1 (from keyframe 20, 40 deg off) comes back at keyframe 36 (keyframe 0's place) and
// keyframe 37 (keyframe 1's place, 0.35 m on). With merge confirmation the first merge waits;
// the second, asking for the same correction of the segment, closes it. A second candidate
// that is the look-alike 120 deg on (keyframe 13 for keyframe 37) asks for another correction
// and does not confirm it.
class MergeConfirmTest : public LoopCloserTest {
 protected:
  void buildWithOneMore() {
    const SE3 jump(SO3::exp(Eigen::Vector3d(0, 0, 40.0 * kPi / 180.0)), Eigen::Vector3d::Zero());
    build(20, jump);
    std::vector<PointId> lm_point(ring_.landmarks.size(), kNoId);
    const KeyFrame* prev = map_.keyFrame(last_);
    for (size_t f = 0; f < prev->points.size(); ++f)
      if (prev->points[f] != kNoId) {
        // Features of keyframe 36 are in landmark order of what it sees; find each landmark.
      }
    std::vector<PointId> none(ring_.landmarks.size(), kNoId);
    const KeyFrameId k37 = ring_.addKeyFrame(map_, kLap + 1, &none, false, jump);
    map_.keyFrame(k37)->segment = 1;
    map_.keyFrame(k37)->parent = last_;
  }
  LoopCloser closerFor(std::map<KeyFrameId, std::vector<KeyFrameId>> c, double confirm_m) {
    SlamParams params;
    params.loop.merge_confirm_m = confirm_m;
    params.loop.cooldown_keyframes = 0;
    params.loop.max_correction_ratio = 1.0;  // the look-alike passes the bound
    params.loop.max_correction_deg = 180.0;
    return LoopCloser(map_, params, ring_.K, std::vector<double>(8, 1.0),
                      std::make_shared<MapDetector>(std::move(c)));
  }
};

TEST_F(MergeConfirmTest, AMergeIsClosedOnceASecondCandidateConfirmsIt) {
  buildWithOneMore();
  LoopCloser lc = closerFor({{kLap, {0}}, {kLap + 1, {1}}}, 0.3);
  EXPECT_FALSE(lc.process(kLap));
  LoopStats st = lc.stats();
  EXPECT_EQ(st.rejected_unconfirmed, 1);
  EXPECT_EQ(map_.numSegments(), 2);
  EXPECT_TRUE(lc.process(kLap + 1));
  st = lc.stats();
  EXPECT_EQ(st.accepted, 1);
  EXPECT_EQ(st.segments_merged, 1);
  EXPECT_EQ(map_.numSegments(), 1);
  EXPECT_LT((map_.keyFrame(kLap + 1)->centre() - Ring::truePose(kLap + 1).translation()).norm(),
            0.05);
}

TEST_F(MergeConfirmTest, ALookAlikeDoesNotConfirmAMerge) {
  buildWithOneMore();
  LoopCloser lc = closerFor({{kLap, {0}}, {kLap + 1, {13}}}, 0.3);
  EXPECT_FALSE(lc.process(kLap));
  EXPECT_FALSE(lc.process(kLap + 1));
  const LoopStats st = lc.stats();
  EXPECT_EQ(st.accepted, 0);
  EXPECT_EQ(st.rejected_unconfirmed, 2);
  EXPECT_EQ(map_.numSegments(), 2);
  // Without confirmation the first merge closes at once.
  LoopCloser off = closerFor({{kLap, {0}}}, 0.0);
  EXPECT_TRUE(off.process(kLap));
}

TEST(LoopCloserParamsTest, InvalidParamsAreNamed) {
  LoopCloserParams p;
  EXPECT_TRUE(p.validate().empty());
  p.min_inliers = 3;
  EXPECT_NE(p.validate().find("min_inliers"), std::string::npos);
  SlamParams sp;
  sp.loop.max_correction_deg = 0;
  EXPECT_NE(sp.validate().find("max_correction_deg"), std::string::npos);
  p = LoopCloserParams{};
  p.min_path_to_separation = -1;
  EXPECT_NE(p.validate().find("min_path_to_separation"), std::string::npos);
  p = LoopCloserParams{};
  p.min_turn_deg = -1;
  EXPECT_NE(p.validate().find("min_turn_deg"), std::string::npos);
  p = LoopCloserParams{};
  p.ambiguity_m = -1;
  EXPECT_NE(p.validate().find("ambiguity_m"), std::string::npos);
  p = LoopCloserParams{};
  p.merge_confirm_m = -1;
  EXPECT_NE(p.validate().find("merge_confirm_m"), std::string::npos);
  p = LoopCloserParams{};
  p.confirm_keyframes = -1;
  EXPECT_NE(p.validate().find("confirm_keyframes"), std::string::npos);
  p = LoopCloserParams{};
  p.bridge_keyframes = -1;
  EXPECT_NE(p.validate().find("bridge_keyframes"), std::string::npos);
}

}  // namespace
}  // namespace wayfinder::slam
