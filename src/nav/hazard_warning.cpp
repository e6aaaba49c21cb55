#include <wayfinder/nav/hazard_warning.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {

const char* hazardKindName(HazardKind kind) {
  switch (kind) {
    case HazardKind::kObstacle:
      return "obstacle";
    case HazardKind::kPerson:
      return "person";
    case HazardKind::kStepDown:
      return "step_down";
    case HazardKind::kStepUp:
      return "step_up";
  }
  return "unknown";
}

int clockPosition(double bearing_deg) {
  double b = std::fmod(bearing_deg, 360.0);
  if (b < 0) b += 360.0;
  const int c = static_cast<int>(std::lround(b / 30.0)) % 12;
  return c == 0 ? 12 : c;
}

std::string directionPhrase(double bearing_deg) {
  const double a = std::abs(bearing_deg);
  const char* side = bearing_deg > 0 ? "right" : "left";
  if (a < 10.0) return "ahead";
  if (a < 30.0) return std::string("ahead, slightly ") + side;
  if (a < 100.0) return std::string("on your ") + side;
  return std::string("behind you, ") + side;
}

std::string distancePhrase(double d) {
  char buf[32];
  if (d < 3.0) {
    const double r = std::max(0.5, std::round(d * 2.0) / 2.0);
    if (r == std::floor(r))
      std::snprintf(buf, sizeof buf, "%d %s", int(r), r == 1.0 ? "metre" : "metres");
    else
      std::snprintf(buf, sizeof buf, "%.1f metres", r);
  } else {
    std::snprintf(buf, sizeof buf, "%d metres", int(std::lround(d)));
  }
  return buf;
}

std::string HazardWarningParams::validate() const {
  if (!(corridor_half_width_m > 0)) return "corridor_half_width_m must be > 0";
  if (!(warn_distance_m > 0 && person_warn_distance_m > 0)) return "warn distances must be > 0";
  if (!(near_distance_m >= 0)) return "near_distance_m must be >= 0";
  if (!(walking_speed_mps > 0)) return "walking_speed_mps must be > 0";
  if (!(approach_speed_mps > 0)) return "approach_speed_mps must be > 0";
  if (confirm_window < 1 || confirm_frames < 1 || confirm_frames > confirm_window)
    return "need 1 <= confirm_frames <= confirm_window";
  if (!(match_bearing_deg > 0 && match_distance_m > 0)) return "match gates must be > 0";
  if (!(repeat_s >= 0 && repeat_closer_m > 0 && min_gap_s >= 0)) return "bad repeat/gap times";
  if (!(urgent > 0 && urgent <= 1)) return "urgent must be in (0, 1]";
  if (max_per_frame < 1) return "max_per_frame must be >= 1";
  if (!(wall_min_length_m >= 0 && wall_max_angle_deg >= 0 && wall_max_angle_deg < 90 &&
        wall_max_residual_m > 0 && wall_clearance_m >= 0))
    return "need wall_min_length_m >= 0, 0 <= wall_max_angle_deg < 90, wall_max_residual_m > 0, "
           "wall_clearance_m >= 0";
  return {};
}

HazardWarner::HazardWarner(const HazardWarningParams& params) : params_(params) {
  if (auto err = params.validate(); !err.empty()) throw InputError("HazardWarningParams: " + err);
}

namespace {
// Radial velocity (m/s, negative = closing) of a person hazard.
double radialSpeed(const Hazard& h) {
  const double br = h.bearing_deg * M_PI / 180.0;
  const Eigen::Vector2d dir(std::sin(br), std::cos(br));
  return h.velocity.dot(dir);
}

// A floor-frame vector in the walking frame (x right of, y along the walking direction).
Eigen::Vector2d toWalkFrame(const Eigen::Vector2d& q, double walk_bearing_deg) {
  if (walk_bearing_deg == 0.0) return q;
  const double b = walk_bearing_deg * M_PI / 180.0, c = std::cos(b), s = std::sin(b);
  return {c * q.x() - s * q.y(), s * q.x() + c * q.y()};
}

// The best straight run of points (most inliers within tol of a line through two of them),
// refined by least squares on its inliers. Deterministic: pairs are taken at fixed spacings.
struct LineRun {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero(), dir = Eigen::Vector2d::UnitY();  // unit, y >= 0
  std::vector<size_t> inliers;
  double length = 0;
};
LineRun bestLine(const std::vector<Eigen::Vector2d>& pts, const std::vector<bool>& skip,
                 double tol) {
  LineRun best;
  std::vector<size_t> idx;
  for (size_t i = 0; i < pts.size(); ++i)
    if (!skip[i]) idx.push_back(i);
  const size_t n = idx.size();
  if (n < 4) return best;
  auto inliersOf = [&](const Eigen::Vector2d& c, const Eigen::Vector2d& d) {
    const Eigen::Vector2d nrm(-d.y(), d.x());
    std::vector<size_t> in;
    for (size_t k : idx)
      if (std::abs(nrm.dot(pts[k] - c)) <= tol) in.push_back(k);
    return in;
  };
  const size_t step = std::max<size_t>(1, n / 12);
  for (size_t a = 0; a < n; a += step)
    for (size_t gap : {n / 4, n / 2, size_t{3}})
      if (gap > 0 && a + gap < n) {
        const Eigen::Vector2d p = pts[idx[a]], q = pts[idx[a + gap]];
        if ((q - p).norm() < 0.3) continue;
        auto in = inliersOf(p, (q - p).normalized());
        if (in.size() > best.inliers.size()) best.inliers = std::move(in);
      }
  if (best.inliers.size() < 4) return LineRun{};
  // Least squares (principal axis) on the inliers, then the inliers of that line.
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (size_t k : best.inliers) c += pts[k];
    c /= static_cast<double>(best.inliers.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (size_t k : best.inliers) cov += (pts[k] - c) * (pts[k] - c).transpose();
    const double a = cov(0, 0), b = cov(0, 1), d = cov(1, 1);
    const double ang = 0.5 * std::atan2(2 * b, a - d);  // principal axis angle from x
    Eigen::Vector2d dir(std::cos(ang), std::sin(ang));
    if (dir.y() < 0) dir = -dir;
    best.centre = c;
    best.dir = dir;
    if (pass == 0) {
      auto in = inliersOf(c, dir);
      if (in.size() >= 4) best.inliers = std::move(in);
    }
  }
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t k : best.inliers) {
    const double s = best.dir.dot(pts[k] - best.centre);
    lo = std::min(lo, s), hi = std::max(hi, s);
  }
  best.length = hi - lo;
  return best;
}
}  // namespace

std::vector<Eigen::Vector2d> HazardWarner::pointsOffWalls(const Hazard& h,
                                                          double walk_bearing_deg) const {
  const HazardWarningParams& p = params_;
  if (h.kind != HazardKind::kObstacle || p.wall_min_length_m <= 0 || h.points.size() < 4)
    return h.points;
  std::vector<Eigen::Vector2d> walk;  // the points in the walking frame
  for (const auto& q : h.points) walk.push_back(toWalkFrame(q, walk_bearing_deg));
  std::vector<bool> examined(h.points.size(), false), removed(h.points.size(), false);
  const double cos_max = std::cos(p.wall_max_angle_deg * M_PI / 180.0);
  // Up to three straight runs (a corridor's two walls and the end wall can be one component).
  for (int line = 0; line < 3; ++line) {
    const LineRun run = bestLine(walk, examined, p.wall_max_residual_m);
    if (run.inliers.empty()) break;
    for (size_t k : run.inliers) examined[k] = true;
    // Long, along the walking direction (the forward axis) and clear of the body: walked past.
    const double clearance = std::abs(run.centre.x() * run.dir.y() - run.centre.y() * run.dir.x());
    if (run.length < p.wall_min_length_m || run.dir.y() < cos_max || clearance < p.wall_clearance_m)
      continue;
    for (size_t k : run.inliers) removed[k] = true;
  }
  std::vector<Eigen::Vector2d> out;
  for (size_t i = 0; i < h.points.size(); ++i)
    if (!removed[i]) out.push_back(h.points[i]);
  return out;
}

double HazardWarner::urgency(const Hazard& h, double walk_bearing_deg) const {
  const HazardWarningParams& p = params_;
  const bool person = h.kind == HazardKind::kPerson;
  const double reach = person ? p.person_warn_distance_m : p.warn_distance_m;
  // Nearest forward distance of the hazard inside the walking corridor (people: now or in
  // the next two seconds at their velocity).
  double d_path = std::numeric_limits<double>::infinity();
  auto consider = [&](const Eigen::Vector2d& q) {
    if (std::abs(q.x()) < p.corridor_half_width_m && q.y() > -0.2) d_path = std::min(d_path, q.y());
  };
  std::vector<Eigen::Vector2d> pts = pointsOffWalls(h, walk_bearing_deg);
  double distance = h.distance_m;
  if (pts.empty() && !h.points.empty()) return -1.0;  // all of it a wall alongside the path
  if (pts.size() < h.points.size()) {  // part of it is a wall alongside: judge the rest
    distance = std::numeric_limits<double>::infinity();
    for (const auto& q : pts) distance = std::min(distance, q.norm());
  }
  if (pts.empty()) {
    const double br = h.bearing_deg * M_PI / 180.0;
    pts.emplace_back(h.distance_m * std::sin(br), h.distance_m * std::cos(br));
  }
  const Eigen::Vector2d v_walk = toWalkFrame(h.velocity, walk_bearing_deg);
  for (const auto& q_floor : pts) {
    const Eigen::Vector2d q = toWalkFrame(q_floor, walk_bearing_deg);
    consider(q);
    if (person)
      for (double dt : {1.0, 2.0}) consider(q + dt * v_walk);
  }
  const double closing = person ? std::max(0.0, -radialSpeed(h)) : 0.0;
  const bool approaching = person && closing >= p.approach_speed_mps && distance <= reach &&
                           std::abs(h.bearing_deg) < 75.0;
  double d;
  if (d_path <= reach)
    d = std::max(0.0, std::min(d_path, distance + 0.3));
  else if (distance <= p.near_distance_m || approaching)
    d = distance;
  else
    return -1.0;
  const double ttc = d / (p.walking_speed_mps + closing);
  const double horizon = p.warn_distance_m / p.walking_speed_mps;
  double u = 1.0 - ttc / horizon;
  if (h.kind == HazardKind::kStepDown) u += 0.1;  // a fall is worse than a bump
  return std::clamp(u, 0.05, 1.0);
}

HazardWarning HazardWarner::describe(TimeNs t_ns, const Hazard& h, double walk_bearing_deg) const {
  HazardWarning w;
  w.kind = h.kind;
  w.bearing_deg = h.bearing_deg;
  w.distance_m = h.distance_m;
  if (h.kind == HazardKind::kObstacle && h.points.size() >= 4) {
    // Part of it a wall alongside the path: say where the rest (a corner, a door frame) is.
    const std::vector<Eigen::Vector2d> rest = pointsOffWalls(h, walk_bearing_deg);
    if (!rest.empty() && rest.size() < h.points.size()) {
      const auto it = std::min_element(rest.begin(), rest.end(), [](const auto& a, const auto& b) {
        return a.squaredNorm() < b.squaredNorm();
      });
      w.distance_m = it->norm();
      w.bearing_deg = std::atan2(it->x(), it->y()) * 180.0 / M_PI;
    }
  }
  w.clock = clockPosition(w.bearing_deg);
  w.t_ns = t_ns;
  w.track_id = h.track_id;
  w.urgency = std::max(0.0, urgency(h, walk_bearing_deg));
  const std::string dist = distancePhrase(w.distance_m);
  switch (h.kind) {
    case HazardKind::kObstacle:
      w.text = "Obstacle " + directionPhrase(w.bearing_deg) + ", " + dist;
      break;
    case HazardKind::kPerson: {
      w.approaching = -radialSpeed(h) >= params_.approach_speed_mps;
      if (w.approaching && std::abs(h.bearing_deg) >= 20.0)
        w.text = std::string("Person approaching from the ") +
                 (h.bearing_deg > 0 ? "right" : "left") + ", " + dist;
      else if (w.approaching)
        w.text = "Person approaching ahead, " + dist;
      else
        w.text = "Person " + directionPhrase(h.bearing_deg) + ", " + dist;
      break;
    }
    case HazardKind::kStepDown:
      w.text = "Step down " + directionPhrase(h.bearing_deg) + ", " + dist;
      break;
    case HazardKind::kStepUp:
      w.text = "Step up " + directionPhrase(h.bearing_deg) + ", " + dist;
      break;
  }
  return w;
}

std::vector<HazardWarning> HazardWarner::update(TimeNs t_ns, const std::vector<Hazard>& hazards,
                                                double walk_bearing_deg) {
  const HazardWarningParams& p = params_;
  for (auto& m : memory_) m.matched = false;
  struct Current {
    const Hazard* h;
    double u;
    size_t m;  // index into memory_
  };
  std::vector<Current> current;
  for (const Hazard& h : hazards) {
    const double u = urgency(h, walk_bearing_deg);
    if (u < 0) continue;
    size_t best = memory_.size();
    double best_cost = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < memory_.size(); ++i) {
      const Memory& m = memory_[i];
      if (m.matched || m.kind != h.kind) continue;
      const bool same_track = h.track_id >= 0 && h.track_id == m.track_id;
      if (h.track_id >= 0 && m.track_id >= 0 && !same_track) continue;
      const double db = std::abs(m.bearing_deg - h.bearing_deg);
      const double dd = std::abs(m.distance_m - h.distance_m);
      if (!same_track && (db > p.match_bearing_deg || dd > p.match_distance_m)) continue;
      const double cost = same_track ? -1.0 : db / p.match_bearing_deg + dd / p.match_distance_m;
      if (cost < best_cost) best_cost = cost, best = i;
    }
    if (best == memory_.size()) memory_.push_back(Memory{h.kind, h.track_id, 0, 0, {}});
    Memory& m = memory_[best];
    m.matched = true;
    m.bearing_deg = h.bearing_deg;
    m.distance_m = h.distance_m;
    m.track_id = h.track_id;
    // Much farther than when it was said: another hazard took this one's place (the sofa
    // passed, the pillar behind it), or the user walked away; either way, new to the user.
    constexpr double kFartherIsNew = 0.5;  // m; a static hazard only comes closer
    if (h.distance_m > m.last_said_distance_m + kFartherIsNew) {
      m.last_said_ns = std::numeric_limits<TimeNs>::min();
      m.last_said_distance_m = std::numeric_limits<double>::infinity();
    }
    current.push_back({&h, u, best});
  }
  for (auto& m : memory_) {
    m.seen.push_back(m.matched);
    while (static_cast<int>(m.seen.size()) > p.confirm_window) m.seen.pop_front();
  }
  const TimeNs repeat_ns = static_cast<TimeNs>(p.repeat_s * 1e9);
  const TimeNs never = std::numeric_limits<TimeNs>::min();
  std::vector<Current> candidates;
  for (const auto& c : current) {
    const Memory& m = memory_[c.m];
    if (std::count(m.seen.begin(), m.seen.end(), true) < p.confirm_frames) continue;
    const bool first = m.last_said_ns == never;
    const bool closer = m.last_said_distance_m - c.h->distance_m >= p.repeat_closer_m;
    const bool again = !first && t_ns - m.last_said_ns >= repeat_ns && c.u >= p.urgent;
    if (first || closer || again) candidates.push_back(c);
  }
  // Most urgent first, but a hazard not yet said goes before a reminder of one already said
  // (the box behind the table the user already knows of), unless the reminder is urgent.
  auto rank = [&](const Current& c) {
    const bool said = memory_[c.m].last_said_ns != never;
    return (!said || c.u >= p.urgent) ? 1 : 0;
  };
  std::stable_sort(candidates.begin(), candidates.end(), [&](const Current& a, const Current& b) {
    const int ra = rank(a), rb = rank(b);
    return ra != rb ? ra > rb : a.u > b.u;
  });
  std::vector<HazardWarning> out;
  const bool gap_ok = last_warning_ns_ == never ||
                      t_ns - last_warning_ns_ >= static_cast<TimeNs>(p.min_gap_s * 1e9);
  for (const auto& c : candidates) {
    if (static_cast<int>(out.size()) >= p.max_per_frame) break;
    if (!gap_ok && c.u < p.urgent) continue;
    out.push_back(describe(t_ns, *c.h, walk_bearing_deg));
    memory_[c.m].last_said_ns = t_ns;
    memory_[c.m].last_said_distance_m = c.h->distance_m;
    last_warning_ns_ = t_ns;
  }
  // Forget hazards not seen for a while, unless said recently (so they are not repeated).
  memory_.erase(std::remove_if(memory_.begin(), memory_.end(),
                               [&](const Memory& m) {
                                 const bool seen = std::count(m.seen.begin(), m.seen.end(), true);
                                 const bool said =
                                     m.last_said_ns != never && t_ns - m.last_said_ns < repeat_ns;
                                 return !seen && !said;
                               }),
                memory_.end());
  return out;
}

}  // namespace wayfinder::nav
