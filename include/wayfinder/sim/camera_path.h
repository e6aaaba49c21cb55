#pragma once
/// @file Camera trajectories: a person walking a route (head bob, head turns), a robot
/// (smooth, level), and TUM-like presets (static, xyz, rpy, halfsphere).
/// Poses are T_world_cam with the camera frame x right, y down, z forward, world z up.

#include <functional>
#include <memory>
#include <string>
#include <vector>
#include <wayfinder/core/se3.h>
#include <wayfinder/map/floorplan.h>

namespace wayfinder::sim {

/// A camera trajectory defined at any time t in [0, duration()], seconds.
/// Const methods are thread-safe.
class CameraPath {
 public:
  virtual ~CameraPath() = default;
  /// T_world_cam at time t (clamped to the path's span).
  virtual SE3 pose(double t) const = 0;
  /// Natural length of the path, s.
  virtual double duration() const = 0;
};

/// Builds the rotation of a camera looking along heading yaw (rad, CCW from +x), pitched up
/// by `pitch` (rad) and rolled clockwise by `roll` (rad) about its optical axis.
SO3 lookRotation(double yaw, double pitch, double roll);

/// How a route is walked.
struct WalkParams {
  double speed_mps = 1.0;        ///< cruising speed, m/s
  double eye_height_m = 1.6;     ///< camera height, m (chest: 1.3; robot: 0.8)
  double bob_m = 0.025;          ///< vertical head bob amplitude, m (0 for robots)
  double sway_m = 0.015;         ///< lateral sway amplitude, m
  double step_hz = 1.8;          ///< steps per second
  double head_turn_rad = 0.35;   ///< amplitude of occasional head turns, rad (0: none)
  double pitch_rad = -0.08;      ///< mean pitch (negative: looking slightly down), rad
  double corner_radius_m = 0.6;  ///< smoothing of route corners, m
  double accel_mps2 = 0.8;       ///< start/stop acceleration, m/s^2
  double laps = 1.0;             ///< how many times to walk a closed route
  bool closed = false;           ///< route returns to its start (a loop)
  double zigzag_m = 0.0;         ///< zig-zag walk: lateral amplitude, m (0: straight)
  double zigzag_period_m = 8.0;  ///< zig-zag: metres of travel per left-right cycle
  double speed_min_mps = 0.0;    ///< varying speed: slowest, m/s (0: constant speed_mps)
  double speed_max_mps = 0.0;    ///< varying speed: fastest, m/s
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Floor level (m, relative to the storey) at a plan point, e.g. FloorPlan::floorOffsetAt.
using FloorLevelFn = std::function<double(const map::Vec2&)>;

/// Walks a 2D route (plan points on one floor, metres) at floor elevation `floor_z`.
/// `seed` drives the head turns and speed changes. A zig-zag walk weaves +-zigzag_m
/// across the route (faded in and out over its first and last 2 m) and faces along the
/// weave; with speed_min_mps > 0 the speed varies smoothly in [speed_min_mps, speed_max_mps]. With
/// `floor_level`, the camera height follows the floor (sampled once here, every 5 cm of the route,
/// and smoothed over a stride): steps.
std::unique_ptr<CameraPath> makeWalkPath(const std::vector<map::Vec2>& route, double floor_z,
                                         const WalkParams& params, uint64_t seed,
                                         const FloorLevelFn& floor_level = {});
/// WalkParams for a robot: 0.5 m/s, 0.8 m high, level, no bob, no head turns.
WalkParams robotWalkParams();

/// Hand-held motions in place around `centre` (world, m) looking along `yaw`: "static"
/// (sub-cm jitter), "xyz" (translation along the three axes), "rpy" (rotation about the
/// three axes), "halfsphere" (on a 1 m half sphere, looking at a point ahead).
/// Returns nullptr for an unknown kind.
std::unique_ptr<CameraPath> makeMotionPath(const std::string& kind, const Eigen::Vector3d& centre,
                                           double yaw, double duration_s, uint64_t seed);

/// Shortest walking route (Dijkstra on the plan's graph) through the given node indices,
/// returned as points; nodes must be connected. Throws InputError if not.
std::vector<map::Vec2> routeThrough(const map::FloorPlan& plan, const std::vector<int>& nodes);

}  // namespace wayfinder::sim
