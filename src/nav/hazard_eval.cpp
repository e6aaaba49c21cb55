// Hazard warnings scored against ground truth: each warning is turned into a point in the
// plan frame (walker pose + bearing + distance) and matched to the nearest hazard of a
// compatible kind.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <wayfinder/core/error.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/hazard_eval.h>

namespace wayfinder::nav {

std::string HazardEvalParams::validate() const {
  if (!(min_obstacle_height_m >= 0) || !(min_step_m >= 0)) return "size limits must be >= 0";
  if (!(path_band_m > 0) || !(match_radius_m > 0)) return "path_band_m, match_radius_m must be > 0";
  if (!(body_ahead_m >= 0) || !(min_lead_s >= 0) || !(min_step_distance_m >= 0))
    return "body_ahead_m, min_lead_s, min_step_distance_m must be >= 0";
  if (!(wall_match_m > 0 && wall_path_half_width_m > 0 && walk_direction_s > 0))
    return "wall_match_m, wall_path_half_width_m, walk_direction_s must be > 0";
  return {};
}

std::vector<HazardTruth> readHazardTruth(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw IoError("cannot read '" + path + "'");
  std::vector<HazardTruth> out;
  std::string line;
  for (int ln = 1; std::getline(in, line); ++ln) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    HazardTruth h;
    int n = 0;
    ss >> h.id >> h.kind >> h.height_m >> n;
    const std::string where = path + ":" + std::to_string(ln) + ": ";
    if (!ss || n < 1 || n > 10000)
      throw InputError(where + "expected 'id kind height_m n x y ...'");
    if (h.kind != "obstacle" && h.kind != "step" && h.kind != "wall")
      throw InputError(where + "kind '" + h.kind + "' (obstacle, step or wall)");
    if ((h.kind == "step" || h.kind == "wall") && n != 2)
      throw InputError(where + (h.kind == "step" ? "a step edge" : "a wall segment") +
                       " has 2 points");
    for (int i = 0; i < n; ++i) {
      Eigen::Vector2d p;
      ss >> p.x() >> p.y();
      h.points.push_back(p);
    }
    if (!ss) throw InputError(where + "expected " + std::to_string(n) + " points");
    out.push_back(std::move(h));
  }
  return out;
}

double hazardDistance(const HazardTruth& h, const Eigen::Vector2d& p) {
  if (h.kind == "obstacle" && h.points.size() >= 3 && map::pointInPolygon(p, h.points)) return 0;
  double d = std::numeric_limits<double>::infinity();
  const size_t n = h.points.size();
  if (n == 1) return (p - h.points[0]).norm();
  const size_t segs = h.kind == "obstacle" ? n : n - 1;
  for (size_t i = 0; i < segs; ++i)
    d = std::min(d, map::pointSegmentDistance(p, h.points[i], h.points[(i + 1) % n]));
  return d;
}

namespace {

size_t nearestSample(const std::vector<WalkerSample>& w, double t) {
  const auto it = std::lower_bound(w.begin(), w.end(), t,
                                   [](const WalkerSample& s, double v) { return s.t_s < v; });
  if (it == w.end()) return w.size() - 1;
  const size_t i = it - w.begin();
  if (i > 0 && t - w[i - 1].t_s < it->t_s - t) return i - 1;
  return i;
}

bool compatible(const HazardTruth& h, HazardKind k) {
  if (h.kind == "step") return k == HazardKind::kStepDown || k == HazardKind::kStepUp;
  return h.kind == "obstacle" && k == HazardKind::kObstacle;
}

}  // namespace

HazardEvaluation evaluateHazardWarnings(const std::vector<HazardTruth>& truth,
                                        const std::vector<WalkerSample>& walker,
                                        const std::vector<SaidWarning>& warnings,
                                        const HazardEvalParams& P) {
  if (std::string e = P.validate(); !e.empty()) throw InputError("hazard eval: " + e);
  if (walker.empty()) throw InputError("hazard eval: no walker poses");
  HazardEvaluation ev;
  ev.duration_s = walker.back().t_s - walker.front().t_s;
  std::vector<const HazardTruth*> walls;
  for (const auto& h : truth) {
    if (h.kind == "wall") {
      walls.push_back(&h);
      continue;
    }
    HazardScore s;
    s.hazard = h;
    s.path_distance_m = std::numeric_limits<double>::infinity();
    for (const auto& w : walker)
      s.path_distance_m = std::min(s.path_distance_m, hazardDistance(h, w.position));
    const bool big =
        h.kind == "step" ? h.height_m >= P.min_step_m - 1e-9 : h.height_m > P.min_obstacle_height_m;
    s.required = big && s.path_distance_m <= P.path_band_m;
    s.reach_t_s = walker.back().t_s;
    for (const auto& w : walker)
      if (hazardDistance(h, w.position) <= s.path_distance_m + P.body_ahead_m) {
        s.reach_t_s = w.t_s;
        break;
      }
    ev.hazards.push_back(s);
  }
  for (const auto& wr : warnings) {
    ++ev.warnings;
    if (wr.kind == HazardKind::kPerson) {
      ++ev.person_warnings;
      continue;
    }
    const WalkerSample& w = walker[nearestSample(walker, wr.t_s)];
    const double yaw = w.yaw_rad - wr.bearing_deg * M_PI / 180.0;
    const Eigen::Vector2d at =
        w.position + wr.distance_m * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
    int best = -1;
    double best_d = P.match_radius_m;
    for (size_t i = 0; i < ev.hazards.size(); ++i) {
      const HazardScore& s = ev.hazards[i];
      if (!compatible(s.hazard, wr.kind) || wr.t_s > s.reach_t_s + 1.0) continue;
      const double d = hazardDistance(s.hazard, at);
      if (d <= best_d) best_d = d, best = static_cast<int>(i);
    }
    if (best < 0) {
      // At a wall that is on the walker's true way ahead (direction of travel over the
      // next walk_direction_s)?
      const WalkerSample& w2 = walker[nearestSample(walker, wr.t_s + P.walk_direction_s)];
      const Eigen::Vector2d dir = w2.position - w.position;
      bool wall_ahead = false;
      if (wr.kind == HazardKind::kObstacle && dir.norm() > 0.05) {
        const Eigen::Vector2d u = dir.normalized(), rel = at - w.position;
        const bool on_path = rel.dot(u) > 0 && std::abs(u.x() * rel.y() - u.y() * rel.x()) <=
                                                   P.wall_path_half_width_m;
        for (const HazardTruth* h : walls)
          if (on_path && hazardDistance(*h, at) <= P.wall_match_m) wall_ahead = true;
      }
      ++(wall_ahead ? ev.wall_ahead_warnings : ev.false_warnings);
      continue;
    }
    HazardScore& s = ev.hazards[best];
    if (!s.warned) {
      s.warned = true;
      s.first_warning_t_s = wr.t_s;
      s.first_true_distance_m = hazardDistance(s.hazard, w.position);
      s.first_said_distance_m = wr.distance_m;
      s.lead_s = s.reach_t_s - wr.t_s;
    }
    ++s.warnings;
  }
  for (auto& s : ev.hazards) {
    if (!s.required) {
      s.pass = true;
    } else if (s.hazard.kind == "step") {
      s.pass = s.warned && s.first_true_distance_m >= P.min_step_distance_m;
    } else {
      s.pass = s.warned && s.lead_s >= P.min_lead_s;
    }
  }
  return ev;
}

}  // namespace wayfinder::nav
