#pragma once
/// @file A simulated blind walker for closed-loop trials: it hears guidance events and
/// follows only them, with human imprecision (a slowly varying veer, speed changes, turns
/// that over- or under-rotate, a reaction delay), and finds its way along walls and through
/// doorways with a cane (a short probe ahead): blocked, it trails the obstacle until its
/// intended direction is free. Plan frame (x east, y north, m), yaw rad CCW.

#include <cstdint>
#include <deque>
#include <random>
#include <string>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/instructions.h>
#include <wayfinder/nav/route.h>
#include <wayfinder/sim/walker_hazards.h>

namespace wayfinder::sim {

/// How the walker walks and reacts. Defaults: a confident cane user at about 1 m/s.
struct WalkerParams {
  double speed_mps = 1.0;          ///< mean cruising speed, m/s
  double speed_spread = 0.1;       ///< per-walker speed = speed_mps * (1 + N(0, this)), fraction
  double speed_wobble = 0.1;       ///< slow speed changes within a walk, fraction (1 sigma)
  double veer_deg = 6.0;           ///< slowly varying heading error while walking, deg (1 sigma)
  double veer_tau_s = 3.0;         ///< correlation time of veer and speed changes, s
  double turn_sd_deg = 12.0;       ///< random error of an executed turn, deg (1 sigma)
  double over_rotate_deg = 10.0;   ///< mean over-rotation of executed turns, deg
  double reaction_min_s = 0.6;     ///< delay from a message's start to acting on it, s (min)
  double reaction_max_s = 1.4;     ///< ... (max; uniform in between)
  double turn_rate_deg_s = 90.0;   ///< fastest body rotation, deg/s
  double accel_mps2 = 0.8;         ///< speeding up and slowing down, m/s^2
  double probe_m = 0.5;            ///< the cane reaches this far ahead, m
  double probe_step_deg = 15.0;    ///< blocked: try directions this far apart, deg
  double wall_clearance_m = 0.25;  ///< the body keeps this far from walls (not in doorways), m
  double door_intent_deg = 50.0;  ///< goes through a doorway only aiming within this of across, deg
  double obstacle_margin_m = 0.15;  ///< the cane also stops this close to an obstacle, m
  /// The cane's sweep: in the two-point touch technique the tip swings from one side to the
  /// other ahead of the feet, a little wider than the shoulders, so what stands where the
  /// body is about to go is touched before the body gets there. Ahead of the body
  /// (sweep_ahead_m from its centre to the probe's reach) an obstacle this close to the
  /// walking line is touched, m: 0.30 = the body's 0.25 m + 5 cm. 0 = a probe along the
  /// walking line alone (obstacle_margin_m; the walker of rounds 5-7, the default: its body,
  /// 0.25 m, brushes what passes 0.15-0.25 m beside it; 0.30 changes the other buildings'
  /// trials a little, docs/obstacles.md round 8)
  double sweep_half_width_m = 0.0;
  double sweep_ahead_m = 0.25;  ///< ... the sweep covers from this far ahead of the centre, m
  bool follow = true;           ///< false: walks straight ahead from the start, ignoring everything
  bool react_to_hazards = true;  ///< acts on obstacle/step cues (sim/walker_hazards.h)
  HazardReactionParams hazards;  ///< how it reacts to them
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Turn angle (rad, left +) a walker makes of a spoken message: "turn left" 90 deg,
/// "slight right" -45, "sharp left" 135, "turn around" 180; nullopt when it names no
/// turn. For legs and announcements only the part before ", then" is an action.
std::optional<double> spokenTurn(const nav::GuidanceEvent& event);

/// The walker. Deterministic in its seed. Not thread-safe.
class InstructionFollower {
 public:
  /// Starts standing at `start` (true pose) on `floor`. Throws InputError on bad params.
  InstructionFollower(const map::FloorPlan& plan, int floor, const nav::PlanPose& start,
                      const WalkerParams& params, uint64_t seed);

  /// The walker hears an event released at t_s; it acts on it after its reaction delay.
  void hear(const nav::GuidanceEvent& event, double t_s);
  /// Advances by dt_s to time t_s (end of the step).
  void step(double t_s, double dt_s);

  /// True pose (plan frame).
  const nav::PlanPose& pose() const { return pose_; }
  /// Body rotation rate in the last step, rad/s (left +).
  double yawRate() const { return yaw_rate_; }
  /// Walked distance, m.
  double pathLength() const { return path_m_; }
  /// Stopped for good ("You have arrived" acted on).
  bool stopped() const { return stopped_; }
  /// Walking (the first instruction was acted on and not stopped).
  bool walking() const { return walking_; }
  /// Cane contacts with obstacles (furniture, pillars, ...): probe blocked by one, counted
  /// once per obstacle until the walker is 1.5 m away from it again.
  int obstacleContacts() const { return obstacle_contacts_; }
  /// Its reactions to hazard cues (stops, veers, stepping carefully).
  const HazardReaction& hazards() const { return hazard_; }

 private:
  struct Heard {
    double act_at_s;
    nav::GuidanceEvent event;
  };
  void act(const nav::GuidanceEvent& e);
  /// Index of the obstacle blocking the segment, -1 none; -2 for a wall.
  bool inDoorway(const Eigen::Vector2d& p) const;
  /// `sweep`: a cane probe (the sweep ahead of the body counts), else a step of the body.
  int blockedBy(const Eigen::Vector2d& a, const Eigen::Vector2d& b, bool sweep = false) const;

  const map::FloorPlan& plan_;
  int floor_;
  WalkerParams p_;
  std::mt19937_64 rng_;
  nav::PlanPose pose_;
  double v_ = 0;  ///< current speed, m/s
  double desired_yaw_ = 0, veer_ = 0, wobble_ = 0, speed_ = 1.0, yaw_rate_ = 0, path_m_ = 0;
  bool walking_ = false, stopped_ = false;
  std::deque<Heard> heard_;
  std::vector<char> touching_;  ///< per obstacle: contact counted, not yet re-armed
  int obstacle_contacts_ = 0;
  HazardReaction hazard_;
};

}  // namespace wayfinder::sim
