#pragma once
/// @file A route as the instruction engine sees it: a polyline of plan-frame waypoints
/// (metres, per floor) with the landmarks passed along it, and the projection of a pose
/// onto it. Plain value types; thread-safe to share const.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace wayfinder::nav {

/// A 2D pose on the plan: position (m, plan frame), yaw (rad, CCW from +x), floor index.
struct PlanPose {
  Eigen::Vector2d p = Eigen::Vector2d::Zero();  ///< m, plan frame
  double yaw = 0.0;                             ///< rad, CCW from plan +x
  int floor = 0;                                ///< floor index (0 = ground)
};

/// One waypoint. A floor change happens between consecutive waypoints with different
/// floors; `transition` says how ("elevator", "stairs").
struct RouteWaypoint {
  Eigen::Vector2d p = Eigen::Vector2d::Zero();  ///< m, plan frame
  int floor = 0;
  std::string node_id;     ///< floor-plan graph node, may be empty
  std::string transition;  ///< on a floor change: "elevator" / "stairs"
  bool door = false;       ///< the waypoint is a doorway (a door node of the graph)
};

/// A named thing beside the route, announced when passed ("Room 305 is on your right").
struct RouteLandmark {
  std::string id;    ///< floor-plan id
  std::string name;  ///< spoken name, e.g. "Room 305", "Elevator"
  std::string kind;  ///< "room", "elevator", "stairs", "toilet", "exit", ...
  Eigen::Vector2d p = Eigen::Vector2d::Zero();  ///< m, plan frame
  int floor = 0;
  double s = 0.0;  ///< arc length along the route where it is abeam, m (set by finalize)
};

/// A room or other area beside the route that the route does not pass through; a user
/// inside one has left the route ("entered an area the route does not use").
struct RouteArea {
  std::string id;    ///< floor-plan area id
  std::string name;  ///< spoken name, may be empty ("Room 302")
  int floor = 0;
  std::vector<Eigen::Vector2d> polygon;  ///< outline, m, plan frame
  /// True if p lies inside the outline.
  bool contains(const Eigen::Vector2d& p) const;
};

/// Where a pose lies relative to the route.
struct RouteProjection {
  double s = 0.0;        ///< arc length of the closest point, m
  double lateral = 0.0;  ///< distance from the route, m
  int segment = 0;       ///< index i of the segment waypoints[i] -> waypoints[i + 1]
  Eigen::Vector2d closest = Eigen::Vector2d::Zero();  ///< closest route point, m
  double direction = 0.0;                             ///< route direction there, rad
};

/// A route to a destination. Call finalize() after filling waypoints and landmarks.
struct Route {
  std::vector<RouteWaypoint> waypoints;
  std::vector<RouteLandmark> landmarks;
  std::vector<RouteArea> foreign_areas;   ///< areas near the route that it does not use
  std::string destination_name;           ///< spoken, e.g. "Room 305"
  std::vector<std::string> floor_labels;  ///< spoken label per floor index ("4"); empty: index
  std::vector<double> cum_s;              ///< arc length at each waypoint, m (set by finalize)

  /// Computes cum_s (floor changes add no length) and each landmark's abeam arc length.
  void finalize();
  /// Total length, m.
  double length() const { return cum_s.empty() ? 0.0 : cum_s.back(); }
  /// True if segment i joins two waypoints on different floors.
  bool isFloorChange(size_t i) const;
  /// Closest point of the route on the pose's floor, preferring arc lengths at or after
  /// min_s (m; earlier points cost 0.5 m per metre) so that a route passing near itself
  /// does not make progress jump back.
  /// Empty if the route has no segment on that floor.
  std::optional<RouteProjection> project(const PlanPose& pose, double min_s = -1e18) const;
  /// Spoken label of floor index i ("4").
  std::string floorLabel(int floor) const;
  /// The foreign area containing the pose, or nullptr.
  const RouteArea* foreignAreaAt(const PlanPose& pose) const;
  /// Position at arc length s (m) and the floor there.
  Eigen::Vector2d pointAt(double s, int* floor = nullptr) const;
};

}  // namespace wayfinder::nav
