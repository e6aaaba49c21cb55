#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/nav/guide_localization.h>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include "wf_paths.h"

using namespace wayfinder;
using namespace wayfinder::nav;

namespace {

const map::FloorPlan& office() {
  static const map::FloorPlan plan =
      map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json");
  return plan;
}

Eigen::Vector2d rot(double a, const Eigen::Vector2d& v) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

struct Walk {
  std::vector<PlanPose> truth;
  std::vector<TimeNs> t;
};

// Corridor of floor 3 (index 0): (5,5) -> (25,5) -> (25,11), 1 m/s, 10 Hz.
Walk corridorWalk() {
  const std::vector<Eigen::Vector2d> corners = {{5, 5}, {25, 5}, {25, 11}};
  Walk w;
  for (size_t i = 0; i + 1 < corners.size(); ++i) {
    const Eigen::Vector2d a = corners[i], b = corners[i + 1];
    const double len = (b - a).norm();
    for (double s = 0; s < len; s += 0.1) {
      PlanPose p;
      p.p = a + (b - a) * (s / len);
      p.yaw = std::atan2((b - a).y(), (b - a).x());
      w.truth.push_back(p);
      w.t.push_back(secondsToNs(0.1 * static_cast<double>(w.t.size())));
    }
  }
  return w;
}

struct Stats {
  double rmse_after = 0;  ///< once localized
  double first_err = 0;   ///< dead reckoning at the start
  std::optional<double> localized_after;
  int used = 0;
};

// SLAM poses: the walk in a frame rotated 30 deg and shifted, 3 % scale drift; signs read
// (with their body-frame position) whenever a numbered door's sign is 1-2.5 m away.
Stats run(bool init_at_start, const std::string& misread_first = {}) {
  const auto w = corridorWalk();
  GuideLocalizationParams gp;
  gp.initialize_at_start = init_at_start;
  GuideLocalization loc(office(), w.truth[0], gp);
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 0.01);
  const double th = 0.52;
  const Eigen::Vector2d sh(-3, 7);
  Stats st;
  double se = 0;
  int ne = 0;
  std::set<std::string> read;
  bool misread_done = misread_first.empty();
  for (size_t i = 0; i < w.truth.size(); ++i) {
    const PlanPose& g = w.truth[i];
    PlanPose s;
    s.p = rot(th, (g.p - w.truth[0].p) * 1.03) + sh + Eigen::Vector2d(n(rng), n(rng));
    s.yaw = g.yaw + th;
    const PlanPose out = loc.update(w.t[i], s);
    if (i == 0) st.first_err = (out.p - g.p).norm();
    if (i % 5 == 0) {
      for (const auto& d : office().floors()[0].doors) {
        if (d.sign_text.empty() || read.count(d.sign_text)) continue;
        const Eigen::Vector2d body = rot(-g.yaw, d.position - g.p);
        if (body.x() < 1.0 || body.norm() > 2.5) continue;
        read.insert(d.sign_text);
        if (!misread_done) {
          misread_done = true;
          loc.observeDoor(misread_first, body);
          continue;
        }
        st.used += loc.observeDoor(d.sign_text, body);
      }
    }
    if (loc.localized()) {
      se += (out.p - g.p).squaredNorm();
      ++ne;
    }
  }
  st.localized_after = loc.localizedAfterS();
  st.rmse_after = ne ? std::sqrt(se / ne) : 1e9;
  return st;
}

}  // namespace

TEST(GuideLocalization, PlanarFromSlamCameraConventions) {
  // A camera 2 m ahead (z) and 1 m right (x) of the first one, turned 90 deg to the left
  // (optical axis along -x).
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(-std::numbers::pi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const SE3 T(SO3(R), Eigen::Vector3d(1.0, 0.3, 2.0));
  const PlanPose p = planarFromSlam(T);
  EXPECT_NEAR(p.p.x(), 2.0, 1e-9);
  EXPECT_NEAR(p.p.y(), -1.0, 1e-9);
  EXPECT_NEAR(p.yaw, std::numbers::pi / 2, 1e-9);
  const Eigen::Vector2d b = bodyFromCamera({0.5, -0.2, 3.0});
  EXPECT_NEAR(b.x(), 3.0, 1e-12);
  EXPECT_NEAR(b.y(), -0.5, 1e-12);
}

TEST(GuideLocalization, DeadReckoningUntilDoorsThenFilter) {
  const Stats st = run(false);
  EXPECT_NEAR(st.first_err, 0.0, 1e-9);  // anchored at the start
  ASSERT_TRUE(st.localized_after.has_value());
  EXPECT_LT(*st.localized_after, 15.0);
  EXPECT_GE(st.used, 3);
  EXPECT_LT(st.rmse_after, 0.5);
}

TEST(GuideLocalization, InitializedAtStartIsLocalizedAtOnce) {
  const Stats st = run(true);
  ASSERT_TRUE(st.localized_after.has_value());
  EXPECT_EQ(*st.localized_after, 0.0);
  EXPECT_LT(st.rmse_after, 0.5);
}

TEST(GuideLocalization, MisreadFirstDoorIsOutvoted) {
  const Stats st = run(false, "309");
  ASSERT_TRUE(st.localized_after.has_value());
  EXPECT_LT(st.rmse_after, 0.6);
}

TEST(GuideLocalization, FarSignsAreIgnoredAndParamsValidated) {
  GuideLocalization loc(office(), PlanPose{});
  EXPECT_FALSE(loc.observeDoor("305", Eigen::Vector2d(6.0, 0.0)));
  EXPECT_FALSE(loc.observeDoor("9999"));
  GuideLocalizationParams bad;
  bad.max_door_range_m = 0;
  EXPECT_THROW(GuideLocalization(office(), PlanPose{}, bad), InputError);
}

TEST(GuideLocalization, FewSlamInliersWithDepthHandTheTranslationToTheStepCounter) {
  // SLAM tracks the corridor walk with its steps shrunk to a quarter (far points only):
  // below min_slam_depth_inliers the step counter's distance moves the filter; at or above
  // it SLAM's own translation is kept.
  const auto w = corridorWalk();
  auto walk = [&](int depth_inliers) {
    GuideLocalizationParams gp;
    gp.initialize_at_start = true;
    GuideLocalization loc(office(), w.truth[0], gp);
    PlanPose out;
    for (size_t i = 0; i < 100; ++i) {  // 10 m east
      PlanPose s;
      s.p = 0.25 * (w.truth[i].p - w.truth[0].p);
      MotionCues cues;
      cues.gyro_dyaw_rad = 0.0;
      cues.step_m = i > 0 ? 0.1 : 0.0;
      cues.slam_depth_inliers = depth_inliers;
      out = loc.update(w.t[i], s, true, cues);
    }
    return (out.p - w.truth[99].p).norm();
  };
  EXPECT_LT(walk(10), 0.5);
  EXPECT_GT(walk(40), 5.0);  // trusted: SLAM's quarter steps
  EXPECT_GT(walk(-1), 5.0);  // unknown: trusted
  GuideLocalizationParams bad;
  bad.min_slam_depth_inliers = -1;
  EXPECT_THROW(GuideLocalization(office(), PlanPose{}, bad), InputError);
}

TEST(GuideLocalization, AStepCounterContradictingSlamTakesOverTheTranslation) {
  // The user stands for 2 s, then walks 5 m east at 1 m/s; SLAM, following people walking
  // past, reports 0.14 m per frame while they stand (with plenty of points with depth) and
  // the true steps afterwards. With the check the standing frames move by the counter's zero;
  // without it, the estimate runs 2.8 m ahead.
  const auto w = corridorWalk();
  auto walk = [&](double tolerance_m) {
    GuideLocalizationParams gp;
    gp.initialize_at_start = true;
    gp.slam_step_tolerance_m = tolerance_m;
    GuideLocalization loc(office(), w.truth[0], gp);
    PlanPose out, s;
    for (size_t i = 0; i < 70; ++i) {
      const bool standing = i <= 20;
      const size_t k = standing ? 0 : i - 20;  // truth index: walking from frame 21 on
      if (i > 0) s.p += standing ? Eigen::Vector2d(0.14, 0.0) : w.truth[k].p - w.truth[k - 1].p;
      MotionCues cues;
      cues.gyro_dyaw_rad = 0.0;
      cues.step_m = standing ? 0.0 : 0.1;
      cues.slam_depth_inliers = 120;
      out = loc.update(w.t[i], s, true, cues);
    }
    return std::pair((out.p - w.truth[49].p).norm(), loc.stepDisagreements());
  };
  const auto [checked, disagreements] = walk(0.05);
  EXPECT_LT(checked, 0.3);
  EXPECT_EQ(disagreements, 20);  // the standing frames after the first, none walking
  const auto [unchecked, none] = walk(-1.0);
  EXPECT_GT(unchecked, 2.0);
  EXPECT_EQ(none, 0);
  GuideLocalizationParams bad;
  bad.slam_step_tolerance_frac = -0.1;
  EXPECT_THROW(GuideLocalization(office(), PlanPose{}, bad), InputError);
}

TEST(SignInBody, MedianValidDepthAtTheBoxCentre) {
  PinholeCamera cam;
  cam.distortion = {};
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(0));
  const cv::Rect box(400, 200, 41, 21);  // centre (420.5, 210.5): right of the axis
  depth(box).setTo(2.0f);
  depth(cv::Rect(400, 200, 41, 5)).setTo(9.0f);  // a minority farther away
  depth(cv::Rect(400, 205, 10, 3)).setTo(std::numeric_limits<float>::quiet_NaN());
  const auto body = signInBody(depth, box, cam);
  ASSERT_TRUE(body.has_value());
  EXPECT_NEAR(body->x(), 2.0, 1e-9);                               // forward = depth
  EXPECT_NEAR(body->y(), -(420.5 - cam.cx) / cam.fx * 2.0, 1e-9);  // right of the axis: y < 0
  EXPECT_LT(body->y(), 0.0);
  // No valid depth in the box (and a box partly outside the image): no position.
  EXPECT_FALSE(signInBody(depth, cv::Rect(600, 400, 80, 120), cam).has_value());
}

TEST(WallPointsFromDepth, KeepsWallsDropsFloorAndCeiling) {
  PinholeCamera cam;
  cam.distortion = {};
  // A camera 1.6 m above a flat floor, level (pitch 0), facing a wall 3 m ahead: the lower
  // image rows see the floor (dropped), the rows near the horizon see the wall (kept).
  const double h = 1.6;
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(0));
  for (int v = 0; v < depth.rows; ++v) {
    const double ray_down = (v - cam.cy) / cam.fy;  // y / z of the ray
    for (int u = 0; u < depth.cols; ++u) {
      double z = 3.0;                                                  // the wall
      if (ray_down > 0 && h / ray_down < 3.0) z = h / ray_down;        // the floor, nearer
      if (ray_down < 0 && -1.4 / ray_down < 3.0) z = -1.4 / ray_down;  // a 3 m ceiling
      depth.at<float>(v, u) = static_cast<float>(z);
    }
  }
  const auto pts = wallPointsFromDepth(depth, cam, h, 0.0, 0.3, 2.0, 4.5, 16, 1000);
  ASSERT_GT(pts.size(), 100u);
  for (const auto& p : pts) EXPECT_NEAR(p.x(), 3.0, 1e-6);
  // Heights kept: 0.3-2.0 m above the floor, i.e. rays from 1.3 m down to 0.4 m up at 3 m.
  const auto few = wallPointsFromDepth(depth, cam, h, 0.0, 0.3, 2.0, 4.5, 16, 20);
  EXPECT_EQ(few.size(), 20u);
  // Pitched down 0.2 rad with the same image: points are turned, not just copied.
  const auto pitched = wallPointsFromDepth(depth, cam, h, -0.2, 0.3, 2.0, 4.5, 16, 1000);
  EXPECT_NE(pitched.size(), pts.size());
  EXPECT_THROW(wallPointsFromDepth(cv::Mat(4, 4, CV_16U), cam, h, 0, 0.3, 2, 4.5, 1, 10),
               InputError);
}
