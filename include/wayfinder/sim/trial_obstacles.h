#pragma once
/// @file Obstacle perception in the closed-loop trials (issue 9): each step a chest depth
/// camera is rendered from the walker's pose; the frame goes through nav::ObstaclePipeline
/// (floor -> polar map -> warnings + local plan toward the route a few metres ahead), and
/// ObstacleCues turns its output into guidance events pushed to the instruction engine
/// ("Obstacle ahead, 1.5 metres", "Step down ahead, 3 metres", "Veer left", "Stop", "Go
/// ahead"), most urgent first. CollisionMonitor scores the walker's true pose honestly: its
/// body (a disc) touching an obstacle, or crossing a step it was not warned of and did not
/// step carefully over, is a collision. Cane contacts are counted by the walker (allowed).

#include <deque>
#include <optional>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/instructions.h>
#include <wayfinder/nav/obstacle.h>

namespace wayfinder::sim {

/// Settings of obstacle perception and cues in a trial.
struct TrialObstacleParams {
  bool enabled = false;       ///< run perception and push hazard cues
  double eye_height_m = 1.4;  ///< the obstacle camera (chest, as the obstacle_course preset), m
  /// The floor fit knows the camera's height (eye_height_m; pipeline.ground.camera_height_m):
  /// fits off it by more than 0.1 m are not the floor the user stands on (false = unknown)
  bool floor_height_prior = true;
  double pitch_rad = -25.0 * 3.14159265358979323846 / 180.0;  ///< its pitch, rad (down -)
  double body_radius_m = 0.25;  ///< the walker's body for collisions, m
  double step_min_m = 0.1;      ///< floor level changes at least this are steps, m
  double goal_ahead_m = 4.0;    ///< the planner aims at the route this far ahead, m
  /// The planner inflates obstacles by this (the pipeline's planner.user_radius_m is
  /// replaced): body 0.25 m + 0.15 m for the walker's imprecision, m
  double plan_clearance_m = 0.4;
  /// ... and takes unknown cells nearer than this as free (planner.blind_range_m: the chest
  /// camera sees the floor from ~1.2 m; what is nearer was seen while approaching), m
  double plan_blind_m = 1.5;
  bool plan_scan_first = true;  ///< planner.scan_first: free heading nearest the route first
  /// planner.unknown_is_free: steer round what is seen (the shadow behind an obstacle and
  /// the floor outside the view are not in the way; drop-offs are hazards, not unknown)
  bool plan_unknown_free = true;
  double plan_scan_max_deg = 30.0;  ///< planner.scan_max_deg: headings inside the view only
  /// planner.steps_block: false = a step on the way is crossed (warned: the walker steps
  /// carefully), not a wall to steer round or stop at
  bool plan_steps_block = false;
  /// pipeline.memory_s: obstacles seen in the last this many seconds, carried by the pose,
  /// still block the plan once out of view (beside the walker while passing them), s.
  /// 0 = off (default: 4 s gave no fewer collisions in 10-trial checks, docs/obstacles.md)
  double plan_memory_s = 0.0;
  /// planner.scan_keep_clearance: already closer than plan_clearance_m to something (a
  /// wall the walker trails, a pillar beside it): headings that get no closer are the way
  /// on, not "Stop" (on since round 9: walkers pressed to a side wall were told "Stop" five
  /// times in 10 s, docs/obstacles.md)
  bool plan_keep_clearance = true;
  /// planner.scan_lanes: keep to a free lane parallel to the walker's heading, planned from
  /// where the walker will be when it acts on a cue; a lane shifted sideways is asked for
  /// with "Keep left/right" (the walker edges over and walks on as before), and a free lane
  /// straight on gives no cue (not a veer back toward the route line: the route guidance
  /// brings the walker back to it). Without lanes, the heading scan alone (veer cues).
  /// Off by default: 15 trials of seed 101 gave 13 collisions against 9 (a keep cue beside
  /// the low sofa, out of the chest camera's view, edged walkers into it; with 5 people in
  /// the 3 m corridor no lane was free on most frames; docs/obstacles.md round 7).
  bool plan_lanes = false;
  double lane_lead_m = 0.8;  ///< planner.lane_lead_m: ~1 s of walking (reaction delay), m
  /// After "Keep left/right", no other keep / veer cue until the walker faces the way it
  /// went before again (it is edging over: its heading is not the lane's), at most this
  /// long, s
  double keep_hold_s = 3.0;
  double stop_ahead_m =
      1.3;  ///< "Stop": no way found and an obstacle or person this close ahead, m
  double stop_half_width_m = 0.45;  ///< ... within this of the body's forward line, m
  double veer_min_deg = 15.0;       ///< planned heading beyond this: "Veer left/right", deg
  /// ... below this: "Veer slightly left/right" (0 = never), deg: the scan's 15-20 deg
  /// turns are "slightly" (the walker turns ~12 deg), 25-30 deg ones "Veer" (~25 deg)
  double veer_slight_below_deg = 22.5;
  /// ... and from this when straight on is not free (the plan's small turn is needed; 90 =
  /// never; 5 was tried), deg
  double veer_blocked_deg = 90.0;
  /// No way found after "Stop": veer away from the nearest thing within stop_ahead_m (not
  /// into a pillar beside the walker on the route's side) instead of toward the route, when
  /// the route is about straight ahead (on since round 9)
  bool stop_away_from_nearest = true;
  /// ... but toward the route whenever it lies at least this far to one side, deg
  /// (negative: sides in turns as before round 9)
  double blind_route_side_deg = 10.0;
  /// Veer cues also when straight on is free and the plan only turns back toward the route
  /// (false: only to get round something; the route guidance's heading corrections bring
  /// the walker back to the route, and a veer back beside a pillar just passed, no longer
  /// in view, turned walkers into it)
  bool veer_back_to_route = true;
  double veer_repeat_s = 2.0;    ///< the same veer cue again after this, s
  double cue_gap_s = 1.5;        ///< any two stop/veer cues at least this far apart, s
  double stop_wait_s = 1.5;      ///< after "Stop": "Go ahead" / "Veer ..." this much later, s
  double moving_window_s = 1.0;  ///< cues only while the pose moved ...
  double moving_min_m = 0.2;     ///< ... at least this far over moving_window_s, m
  int cue_frames = 2;            ///< a planner cue must hold this many frames to be said
  double message_stale_s = 2.0;  ///< queued hazard messages older than this are dropped, s
  /// Hazards farther than the destination by more than this are not warned of or stopped
  /// for, m
  /// (negative: all are said, as before round 8)
  double beyond_goal_m = 0.5;
  /// Steps are remembered where they were seen (plan frame, by the pose) for this long, so a
  /// step is still known once it is under the chest camera's view (nearer than ~1.2 m) or
  /// seen only now and then (a walker pressed to a wall sees it at the edge of the view), s.
  /// 0 = off (before round 9: a step was warned only by the pipeline's warner)
  double step_memory_s = 30.0;
  /// A known step ahead (within step_corridor_m of the body's heading, nearer than
  /// step_remind_m) is warned of again when no step warning has been *said* (released by
  /// the engine: one superseded by "Stop" was never heard) in the last step_retell_m of
  /// walking: "Step down ahead, 1.5 metres". Also while standing (after "Stop"): the user
  /// must know of a step before walking on toward it. m
  double step_remind_m = 2.5;
  double step_corridor_m = 0.5;  ///< m
  double step_retell_m = 3.0;    ///< m
  int step_min_hits = 3;         ///< a remembered step cell counts once seen in this many frames
  /// No veer cue while the body turns faster than this (over the last 0.5 s: a route turn,
  /// "Turn around", is under way and the view sweeps; a veer then undid the turn), deg/s ...
  double veer_max_turn_rate_deg_s = 40.0;
  /// ... or while the route's direction is farther than this from the heading (the route
  /// guidance turns the user first; veers toward it from a heading scan of +-30 deg spun
  /// walkers round), deg
  double veer_max_goal_deg = 75.0;
  /// Within this of the destination, no veer back toward the route when straight on is free
  /// (the route guidance homes the user; a veer said there held back "You have arrived",
  /// which waits for a hazard message to end, by a second: the walker walked past the goal
  /// to the end wall), m
  double veer_quiet_goal_m = 3.0;
  /// ... and within this, no veer at all (the end wall behind the destination, which is
  /// neither warned of nor stopped for, still blocked the planner's 2.5 m scan: "Veer
  /// slightly right" 1 m before the goal turned the walker past it), m
  double veer_none_goal_m = 2.0;
  nav::ObstacleParams pipeline;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Direction of the route `ahead_m` beyond the pose's projection, deg from the pose's
/// heading, positive = right (the planner's goal bearing).
double routeGoalBearingDeg(const nav::Route& route, double progress_m, const nav::PlanPose& pose,
                           double ahead_m);

/// Perception -> guidance events. Not thread-safe.
class ObstacleCues {
 public:
  /// Throws InputError on invalid params.
  explicit ObstacleCues(const TrialObstacleParams& params);
  /// One depth frame (CV_32F metres) of the obstacle camera at T_world_cam (the pose the
  /// system believes, plan frame, z up); pushes at most one message into `engine`.
  /// `goal_distance_m`: how far the destination is (straight line); what lies beyond it by
  /// more than beyond_goal_m is neither warned of nor a reason to stop (the user stops before
  /// it: the end wall behind the destination is no hazard; its warning held back "You have
  /// arrived", and a "Stop" for it ended walks short of the goal).
  void frame(TimeNs t_ns, const cv::Mat& depth_m, const PinholeCamera& camera,
             const SE3& T_world_cam, double goal_bearing_deg, nav::InstructionEngine& engine,
             std::optional<double> goal_distance_m = std::nullopt);
  /// The engine released `event` (call for every released event).
  void released(const nav::GuidanceEvent& event);
  /// Warnings and cues released so far.
  int warningsSaid() const { return warnings_said_; }
  int cuesSaid() const { return cues_said_; }
  /// Thread CPU spent in perception, s.
  double cpuSeconds() const { return cpu_s_; }
  int frames() const { return frames_; }

 private:
  struct Msg {
    std::string text;
    int rank = 0;  ///< stop 5, step reminder / way on 4, step 3, veer 2, obstacle / person 1
    nav::HapticCode haptic = nav::HapticCode::kStop;
    bool interrupt = false;
    std::optional<double> bearing_rad, distance_m;
    TimeNs t_ns = 0;
  };
  void queue(Msg m);
  /// Steps of this frame into the plan-frame memory; a known step ahead not told of in the
  /// last step_retell_m is queued ("Step down ahead, 1.5 metres").
  void rememberSteps(TimeNs t, const nav::ObstacleFrame& f, const SE3& T_world_cam,
                     std::optional<double> goal_distance_m);
  TrialObstacleParams p_;
  nav::ObstaclePipeline pipe_;
  std::vector<Msg> queue_;
  std::optional<Msg> awaiting_;  ///< pushed, not released yet
  nav::LocalCue run_cue_ = nav::LocalCue::kStraight;
  int run_ = 0;
  nav::LocalCue said_cue_ = nav::LocalCue::kStraight;
  TimeNs said_t_ = 0;
  bool stopped_ = false;
  double keep_yaw_ = 0;    ///< heading when the last keep cue was queued, rad
  int blocked_tries_ = 0;  ///< way-round cues given without a plan, in a row
  std::deque<std::pair<TimeNs, Eigen::Vector3d>> track_;  ///< recent positions (pose given)
  std::deque<std::pair<TimeNs, double>> yaws_;            ///< recent headings (last 0.5 s), rad
  /// Steps seen: plan-frame points (x, y), when last seen and whether down, one per 0.1 m cell
  struct StepPoint {
    Eigen::Vector2d p;
    TimeNs t_ns;
    bool down;
    int hits;  ///< frames it was seen in
  };
  std::vector<StepPoint> steps_;
  double path_m_ = 0;  ///< how far the pose has moved, m
  std::optional<Eigen::Vector2d> last_p_;
  std::optional<double> step_told_at_m_;  ///< path_m_ when a step warning was last said
  int warnings_said_ = 0, cues_said_ = 0, frames_ = 0;
  double cpu_s_ = 0;
  bool debug_ = false;  ///< WF_TRIAL_DEBUG set: one line per frame on stderr
};

/// Scores the walker's true pose against the plan's obstacles and steps.
class CollisionMonitor {
 public:
  CollisionMonitor(const map::FloorPlan& plan, int floor, double body_radius_m, double step_min_m);
  /// The walker is at `p` at t_s; `careful`: it is stepping carefully (warned of a step).
  void update(double t_s, const Eigen::Vector2d& p, bool careful);
  int bodyCollisions() const { return body_; }
  int stepFalls() const { return falls_; }
  /// "t 12.3 s: body touched pillar_1", "t 15.0 s: stepped down 0.15 m unwarned".
  const std::vector<std::string>& log() const { return log_; }

 private:
  const map::FloorPlan& plan_;
  int floor_;
  double r_, step_min_;
  std::vector<char> touching_;
  std::optional<double> level_;
  int body_ = 0, falls_ = 0;
  std::vector<std::string> log_;
};

}  // namespace wayfinder::sim
