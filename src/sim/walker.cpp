#include <wayfinder/sim/walker.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>
#include <wayfinder/core/error.h>

namespace wayfinder::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

Eigen::Vector2d dir(double yaw) { return {std::cos(yaw), std::sin(yaw)}; }

bool segmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
    return u.x() * v.y() - u.y() * v.x();
  };
  const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a);
  const double d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0));
}

}  // namespace

std::string WalkerParams::validate() const {
  if (!(speed_mps > 0 && speed_mps < 3)) return "speed_mps must be in (0, 3)";
  if (speed_spread < 0 || speed_spread > 0.5) return "speed_spread must be in [0, 0.5]";
  if (speed_wobble < 0 || speed_wobble > 0.5) return "speed_wobble must be in [0, 0.5]";
  if (veer_deg < 0 || turn_sd_deg < 0) return "veer_deg and turn_sd_deg must be >= 0";
  if (!(veer_tau_s > 0)) return "veer_tau_s must be > 0";
  if (reaction_min_s < 0 || reaction_max_s < reaction_min_s)
    return "need 0 <= reaction_min_s <= reaction_max_s";
  if (!(accel_mps2 > 0)) return "accel_mps2 must be > 0";
  if (!(turn_rate_deg_s > 0)) return "turn_rate_deg_s must be > 0";
  if (!(probe_m > 0.05)) return "probe_m must be > 0.05";
  if (!(probe_step_deg > 0 && probe_step_deg <= 90)) return "probe_step_deg must be in (0, 90]";
  if (obstacle_margin_m < 0 || wall_clearance_m < 0 || sweep_half_width_m < 0 || sweep_ahead_m < 0)
    return "margins must be >= 0";
  if (sweep_half_width_m > 0 && !(sweep_ahead_m < probe_m))
    return "sweep_ahead_m must be below probe_m";
  if (auto e = hazards.validate(); !e.empty()) return "hazards: " + e;
  return {};
}

std::optional<double> spokenTurn(const nav::GuidanceEvent& event) {
  std::string t = event.text;
  std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
  using K = nav::EventKind;
  if (event.kind == K::kLeg || event.kind == K::kTurnAhead || event.kind == K::kApproach) {
    const size_t then = t.find(", then");
    if (then == std::string::npos) return std::nullopt;
    t = t.substr(0, then);
  } else if (event.kind != K::kTurnNow && event.kind != K::kOffRoute &&
             event.kind != K::kWrongWay && event.kind != K::kHeading) {
    return std::nullopt;
  }
  const double s = 180.0 * kDeg;
  // A clock position ("Bear left, 11 o'clock."): face that hour, 30 deg per hour.
  if (const size_t oc = t.find(" o'clock"); oc != std::string::npos) {
    size_t b = oc;
    while (b > 0 && std::isdigit(static_cast<unsigned char>(t[b - 1]))) --b;
    if (b < oc) {
      const int hour = std::stoi(t.substr(b, oc - b));
      if (hour >= 1 && hour <= 12) return wrap((12 - hour) * 30.0 * kDeg);
    }
  }
  if (t.find("turn around") != std::string::npos) return s;
  if (t.find("sharp left") != std::string::npos) return 0.75 * s;
  if (t.find("sharp right") != std::string::npos) return -0.75 * s;
  if (t.find("slight left") != std::string::npos) return 0.25 * s;
  if (t.find("slight right") != std::string::npos) return -0.25 * s;
  if (t.find("left") != std::string::npos) return 0.5 * s;
  if (t.find("right") != std::string::npos) return -0.5 * s;
  return std::nullopt;
}

InstructionFollower::InstructionFollower(const map::FloorPlan& plan, int floor,
                                         const nav::PlanPose& start, const WalkerParams& params,
                                         uint64_t seed)
    : plan_(plan),
      floor_(floor),
      p_(params),
      rng_(seed * 0x9E3779B97F4A7C15ULL + 7),
      pose_(start),
      hazard_(params.hazards) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("walker: " + e);
  if (floor < 0 || floor >= static_cast<int>(plan.floors().size()))
    throw InputError("walker: no floor index " + std::to_string(floor));
  std::normal_distribution<double> N(0, 1);
  speed_ = p_.speed_mps * std::clamp(1.0 + p_.speed_spread * N(rng_), 0.6, 1.4);
  desired_yaw_ = start.yaw;
  touching_.assign(plan.floors()[floor].obstacles.size(), 0);
  if (!p_.follow) walking_ = true;
}

void InstructionFollower::hear(const nav::GuidanceEvent& event, double t_s) {
  if (!p_.follow || stopped_) return;
  std::uniform_real_distribution<double> U(p_.reaction_min_s, p_.reaction_max_s);
  heard_.push_back({t_s + U(rng_), event});
}

void InstructionFollower::act(const nav::GuidanceEvent& e) {
  using K = nav::EventKind;
  if (e.kind == K::kArrived) {
    stopped_ = true;
    walking_ = false;
    return;
  }
  if (e.kind == K::kHazard) {  // obstacle and step cues: sim/walker_hazards.cpp
    if (!p_.react_to_hazards) return;
    const bool was_holding = hazard_.holding();
    if (const auto yaw = hazard_.act(e, pose_.yaw, path_m_, rng_, pose_.p, desired_yaw_)) {
      desired_yaw_ = *yaw;
      if (!hazard_.keeping()) veer_ = 0;  // a veer is a fresh aim; edging sideways is not
    }
    walking_ = !hazard_.holding() && (walking_ || was_holding);
    if (hazard_.holding()) v_ = 0;
    return;
  }
  if (e.kind == K::kPreview || e.kind == K::kPoi || e.kind == K::kAlign ||
      e.kind == K::kUncertain || e.kind == K::kReplan || e.text.empty())
    return;
  walking_ = true;  // any instruction sets the walker going (and ends a hazard stop)
  hazard_.resume();
  if (const auto turn = spokenTurn(e)) {
    hazard_.cancelKeep();  // a turn replaces a sideways shift under way
    std::normal_distribution<double> N(0, 1);
    const double sign = *turn >= 0 ? 1.0 : -1.0;
    // Turns are made relative to where the body faces now; a small correction ("bear
    // left, 11 o'clock") is over-rotated and scattered in proportion (a quarter turn: in full).
    const double scale = std::clamp(std::abs(*turn) / (90.0 * kDeg), 0.5, 1.0);
    desired_yaw_ =
        wrap(pose_.yaw + *turn +
             scale * (sign * p_.over_rotate_deg * kDeg + p_.turn_sd_deg * kDeg * N(rng_)));
  }
}

bool InstructionFollower::inDoorway(const Eigen::Vector2d& p) const {
  const auto& doors = plan_.floors()[floor_].doors;
  for (int i : plan_.doorsNear(floor_, p, 1.5)) {
    const map::Door& d = doors[i];
    const Eigen::Vector2d n = dir(d.facing_rad), along(-n.y(), n.x());
    const Eigen::Vector2d r = p - d.position;
    if (std::abs(r.dot(along)) < 0.5 * d.width_m - 0.05 && std::abs(r.dot(n)) < 0.8) return true;
  }
  return false;
}

int InstructionFollower::blockedBy(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                   bool sweep) const {
  if (!plan_.lineOfSight(floor_, a, b, true)) return -2;
  if (!plan_.lineOfSight(floor_, a, b, false)) {
    // Through a doorway: only on purpose (aiming across the wall), not by veering along a
    // corridor; the cane finds the frame and the walker keeps straight.
    const auto& doors = plan_.floors()[floor_].doors;
    for (int i : plan_.doorsNear(floor_, b, 1.5))
      if (std::abs(std::cos(desired_yaw_ - doors[i].facing_rad)) <
          std::cos(p_.door_intent_deg * kDeg))
        return -2;
  }
  // A body has width: keep off walls except in a doorway.
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / 0.1)));
  for (int i = 1; i <= n; ++i) {
    const Eigen::Vector2d q = a + (b - a) * (static_cast<double>(i) / n);
    if (plan_.distanceToWall(floor_, q) < p_.wall_clearance_m && !inDoorway(q)) return -2;
  }
  // Obstacles: the whole probe keeps the margin (a probe that only checked its tip could
  // pass a corner the next step then refuses, and the walker would freeze there); the part
  // of a cane probe ahead of the body keeps the sweep's half width.
  const auto& obs = plan_.floors()[floor_].obstacles;
  for (size_t i = 0; i < obs.size(); ++i) {
    const auto& poly = obs[i].footprint;
    if (map::pointInPolygon(b, poly)) return static_cast<int>(i);
    for (size_t k = 0; k < poly.size(); ++k) {
      const auto& c = poly[k];
      const auto& d = poly[(k + 1) % poly.size()];
      if (segmentsCross(a, b, c, d)) return static_cast<int>(i);
      for (int j = 1; j <= n; ++j) {
        const double u = static_cast<double>(j) / n;
        const double margin = sweep && u * len >= p_.sweep_ahead_m
                                  ? std::max(p_.obstacle_margin_m, p_.sweep_half_width_m)
                                  : p_.obstacle_margin_m;
        if (map::pointSegmentDistance(a + (b - a) * u, c, d) < margin) return static_cast<int>(i);
      }
    }
  }
  return -1;
}

void InstructionFollower::step(double t_s, double dt_s) {
  while (!heard_.empty() && heard_.front().act_at_s <= t_s) {
    act(heard_.front().event);
    heard_.pop_front();
  }
  yaw_rate_ = 0;
  // Re-arm obstacle contacts once the walker is well away.
  const auto& obs = plan_.floors()[floor_].obstacles;
  for (size_t i = 0; i < obs.size(); ++i) {
    if (!touching_[i]) continue;
    double dmin = 1e9;
    const auto& poly = obs[i].footprint;
    for (size_t k = 0; k < poly.size(); ++k)
      dmin =
          std::min(dmin, map::pointSegmentDistance(pose_.p, poly[k], poly[(k + 1) % poly.size()]));
    if (dmin > 1.5) touching_[i] = 0;
  }
  if (!walking_ || stopped_ || dt_s <= 0) return;
  if (const auto yaw = hazard_.keepDone(pose_.p, rng_)) desired_yaw_ = *yaw;  // edged sideways

  // Ornstein-Uhlenbeck veer and speed wobble.
  std::normal_distribution<double> N(0, 1);
  const double a = std::exp(-dt_s / p_.veer_tau_s), b = std::sqrt(1 - a * a);
  veer_ = a * veer_ + b * p_.veer_deg * kDeg * N(rng_);
  wobble_ = a * wobble_ + b * p_.speed_wobble * N(rng_);

  // The cane: the intended direction if free, else the nearest free one (trailing a wall or
  // an obstacle), preferring the side the body already faces.
  const double want = wrap(desired_yaw_ + veer_);
  std::optional<double> go;
  const int steps = static_cast<int>(std::floor(90.0 / p_.probe_step_deg + 1e-9));
  for (int k = 0; k <= steps && !go; ++k) {
    double offs[2] = {k * p_.probe_step_deg * kDeg, -k * p_.probe_step_deg * kDeg};
    if (wrap(want + offs[1] - pose_.yaw) * wrap(want + offs[1] - pose_.yaw) <
        wrap(want + offs[0] - pose_.yaw) * wrap(want + offs[0] - pose_.yaw))
      std::swap(offs[0], offs[1]);
    for (int j = 0; j < (k == 0 ? 1 : 2) && !go; ++j) {
      const double y = wrap(want + offs[j]);
      const int blk = blockedBy(pose_.p, pose_.p + p_.probe_m * dir(y), true);
      if (blk >= 0 && !touching_[blk]) {
        touching_[blk] = 1;
        ++obstacle_contacts_;
      }
      if (blk == -1) go = y;
    }
  }
  if (!go) {  // boxed in: turn round, as a person at a dead end would
    desired_yaw_ = wrap(pose_.yaw + std::numbers::pi);
    go = desired_yaw_;
  } else if (std::abs(wrap(*go - want)) > 1e-6 && std::abs(wrap(*go - want)) < 45.0 * kDeg) {
    // Shorelining: the cane met a wall at a shallow angle; the walker now follows it and
    // steers a little away from it. A steep block (a turn not yet possible) keeps the aim,
    // so the walker takes the opening when it comes.
    const double side = wrap(*go - want) > 0 ? 1.0 : -1.0;
    desired_yaw_ = wrap(*go + side * 0.5 * p_.probe_step_deg * kDeg);
    veer_ = 0;
  }
  const double max_turn = p_.turn_rate_deg_s * kDeg * dt_s;
  const double dy = std::clamp(wrap(*go - pose_.yaw), -max_turn, max_turn);
  pose_.yaw = wrap(pose_.yaw + dy);
  yaw_rate_ = dy / dt_s;
  // Slower while turning; the step goes where the body faces.
  const double err = std::abs(wrap(*go - pose_.yaw));
  const double v_want = std::min(hazard_.speedCap(path_m_), speed_ * std::max(0.2, 1.0 + wobble_) *
                                                                std::max(0.2, std::cos(err)));
  // People speed up and slow down smoothly (and SLAM's motion model expects it).
  v_ = std::clamp(v_want, v_ - p_.accel_mps2 * dt_s, v_ + p_.accel_mps2 * dt_s);
  const double v = v_;
  const Eigen::Vector2d next = pose_.p + v * dt_s * dir(pose_.yaw);
  if (blockedBy(pose_.p, next) == -1) {
    path_m_ += (next - pose_.p).norm();
    pose_.p = next;
  }
}

}  // namespace wayfinder::sim
