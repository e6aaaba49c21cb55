#include <wayfinder/server/nav_guide.h>

#include <wayfinder/core/error.h>
#include <wayfinder/nav/wording.h>
#include <algorithm>
#include <cmath>
#include <limits>

namespace wayfinder::server {
namespace {

TimeNs secondsNs(double s) { return static_cast<TimeNs>(std::llround(s * 1e9)); }

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

GuideEvent fromNav(const nav::GuidanceEvent& e) {
  GuideEvent g;
  g.t_ns = e.t_ns;
  g.kind = nav::eventKindName(e.kind);
  g.text = e.text;
  if (e.haptic != nav::HapticCode::kNone) g.haptic = nav::hapticName(e.haptic);
  g.vibrate = nav::hapticVibratePattern(e.haptic);
  g.tone_hz = nav::hapticFrequencyHz(e.haptic);
  g.urgent = e.priority >= nav::kPriorityHazard;
  return g;
}

/// One user's guidance: an InstructionEngine fed by the simulated walker.
class NavSessionGuide : public SessionGuide {
 public:
  NavSessionGuide(std::shared_ptr<const map::FloorPlan> plan,
                  std::shared_ptr<const nav::RoutePlanner> planner, const NavGuideParams& params,
                  int start_node, TimeNs now_ns)
      : plan_(std::move(plan)),
        planner_(std::move(planner)),
        params_(params),
        last_real_ns_(now_ns) {
    const auto& n = plan_->nodes().at(start_node);
    pose_.p = n.position;
    pose_.floor = n.floor;
  }

  RouteSummary startRoute(const std::string& query) override {
    // "305", "Room 305", "help desk", "nearest toilet": the planner resolves; of several
    // matches (a kind) the nearest by route wins.
    const auto matches = planner_->resolve(query);
    if (matches.empty())
      throw UnknownDestination("no destination '" + query + "' in " + plan_->name());
    const map::Destination* d = matches.front();
    double best = planner_->cost(pose_, *d);
    for (const auto* m : matches)
      if (const double c = planner_->cost(pose_, *m); c < best) best = c, d = m;
    std::optional<nav::Route> route = planner_->planTo(pose_, *d);  // InputError: unreachable
    if (route->waypoints.size() >= 2)
      pose_.yaw = std::atan2(route->waypoints[1].p.y() - route->waypoints[0].p.y(),
                             route->waypoints[1].p.x() - route->waypoints[0].p.x());
    engine_.emplace(*route, params_.instructions);
    destination_ = d;
    guiding_ = true;
    arrived_ = false;
    s_ = 0.0;
    route_start_sim_ns_ = sim_ns_;
    floor_wait_until_ns_ = 0;
    in_transition_ = false;

    RouteSummary r;
    r.destination_id = d->id;
    r.destination_name = d->name;
    r.length_m = route->length();
    r.turns = countTurns(*route);
    r.preview = d->name + ": " + engine_->preview();
    return r;
  }

  void stop() override {
    if (engine_) engine_->stopSpeech(sim_ns_);
    engine_.reset();
    guiding_ = false;
  }

  GuideStatus status() const override {
    GuideStatus st;
    st.guiding = guiding_;
    st.arrived = arrived_;
    if (destination_) {
      st.destination_id = destination_->id;
      st.destination_name = destination_->name;
    }
    if (engine_ && guiding_)
      st.remaining_m = std::max(0.0, engine_->route().length() - engine_->progress());
    st.x_m = pose_.p.x();
    st.y_m = pose_.p.y();
    st.yaw_rad = pose_.yaw;
    st.floor = pose_.floor;
    st.where = where();
    st.last_instruction = last_text_;
    return st;
  }

  std::vector<GuideEvent> tick(TimeNs now_ns) override {
    std::vector<GuideEvent> out;
    const TimeNs real_dt = std::max<TimeNs>(0, now_ns - last_real_ns_);
    last_real_ns_ = now_ns;
    TimeNs left = static_cast<TimeNs>(static_cast<double>(real_dt) * params_.walker.time_scale);
    const TimeNs step = secondsNs(params_.walker.step_s);
    do {
      const TimeNs dt = std::min(left, step);
      left -= dt;
      sim_ns_ += dt;
      if (!engine_) continue;
      if (!guiding_) {
        if (arrived_ && sim_ns_ <= stop_walking_ns_) walk(dt);  // reacting to "arrived"
        continue;
      }
      walk(dt);
      for (const auto& e : engine_->update(pose_, sim_ns_)) {
        GuideEvent g = fromNav(e);
        if (!g.text.empty()) last_text_ = g.text;
        out.push_back(std::move(g));
      }
      if (engine_->replanRequested()) replan();
      if (engine_->arrived()) {
        guiding_ = false;
        arrived_ = true;
        stop_walking_ns_ = sim_ns_ + secondsNs(params_.walker.reaction_s);
      }
    } while (left > 0);
    return out;
  }

 private:
  // Advances the walker by dt along the route; waits at floor changes (elevator, stairs).
  void walk(TimeNs dt) {
    const nav::Route& route = engine_->route();
    if (sim_ns_ - route_start_sim_ns_ < secondsNs(params_.walker.start_delay_s)) return;
    int floor = pose_.floor;
    if (in_transition_) {
      if (sim_ns_ < floor_wait_until_ns_) return;
      in_transition_ = false;
      pose_.p = route.pointAt(s_ + 1e-6, &floor);
      pose_.floor = floor;
      return;
    }
    const double target = std::min(route.length(), s_ + params_.walker.speed_mps * nsToSeconds(dt));
    const Eigen::Vector2d p = route.pointAt(target, &floor);
    if (floor != pose_.floor) {
      for (size_t i = 0; i + 1 < route.waypoints.size(); ++i)
        if (route.isFloorChange(i) && route.cum_s[i] >= s_ - 1e-9 && route.cum_s[i] <= target) {
          s_ = route.cum_s[i];
          break;
        }
      pose_.p = route.pointAt(s_);
      in_transition_ = true;
      floor_wait_until_ns_ = sim_ns_ + secondsNs(params_.walker.transition_s);
      return;
    }
    const auto proj = route.project({p, pose_.yaw, floor}, s_ - 0.5);
    if (proj) pose_.yaw = proj->direction;
    s_ = target;
    pose_.p = p;
  }

  void replan() {
    if (!destination_) return;
    try {
      engine_->setRoute(planner_->planTo(pose_, *destination_));
      s_ = 0.0;
    } catch (const InputError&) {
      // No way from here: keep the old route; the engine keeps saying what it knows.
    }
  }

  static int countTurns(const nav::Route& r) {
    int turns = 0;
    for (size_t i = 1; i + 1 < r.waypoints.size(); ++i) {
      if (r.isFloorChange(i - 1) || r.isFloorChange(i)) continue;
      const Eigen::Vector2d a = r.waypoints[i].p - r.waypoints[i - 1].p;
      const Eigen::Vector2d b = r.waypoints[i + 1].p - r.waypoints[i].p;
      if (a.norm() < 1e-6 || b.norm() < 1e-6) continue;
      const double ang = std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
      if (nav::classifyTurn(ang, params_turns_) != nav::TurnClass::kStraight) ++turns;
    }
    return turns;
  }
  static inline const nav::TurnWordParams params_turns_{};

  std::string where() const {
    std::string text;
    const auto& floors = plan_->floors();
    if (pose_.floor >= 0 && pose_.floor < static_cast<int>(floors.size()) && floors.size() > 1)
      text = floors[pose_.floor].name.empty() ? "Floor " + floors[pose_.floor].id
                                              : floors[pose_.floor].name;
    const int area = plan_->areaAt(pose_.floor, pose_.p);
    if (area >= 0) {
      const auto& a = floors.at(pose_.floor).areas.at(area);
      std::string name = !a.name.empty()     ? a.name
                         : !a.number.empty() ? "Room " + a.number
                                             : map::toString(a.kind);
      text += (text.empty() ? "" : ", ") + (text.empty() ? name : lower(name));
    }
    const map::Destination* near = nullptr;
    double best = params_.where_near_m;
    for (const auto& d : plan_->destinations()) {
      if (d.floor != pose_.floor) continue;
      const double dist = (d.position - pose_.p).norm();
      if (dist < best) best = dist, near = &d;
    }
    if (near) text += (text.empty() ? "Near " : ", near ") + near->name;
    if (text.empty()) text = "Position known, but no named place nearby";
    text[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(text[0])));
    return text + ".";
  }

  std::shared_ptr<const map::FloorPlan> plan_;
  std::shared_ptr<const nav::RoutePlanner> planner_;
  NavGuideParams params_;
  std::optional<nav::InstructionEngine> engine_;
  const map::Destination* destination_ = nullptr;
  nav::PlanPose pose_;
  bool guiding_ = false, arrived_ = false, in_transition_ = false;
  TimeNs stop_walking_ns_ = 0;  ///< the walker stands from here on after arriving
  double s_ = 0.0;              ///< walker's arc length along the route, m
  TimeNs sim_ns_ = 0, last_real_ns_ = 0, route_start_sim_ns_ = 0, floor_wait_until_ns_ = 0;
  std::string last_text_;
};

}  // namespace

std::string WalkerParams::validate() const {
  if (!(speed_mps > 0 && speed_mps <= 10)) return "walker speed must be in (0, 10] m/s";
  if (!(time_scale > 0 && time_scale <= 100)) return "time_scale must be in (0, 100]";
  if (!(start_delay_s >= 0) || !(transition_s >= 0) || !(reaction_s >= 0))
    return "delays must be >= 0 s";
  if (!(step_s > 0 && step_s <= 1)) return "step_s must be in (0, 1] s";
  return {};
}

std::string NavGuideParams::validate() const {
  if (auto e = instructions.validate(); !e.empty()) return "instructions: " + e;
  if (auto e = walker.validate(); !e.empty()) return "walker: " + e;
  if (auto e = planner.validate(); !e.empty()) return "planner: " + e;
  if (!(where_near_m >= 0)) return "where_near_m must be >= 0";
  return {};
}

NavGuideFactory::NavGuideFactory(std::shared_ptr<const map::FloorPlan> plan, NavGuideParams params)
    : plan_(std::move(plan)), params_(std::move(params)) {
  WF_ASSERT(plan_, "NavGuideFactory needs a floor plan");
  if (auto e = params_.validate(); !e.empty()) throw InputError("guide: " + e);
  planner_ = std::make_shared<const nav::RoutePlanner>(*plan_, params_.planner);
  if (plan_->nodes().empty()) throw InputError(plan_->name() + ": floor plan has no graph nodes");
  if (!params_.start.empty()) {
    start_node_ = plan_->nodeIndex(params_.start);
    if (start_node_ < 0) {
      const map::Destination* d = plan_->findDestination(params_.start);
      if (!d) throw InputError("start '" + params_.start + "' is neither a node nor a destination");
      start_node_ = d->node;
    }
  } else {
    start_node_ = 0;
    for (const auto& d : plan_->destinations())
      if (d.kind == map::DestinationKind::Entrance || d.kind == map::DestinationKind::Exit) {
        start_node_ = d.node;
        break;
      }
  }
}

std::vector<DestinationInfo> NavGuideFactory::destinations() const {
  std::vector<DestinationInfo> out;
  const auto& floors = plan_->floors();
  for (const auto& d : plan_->destinations()) {
    std::string floor;
    if (d.floor >= 0 && d.floor < static_cast<int>(floors.size()))
      floor = floors[d.floor].name.empty() ? "Floor " + floors[d.floor].id : floors[d.floor].name;
    out.push_back({d.id, d.name, map::toString(d.kind), d.number, floor});
  }
  return out;
}

std::unique_ptr<SessionGuide> NavGuideFactory::create(TimeNs now_ns) {
  return std::make_unique<NavSessionGuide>(plan_, planner_, params_, start_node_, now_ns);
}

}  // namespace wayfinder::server
