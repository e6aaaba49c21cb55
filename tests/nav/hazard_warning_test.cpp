#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <wayfinder/core/error.h>
#include <wayfinder/nav/hazard_warning.h>

namespace wayfinder::nav {
namespace {

constexpr TimeNs kFrame = 33'333'333;  // 30 fps

Hazard obstacleAt(double bearing_deg, double distance_m, HazardKind kind = HazardKind::kObstacle) {
  Hazard h;
  h.kind = kind;
  h.bearing_deg = bearing_deg;
  h.distance_m = distance_m;
  const double b = bearing_deg * M_PI / 180.0;
  h.points.emplace_back(distance_m * std::sin(b), distance_m * std::cos(b));
  return h;
}

TEST(HazardWarning, ClockPositionsAndPhrases) {
  EXPECT_EQ(clockPosition(0), 12);
  EXPECT_EQ(clockPosition(14), 12);
  EXPECT_EQ(clockPosition(30), 1);
  EXPECT_EQ(clockPosition(90), 3);
  EXPECT_EQ(clockPosition(-90), 9);
  EXPECT_EQ(clockPosition(-35), 11);
  EXPECT_EQ(clockPosition(180), 6);
  EXPECT_EQ(directionPhrase(3), "ahead");
  EXPECT_EQ(directionPhrase(18), "ahead, slightly right");
  EXPECT_EQ(directionPhrase(-50), "on your left");
  EXPECT_EQ(distancePhrase(1.45), "1.5 metres");
  EXPECT_EQ(distancePhrase(2.1), "2 metres");
  EXPECT_EQ(distancePhrase(0.9), "1 metre");
  EXPECT_EQ(distancePhrase(4.4), "4 metres");
}

TEST(HazardWarning, TextsOfTheIssue) {
  HazardWarner w;
  EXPECT_EQ(w.describe(0, obstacleAt(2, 1.5)).text, "Obstacle ahead, 1.5 metres");
  EXPECT_EQ(w.describe(0, obstacleAt(15, 2.0, HazardKind::kPerson)).text,
            "Person ahead, slightly right, 2 metres");
  EXPECT_EQ(w.describe(0, obstacleAt(0, 2.0, HazardKind::kStepDown)).text,
            "Step down ahead, 2 metres");
  Hazard p = obstacleAt(-45, 2.5, HazardKind::kPerson);
  p.velocity = Eigen::Vector2d(0.7, -0.7);  // walking towards the user from the left
  const HazardWarning pw = w.describe(0, p);
  EXPECT_TRUE(pw.approaching);
  EXPECT_EQ(pw.text, "Person approaching from the left, 2.5 metres");
  EXPECT_EQ(pw.clock, 11);
}

TEST(HazardWarning, SilentWhenClearOrOffThePath) {
  HazardWarner w;
  for (int i = 0; i < 100; ++i) {
    EXPECT_TRUE(w.update(i * kFrame, {}).empty());
    // 2 m to the side of the path, 3 m ahead: not on the walking path.
    EXPECT_TRUE(w.update(i * kFrame, {obstacleAt(35, 3.6)}).empty());
    EXPECT_TRUE(w.update(i * kFrame, {obstacleAt(0, 5.0)}).empty());  // too far yet
  }
}

TEST(HazardWarning, ConfirmedThenRateLimited) {
  HazardWarner w;
  // A static obstacle 2 m ahead, seen on every frame for 10 s: said once, after 2 frames.
  int said = 0, first_frame = -1;
  for (int i = 0; i < 300; ++i) {
    const auto out = w.update(i * kFrame, {obstacleAt(0, 2.0)});
    if (!out.empty() && first_frame < 0) first_frame = i;
    said += static_cast<int>(out.size());
  }
  EXPECT_EQ(said, 1);
  EXPECT_EQ(first_frame, 1);
  // A single-frame flicker is never said.
  HazardWarner w2;
  EXPECT_TRUE(w2.update(0, {obstacleAt(0, 2.0)}).empty());
  for (int i = 1; i < 30; ++i) EXPECT_TRUE(w2.update(i * kFrame, {}).empty());
}

TEST(HazardWarning, RepeatsAsTheUserClosesIn) {
  HazardWarner w;
  std::vector<double> said_at;
  for (int i = 0; i < 75; ++i) {  // walking at 1 m/s from 3 m to 0.5 m
    const double d = 3.0 - i / 30.0;
    for (const auto& out : w.update(i * kFrame, {obstacleAt(0, d)}))
      said_at.push_back(out.distance_m);
  }
  ASSERT_GE(said_at.size(), 3u);
  EXPECT_LE(said_at.size(), 4u);
  EXPECT_GT(said_at.front(), 2.8);
  for (size_t k = 1; k < said_at.size(); ++k) EXPECT_LE(said_at[k], said_at[k - 1] - 0.99);
}

TEST(HazardWarning, MostUrgentFirstAndOneAtATime) {
  HazardWarningParams p;
  p.max_per_frame = 2;
  p.min_gap_s = 0;
  HazardWarner w(p);
  const std::vector<Hazard> hs{obstacleAt(0, 2.8), obstacleAt(-5, 1.2, HazardKind::kStepDown)};
  w.update(0, hs);
  const auto out = w.update(kFrame, hs);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].kind, HazardKind::kStepDown);
  EXPECT_GT(out[0].urgency, out[1].urgency);
  // With the default one per frame and a 1 s gap, the second waits.
  HazardWarner w1;
  w1.update(0, hs);
  EXPECT_EQ(w1.update(kFrame, hs).size(), 1u);
  int later = 0;
  for (int i = 2; i < 60; ++i) {
    const auto o = w1.update(i * kFrame, hs);
    if (!o.empty()) {
      EXPECT_GE(i * kFrame - kFrame, 1'000'000'000 - kFrame);
      EXPECT_EQ(o[0].kind, HazardKind::kObstacle);
      ++later;
    }
  }
  EXPECT_EQ(later, 1);
}

// The near edge of a straight wall from a to b as the polar map gives it: one point per
// degree of bearing, at the nearest wall point along that bearing.
Hazard wallFrom(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  Hazard h;
  h.kind = HazardKind::kObstacle;
  h.distance_m = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= 400; ++k) {
    const Eigen::Vector2d q = a + (b - a) * (k / 400.0);
    const double bearing = std::atan2(q.x(), q.y()) * 180 / M_PI;
    if (!h.points.empty()) {
      const Eigen::Vector2d& l = h.points.back();
      if (std::abs(std::atan2(l.x(), l.y()) * 180 / M_PI - bearing) < 1.0) continue;
    }
    h.points.push_back(q);
    if (q.norm() < h.distance_m) h.distance_m = q.norm(), h.bearing_deg = bearing;
  }
  return h;
}

Eigen::Vector2d rotated(const Eigen::Vector2d& q, double deg) {
  const double r = deg * M_PI / 180;
  return {std::cos(r) * q.x() - std::sin(r) * q.y(), std::sin(r) * q.x() + std::cos(r) * q.y()};
}

TEST(HazardWarning, WallAlongsideThePathIsNotWarned) {
  HazardWarner w;
  // A wall 0.6 m to the right, seen from 1 to 7 m ahead, with the head turned 0..20 deg
  // towards it: the straight edge crosses the forward corridor, yet the user walks past it.
  for (double turn : {0.0, -10.0, -20.0}) {
    const Hazard wall = wallFrom(rotated({0.6, 1.0}, turn), rotated({0.6, 7.0}, turn));
    ASSERT_GE(wall.points.size(), 10u);
    EXPECT_LT(w.urgency(wall), 0.0) << "turn " << turn;
    EXPECT_TRUE(w.pointsOffWalls(wall).empty());
  }
  // The same wall 0.3 m away (the body would brush it) is warned, as is a wall across the path
  // and one met at 45 deg.
  EXPECT_GE(w.urgency(wallFrom({0.3, 1.0}, {0.3, 7.0})), 0.0);
  EXPECT_GE(w.urgency(wallFrom({-3.0, 2.0}, {3.0, 2.0})), 0.0);
  EXPECT_GE(w.urgency(wallFrom({2.5, 0.5}, {-0.5, 3.5})), 0.0);
  // A sofa 1.8 m long, 0.45 m aside, is too close to the body to be walked past: warned.
  EXPECT_GE(w.urgency(wallFrom({0.45, 1.5}, {0.45, 3.3})), 0.0);
  // A corner: the wall alongside plus the end wall across the path 3 m ahead. The warning
  // speaks of the end wall, ahead, not of the side wall's nearest point.
  Hazard corner = wallFrom({0.7, 0.3}, {0.7, 2.9});
  const Hazard end = wallFrom({0.7, 2.9}, {-1.2, 2.9});
  corner.points.insert(corner.points.end(), end.points.begin(), end.points.end());
  EXPECT_LT(corner.distance_m, 1.1);
  std::vector<HazardWarning> said;
  for (int i = 0; i < 10; ++i)
    for (auto& o : w.update(i * kFrame, {corner})) said.push_back(o);
  ASSERT_EQ(said.size(), 1u);
  EXPECT_GT(said[0].distance_m, 2.8);
  EXPECT_LT(std::abs(said[0].bearing_deg), 25.0);
}

TEST(HazardWarning, CorridorFollowsTheWalkingDirection) {
  // The camera looks 20 deg left of where the user walks: a box 0.2 m right of the path,
  // 2.5 m ahead, is at a camera bearing of ~25 deg, outside the corridor along the camera's
  // axis, but on the path along the walking direction.
  const Eigen::Vector2d box_walk(0.2, 2.5);
  const Eigen::Vector2d q = rotated(box_walk, -20.0);  // walking frame -> camera floor frame
  const Hazard box = obstacleAt(std::atan2(q.x(), q.y()) * 180 / M_PI, q.norm());
  HazardWarner w;
  EXPECT_LT(w.urgency(box, 0.0), 0.0);
  EXPECT_GT(w.urgency(box, 20.0), 0.0);
  // ... and a wall alongside the walking direction, seen 20 deg off the camera's axis.
  const Hazard wall = wallFrom(rotated({0.6, 1.0}, -20.0), rotated({0.6, 7.0}, -20.0));
  EXPECT_LT(w.urgency(wall, 20.0), 0.0);
  // Walking 35 deg right of that wall's direction: it is met ahead, and warned.
  EXPECT_GT(w.urgency(wall, 55.0), 0.0);
}

TEST(HazardWarning, AHazardBehindOneAlreadySaidIsSaidToo) {
  HazardWarner w;
  int said = 0;
  // The sofa, 1.2 m ahead, said; then it is passed and a pillar 1.8 m beyond it takes its
  // place in the map, within the same-hazard gates: the pillar is new, and said.
  for (int i = 0; i < 40; ++i)
    said += static_cast<int>(w.update(i * kFrame, {obstacleAt(0, 1.2)}).size());
  EXPECT_EQ(said, 1);
  double pillar_at = 0;
  for (int i = 40; i < 80; ++i)
    for (const auto& o : w.update(i * kFrame, {obstacleAt(5, 2.0 - 0.01 * (i - 40))}))
      pillar_at = o.distance_m;
  EXPECT_GT(pillar_at, 1.5);
}

TEST(HazardWarning, RejectsBadParams) {
  HazardWarningParams p;
  p.confirm_frames = 5;
  p.confirm_window = 3;
  EXPECT_THROW(HazardWarner{p}, InputError);
}

}  // namespace
}  // namespace wayfinder::nav
