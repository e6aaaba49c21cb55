#pragma once
/// @file The instruction engine: turns a route and the user's pose over time into short
/// guidance events (text + haptic code), spaced so it never chatters (GUIDANCE.md).
/// Deterministic: the same (route, poses, times) give the same events.

#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>
#include <wayfinder/core/time.h>
#include <wayfinder/nav/route.h>
#include <wayfinder/nav/wording.h>

namespace wayfinder::nav {

/// What an event is about.
enum class EventKind {
  kPreview,       ///< route summary before starting
  kLeg,           ///< "Go straight 12 metres"
  kTurnAhead,     ///< "In 6 metres, turn left"
  kTurnNow,       ///< "Turn left now"
  kReassure,      ///< "Continue straight, 20 metres"
  kPoi,           ///< "Room 305 is on your right"
  kFloorChange,   ///< "Take the elevator to floor 2"
  kFloorReached,  ///< "Floor 2"
  kApproach,      ///< "Room 305 in 6 metres"
  kArrived,       ///< "You have arrived. Room 305 is on your left."
  kOffRoute,      ///< "Off route. Turn around."
  kBackOnRoute,   ///< "Back on route."
  kWrongWay,      ///< "You may be going the wrong way. Turn around."
  kReplan,        ///< the engine asks its owner for a new route
  kUncertain,     ///< "Position uncertain."
  kAlign,         ///< haptic-only tick: heading now within align_deg of the new leg
  kHazard,        ///< obstacle / step warning from perception (jumps the queue)
  kHeading,       ///< heading correction on a leg: "Bear left, 11 o'clock."
};
/// Stable snake_case name ("turn_now", ...), used in JSON.
const char* eventKindName(EventKind kind);

/// Priorities: higher jumps the queue.
constexpr int kPriorityInfo = 0, kPriorityInstruction = 1, kPriorityUrgent = 2, kPriorityHazard = 3;

/// One thing to say and/or feel. Plain struct; serializes with toJson().
struct GuidanceEvent {
  EventKind kind = EventKind::kLeg;
  std::string text;  ///< empty for haptic-only events
  HapticCode haptic = HapticCode::kNone;
  int priority = kPriorityInfo;
  TimeNs t_ns = 0;                    ///< when it was released to speech / haptics
  std::optional<double> bearing_rad;  ///< of the thing talked about, relative to heading, left +
  std::optional<double> distance_m;   ///< to the thing talked about, m
  bool interrupt = false;             ///< cut off the message being spoken (a turn is due now)
};

/// {"kind","text","haptic","haptic_hz","vibrate_ms","priority","t_ns","interrupt"
/// [,"bearing_deg","clock","distance_m"]}.
nlohmann::json toJson(const GuidanceEvent& event);

/// How much is said.
enum class Verbosity { kMinimal, kNormal, kDetailed };

/// Timings and wording; defaults from GUIDANCE.md.
struct InstructionParams {
  double announce_m = 6.0;  ///< announce a turn this far ahead, m
  double now_m = 2.0;       ///< "turn left now" at most this far before the turn, m
  /// "Turn now" and "You have arrived" are said this long before the point at the user's
  /// measured walking speed (a user acts on a short cue after about a second), s.
  double lead_s = 1.0;
  double min_now_m = 0.3;  ///< ... but never closer to the point than this, m
  /// "Turn left now" names the turn from the user's heading to the next leg, unless that
  /// differs from the route's own turn by more than this (then the route's turn), deg
  double turn_from_heading_max_deg = 60.0;
  double door_clear_m = 0.5;  ///< a turn just after a doorway: "now" once this far through it, m
  double pass_m = 1.0;        ///< a turn is passed this far beyond it along the route, m
  double leg_merge_m = 2.0;   ///< legs shorter than announce_m + this start with the turn, m
  double reassure_every_m = 10.0;      ///< remaining distance on long legs about this often, m
  double reassure_skip_first_m = 4.0;  ///< no reassurance in the first metres of a leg, m
  double off_route_m = 2.0;            ///< declare off route this far from it (indoors), m
  double replan_m = 3.0;               ///< ask for a new route this far from it, m
  double back_on_route_m = 1.0;        ///< off-route state ends within this distance, m
  double off_route_repeat_s = 10.0;    ///< off-route / wrong-way at most this often, s
  double wrong_way_deg = 120.0;        ///< heading this far from the route direction is wrong, deg
  double wrong_way_hold_s = 2.0;       ///< ... for at least this long, s
  /// Heading corrections on a leg: the direction to the route point pursuit_m ahead differs
  /// from the user's heading by more than correct_deg for correct_hold_s: "Bear left,
  /// 11 o'clock." (at most every correct_every_s, not within correct_settle_s of an action).
  double correct_deg = 30.0;
  double correct_hold_s = 1.0;
  double correct_every_s = 4.0;
  double correct_settle_s = 3.0;
  double pursuit_m = 2.0;
  double poi_range_m = 5.0;      ///< announce landmarks within this distance, m
  double poi_abeam_m = 1.5;      ///< ... when within this arc length of abeam, m
  double poi_min_gap_s = 20.0;   ///< at most one landmark announcement per this time, s
  double poi_same_gap_s = 60.0;  ///< the same landmark not again within this time, s
  /// "You have arrived" when the user, reacting in lead_s, will stop within arrive_m of the
  /// destination and no more than arrive_ahead_m short of it along their heading, m ...
  /// (The reaction spreads the stop both ways; aiming the stop at the point, not 0.6 m
  /// before it, keeps both ends of the spread close.)
  double arrive_m = 0.6;
  double arrive_ahead_m = 0.1;
  /// Where the user stops: a user slowed by a turn speeds up again at about this rate toward
  /// the speed they walked at before (people regain walking speed within 1-2 s), m/s^2
  double gait_accel_mps2 = 0.7;
  double arrive_radius_m = 1.0;  ///< ... or stands (below standing_mps) within this of it, m
  /// ... or the stop point passes it this close and recedes (arrive_radius_m after a turn to
  /// it), m
  double arrive_pass_m = 0.8;
  /// Within this of the destination, a stop point level with or past it but wide of it gets
  /// "Turn right now." toward it (not within approach_settle_s of the last action), m
  double approach_m = 3.0;
  double approach_settle_s = 2.0;
  double approach_max_turn_deg_s = 20.0;  ///< ... and only while turning slower than this, deg/s
  /// Homing on the last leg: between home_min_m and home_m from the destination the heading
  /// corrections aim at the destination itself and are given when the user's line would miss
  /// it by more than home_miss_m at an angle over home_deg (not only beyond correct_deg), m
  double home_m = 5.0;
  double home_min_m = 1.5;
  double home_miss_m = 0.5;
  double home_deg = 20.0;
  double standing_mps = 0.3;       ///< slower than this counts as standing, m/s
  double align_deg = 15.0;         ///< tick when heading is this close to the new leg, deg
  double align_window_s = 10.0;    ///< look for alignment this long after a turn, s
  double words_per_s = 2.5;        ///< speech rate used to estimate message length, 1/s
  double speech_gap_s = 0.5;       ///< silence after each message, s
  double stale_s = 6.0;            ///< queued info/leg messages older than this are dropped, s
  double hazard_stale_s = 3.0;     ///< queued hazards older than this are dropped, s
  double uncertain_sigma_m = 1.5;  ///< position sigma above which distances get "about", m
  bool clock_positions = false;    ///< landmarks as "at 2 o'clock" instead of left/right
  bool preview = true;             ///< say the route summary first
  Verbosity verbosity = Verbosity::kNormal;
  TurnWordParams turn_words;
  DistanceWordParams distance_words;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// The engine. Not thread-safe: one owner calls update() from one thread, in time order.
class InstructionEngine {
 public:
  /// Throws InputError if params are invalid. The route must be finalized.
  explicit InstructionEngine(Route route, const InstructionParams& params = {});

  /// Advances to time t_ns with the user's current pose; returns the events released now
  /// (at most one spoken message per call, plus haptic-only ticks).
  /// position_sigma_m: 1-sigma position uncertainty, m (0 if unknown).
  std::vector<GuidanceEvent> update(const PlanPose& pose, TimeNs t_ns,
                                    double position_sigma_m = 0.0);
  /// A hazard from perception; spoken next (ahead of anything queued). With `interrupt`
  /// ("Stop") it cuts off the message being spoken instead of waiting for it.
  void pushHazard(const std::string& text, TimeNs t_ns, std::optional<double> bearing_rad = {},
                  std::optional<double> distance_m = {}, HapticCode haptic = HapticCode::kStop,
                  bool interrupt = false);
  /// Replaces the route (after a re-plan), keeping rate limits; the next update starts it.
  void setRoute(Route route);
  /// The last spoken event, re-released at t_ns (the user asked "repeat").
  std::optional<GuidanceEvent> repeatLast(TimeNs t_ns);
  /// Drops anything queued and frees the speech channel (the user said "stop").
  void stopSpeech(TimeNs t_ns);

  /// True after kReplan until setRoute().
  bool replanRequested() const { return replan_requested_; }
  bool arrived() const { return arrived_; }
  /// Progress along the route, m.
  double progress() const { return s_; }
  const Route& route() const { return route_; }
  /// "2 turns, about 45 metres, past Room 301 and Elevator."
  std::string preview() const;
  /// Spoken messages dropped as stale or superseded so far.
  int droppedCount() const { return dropped_; }

 private:
  struct Decision {
    enum Type { kTurn, kFloor, kDestination } type = kTurn;
    double s = 0;      ///< arc length, m
    double angle = 0;  ///< turn angle, rad, left +
    int to_floor = 0;
    std::string transition;
    double out_dir = 0;  ///< direction of the leg after it, rad
    double now_m = 0;    ///< "now" this far before it, m
    bool announced = false, now_said = false;
  };
  struct Candidate {
    GuidanceEvent event;
    int decision = -1;
    int landmark = -1;
    TimeNs created = 0;
    bool yielded = false;   ///< a route message that has waited behind a hazard already
    bool approach = false;  ///< the turn toward the destination from close by
  };
  struct LandmarkState {
    std::optional<TimeNs> last_said;
    bool left_range = false;
  };

  void buildDecisions();
  /// "Off route. Turn left." from this pose (turn word toward the route's nearest point).
  Candidate offRouteMessage(const PlanPose& pose, TimeNs t) const;
  void submit(Candidate c, TimeNs t, std::vector<GuidanceEvent>* out);
  void release(Candidate c, TimeNs t, std::vector<GuidanceEvent>* out);
  bool stale(const Candidate& c, TimeNs t) const;
  void onDropped(const Candidate& c);
  /// deferred_ -> pending_ (pending_ is empty).
  void promoteDeferred(TimeNs t);
  Candidate make(EventKind kind, std::string text, HapticCode haptic, int priority, TimeNs t) const;
  std::string dist(double m) const;
  std::string landmarkPhrase(const RouteLandmark& lm, double bearing) const;
  void guideOnRoute(const PlanPose& pose, const RouteProjection& proj, TimeNs t,
                    std::vector<Candidate>* cands);
  void checkLandmarks(const PlanPose& pose, TimeNs t, std::vector<Candidate>* cands);
  /// Distance before a point at which "now" is said at the current speed, capped at cap_m.
  double leadDistance(double cap_m) const;
  /// How far the user walks in lead_s from now (speeding up again toward cruise_), m.
  double stopTravel() const;
  void trackSpeed(const PlanPose& pose, TimeNs t);

  Route route_;
  InstructionParams p_;
  std::vector<Decision> decisions_;
  std::vector<LandmarkState> lm_state_;
  size_t next_ = 0;  ///< index of the next decision not yet passed
  double s_ = 0.0;
  double leg_start_s_ = 0.0, last_reassure_s_ = 0.0;
  bool started_ = false, leg_pending_ = true, orient_next_leg_ = true;
  bool arrived_ = false, replan_requested_ = false, off_route_ = false, uncertain_ = false;
  std::optional<int> waiting_floor_;
  std::optional<TimeNs> last_off_route_t_, last_wrong_way_t_, wrong_way_since_, last_poi_t_;
  std::optional<TimeNs> last_uncertain_t_;
  std::optional<double> align_dir_;
  TimeNs align_until_ = 0;
  double sigma_ = 0.0;
  double speed_ = 0.0;     ///< smoothed walking speed, m/s
  double cruise_ = 0.0;    ///< the speed the user walks at when not slowed, m/s
  double yaw_rate_ = 0.0;  ///< smoothed turning rate, rad/s (magnitude)
  std::optional<PlanPose> last_pose_;
  TimeNs last_pose_t_ = 0;
  std::optional<TimeNs> heading_off_since_, last_correct_t_, last_action_t_;
  int approach_turns_ = 0;                ///< turns toward the destination given on this route
  std::optional<double> last_stop_dist_;  ///< where the user would stop, to the destination, m
  TimeNs busy_until_ = 0;
  std::optional<Candidate> pending_;
  /// Next after pending_: a route message a hazard went ahead of, or a hazard waiting behind
  /// a route message that has yielded once (pushHazard, submit).
  std::optional<Candidate> deferred_;
  std::optional<GuidanceEvent> last_spoken_;
  bool last_spoken_approach_ = false;  ///< last_spoken_ is the turn toward the destination
  int dropped_ = 0;
};

}  // namespace wayfinder::nav
