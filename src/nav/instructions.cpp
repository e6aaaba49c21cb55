#include <wayfinder/nav/instructions.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

TimeNs sec(double s) { return static_cast<TimeNs>(std::llround(s * 1e9)); }

std::string capitalize(std::string s) {
  if (!s.empty()) s[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(s[0])));
  return s;
}

int wordCount(const std::string& text) {
  std::istringstream is(text);
  std::string w;
  int n = 0;
  while (is >> w) ++n;
  return n;
}

double headingTo(const Eigen::Vector2d& from, const Eigen::Vector2d& to) {
  const Eigen::Vector2d d = to - from;
  return std::atan2(d.y(), d.x());
}

}  // namespace

const char* eventKindName(EventKind kind) {
  switch (kind) {
    case EventKind::kPreview:
      return "preview";
    case EventKind::kLeg:
      return "leg";
    case EventKind::kTurnAhead:
      return "turn_ahead";
    case EventKind::kTurnNow:
      return "turn_now";
    case EventKind::kReassure:
      return "reassure";
    case EventKind::kPoi:
      return "poi";
    case EventKind::kFloorChange:
      return "floor_change";
    case EventKind::kFloorReached:
      return "floor_reached";
    case EventKind::kApproach:
      return "approach";
    case EventKind::kArrived:
      return "arrived";
    case EventKind::kOffRoute:
      return "off_route";
    case EventKind::kBackOnRoute:
      return "back_on_route";
    case EventKind::kWrongWay:
      return "wrong_way";
    case EventKind::kReplan:
      return "replan";
    case EventKind::kUncertain:
      return "uncertain";
    case EventKind::kAlign:
      return "align";
    case EventKind::kHazard:
      return "hazard";
    case EventKind::kHeading:
      return "heading";
  }
  return "unknown";
}

nlohmann::json toJson(const GuidanceEvent& e) {
  nlohmann::json j;
  j["kind"] = eventKindName(e.kind);
  j["text"] = e.text;
  j["haptic"] = hapticName(e.haptic);
  j["haptic_hz"] = hapticFrequencyHz(e.haptic);
  j["vibrate_ms"] = hapticVibratePattern(e.haptic);
  j["priority"] = e.priority;
  j["t_ns"] = e.t_ns;
  j["interrupt"] = e.interrupt;
  if (e.bearing_rad) {
    j["bearing_deg"] = std::round(*e.bearing_rad / kDeg * 10.0) / 10.0;
    j["clock"] = clockHour(*e.bearing_rad);
  }
  if (e.distance_m) j["distance_m"] = std::round(*e.distance_m * 100.0) / 100.0;
  return j;
}

std::string InstructionParams::validate() const {
  if (!(now_m > 0 && announce_m > now_m)) return "need 0 < now_m < announce_m";
  if (door_clear_m < 0) return "door_clear_m must be >= 0";
  if (!(turn_from_heading_max_deg >= 0)) return "turn_from_heading_max_deg must be >= 0";
  if (!(lead_s >= 0 && min_now_m > 0 && min_now_m <= now_m))
    return "need lead_s >= 0 and 0 < min_now_m <= now_m";
  if (!(correct_deg > 0 && correct_deg < wrong_way_deg && correct_hold_s >= 0 &&
        correct_every_s >= 0 && correct_settle_s >= 0 && pursuit_m > 0))
    return "bad heading-correction settings";
  if (!(arrive_radius_m >= arrive_pass_m && arrive_pass_m >= arrive_m && standing_mps >= 0))
    return "need arrive_m <= arrive_pass_m <= arrive_radius_m and standing_mps >= 0";
  if (!(arrive_ahead_m >= 0 && gait_accel_mps2 >= 0))
    return "arrive_ahead_m and gait_accel_mps2 must be >= 0";
  if (!(home_m >= home_min_m && home_min_m >= 0 && home_miss_m > 0 && home_deg > 0))
    return "need 0 <= home_min_m <= home_m, home_miss_m > 0 and home_deg > 0";
  if (!(approach_m > 0 && approach_settle_s >= 0 && approach_max_turn_deg_s > 0))
    return "need approach_m > 0, approach_settle_s >= 0 and approach_max_turn_deg_s > 0";
  if (!(pass_m >= 0 && leg_merge_m >= 0)) return "pass_m and leg_merge_m must be >= 0";
  if (!(reassure_every_m > 0 && reassure_skip_first_m >= 0)) return "bad reassurance distances";
  if (!(off_route_m > back_on_route_m && replan_m >= off_route_m && back_on_route_m > 0))
    return "need 0 < back_on_route_m < off_route_m <= replan_m";
  if (!(wrong_way_deg > 90 && wrong_way_deg <= 180)) return "wrong_way_deg must be in (90, 180]";
  if (!(poi_range_m > 0 && poi_abeam_m > 0 && poi_min_gap_s >= 0 && poi_same_gap_s >= 0))
    return "bad landmark announcement settings";
  if (!(arrive_m > 0 && align_deg > 0 && words_per_s > 0 && speech_gap_s >= 0 && stale_s > 0 &&
        hazard_stale_s > 0 && wrong_way_hold_s >= 0 && off_route_repeat_s >= 0))
    return "arrive_m, align_deg, words_per_s, stale_s must be > 0";
  if (auto e = turn_words.validate(); !e.empty()) return "turn_words: " + e;
  if (auto e = distance_words.validate(); !e.empty()) return "distance_words: " + e;
  return {};
}

InstructionEngine::InstructionEngine(Route route, const InstructionParams& params)
    : route_(std::move(route)), p_(params) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("instruction params: " + e);
  WF_ASSERT(route_.cum_s.size() == route_.waypoints.size(), "Route::finalize() not called");
  buildDecisions();
}

void InstructionEngine::setRoute(Route route) {
  WF_ASSERT(route.cum_s.size() == route.waypoints.size(), "Route::finalize() not called");
  route_ = std::move(route);
  buildDecisions();
  next_ = 0;
  s_ = 0;
  leg_pending_ = true;
  orient_next_leg_ = true;
  arrived_ = false;
  replan_requested_ = false;
  off_route_ = false;
  waiting_floor_.reset();
  align_dir_.reset();
  heading_off_since_.reset();
  last_stop_dist_.reset();
  approach_turns_ = 0;
  // A queued message about the old route is meaningless now.
  if (pending_ && pending_->event.kind != EventKind::kHazard &&
      pending_->event.kind != EventKind::kOffRoute) {
    pending_.reset();
    ++dropped_;
  }
  if (deferred_ && deferred_->event.kind != EventKind::kHazard) {
    deferred_.reset();
    ++dropped_;
  }
  for (auto& st : lm_state_) st = {};
}

void InstructionEngine::buildDecisions() {
  decisions_.clear();
  lm_state_.assign(route_.landmarks.size(), {});
  const auto& w = route_.waypoints;
  auto dir = [&](size_t i) { return headingTo(w[i].p, w[i + 1].p); };
  for (size_t i = 1; i + 1 < w.size(); ++i) {
    if (route_.isFloorChange(i)) {
      Decision d;
      d.type = Decision::kFloor;
      d.s = route_.cum_s[i];
      d.to_floor = w[i + 1].floor;
      d.transition = w[i + 1].transition.empty() ? w[i].transition : w[i + 1].transition;
      if (d.transition.empty()) d.transition = "elevator";
      d.out_dir = i + 2 < w.size() ? dir(i + 1) : 0.0;
      d.now_m = p_.now_m;
      decisions_.push_back(d);
      continue;
    }
    if (route_.isFloorChange(i - 1)) continue;  // leaving the elevator: the leg just starts
    const double angle = wrapAngle(dir(i) - dir(i - 1));
    if (classifyTurn(angle, p_.turn_words) == TurnClass::kStraight) continue;
    Decision d;
    d.type = Decision::kTurn;
    d.s = route_.cum_s[i];
    d.angle = angle;
    d.out_dir = dir(i);
    // A turn right after a doorway is given once the user is through it: turning early
    // walks into the wall beside the door (closed-loop trials showed it).
    d.now_m = p_.now_m;
    for (size_t j = i + 1; j-- > 0;) {
      const double back = route_.cum_s[i] - route_.cum_s[j];
      if (back >= p_.now_m) break;
      if (w[j].door) d.now_m = std::max(0.3, std::min(d.now_m, back - p_.door_clear_m));
    }
    decisions_.push_back(d);
  }
  Decision dest;
  dest.type = Decision::kDestination;
  dest.s = route_.length();
  dest.now_m = p_.now_m;
  decisions_.push_back(dest);
}

double InstructionEngine::leadDistance(double cap_m) const {
  return std::min(cap_m, std::max(p_.min_now_m, speed_ * p_.lead_s));
}

double InstructionEngine::stopTravel() const {
  const double T = p_.lead_s, v0 = speed_, a = p_.gait_accel_mps2;
  if (v0 <= p_.standing_mps || v0 >= cruise_ || a <= 0) return v0 * T;
  const double tr = (cruise_ - v0) / a;  // time to be back at the walking speed
  if (tr >= T) return v0 * T + 0.5 * a * T * T;
  return v0 * tr + 0.5 * a * tr * tr + cruise_ * (T - tr);
}

void InstructionEngine::trackSpeed(const PlanPose& pose, TimeNs t) {
  constexpr double kTauS = 0.5, kMaxMps = 2.5;  // a jump of the estimate is not walking
  if (last_pose_ && t > last_pose_t_ && last_pose_->floor == pose.floor) {
    const double dt = nsToSeconds(t - last_pose_t_);
    const double v = std::min(kMaxMps, (pose.p - last_pose_->p).norm() / dt);
    const double w = std::abs(wrapAngle(pose.yaw - last_pose_->yaw)) / dt;
    speed_ += (1.0 - std::exp(-dt / kTauS)) * (v - speed_);
    yaw_rate_ += (1.0 - std::exp(-dt / kTauS)) * (w - yaw_rate_);
    // The walking speed: follows a faster pace within a second, a slower one only slowly, and
    // not while standing.
    constexpr double kUpS = 1.0, kDownS = 10.0;
    if (speed_ > cruise_)
      cruise_ += (1.0 - std::exp(-dt / kUpS)) * (speed_ - cruise_);
    else if (speed_ > p_.standing_mps)
      cruise_ += (1.0 - std::exp(-dt / kDownS)) * (speed_ - cruise_);
  }
  last_pose_ = pose;
  last_pose_t_ = t;
}

std::string InstructionEngine::dist(double m) const {
  return distancePhrase(m, sigma_ > p_.uncertain_sigma_m, p_.distance_words);
}

InstructionEngine::Candidate InstructionEngine::make(EventKind kind, std::string text,
                                                     HapticCode haptic, int priority,
                                                     TimeNs t) const {
  Candidate c;
  c.event.kind = kind;
  c.event.text = std::move(text);
  c.event.haptic = haptic;
  c.event.priority = priority;
  c.created = t;
  c.decision = static_cast<int>(next_);
  return c;
}

std::string InstructionEngine::preview() const {
  int turns = 0;
  std::vector<std::string> floors;
  for (const auto& d : decisions_) {
    if (d.type == Decision::kTurn) ++turns;
    if (d.type == Decision::kFloor)
      floors.push_back("the " + d.transition + " to floor " + route_.floorLabel(d.to_floor));
  }
  std::string text = (turns == 0 ? std::string("No turns, ")
                                 : std::to_string(turns) + (turns == 1 ? " turn, " : " turns, ")) +
                     distancePhrase(route_.length(), true, p_.distance_words);
  if (!floors.empty()) {
    text += ", taking ";
    for (size_t i = 0; i < floors.size(); ++i) text += (i ? " and " : "") + floors[i];
  }
  std::vector<std::string> past;
  // Landmarks the user is already standing at (the start's own door or place) are not
  // "passed"; the preview names the next ones.
  constexpr double kAtStartM = 3.0;
  for (const auto& lm : route_.landmarks)
    if (lm.name != route_.destination_name && lm.s > kAtStartM && past.size() < 2)
      past.push_back(lm.name);
  if (!past.empty()) {
    text += ", past ";
    for (size_t i = 0; i < past.size(); ++i) text += (i ? " and " : "") + past[i];
  }
  return text + ".";
}

std::string InstructionEngine::landmarkPhrase(const RouteLandmark& lm, double bearing) const {
  const bool is_room = lm.kind == "room" || lm.kind == "office";
  if (p_.clock_positions) return lm.name + " at " + std::to_string(clockHour(bearing)) + " o'clock";
  const double a = std::abs(bearing);
  std::string where = a < 30 * kDeg    ? "ahead"
                      : a > 150 * kDeg ? "behind you"
                      : bearing > 0    ? "on your left"
                                       : "on your right";
  return lm.name + (is_room ? " is " : " ") + where;
}

void InstructionEngine::release(Candidate c, TimeNs t, std::vector<GuidanceEvent>* out) {
  c.event.t_ns = t;
  if (!c.event.text.empty()) {
    const double dur = wordCount(c.event.text) / p_.words_per_s + p_.speech_gap_s;
    busy_until_ = t + sec(dur);
    last_spoken_ = c.event;
    last_spoken_approach_ = c.approach;
    switch (c.event.kind) {  // things the user acts on: corrections wait until done
      case EventKind::kTurnNow:
      case EventKind::kLeg:
      case EventKind::kOffRoute:
      case EventKind::kWrongWay:
      case EventKind::kHeading:
      case EventKind::kBackOnRoute:
        last_action_t_ = t;
        break;
      default:
        break;
    }
  }
  out->push_back(c.event);
}

void InstructionEngine::submit(Candidate c, TimeNs t, std::vector<GuidanceEvent>* out) {
  if (c.event.text.empty()) {  // haptic-only: never waits for speech
    release(std::move(c), t, out);
    return;
  }
  if (t >= busy_until_ && !pending_) {
    release(std::move(c), t, out);
    return;
  }
  // A turn due now cuts off a mere announcement or remark rather than wait and go stale.
  const bool due_now = c.event.kind == EventKind::kTurnNow ||
                       c.event.kind == EventKind::kFloorChange ||
                       c.event.kind == EventKind::kArrived;
  // The arrival also cuts off an off-route or other route message: the user is there now.
  const bool arrival = c.event.kind == EventKind::kArrived;
  auto yields = [&](const GuidanceEvent& e) {
    return e.priority < kPriorityUrgent ||
           (arrival && e.kind != EventKind::kHazard && e.kind != EventKind::kArrived &&
            e.kind != EventKind::kTurnNow);
  };
  // ... and the turn toward the destination from close by: the user who turned is there.
  const bool cuts_last =
      last_spoken_ && (yields(*last_spoken_) || (arrival && last_spoken_approach_));
  if (due_now && t < busy_until_ && cuts_last && (!pending_ || yields(pending_->event))) {
    if (pending_) onDropped(*pending_);
    pending_.reset();
    c.event.interrupt = true;
    release(std::move(c), t, out);
    return;
  }
  // The arrival is said once (arrived_ is set): a queued hazard never drops it.
  if (!pending_ || c.event.priority >= pending_->event.priority ||
      c.event.kind == EventKind::kArrived) {
    c.yielded = (pending_ && pending_->yielded) ||
                (t < busy_until_ && last_spoken_ && last_spoken_->kind == EventKind::kHazard);
    if (pending_) onDropped(*pending_);
    if (deferred_ && deferred_->event.kind != EventKind::kHazard) {  // the arrival: alone
      onDropped(*deferred_);
      deferred_.reset();
    }
    pending_ = std::move(c);
  } else if (pending_->event.kind == EventKind::kHazard && c.event.priority >= kPriorityUrgent &&
             !pending_->event.interrupt) {
    // A turn due now goes before a warning not yet begun (which follows it), not after it.
    if (deferred_) onDropped(*deferred_);
    deferred_ = std::move(*pending_);
    c.yielded = true;
    pending_ = std::move(c);
  } else if (pending_->event.kind == EventKind::kHazard && !deferred_) {
    c.yielded = true;  // a route message waits behind the hazard; no later hazard goes first
    deferred_ = std::move(c);
  } else {
    onDropped(c);
  }
}

void InstructionEngine::onDropped(const Candidate& c) {
  ++dropped_;
  // A superseded turn instruction is generated again while it still applies.
  if (c.decision != static_cast<int>(next_) || c.decision < 0) return;
  Decision& d = decisions_[c.decision];
  if (c.event.kind == EventKind::kTurnNow) d.now_said = false;
  if (c.event.kind == EventKind::kTurnAhead) d.announced = false;
  if (c.event.kind == EventKind::kFloorChange) {
    d.now_said = false;
    waiting_floor_.reset();
  }
}

bool InstructionEngine::stale(const Candidate& c, TimeNs t) const {
  const double age = nsToSeconds(t - c.created);
  switch (c.event.kind) {
    case EventKind::kHazard:
      return age > p_.hazard_stale_s;
    case EventKind::kTurnAhead:
      return c.decision != static_cast<int>(next_) ||
             decisions_[next_].s - s_ <= decisions_[next_].now_m;
    case EventKind::kTurnNow:
    case EventKind::kFloorChange:
      return c.decision != static_cast<int>(next_);
    case EventKind::kOffRoute:
      return !off_route_;
    case EventKind::kWrongWay:
      return age > p_.stale_s;
    case EventKind::kArrived:
    case EventKind::kReplan:
    case EventKind::kPreview:
      return false;
    default:
      return age > p_.stale_s || c.decision != static_cast<int>(next_);
  }
}

void InstructionEngine::pushHazard(const std::string& text, TimeNs t_ns,
                                   std::optional<double> bearing_rad,
                                   std::optional<double> distance_m, HapticCode haptic,
                                   bool interrupt) {
  Candidate c = make(EventKind::kHazard, text, haptic, kPriorityHazard, t_ns);
  c.event.interrupt = interrupt;
  c.event.bearing_rad = bearing_rad;
  c.event.distance_m = distance_m;
  if (pending_ && pending_->event.kind == EventKind::kArrived) {
    ++dropped_;  // the arrival goes first (it is generated once)
    return;
  }
  // A route message is never lost to a hazard: it waits behind one hazard (deferred_), and
  // once it has, later hazards wait behind it unless they interrupt ("Stop", "Veer").
  const bool route_waits = pending_ && pending_->event.kind != EventKind::kHazard;
  if (route_waits && pending_->yielded && !interrupt) {
    if (deferred_) onDropped(*deferred_);  // an older hazard: superseded
    deferred_ = std::move(c);
    return;
  }
  if (route_waits) {
    if (deferred_) onDropped(*deferred_);
    deferred_ = std::move(*pending_);
    deferred_->yielded = true;
  } else if (pending_) {
    onDropped(*pending_);  // an older hazard: superseded
  }
  pending_ = std::move(c);  // released at the next update once the channel is free
}

void InstructionEngine::promoteDeferred(TimeNs t) {
  if (!deferred_) return;
  Candidate d = std::move(*deferred_);
  deferred_.reset();
  if (!stale(d, t)) {
    pending_ = std::move(d);
    return;
  }
  // A route message gone stale while it waited is composed again (a leg with the distance
  // left now; a turn while it still applies).
  onDropped(d);
  if (d.event.kind == EventKind::kLeg && d.decision == static_cast<int>(next_)) leg_pending_ = true;
}

std::optional<GuidanceEvent> InstructionEngine::repeatLast(TimeNs t_ns) {
  if (!last_spoken_) return std::nullopt;
  std::vector<GuidanceEvent> out;
  Candidate c;
  c.event = *last_spoken_;
  c.created = t_ns;
  release(std::move(c), t_ns, &out);
  return out.front();
}

void InstructionEngine::stopSpeech(TimeNs t_ns) {
  if (pending_) onDropped(*pending_);
  pending_.reset();
  if (deferred_) onDropped(*deferred_);
  deferred_.reset();
  busy_until_ = t_ns;
}

InstructionEngine::Candidate InstructionEngine::offRouteMessage(const PlanPose& pose,
                                                                TimeNs t) const {
  const auto proj = route_.project(pose, s_ - 2.0);
  const RouteArea* foreign = route_.foreignAreaAt(pose);
  std::string text = foreign && !foreign->name.empty()
                         ? "Off route, you are in " + foreign->name + "."
                         : std::string("Off route.");
  HapticCode h = HapticCode::kStop;
  std::optional<double> bearing;
  if (proj) {
    bearing = wrapAngle(headingTo(pose.p, proj->closest) - pose.yaw);
    const TurnClass tc = classifyTurn(*bearing, p_.turn_words);
    text += tc == TurnClass::kStraight ? " The route is ahead."
                                       : " " + capitalize(turnPhrase(tc)) + ".";
    h = turnHaptic(tc);
  }
  Candidate c = make(EventKind::kOffRoute, text, h, kPriorityUrgent, t);
  c.event.bearing_rad = bearing;
  if (proj) c.event.distance_m = proj->lateral;
  return c;
}

std::vector<GuidanceEvent> InstructionEngine::update(const PlanPose& pose, TimeNs t,
                                                     double position_sigma_m) {
  std::vector<GuidanceEvent> out;
  sigma_ = position_sigma_m;
  trackSpeed(pose, t);
  // The queued message goes first once the previous one is finished.
  if (!pending_) promoteDeferred(t);
  if (pending_ && (t >= busy_until_ || pending_->event.interrupt)) {
    Candidate c = std::move(*pending_);
    pending_.reset();
    if (stale(c, t)) {
      ++dropped_;  // stale: not regenerated
    } else {
      // Where the route lies is said from where the user stands and faces now, not from
      // where they were when the message was queued (they may have turned meanwhile).
      if (c.event.kind == EventKind::kOffRoute) c = offRouteMessage(pose, c.created);
      release(std::move(c), t, &out);
    }
    promoteDeferred(t);  // what waited behind it is next
  }
  if (arrived_) return out;

  std::vector<Candidate> cands;
  if (!started_) {
    started_ = true;
    if (p_.preview)
      cands.push_back(
          make(EventKind::kPreview, preview(), HapticCode::kNone, kPriorityInstruction, t));
  }

  // Uncertainty is said once when it starts (at most every off_route_repeat_s).
  const bool uncertain = position_sigma_m > p_.uncertain_sigma_m;
  if (uncertain && !uncertain_ &&
      (!last_uncertain_t_ || nsToSeconds(t - *last_uncertain_t_) >= p_.off_route_repeat_s)) {
    cands.push_back(make(EventKind::kUncertain, "Position uncertain.", HapticCode::kNone,
                         kPriorityInstruction, t));
    last_uncertain_t_ = t;
  }
  uncertain_ = uncertain;

  if (waiting_floor_) {
    if (pose.floor != *waiting_floor_) {
      for (auto& c : cands) submit(std::move(c), t, &out);
      return out;
    }
    cands.push_back(make(EventKind::kFloorReached,
                         "Floor " + route_.floorLabel(*waiting_floor_) + ".", HapticCode::kNone,
                         kPriorityInstruction, t));
    waiting_floor_.reset();
    ++next_;
    leg_pending_ = true;
    orient_next_leg_ = true;
  }

  const auto proj = route_.project(pose, s_ - 2.0);
  const double lateral = proj ? proj->lateral : std::numeric_limits<double>::infinity();
  // Inside a room the route does not use (through a side door): off route at once.
  const RouteArea* foreign = route_.foreignAreaAt(pose);

  // Off route: declare, then ask for a new route; nothing else is said meanwhile. Close to
  // the destination on its leg the off-route state ends early: the last metres are guided
  // to the point itself (homing, the approach turn, the arrival).
  const bool near_goal = decisions_[next_].type == Decision::kDestination &&
                         (pose.p - route_.waypoints.back().p).norm() <= p_.approach_m;
  if (foreign || (lateral > p_.off_route_m && !near_goal) ||
      (off_route_ && lateral > p_.back_on_route_m && !near_goal)) {
    const bool repeat_ok =
        !last_off_route_t_ || nsToSeconds(t - *last_off_route_t_) >= p_.off_route_repeat_s;
    if ((foreign || (lateral > p_.off_route_m && !near_goal)) && (!off_route_ || repeat_ok)) {
      off_route_ = true;
      last_off_route_t_ = t;
      cands.push_back(offRouteMessage(pose, t));
    }
    if ((foreign || lateral > p_.replan_m) && !replan_requested_) {
      replan_requested_ = true;
      // Said unless the off-route message goes with it (one urgent message, not two).
      const bool said = std::any_of(cands.begin(), cands.end(), [](const Candidate& c) {
        return c.event.kind == EventKind::kOffRoute;
      });
      cands.push_back(make(EventKind::kReplan, said ? "" : "Finding a new route.",
                           HapticCode::kNone, kPriorityUrgent, t));
    }
    std::stable_sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) {
      return a.event.priority > b.event.priority;
    });
    for (auto& c : cands) submit(std::move(c), t, &out);
    return out;
  }
  if (off_route_) {
    off_route_ = false;
    cands.push_back(
        make(EventKind::kBackOnRoute, "Back on route.", HapticCode::kStraight, kPriorityUrgent, t));
    leg_pending_ = true;
    orient_next_leg_ = true;  // the user faces the route, not along it
  }

  s_ = proj->s;
  guideOnRoute(pose, *proj, t, &cands);
  std::stable_sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) {
    return a.event.priority > b.event.priority;
  });
  for (auto& c : cands) submit(std::move(c), t, &out);
  return out;
}

void InstructionEngine::guideOnRoute(const PlanPose& pose, const RouteProjection& proj, TimeNs t,
                                     std::vector<Candidate>* cands) {
  // Turns behind us are passed.
  while (next_ < decisions_.size() && decisions_[next_].type == Decision::kTurn &&
         s_ > decisions_[next_].s + p_.pass_m) {
    ++next_;
    leg_pending_ = true;
  }
  WF_ASSERT(next_ < decisions_.size(), "destination decision missing");
  Decision& d = decisions_[next_];
  const double remaining = d.s - s_;
  // "Now" early enough that a user reacting in lead_s turns (or stops) at the point.
  const double now_m = leadDistance(d.now_m);

  // Alignment tick after a turn: the user faces the new leg.
  if (align_dir_ && t <= align_until_ &&
      std::abs(wrapAngle(pose.yaw - *align_dir_)) <= p_.align_deg * kDeg) {
    cands->push_back(make(EventKind::kAlign, "", HapticCode::kTick, kPriorityInfo, t));
    align_dir_.reset();
  }

  // Wrong way: facing far from the route direction for a while.
  const double heading_err = std::abs(wrapAngle(pose.yaw - proj.direction));
  if (heading_err > p_.wrong_way_deg * kDeg && remaining > p_.now_m) {
    if (!wrong_way_since_) wrong_way_since_ = t;
    if (nsToSeconds(t - *wrong_way_since_) >= p_.wrong_way_hold_s &&
        (!last_wrong_way_t_ || nsToSeconds(t - *last_wrong_way_t_) >= p_.off_route_repeat_s)) {
      last_wrong_way_t_ = t;
      cands->push_back(make(EventKind::kWrongWay, "You may be going the wrong way. Turn around.",
                            HapticCode::kStop, kPriorityUrgent, t));
    }
  } else {
    wrong_way_since_.reset();
  }

  // Heading correction on a leg: the user walks away from the route point ahead (veer, an
  // over-rotated turn, a wall followed the wrong way). Not near the next turn or the end,
  // and not before the last instruction has been carried out. On the last metres of a
  // straight last leg (homing) the aim is the destination itself: a user whose line would
  // pass it wide (drifted to the far side of a corridor) is turned to it before the end,
  // where only a turn on the spot would be left.
  const Eigen::Vector2d goal = route_.waypoints.back().p;
  const double goal_dist = (pose.p - goal).norm();
  const bool homing = d.type == Decision::kDestination && goal_dist <= p_.home_m &&
                      goal_dist >= p_.home_min_m && d.s - s_ <= goal_dist + 0.2;
  if ((homing || d.s - s_ > std::max(1.0, now_m + 0.5)) && speed_ > 0.2 &&
      (!last_action_t_ || nsToSeconds(t - *last_action_t_) >= p_.correct_settle_s)) {
    const Eigen::Vector2d target = homing ? goal : route_.pointAt(std::min(s_ + p_.pursuit_m, d.s));
    const double err = wrapAngle(headingTo(pose.p, target) - pose.yaw);
    const bool off =
        homing ? std::abs(err) > p_.home_deg * kDeg &&
                     goal_dist * std::sin(std::min(std::abs(err), 0.5 * std::numbers::pi)) >
                         p_.home_miss_m
               : std::abs(err) > p_.correct_deg * kDeg;
    if (off && std::abs(err) <= p_.wrong_way_deg * kDeg) {
      if (!heading_off_since_) heading_off_since_ = t;
      const bool channel = t >= busy_until_ && !pending_ && cands->empty();
      if (channel && nsToSeconds(t - *heading_off_since_) >= p_.correct_hold_s &&
          (!last_correct_t_ || nsToSeconds(t - *last_correct_t_) >= p_.correct_every_s)) {
        last_correct_t_ = t;
        heading_off_since_.reset();
        const std::string text = std::string(err > 0 ? "Bear left, " : "Bear right, ") +
                                 std::to_string(clockHour(err)) + " o'clock.";
        Candidate c =
            make(EventKind::kHeading, text, err > 0 ? HapticCode::kLeft : HapticCode::kRight,
                 kPriorityInstruction, t);
        c.event.bearing_rad = err;
        cands->push_back(std::move(c));
      }
    } else {
      heading_off_since_.reset();
    }
  }

  const bool minimal = p_.verbosity == Verbosity::kMinimal;
  // Non-urgent messages are composed only when they can be spoken now, so their
  // distances are current.
  auto channel_free = [&] {
    return t >= busy_until_ && !pending_ &&
           std::none_of(cands->begin(), cands->end(),
                        [](const Candidate& c) { return !c.event.text.empty(); });
  };
  const bool free = channel_free();
  auto turn_text = [&](const Decision& dd) {
    if (dd.type == Decision::kFloor)
      return "take the " + dd.transition + " to floor " + route_.floorLabel(dd.to_floor);
    return turnPhrase(classifyTurn(dd.angle, p_.turn_words));
  };

  // Arrival: where the user will stop, reacting in lead_s at the current speed, is at the
  // destination (or the user stands close to it). Not from the arc length alone: level with
  // the door but across the corridor is not there.
  const Eigen::Vector2d heading(std::cos(pose.yaw), std::sin(pose.yaw));
  const double travel = stopTravel();
  const Eigen::Vector2d stop_at = pose.p + travel * heading;
  // Passing the destination a little wide, the stop point is closest to it now: better there
  // than walking on. Passing wider than arrive_pass_m, the user is turned to it instead (below);
  // after such a turn a closest pass within arrive_radius_m will do.
  const double stop_dist = (stop_at - goal).norm();
  const double pass_limit = approach_turns_ > 0 ? p_.arrive_radius_m : p_.arrive_pass_m;
  // Just after a turn toward it the stop point swings round: not a pass until the user acted.
  const bool turning_to_it =
      approach_turns_ > 0 && last_action_t_ && nsToSeconds(t - *last_action_t_) < p_.lead_s;
  const bool receding = !turning_to_it && last_stop_dist_ && stop_dist > *last_stop_dist_ &&
                        *last_stop_dist_ <= pass_limit;
  last_stop_dist_ = stop_dist;
  const double stop_short = (goal - stop_at).dot(heading);
  // Turned toward it from close by (after "Turn right now." to it): the user's stop point
  // swings round with the turn; once they face it within arrive_radius_m, a second's walk
  // ends about at it.
  constexpr double kTurnedToItRad = 45.0 * kDeg;
  const bool turned_to_it =
      approach_turns_ > 0 && goal_dist <= p_.arrive_radius_m &&
      std::abs(wrapAngle(headingTo(pose.p, goal) - pose.yaw)) <= kTurnedToItRad;
  if (d.type == Decision::kDestination && remaining <= p_.arrive_radius_m + travel &&
      ((stop_dist <= p_.arrive_m && stop_short <= p_.arrive_ahead_m) || receding || turned_to_it ||
       (goal_dist <= p_.arrive_radius_m && speed_ < p_.standing_mps))) {
    std::string text = "You have arrived.";
    std::optional<double> bearing;
    for (const auto& lm : route_.landmarks) {
      if (lm.name == route_.destination_name && lm.floor == pose.floor) {
        bearing = wrapAngle(headingTo(pose.p, lm.p) - pose.yaw);
        text += " " + landmarkPhrase(lm, *bearing) + ".";
        break;
      }
    }
    if (text == "You have arrived." && !route_.destination_name.empty())
      text = "You have arrived at " + route_.destination_name + ".";
    arrived_ = true;
    Candidate c = make(EventKind::kArrived, text, HapticCode::kStop, kPriorityUrgent, t);
    c.event.bearing_rad = bearing;
    cands->push_back(std::move(c));
    return;
  }

  // The stop point is level with the destination (or past it) but beside it (the far side of
  // the corridor, a wide pass in a hall), or the user walks away from it: turn the user to
  // it, as seen from where the turn will be made (the stop point), then arrive on the way in.
  if (d.type == Decision::kDestination && goal_dist <= p_.approach_m &&
      remaining <= p_.approach_m && stop_short <= 0.0 &&
      yaw_rate_ < p_.approach_max_turn_deg_s * kDeg &&
      (!last_action_t_ || nsToSeconds(t - *last_action_t_) >= p_.approach_settle_s)) {
    const double bearing = wrapAngle(headingTo(stop_at, goal) - pose.yaw);
    const TurnClass tc = classifyTurn(bearing, p_.turn_words);
    if (std::abs(bearing) > p_.correct_deg * kDeg && tc != TurnClass::kStraight) {
      Candidate c = make(EventKind::kTurnNow, capitalize(turnPhrase(tc)) + " now.", turnHaptic(tc),
                         kPriorityUrgent, t);
      c.event.bearing_rad = bearing;
      c.event.distance_m = goal_dist;
      c.approach = true;
      cands->push_back(std::move(c));
      ++approach_turns_;
      return;
    }
  }

  // Leg start: how far to go, or the turn right away on short legs. Also while hazards hold
  // the channel: it then waits behind one (submit), so back-to-back hazards cannot starve it.
  const bool hazards_hold =
      !deferred_ && (!pending_ || pending_->event.kind == EventKind::kHazard) &&
      (t >= busy_until_ || (last_spoken_ && last_spoken_->kind == EventKind::kHazard)) &&
      std::none_of(cands->begin(), cands->end(),
                   [](const Candidate& c) { return !c.event.text.empty(); });
  if (leg_pending_ && (free || hazards_hold)) {
    // Where to face first: on the first leg and after a re-plan, and whenever the user does
    // not face along the leg (a turn over-rotated, a shelf end followed).
    const bool orient =
        orient_next_leg_ || std::abs(wrapAngle(proj.direction - pose.yaw)) > p_.correct_deg * kDeg;
    leg_pending_ = false;
    orient_next_leg_ = false;
    leg_start_s_ = s_;
    last_reassure_s_ = s_;
    std::string prefix;
    if (orient) {
      const TurnClass tc = classifyTurn(proj.direction - pose.yaw, p_.turn_words);
      if (tc != TurnClass::kStraight) prefix = capitalize(turnPhrase(tc)) + ", then ";
    }
    if (remaining > p_.announce_m + p_.leg_merge_m) {
      if (!minimal || !prefix.empty()) {
        std::string text = prefix.empty() ? "Go straight " + dist(remaining)
                                          : prefix + "go straight " + dist(remaining);
        Candidate c =
            make(EventKind::kLeg, text + ".", HapticCode::kStraight, kPriorityInstruction, t);
        c.event.distance_m = remaining;
        cands->push_back(std::move(c));
      }
    } else if (remaining > now_m) {
      d.announced = true;
      std::string text;
      if (d.type == Decision::kDestination)
        text = (route_.destination_name.empty() ? std::string("Destination")
                                                : route_.destination_name) +
               " in " + dist(remaining);
      else
        text = "In " + dist(remaining) + ", " + turn_text(d);
      text = prefix.empty() ? text : prefix + (text[0] == 'I' ? "in" + text.substr(2) : text);
      Candidate c =
          make(d.type == Decision::kDestination ? EventKind::kApproach : EventKind::kTurnAhead,
               text + ".", HapticCode::kNone, kPriorityInstruction, t);
      c.event.distance_m = remaining;
      cands->push_back(std::move(c));
    }
  }

  if (d.type != Decision::kDestination && remaining <= now_m && !d.now_said) {
    d.now_said = d.announced = true;
    Candidate c;
    if (d.type == Decision::kFloor) {
      c = make(EventKind::kFloorChange, capitalize(turn_text(d)) + ".", HapticCode::kStop,
               kPriorityUrgent, t);
      waiting_floor_ = d.to_floor;
    } else {
      // The turn word from where the user faces now (they turn by the word from there): a
      // user who veered or cut the corner would otherwise over-turn by as much. Facing the
      // next leg already (within the straight band), no turn is said; the align tick and
      // heading corrections do the rest.
      double angle = wrapAngle(d.out_dir - pose.yaw);
      TurnClass tc = classifyTurn(angle, p_.turn_words);
      if (std::abs(wrapAngle(angle - d.angle)) > p_.turn_from_heading_max_deg * kDeg) {
        angle = d.angle;  // facing far off (still turning from the last cue): the route's turn
        tc = classifyTurn(angle, p_.turn_words);
      }
      align_dir_ = d.out_dir;
      align_until_ = t + sec(p_.align_window_s);
      if (tc != TurnClass::kStraight) {
        c = make(EventKind::kTurnNow, capitalize(turnPhrase(tc)) + " now.", turnHaptic(tc),
                 kPriorityUrgent, t);
        c.event.bearing_rad = angle;
      }
    }
    if (!c.event.text.empty()) {
      c.event.distance_m = std::max(0.0, remaining);
      cands->push_back(std::move(c));
    }
  } else if (!d.announced && free && remaining <= p_.announce_m && remaining > now_m) {
    d.announced = true;
    std::string text = d.type == Decision::kDestination
                           ? (route_.destination_name.empty() ? std::string("Destination")
                                                              : route_.destination_name) +
                                 " in " + dist(remaining)
                           : "In " + dist(remaining) + ", " + turn_text(d);
    Candidate c =
        make(d.type == Decision::kDestination ? EventKind::kApproach : EventKind::kTurnAhead,
             text + ".", HapticCode::kNone, kPriorityInstruction, t);
    c.event.distance_m = remaining;
    cands->push_back(std::move(c));
  } else if (!minimal && free && !leg_pending_ && remaining > p_.announce_m + p_.leg_merge_m &&
             s_ - last_reassure_s_ >= p_.reassure_every_m &&
             s_ - leg_start_s_ >= p_.reassure_skip_first_m) {
    last_reassure_s_ = s_;
    std::string text = "Continue straight, " + dist(remaining);
    if (p_.verbosity == Verbosity::kDetailed && d.type != Decision::kDestination)
      text += ", then " + turn_text(d);
    Candidate c = make(EventKind::kReassure, text + ".", HapticCode::kNone, kPriorityInfo, t);
    c.event.distance_m = remaining;
    cands->push_back(std::move(c));
  }

  if (!minimal && channel_free()) checkLandmarks(pose, t, cands);
}

void InstructionEngine::checkLandmarks(const PlanPose& pose, TimeNs t,
                                       std::vector<Candidate>* cands) {
  for (size_t i = 0; i < route_.landmarks.size(); ++i) {
    const RouteLandmark& lm = route_.landmarks[i];
    LandmarkState& st = lm_state_[i];
    const double range = (lm.p - pose.p).norm();
    const bool in_range = lm.floor == pose.floor && range <= p_.poi_range_m;
    if (!in_range && st.last_said) st.left_range = true;
    if (!in_range || lm.name == route_.destination_name) continue;
    if (std::abs(lm.s - s_) > p_.poi_abeam_m) continue;
    if (st.last_said && !st.left_range && nsToSeconds(t - *st.last_said) < p_.poi_same_gap_s)
      continue;
    if (last_poi_t_ && nsToSeconds(t - *last_poi_t_) < p_.poi_min_gap_s) continue;
    const double bearing = wrapAngle(headingTo(pose.p, lm.p) - pose.yaw);
    Candidate c = make(EventKind::kPoi, landmarkPhrase(lm, bearing) + ".", HapticCode::kNone,
                       kPriorityInfo, t);
    c.event.bearing_rad = bearing;
    c.event.distance_m = range;
    c.landmark = static_cast<int>(i);
    st.last_said = t;
    st.left_range = false;
    last_poi_t_ = t;
    cands->push_back(std::move(c));
    break;  // one landmark per update
  }
}

}  // namespace wayfinder::nav
