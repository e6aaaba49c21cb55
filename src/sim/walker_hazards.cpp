#include <wayfinder/sim/walker_hazards.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <numbers>

namespace wayfinder::sim {

namespace {
double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }
bool startsWith(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }
}  // namespace

std::string HazardReactionParams::validate() const {
  if (veer_deg < 0 || veer_deg > 90 || veer_sd_deg < 0) return "veer_deg must be in [0, 90]";
  if (slight_deg < 0 || slight_deg > 90 || slight_sd_deg < 0)
    return "slight_deg must be in [0, 90]";
  if (!(warned_speed_mps > 0) || !(careful_speed_mps > 0)) return "speeds must be > 0";
  if (warned_for_m < 0 || careful_for_m < 0) return "distances must be >= 0";
  if (!(keep_shift_m > 0) || keep_shift_sd_m < 0 || !(keep_angle_deg > 0 && keep_angle_deg < 90) ||
      keep_angle_sd_deg < 0 || keep_return_sd_deg < 0)
    return "keep_shift_m must be > 0, keep_angle_deg in (0, 90), spreads >= 0";
  return {};
}

HazardCue parseHazardCue(const std::string& text, bool* slight) {
  std::string t = text;
  std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool sl = startsWith(t, "veer slightly ");
  if (slight) *slight = sl;
  if (sl) t = "veer " + t.substr(14);
  if (startsWith(t, "stop")) return HazardCue::kStop;
  if (startsWith(t, "go ahead")) return HazardCue::kGoAhead;
  if (startsWith(t, "veer left")) return HazardCue::kVeerLeft;
  if (startsWith(t, "veer right")) return HazardCue::kVeerRight;
  if (startsWith(t, "keep left")) return HazardCue::kKeepLeft;
  if (startsWith(t, "keep right")) return HazardCue::kKeepRight;
  if (startsWith(t, "step")) return HazardCue::kStep;
  if (startsWith(t, "obstacle") || startsWith(t, "person")) return HazardCue::kObstacle;
  return HazardCue::kNone;
}

std::optional<double> HazardReaction::act(const nav::GuidanceEvent& event, double yaw,
                                          double walked_m, std::mt19937_64& rng) {
  return act(event, yaw, walked_m, rng, Eigen::Vector2d::Zero(), yaw);
}

std::optional<double> HazardReaction::act(const nav::GuidanceEvent& event, double yaw,
                                          double walked_m, std::mt19937_64& rng,
                                          const Eigen::Vector2d& p, double intended_yaw) {
  const HazardCue c = parseHazardCue(event.text);
  if (c != HazardCue::kObstacle && c != HazardCue::kStep && c != HazardCue::kNone) keep_.reset();
  switch (c) {
    case HazardCue::kKeepLeft:
    case HazardCue::kKeepRight: {
      holding_ = false;
      ++keeps_;
      const double sign = c == HazardCue::kKeepLeft ? 1.0 : -1.0;  // yaw is CCW: left +
      std::normal_distribution<double> N(0, 1);
      Keep k;
      k.origin = p;
      k.base_yaw = intended_yaw;
      k.side = sign * Eigen::Vector2d(-std::sin(intended_yaw), std::cos(intended_yaw));
      k.target_m = std::max(0.15, p_.keep_shift_m + p_.keep_shift_sd_m * N(rng));
      keep_ = k;
      const double deg = std::clamp(p_.keep_angle_deg + p_.keep_angle_sd_deg * N(rng), 10.0, 60.0);
      return wrap(intended_yaw + sign * deg * std::numbers::pi / 180.0);
    }
    case HazardCue::kStop:
      holding_ = true;
      ++stops_;
      return std::nullopt;
    case HazardCue::kGoAhead:
      holding_ = false;
      return std::nullopt;
    case HazardCue::kVeerLeft:
    case HazardCue::kVeerRight: {
      holding_ = false;
      ++veers_;
      bool slight = false;
      const double sign = parseHazardCue(event.text, &slight) == HazardCue::kVeerLeft ? 1.0 : -1.0;
      std::normal_distribution<double> N(0, 1);
      const double deg = slight ? std::max(0.0, p_.slight_deg + p_.slight_sd_deg * N(rng))
                                : std::max(0.0, p_.veer_deg + p_.veer_sd_deg * N(rng));
      return wrap(yaw + sign * deg * std::numbers::pi / 180.0);
    }
    case HazardCue::kObstacle:
      ++warnings_;
      warned_at_m_ = walked_m;
      return std::nullopt;
    case HazardCue::kStep:
      ++warnings_;
      careful_at_m_ = walked_m;
      return std::nullopt;
    case HazardCue::kNone:
      return std::nullopt;
  }
  return std::nullopt;
}

std::optional<double> HazardReaction::keepDone(const Eigen::Vector2d& p, std::mt19937_64& rng) {
  if (!keep_) return std::nullopt;
  const Eigen::Vector2d d = p - keep_->origin;
  const double sideways = d.dot(keep_->side);
  const double along2 = d.squaredNorm() - sideways * sideways;
  if (sideways < keep_->target_m && along2 < 9.0) return std::nullopt;
  std::normal_distribution<double> N(0, 1);
  const double yaw =
      wrap(keep_->base_yaw + p_.keep_return_sd_deg * std::numbers::pi / 180.0 * N(rng));
  keep_.reset();
  return yaw;
}

double HazardReaction::speedCap(double walked_m) const {
  double cap = std::numeric_limits<double>::infinity();
  if (warned_at_m_ && walked_m - *warned_at_m_ <= p_.warned_for_m) cap = p_.warned_speed_mps;
  if (careful(walked_m)) cap = std::min(cap, p_.careful_speed_mps);
  return cap;
}

bool HazardReaction::careful(double walked_m) const {
  return careful_at_m_ && walked_m - *careful_at_m_ <= p_.careful_for_m;
}

}  // namespace wayfinder::sim
