#pragma once
/// @file Local planning in the polar map (the outdoor navigation seed's local level):
/// frontier cells (free next to unknown) clustered; the subgoal is the cluster centre
/// closest in direction to the route's next waypoint; a collision-free path to it by RRT
/// (OMPL), replanned when the map invalidates it. Floor frame: x right, y forward, m.

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>
#include <wayfinder/core/time.h>
#include <wayfinder/nav/polar_map.h>

namespace wayfinder::nav {

/// A cue the guidance engine can turn into speech or vibration.
enum class LocalCue { kStraight, kVeerLeft, kVeerRight, kStop, kKeepLeft, kKeepRight };
/// "straight", "veer_left", "veer_right", "stop", "keep_left", "keep_right".
const char* localCueName(LocalCue cue);

/// A cluster of frontier cells.
struct Frontier {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  ///< mean of its cell centres, m
  double bearing_deg = 0.0;                          ///< of the centre, deg
  int cells = 0;                                     ///< number of frontier cells
};

/// The result of one planning call.
struct LocalPlan {
  bool found = false;                      ///< a collision-free path to the subgoal exists
  bool replanned = false;                  ///< RRT ran on this call (else the path was kept)
  std::vector<Frontier> frontiers;         ///< all clusters
  std::optional<Eigen::Vector2d> subgoal;  ///< chosen frontier centre (made free), m
  std::vector<Eigen::Vector2d> path;       ///< from the user (0, 0) to the subgoal, m
  double heading_deg = 0.0;                ///< direction of the path at lookahead, deg
  bool straight_free = false;              ///< scan mode: straight on (0 deg) is free too
  /// The nearest blocked point (map obstacle or extra point, not inflated) within 1.5 m, m
  std::optional<Eigen::Vector2d> nearest_blocked;
  /// Lane mode (scan_lanes): the sideways shift of the nearest free lane parallel to the
  /// heading, m (+ = right; 0 = the lane straight on is free); unset when no lane is free.
  std::optional<double> lane_shift_m;
  LocalCue cue = LocalCue::kStop;  ///< straight / veer / stop / keep left / keep right
};

/// Planner settings.
struct LocalPlannerParams {
  double grid_resolution_m = 0.1;  ///< Cartesian occupancy grid used by the collision check, m
  double grid_extent_m = 8.0;      ///< grid covers x in [-extent, extent], y in [-1, extent], m
  double user_radius_m = 0.35;     ///< obstacles inflated by this, m
  double blind_range_m = 1.0;      ///< unknown cells nearer than this count as free (under the
                                   ///< camera's view), m
  bool unknown_is_free = false;    ///< treat all unknown cells as free (optimistic)
  /// Raised / lower floor (past a step) blocks like an obstacle; false: traversable (a step
  /// on the route is crossed with care after its warning, not walked round).
  bool steps_block = true;
  int min_frontier_cells = 3;        ///< smaller clusters are ignored
  double min_subgoal_range_m = 1.0;  ///< frontiers nearer than this are not subgoals, m
  double rrt_range_m = 0.4;          ///< RRT step, m
  double goal_bias = 0.1;            ///< RRT goal bias, [0, 1]
  double solve_time_s = 0.005;       ///< RRT time budget per subgoal tried, s
  double goal_tolerance_m = 0.2;     ///< path end within this of the subgoal, m
  double lookahead_m = 1.0;          ///< heading measured to the path point this far, m
  double straight_deg = 10.0;        ///< |heading| below this: straight, deg
  double subgoal_change_m = 0.7;     ///< replan if the subgoal moved more than this, m
  int max_subgoals = 2;              ///< subgoals tried (best direction first) before "stop"
  double cluster_radius_m = 1.0;     ///< frontier cells within this of a cluster centre join it, m
  /// Heading scan first (guidance in trials): the straight segment of scan_length_m, among
  /// headings within +-scan_max_deg every scan_step_deg, that is free and closest in
  /// direction to the route's waypoint (then the same at 0.6 x the length); none free: not
  /// found (stop). Frontiers and RRT are not used in this mode.
  bool scan_first = false;
  double scan_length_m = 2.5;   ///< m
  double scan_max_deg = 60.0;   ///< deg
  double scan_step_deg = 5.0;   ///< deg
  double scan_side_deg = 20.0;  ///< extra cost of passing on the other side than last plan, deg
  /// Scan mode, the user already nearer than user_radius_m to something (e.g. a remembered
  /// obstacle beside them): headings that get no closer to it than now (within one grid
  /// cell) are taken as free, so the plan leads away from it or along it, never into it.
  bool scan_keep_clearance = false;
  /// Scan mode, lanes first (guidance in trials): the user keeps walking on their heading;
  /// from where they will be when a cue takes effect (lane_lead_m ahead: reaction ~1 s),
  /// the lane straight on must be free for lane_length_m. If it is not, the nearest lane
  /// shifted sideways (every lane_step_m up to lane_max_shift_m, reached at lane_angle_deg
  /// to the heading, the route's side first on a tie) that is free gives cue keep left /
  /// keep right; no lane free: the heading scan as without lanes. A free lane straight on
  /// is "straight" even when the route lies to one side (returning to it is the route
  /// guidance's job, not an obstacle cue's).
  bool scan_lanes = false;
  double lane_lead_m = 0.8;       ///< m
  double lane_length_m = 2.5;     ///< m
  double lane_step_m = 0.2;       ///< m
  double lane_max_shift_m = 0.8;  ///< m
  double lane_angle_deg = 30.0;   ///< deg
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Plans in the latest polar map. Not thread-safe.
class LocalPlanner {
 public:
  /// Throws InputError if params are invalid.
  explicit LocalPlanner(const LocalPlannerParams& params = {});
  ~LocalPlanner();
  LocalPlanner(LocalPlanner&&) noexcept;
  LocalPlanner& operator=(LocalPlanner&&) noexcept;

  /// Plans (or keeps the previous path if still valid) towards the route's next waypoint.
  /// @param goal_bearing_deg  direction of the next route waypoint, deg (0 = ahead)
  LocalPlan plan(const PolarHeightMap& map, double goal_bearing_deg);
  /// The same with extra blocked floor-frame points (e.g. obstacles seen earlier, now out
  /// of view beside or behind the user), inflated like the map's obstacles.
  LocalPlan plan(const PolarHeightMap& map, double goal_bearing_deg,
                 const std::vector<Eigen::Vector2d>& extra_blocked);
  /// Frontier clusters of a map, largest first.
  std::vector<Frontier> frontiers(const PolarHeightMap& map) const;
  /// True if the floor-frame point is free in the occupancy grid of the last plan() call.
  bool isFree(const Eigen::Vector2d& p) const;
  /// True if the straight segment a-b is free in that grid.
  bool segmentFree(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const;

 private:
  struct Impl;
  LocalPlannerParams params_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace wayfinder::nav
