#pragma once
/// @file Route planning on the floor plan's walkable graph: A* from a pose to a named
/// destination (number, name, id, or kind: "nearest toilet", "elevator"), across floors
/// through elevator and stairs links, with the landmarks passed along the way.

#include <string>
#include <vector>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/route.h>

namespace wayfinder::nav {

/// How routes are chosen.
struct RoutePlannerParams {
  double max_entry_m = 15.0;         ///< join the graph at nodes in sight within this, m
  int entry_candidates = 6;          ///< ... at most this many nearest visible nodes
  bool avoid_stairs = false;         ///< never take stairs links (wheelchair, cane users)
  double stairs_extra_m = 0.0;       ///< added cost per stairs edge, m
  double landmark_corridor_m = 3.0;  ///< doors / places this close to the route are landmarks, m
  /// Clearance: a graph edge passing nearer than this to a wall or a plan obstacle (sofa,
  /// pillar) is bent sideways, where there is room, so the route keeps this far from them
  /// (required clearance tapers to 0 at the edge's ends: doors, the start); 0.6 is what a
  /// user expects. 0 = the graph's straight edges (default: in closed-loop trials the walker
  /// follows words, not the line, and 0.6 gave no fewer collisions and slightly longer walks
  /// in the library and station; docs/obstacles.md round 8), m
  double clearance_m = 0.0;
  /// ... never bending through a place nearer than this to them (the body), m
  double clearance_min_m = 0.3;
  double clearance_band_m = 1.2;  ///< ... and at most this far off the edge, m
  /// ... each bend at most this sharp (below the 22.5 deg a turn is spoken from: the bends
  /// are followed by heading, not announced), deg
  double clearance_bend_deg = 20.0;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Plans routes on one floor plan. Holds a reference: the plan must outlive the planner.
/// Thread-safety: const methods may be called concurrently.
class RoutePlanner {
 public:
  /// Throws InputError if params are invalid.
  explicit RoutePlanner(const map::FloorPlan& plan, const RoutePlannerParams& params = {});

  /// Destinations a spoken or typed query names: "305", "Room 305", "elevator", "nearest
  /// toilet", "help desk". Several for a kind (the planner picks the nearest by route).
  /// Empty when nothing matches.
  std::vector<const map::Destination*> resolve(const std::string& query) const;

  /// Shortest route from a pose (plan frame, floor index) to the destination a query names.
  /// Throws InputError("unknown destination 'x'") or ("no route to 'x' from here").
  Route plan(const PlanPose& from, const std::string& query) const;
  /// Shortest route to one destination; throws InputError if unreachable.
  Route planTo(const PlanPose& from, const map::Destination& dest) const;
  /// Cost (m) of the shortest route to a destination, infinity if unreachable.
  double cost(const PlanPose& from, const map::Destination& dest) const;

  const map::FloorPlan& floorPlan() const { return plan_; }

 private:
  struct Search;
  /// A* from the pose to the node; returns node indices (empty if none) and the cost.
  std::vector<int> search(const PlanPose& from, int goal, double* cost) const;
  Route buildRoute(const PlanPose& from, const std::vector<int>& nodes,
                   const map::Destination& dest) const;
  /// Bends the route's edges away from walls and obstacles (clearance_m); see RoutePlannerParams.
  void keepClearance(Route* r) const;
  /// Fills Route::foreign_areas: enclosed areas on the route's floors it does not pass through.
  void addForeignAreas(Route* r, const map::Destination& dest) const;

  const map::FloorPlan& plan_;
  RoutePlannerParams p_;
};

}  // namespace wayfinder::nav
