// Walk variations for view-based route localization (issue 10): zig-zag across the route,
// and speed changes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <wayfinder/sim/camera_path.h>

namespace ws = wayfinder::sim;
using wayfinder::map::Vec2;

namespace {

// Camera heading (rad, CCW from +x) of a pose: the optical axis projected on the floor.
double yawOf(const wayfinder::SE3& T) {
  const Eigen::Vector3d z = T.rotationMatrix().col(2);
  return std::atan2(z.y(), z.x());
}

}  // namespace

TEST(SimWalk, ZigZagWeavesAcrossTheRouteAndFacesAlongTheWeave) {
  ws::WalkParams p;
  p.head_turn_rad = 0;
  p.sway_m = 0;
  p.zigzag_m = 0.5;
  p.zigzag_period_m = 8.0;
  const auto path = ws::makeWalkPath({Vec2(0, 0), Vec2(40, 0)}, 0.0, p, 3);
  double y_min = 1e9, y_max = -1e9, yaw_max = 0;
  for (double t = 0; t < path->duration(); t += 0.05) {
    const wayfinder::SE3 T = path->pose(t);
    const double x = T.translation().x();
    if (x < 4 || x > 36) continue;  // faded in and out over 2 m (plus corner smoothing)
    y_min = std::min(y_min, T.translation().y());
    y_max = std::max(y_max, T.translation().y());
    yaw_max = std::max(yaw_max, std::abs(yawOf(T)));
  }
  EXPECT_NEAR(y_max, 0.5, 0.03);
  EXPECT_NEAR(y_min, -0.5, 0.03);
  // Facing along the weave: atan(2 pi A / P) = 21.4 degrees at the crossings.
  EXPECT_NEAR(yaw_max * 180 / M_PI, 21.4, 1.5);
  // Without the option the walk stays on the line.
  p.zigzag_m = 0;
  const auto straight = ws::makeWalkPath({Vec2(0, 0), Vec2(40, 0)}, 0.0, p, 3);
  EXPECT_LT(std::abs(straight->pose(20.0).translation().y()), 1e-6);
}

TEST(SimWalk, SpeedVariesWithinTheRangeAndTheWalkEndsAtTheRouteEnd) {
  ws::WalkParams p;
  p.speed_min_mps = 0.6;
  p.speed_max_mps = 1.6;
  const auto path = ws::makeWalkPath({Vec2(0, 0), Vec2(60, 0)}, 0.0, p, 5);
  double v_min = 1e9, v_max = 0;
  const double dt = 0.5;
  for (double t = 3; t + dt < path->duration() - 3; t += dt) {
    const double v =
        (path->pose(t + dt).translation() - path->pose(t).translation()).head<2>().norm() / dt;
    v_min = std::min(v_min, v);
    v_max = std::max(v_max, v);
  }
  EXPECT_GT(v_min, 0.5);
  EXPECT_LT(v_max, 1.7);
  EXPECT_GT(v_max - v_min, 0.5) << "speed should change noticeably";
  EXPECT_NEAR(path->pose(path->duration()).translation().x(), 60.0, 0.3);
  // Deterministic in the seed; another seed walks at other speeds.
  const auto again = ws::makeWalkPath({Vec2(0, 0), Vec2(60, 0)}, 0.0, p, 5);
  const auto other = ws::makeWalkPath({Vec2(0, 0), Vec2(60, 0)}, 0.0, p, 6);
  EXPECT_DOUBLE_EQ(again->duration(), path->duration());
  EXPECT_NE(other->duration(), path->duration());
  ws::WalkParams bad = p;
  bad.speed_max_mps = 0.3;
  EXPECT_FALSE(bad.validate().empty());
}
