#pragma once
/// @file The phone server's guide over the real nav layer: routes from nav::RoutePlanner on
/// the floor plan, nav::InstructionEngine for what to say, and a simulated walker that walks
/// each route (the `--source sim:<speed>` of `wayfinder serve`) so that a phone sees a
/// guided run without a camera.

#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/instructions.h>
#include <wayfinder/nav/route.h>
#include <wayfinder/nav/route_planner.h>
#include <wayfinder/server/guide.h>
#include <memory>
#include <optional>
#include <string>

namespace wayfinder::server {

/// The simulated walker: follows the planned route at a steady pace.
struct WalkerParams {
  double speed_mps = 1.2;      ///< walking speed along the route, m/s
  double time_scale = 1.0;     ///< simulated seconds per real second (> 1 plays faster)
  double start_delay_s = 3.0;  ///< standing still after a route starts (preview is spoken), s
  double transition_s = 6.0;   ///< time spent in the elevator / on the stairs per floor, s
  double step_s = 0.1;         ///< longest simulation step, s
  /// After "You have arrived" the walker keeps walking this long before it stands, as a
  /// person reacting to the cue does (the engine says it nav::InstructionParams::lead_s
  /// early for this), s
  double reaction_s = 1.0;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Everything a NavGuideFactory needs besides the plan.
struct NavGuideParams {
  nav::InstructionParams instructions;  ///< wording and timing of guidance
  nav::RoutePlannerParams planner;      ///< how routes are chosen
  WalkerParams walker;                  ///< the simulated walk
  std::string start;          ///< where users start: node id, or destination id/number/name;
                              ///< empty: the first entrance or exit, else node 0
  double where_near_m = 6.0;  ///< "near X" in Where am I for destinations this close, m
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Makes one NavSessionGuide per phone, all on the same plan. Thread-safe.
class NavGuideFactory : public GuideFactory {
 public:
  /// Throws InputError for invalid params or an unknown start.
  NavGuideFactory(std::shared_ptr<const map::FloorPlan> plan, NavGuideParams params = {});
  std::vector<DestinationInfo> destinations() const override;
  std::unique_ptr<SessionGuide> create(TimeNs now_ns) override;
  /// Node index users start at.
  int startNode() const { return start_node_; }

 private:
  std::shared_ptr<const map::FloorPlan> plan_;
  NavGuideParams params_;
  std::shared_ptr<const nav::RoutePlanner> planner_;  ///< shared by sessions (const: thread-safe)
  int start_node_ = 0;
};

}  // namespace wayfinder::server
