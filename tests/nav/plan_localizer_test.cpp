#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <wayfinder/core/error.h>
#include <wayfinder/nav/plan_localizer.h>
#include <wayfinder/nav/wording.h>
#include "wf_paths.h"

using namespace wayfinder;
using namespace wayfinder::nav;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

const map::FloorPlan& office() {
  static const map::FloorPlan plan =
      map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json");
  return plan;
}

Eigen::Vector2d rot(double a, const Eigen::Vector2d& v) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

// Ground truth: the corridor loop of floor 3 (index 0), 1 m/s, 10 Hz, then a second lap.
std::vector<PlanPose> loopWalk() {
  const std::vector<Eigen::Vector2d> corners = {{5, 5}, {25, 5}, {25, 11}, {5, 11}, {5, 5}};
  std::vector<PlanPose> out;
  for (int lap = 0; lap < 2; ++lap) {
    for (size_t i = 0; i + 1 < corners.size(); ++i) {
      const Eigen::Vector2d a = corners[i], b = corners[i + 1];
      const double len = (b - a).norm();
      const double yaw = std::atan2((b - a).y(), (b - a).x());
      for (double s = 0; s < len; s += 0.1) {
        PlanPose p;
        p.p = a + (b - a) * (s / len);
        p.yaw = yaw;
        out.push_back(p);
      }
    }
  }
  return out;
}

struct Result {
  double rmse = 0, max_err = 0, final_err = 0;
  double odo_rmse = 0;  ///< SLAM poses through the bootstrap transform alone (baseline)
  int inconsistent = 0;
  int bootstrap_step = -1, doors_read = 0;
  bool localized = false;
};

// Runs the filter on a noisy SLAM version of the walk, with door readings near signs,
// one of them misread as `misread` (a number that exists elsewhere on the floor).
Result run(const std::string& misread, uint32_t noise_seed, int misread_at = 4) {
  const auto truth = loopWalk();
  std::mt19937 rng(noise_seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  // The SLAM frame is rotated and shifted from the plan, and drifts (2 % scale, noise).
  const double theta = 40 * kDeg;
  const Eigen::Vector2d shift(2.0, -3.0);
  PlanPose slam;
  slam.p = rot(theta, truth[0].p) + shift;
  slam.yaw = truth[0].yaw + theta;
  PlanLocalizerParams params;
  params.seed = noise_seed;
  PlanLocalizer pf(office(), 0, params);
  const auto& doors = office().floors()[0].doors;
  std::vector<int> last_read(doors.size(), -100000);
  Result r;
  double se = 0, se_odo = 0;
  int n = 0;
  for (size_t k = 0; k < truth.size(); ++k) {
    if (k > 0) {
      const Eigen::Vector2d d_body = rot(-truth[k - 1].yaw, truth[k].p - truth[k - 1].p);
      const double dyaw = wrapAngle(truth[k].yaw - truth[k - 1].yaw);
      const Eigen::Vector2d noisy = d_body * 1.02 + Eigen::Vector2d(n01(rng), n01(rng)) * 0.01;
      slam.p += rot(slam.yaw, noisy);
      slam.yaw = wrapAngle(slam.yaw + dyaw + n01(rng) * 0.3 * kDeg);
    }
    pf.update(secondsToNs(k * 0.1), slam);
    // Door signs within 2.5 m ahead or beside, read once per pass (every 10 s at most).
    for (size_t i = 0; i < doors.size(); ++i) {
      if (doors[i].sign_text.empty()) continue;
      const Eigen::Vector2d rel = rot(-truth[k].yaw, doors[i].position - truth[k].p);
      if (rel.norm() > 2.5 || rel.x() < 0.3 || static_cast<int>(k) - last_read[i] < 100) continue;
      last_read[i] = static_cast<int>(k);
      std::string number = doors[i].sign_text;
      if (++r.doors_read == misread_at) number = misread;
      pf.observeDoor(number, rel + Eigen::Vector2d(n01(rng), n01(rng)) * 0.1);
    }
    // Corridor wall direction from depth, once a second.
    if (k % 10 == 5) pf.observeWallDirection(-truth[k].yaw + n01(rng) * 1.0 * kDeg);
    if (pf.localized() && r.bootstrap_step < 0) r.bootstrap_step = static_cast<int>(k);
    if (pf.localized()) {
      const double e = (pf.estimate().p - truth[k].p).norm();
      if (static_cast<int>(k) > r.bootstrap_step + 50) {  // 5 s after the preliminary stage
        se += e * e;
        se_odo += (pf.slamToPlan().apply(slam).p - truth[k].p).squaredNorm();
        ++n;
        r.max_err = std::max(r.max_err, e);
      }
      r.final_err = e;
    }
  }
  r.localized = pf.localized();
  r.rmse = n ? std::sqrt(se / n) : 1e9;
  r.odo_rmse = n ? std::sqrt(se_odo / n) : 1e9;
  r.inconsistent = pf.inconsistentDoorCount();
  return r;
}

}  // namespace

TEST(PlanLocalizer, BootstrapsFromTwoDoorsAndTracksTheLoopDespiteAMisread) {
  const Result r = run("309", 3);
  std::printf(
      "plan localizer: %d doors read (one misread, %d inconsistent), localized at step "
      "%d, RMSE %.3f m, max %.3f m, final %.3f m; odometry + bootstrap alone %.3f m\n",
      r.doors_read, r.inconsistent, r.bootstrap_step, r.rmse, r.max_err, r.final_err, r.odo_rmse);
  ASSERT_TRUE(r.localized);
  EXPECT_GE(r.bootstrap_step, 0);
  EXPECT_LT(r.bootstrap_step, 100);  // two doors within the first 10 m
  EXPECT_LE(r.rmse, 0.5);
  EXPECT_LE(r.final_err, 0.5);
}

TEST(PlanLocalizer, SeveralNoiseSeedsStayWithinHalfAMetre) {
  int ok = 0;
  for (uint32_t seed : {11u, 12u, 13u, 14u, 15u}) {
    const Result r = run("307", seed);
    std::printf("seed %u: RMSE %.3f m, max %.3f m; odometry + bootstrap alone %.3f m\n", seed,
                r.rmse, r.max_err, r.odo_rmse);
    ok += r.localized && r.rmse <= 0.5;
  }
  EXPECT_EQ(ok, 5);
}

TEST(PlanLocalizer, MisreadInThePreliminaryStageIsOutvoted) {
  // The very first door is misread as 309 (across the floor): the pair distances disagree
  // with the plan, so the transform waits for a consistent pair.
  const Result r = run("309", 5, 1);
  std::printf("misread first door: localized at step %d, RMSE %.3f m\n", r.bootstrap_step, r.rmse);
  ASSERT_TRUE(r.localized);
  EXPECT_LE(r.rmse, 0.5);
}

TEST(PlanLocalizer, UnknownNumberIsIgnored) {
  PlanLocalizer pf(office(), 0);
  EXPECT_FALSE(pf.observeDoor("999"));
  EXPECT_FALSE(pf.localized());
  EXPECT_THROW(PlanLocalizer(office(), 7), InputError);
}

TEST(PlanLocalizer, WallDirectionCorrectsHeading) {
  PlanLocalizerParams params;
  params.init_yaw_sigma_deg = 6.0;
  PlanLocalizer pf(office(), 0, params);
  PlanPose start;
  start.p = {15, 5};
  start.yaw = 8 * kDeg;  // the true heading is 0 (east, along the south corridor)
  pf.initialize(start);
  EXPECT_NEAR(pf.estimate().yaw, 8 * kDeg, 2 * kDeg);
  // The corridor walls are seen along the body x axis (the user faces along them).
  for (int i = 0; i < 5; ++i) pf.observeWallDirection(0.0);
  EXPECT_NEAR(pf.estimate().yaw, 0.0, 2.5 * kDeg) << pf.estimate().yaw / kDeg;
}

TEST(PlanLocalizer, CornerCorrectsPosition) {
  PlanLocalizerParams params;
  params.init_sigma_m = 0.8;
  PlanLocalizer pf(office(), 0, params);
  PlanPose start;
  start.p = {24.5, 5.3};  // truth (25, 5), facing east toward the south-east corner (26, 4)
  pf.initialize(start);
  for (int i = 0; i < 3; ++i) pf.observeCorner({1.0, -1.0});
  EXPECT_LT((pf.estimate().p - Eigen::Vector2d(25, 5)).norm(), 0.35) << pf.estimate().p.transpose();
}

namespace {

// What a depth camera's horizontal slice sees from `pose`: the nearest wall or obstacle
// outline along rays over a 60 deg field of view, as body-frame points (range <= 4.5 m).
std::vector<Eigen::Vector2d> castScan(const map::FloorPlan& plan, int floor, const PlanPose& pose) {
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segs;
  for (const auto& s : plan.wallSegments(floor)) segs.emplace_back(s.a, s.b);
  for (const auto& o : plan.floors()[floor].obstacles)
    for (size_t k = 0; k < o.footprint.size(); ++k)
      segs.emplace_back(o.footprint[k], o.footprint[(k + 1) % o.footprint.size()]);
  std::vector<Eigen::Vector2d> out;
  for (int i = 0; i < 40; ++i) {
    const double a = (-30.0 + 60.0 * i / 39.0) * kDeg;
    const Eigen::Vector2d d(std::cos(pose.yaw + a), std::sin(pose.yaw + a));
    double best = 4.5;
    for (const auto& [p, q] : segs) {
      const Eigen::Vector2d e = q - p;
      const double den = d.x() * e.y() - d.y() * e.x();
      if (std::abs(den) < 1e-12) continue;
      const Eigen::Vector2d w = p - pose.p;
      const double t = (w.x() * e.y() - w.y() * e.x()) / den;
      const double u = (w.x() * d.y() - w.y() * d.x()) / den;
      if (t > 0.05 && u >= 0 && u <= 1) best = std::min(best, t);
    }
    if (best < 4.5) out.push_back(rot(-pose.yaw, best * d));
  }
  return out;
}

}  // namespace

TEST(PlanLocalizer, ScanDistanceFieldMeasuresToTheNearestWall) {
  PlanLocalizer pf(office(), 0);
  // South corridor of floor 3: y from 4 to 6 at x = 15 (walls at y = 4 and y = 6).
  for (const auto& s : office().wallSegments(0)) {
    const Eigen::Vector2d m = 0.5 * (s.a + s.b);
    EXPECT_LT(pf.scanFieldDistance(m), 0.05);  // on a wall
  }
  const Eigen::Vector2d q(15.0, 5.0);
  EXPECT_NEAR(pf.scanFieldDistance(q), std::min(1.0, office().distanceToWall(0, q)), 0.05);
  EXPECT_DOUBLE_EQ(pf.scanFieldDistance({-100.0, -100.0}), 1.0);  // outside: clamped
}

TEST(PlanLocalizer, WallScanCorrectsHeadingAndTheOffsetAcrossTheCorridor) {
  PlanLocalizerParams params;
  params.init_sigma_m = 0.4;
  params.init_yaw_sigma_deg = 8.0;
  PlanLocalizer pf(office(), 0, params);
  PlanPose truth;
  truth.p = {12.0, 5.0};
  truth.yaw = 0.0;  // east along the south corridor, toward its east end
  PlanPose start = truth;
  start.p += Eigen::Vector2d(0.0, 0.35);
  start.yaw = 7 * kDeg;
  pf.initialize(start);
  PlanPose odo;  // odometry: the true motion, 0.1 m per step
  pf.update(0, odo);
  for (int k = 1; k <= 30; ++k) {
    truth.p.x() += 0.1;
    odo.p.x() += 0.1;
    pf.update(secondsToNs(0.1 * k), odo);
    pf.observeScan(castScan(office(), 0, truth));
  }
  const PlanPose e = pf.estimate();
  EXPECT_LT(std::abs(e.p.y() - truth.p.y()), 0.12) << e.p.transpose();
  EXPECT_LT(std::abs(wrapAngle(e.yaw - truth.yaw)), 2.5 * kDeg) << e.yaw / kDeg;
  // Without the scan the error stays: the filter only spreads.
  PlanLocalizer blind(office(), 0, params);
  blind.initialize(start);
  EXPECT_GT(std::abs(blind.estimate().p.y() - 5.0), 0.25);
}

TEST(PlanLocalizer, ScanParamsAreChecked) {
  PlanLocalizerParams bad;
  bad.scan_sigma_m = 0;
  EXPECT_THROW(PlanLocalizer(office(), 0, bad), InputError);
  bad = {};
  bad.lost_noise_scale = 0.5;
  EXPECT_THROW(PlanLocalizer(office(), 0, bad), InputError);
}

TEST(PlanLocalizer, GyroCarriesTheTurnWhileSlamOnlyPredicts) {
  // SLAM lost in a turn repeats its last pose (no turn); the gyro's increments turn the
  // particles instead. Tracked frames keep SLAM's increment (fused with the gyro's).
  PlanLocalizer pf(office(), 0);
  PlanPose start;
  start.p = {15, 5};
  pf.initialize(start);
  const PlanPose held;  // the SLAM pose, unchanged while lost
  pf.update(0, held);
  for (int k = 1; k <= 10; ++k) pf.update(secondsToNs(0.1 * k), held, 0.1, true);
  EXPECT_NEAR(pf.estimate().yaw, 1.0, 3 * kDeg);
  PlanLocalizer blind(office(), 0);
  blind.initialize(start);
  blind.update(0, held);
  for (int k = 1; k <= 10; ++k) blind.update(secondsToNs(0.1 * k), held, std::nullopt, true);
  EXPECT_NEAR(blind.estimate().yaw, 0.0, 3 * kDeg);
}

TEST(PlanLocalizer, StepsCarryThePositionWhereSlamHasNoTranslation) {
  // East along the south corridor at 0.1 m per frame for 5 m. SLAM's steps shrink to a fifth
  // (tracked on far points only) or stop (lost, the pose held); a step counter's distance
  // carries the filter on those frames, and is not used while SLAM's translation is trusted.
  PlanPose start;
  start.p = {8, 5};
  const int n = 50;
  auto walk = [&](double slam_share, bool lost, std::optional<double> step, bool trusted) {
    PlanLocalizer pf(office(), 0);
    pf.initialize(start);
    for (int k = 0; k <= n; ++k) {
      PlanPose slam;
      slam.p = {(lost ? 0.0 : slam_share) * 0.1 * k, 0};
      pf.update(secondsToNs(0.1 * k), slam, 0.0, lost, k > 0 ? step : std::nullopt, trusted);
    }
    return pf.estimate().p.x() - start.p.x();
  };
  EXPECT_NEAR(walk(0.2, false, 0.1, false), 5.0, 0.4);           // shrunk steps: the counter's
  EXPECT_NEAR(walk(0.2, false, std::nullopt, false), 1.0, 0.3);  // no counter: SLAM's
  EXPECT_NEAR(walk(0.0, true, 0.1, true), 5.0, 0.4);             // lost: the counter's
  EXPECT_NEAR(walk(1.0, false, 0.05, true), 5.0, 0.3);           // trusted SLAM: the counter unused
  PlanLocalizerParams bad;
  bad.step_noise_frac = -0.1;
  EXPECT_THROW(PlanLocalizer(office(), 0, bad), InputError);
}

TEST(PlanLocalizer, WithoutSlamTranslationTheGyroAloneTurns) {
  // Tracked on far points only, SLAM takes part of the forward motion for a turn (here 2 deg
  // per frame); the gyro (no turn) decides on those frames, and is fused on trusted ones.
  PlanPose start;
  start.p = {8, 5};
  auto walk = [&](bool trusted) {
    PlanLocalizer pf(office(), 0);
    pf.initialize(start);
    for (int k = 0; k <= 20; ++k) {
      PlanPose slam;
      slam.yaw = 2 * kDeg * k;
      pf.update(secondsToNs(0.1 * k), slam, 0.0, false, 0.05, trusted);
    }
    return pf.estimate().yaw;
  };
  EXPECT_NEAR(walk(false), 0.0, 3 * kDeg);
  EXPECT_GT(walk(true), 10 * kDeg);  // fused: SLAM's turn counts for much of it
}

TEST(PlanLocalizer, ParticlesCarryingTheGyroBiasKeepTheHeadingOnALongWalk) {
  // East along the south corridor for 18 s; the heading comes from a gyro with a 0.5 deg/s
  // bias (SLAM's translation untrusted: the step counter moves, the gyro turns), the walls seen
  // in depth correct it. Per-frame gyro noise cannot absorb a bias (9 deg by the end); with
  // the bias as part of each particle the scan picks it.
  auto walk = [&](double bias_sigma_deg_s) {
    PlanLocalizerParams params;
    params.imu_yaw_sigma_deg = 0.05;
    params.imu_bias_sigma_deg_s = bias_sigma_deg_s;
    PlanLocalizer pf(office(), 0, params);
    PlanPose truth;
    truth.p = {6.0, 5.0};
    pf.initialize(truth);
    const PlanPose slam;  // no trusted SLAM motion
    double sum = 0;
    for (int k = 0; k <= 180; ++k) {
      if (k > 0) truth.p.x() += 0.1;
      pf.update(secondsToNs(0.1 * k), slam, k > 0 ? 0.5 * kDeg * 0.1 : 0.0, false, 0.1, false);
      pf.observeScan(castScan(office(), 0, truth));
      if (k > 90) sum += std::abs(wrapAngle(pf.estimate().yaw)) / 90;
    }
    return std::pair(sum, pf.gyroBias());
  };
  const auto [with_bias, bias] = walk(0.3);
  const auto [without, none] = walk(0.0);
  std::printf(
      "mean heading error over the last 9 s: %.2f deg with the bias state (bias %.3f "
      "deg/s), %.2f deg without\n",
      with_bias / kDeg, bias / kDeg, without / kDeg);
  EXPECT_LT(with_bias, 0.6 * without);
  EXPECT_GT(without, 1.5 * kDeg);  // the bias turns a filter without it
  EXPECT_NEAR(bias, 0.5 * kDeg, 0.25 * kDeg);
  EXPECT_EQ(none, 0.0);
  PlanLocalizerParams bad;
  bad.imu_bias_sigma_deg_s = -1;
  EXPECT_THROW(PlanLocalizer(office(), 0, bad), InputError);
}
