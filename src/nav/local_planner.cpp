#include <wayfinder/nav/local_planner.h>

#include <algorithm>
#include <cmath>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/util/Console.h>
#include <opencv2/imgproc.hpp>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {
namespace ob = ompl::base;
namespace og = ompl::geometric;

const char* localCueName(LocalCue cue) {
  switch (cue) {
    case LocalCue::kStraight:
      return "straight";
    case LocalCue::kVeerLeft:
      return "veer_left";
    case LocalCue::kVeerRight:
      return "veer_right";
    case LocalCue::kStop:
      return "stop";
    case LocalCue::kKeepLeft:
      return "keep_left";
    case LocalCue::kKeepRight:
      return "keep_right";
  }
  return "unknown";
}

std::string LocalPlannerParams::validate() const {
  if (!(grid_resolution_m > 0 && grid_extent_m > 2 * grid_resolution_m))
    return "need 0 < grid_resolution_m << grid_extent_m";
  if (!(user_radius_m >= 0 && blind_range_m >= 0)) return "radii must be >= 0";
  if (min_frontier_cells < 1) return "min_frontier_cells must be >= 1";
  if (!(rrt_range_m > 0 && goal_bias >= 0 && goal_bias <= 1)) return "bad RRT range/bias";
  if (!(solve_time_s > 0)) return "solve_time_s must be > 0";
  if (!(goal_tolerance_m > 0 && lookahead_m > 0 && straight_deg > 0)) return "bad tolerances";
  if (!(subgoal_change_m > 0 && cluster_radius_m > 0)) return "bad subgoal/cluster distances";
  if (max_subgoals < 1) return "max_subgoals must be >= 1";
  if (!(scan_length_m > 0 && scan_max_deg >= 0 && scan_step_deg > 0 && scan_side_deg >= 0))
    return "bad heading scan";
  if (!(lane_lead_m >= 0 && lane_length_m > 0 && lane_step_m > 0 && lane_max_shift_m >= 0 &&
        lane_angle_deg > 0 && lane_angle_deg < 90))
    return "bad lanes (lane_angle_deg in (0, 90), lengths > 0)";
  return {};
}

struct LocalPlanner::Impl {
  cv::Mat blocked;  // CV_8U, 255 = not traversable; row j = y, column i = x
  // Polar cell index (b * rangeBins + r) of every grid cell, -1 = outside the map; the
  // geometry is fixed, so it is computed once per map shape.
  std::vector<int> lut;
  int lut_nb = -1, lut_nr = -1;
  double res = 0.1, extent = 8.0;
  LocalPlan last;

  bool toCell(const Eigen::Vector2d& p, int* i, int* j) const {
    *i = static_cast<int>(std::floor((p.x() + extent) / res));
    *j = static_cast<int>(std::floor((p.y() + 1.0) / res));
    return *i >= 0 && *j >= 0 && *i < blocked.cols && *j < blocked.rows;
  }
  Eigen::Vector2d centre(int i, int j) const {
    return {-extent + (i + 0.5) * res, -1.0 + (j + 0.5) * res};
  }
  bool free(const Eigen::Vector2d& p) const {
    int i, j;
    return !blocked.empty() && toCell(p, &i, &j) && blocked.at<uint8_t>(j, i) == 0;
  }
};

LocalPlanner::LocalPlanner(const LocalPlannerParams& params)
    : params_(params), impl_(std::make_unique<Impl>()) {
  if (auto err = params.validate(); !err.empty()) throw InputError("LocalPlannerParams: " + err);
  impl_->res = params.grid_resolution_m;
  impl_->extent = params.grid_extent_m;
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);  // OMPL's console chatter is per process
}
LocalPlanner::~LocalPlanner() = default;
LocalPlanner::LocalPlanner(LocalPlanner&&) noexcept = default;
LocalPlanner& LocalPlanner::operator=(LocalPlanner&&) noexcept = default;

bool LocalPlanner::isFree(const Eigen::Vector2d& p) const { return impl_->free(p); }

bool LocalPlanner::segmentFree(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / (0.5 * impl_->res))));
  for (int k = 0; k <= n; ++k)
    if (!impl_->free(a + (b - a) * (double(k) / n))) return false;
  return true;
}

std::vector<Frontier> LocalPlanner::frontiers(const PolarHeightMap& map) const {
  std::vector<Frontier> clusters;
  std::vector<Eigen::Vector2d> sums;
  if (!map.valid()) return clusters;
  const int nb = map.bearingBins(), nr = map.rangeBins();
  auto unknown = [&](int b, int r) {
    if (b < 0 || b >= nb || r >= nr) return true;  // off the map counts as unexplored
    if (r < 0) return false;
    return map.cell(b, r).state == CellState::kUnknown && map.rangeOf(r) >= params_.blind_range_m;
  };
  for (int b = 0; b < nb; ++b) {
    for (int r = 0; r < nr; ++r) {
      if (map.cell(b, r).state != CellState::kFree) continue;
      if (!(unknown(b - 1, r) || unknown(b + 1, r) || unknown(b, r - 1) || unknown(b, r + 1)))
        continue;
      const double br = map.bearingOf(b) * M_PI / 180.0;
      const Eigen::Vector2d c(map.rangeOf(r) * std::sin(br), map.rangeOf(r) * std::cos(br));
      size_t k = 0;
      for (; k < clusters.size(); ++k)
        if ((clusters[k].centre - c).norm() < params_.cluster_radius_m) break;
      if (k == clusters.size()) {
        clusters.push_back(Frontier{c, 0.0, 0});
        sums.push_back(Eigen::Vector2d::Zero());
      }
      sums[k] += c;
      ++clusters[k].cells;
      clusters[k].centre = sums[k] / clusters[k].cells;
    }
  }
  std::vector<Frontier> out;
  for (auto& f : clusters) {
    if (f.cells < params_.min_frontier_cells) continue;
    f.bearing_deg = std::atan2(f.centre.x(), f.centre.y()) * 180.0 / M_PI;
    out.push_back(f);
  }
  std::sort(out.begin(), out.end(),
            [](const Frontier& a, const Frontier& b) { return a.cells > b.cells; });
  return out;
}

namespace {
double angleDiffDeg(double a, double b) {
  double d = std::fmod(a - b + 540.0, 360.0) - 180.0;
  return std::abs(d);
}
}  // namespace

LocalPlan LocalPlanner::plan(const PolarHeightMap& map, double goal_bearing_deg) {
  return plan(map, goal_bearing_deg, {});
}

LocalPlan LocalPlanner::plan(const PolarHeightMap& map, double goal_bearing_deg,
                             const std::vector<Eigen::Vector2d>& extra_blocked) {
  const LocalPlannerParams& p = params_;
  Impl& im = *impl_;
  const int W = static_cast<int>(std::ceil(2 * im.extent / im.res));
  const int H = static_cast<int>(std::ceil((im.extent + 1.0) / im.res));
  cv::Mat hard(H, W, CV_8U, cv::Scalar(0)), soft(H, W, CV_8U, cv::Scalar(0));
  if (im.lut_nb != map.bearingBins() || im.lut_nr != map.rangeBins()) {
    im.lut.assign(static_cast<size_t>(W) * H, -1);
    for (int j = 0; j < H; ++j)
      for (int i = 0; i < W; ++i)
        if (const auto bin = map.binOf(im.centre(i, j)))
          im.lut[static_cast<size_t>(j) * W + i] = bin->first * map.rangeBins() + bin->second;
    im.lut_nb = map.bearingBins();
    im.lut_nr = map.rangeBins();
  }
  const double blind2 = p.blind_range_m * p.blind_range_m;
  for (int j = 0; j < H; ++j) {
    for (int i = 0; i < W; ++i) {
      const Eigen::Vector2d c = im.centre(i, j);
      const int k = map.valid() ? im.lut[static_cast<size_t>(j) * W + i] : -1;
      const bool near = c.squaredNorm() < blind2;
      if (k < 0) {
        if (!near) soft.at<uint8_t>(j, i) = 255;
        continue;
      }
      switch (map.cell(k / map.rangeBins(), k % map.rangeBins()).state) {
        case CellState::kFree:
          break;
        case CellState::kUnknown:
          if (!near && !p.unknown_is_free) soft.at<uint8_t>(j, i) = 255;
          break;
        case CellState::kRaised:
        case CellState::kLower:
          if (p.steps_block) hard.at<uint8_t>(j, i) = 255;
          break;
        default:
          hard.at<uint8_t>(j, i) = 255;  // obstacles, people, steps: inflate
      }
    }
  }
  // Lane mode: the extra points (remembered obstacles beside the user) block the lanes only;
  // the heading scan and the rest plan on what is seen now.
  const bool lanes_only = p.scan_first && p.scan_lanes && !extra_blocked.empty();
  cv::Mat seen_hard = lanes_only ? hard.clone() : cv::Mat();
  for (const auto& q : extra_blocked) {
    int i, j;
    im.toCell(q, &i, &j);  // (its bounds are the last grid's: check against this one)
    if (i >= 0 && j >= 0 && i < W && j < H) hard.at<uint8_t>(j, i) = 255;
  }
  // Clearance (distance to the nearest blocked cell centre) for the keep-clearance rule.
  cv::Mat clearance;
  if (p.scan_first && p.scan_keep_clearance) {
    cv::distanceTransform(~hard, clearance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    clearance *= im.res;
  }
  LocalPlan out;
  {
    // The nearest blocked cell within 1.5 m (which side to step away to when no way is found).
    const int r = static_cast<int>(std::ceil(1.5 / im.res));
    int ci, cj;
    im.toCell(Eigen::Vector2d::Zero(), &ci, &cj);
    double best = 1.5;
    for (int j = std::max(0, cj - r); j <= std::min(H - 1, cj + r); ++j)
      for (int i = std::max(0, ci - r); i <= std::min(W - 1, ci + r); ++i)
        if (hard.at<uint8_t>(j, i) != 0 && im.centre(i, j).norm() < best) {
          best = im.centre(i, j).norm();
          out.nearest_blocked = im.centre(i, j);
        }
  }
  const int k = 2 * static_cast<int>(std::ceil(p.user_radius_m / im.res)) + 1;
  if (k > 1) cv::dilate(hard, hard, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  im.blocked = hard | soft;
  cv::Mat lane_blocked = im.blocked;  // the lanes' grid: with the extra points
  if (lanes_only) {
    if (k > 1)
      cv::dilate(seen_hard, seen_hard, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
    im.blocked = seen_hard | soft;
  }

  out.frontiers = frontiers(map);
  const Eigen::Vector2d start(0, 0);
  // Inside the inflation already: free = no nearer to the blocked cells than the start.
  double keep = -1.0;
  if (map.valid() && !im.free(start) && !clearance.empty()) {
    int i, j;
    if (im.toCell(start, &i, &j) && soft.at<uint8_t>(j, i) == 0)
      keep = clearance.at<float>(j, i) - 0.5 * im.res;
  }
  if (!map.valid() || (!im.free(start) && keep <= 0)) {
    im.last = out;
    return out;  // no floor, or something within the user's radius: stop
  }
  auto scanFree = [&](const Eigen::Vector2d& b) {
    if (keep <= 0) return segmentFree(start, b);
    const int n = std::max(1, static_cast<int>(std::ceil(b.norm() / (0.5 * im.res))));
    for (int s = 1; s <= n; ++s) {
      int i, j;
      if (!im.toCell(b * (double(s) / n), &i, &j) || soft.at<uint8_t>(j, i) != 0) return false;
      if (hard.at<uint8_t>(j, i) != 0 && clearance.at<float>(j, i) < keep) return false;
    }
    return true;
  };
  if (p.scan_first && p.scan_lanes) {
    // Lanes parallel to the heading, from where the user will be when a cue takes effect.
    const Eigen::Vector2d o(0.0, p.lane_lead_m);
    const double run = 1.0 / std::tan(p.lane_angle_deg * M_PI / 180.0);  // forward per sideways
    auto laneFree = [&](double s) {
      const Eigen::Vector2d a = o + Eigen::Vector2d(s, std::abs(s) * run);
      auto laneSegmentFree = [&](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
        const int m = std::max(1, static_cast<int>(std::ceil((v - u).norm() / (0.5 * im.res))));
        for (int q = 0; q <= m; ++q) {
          int i, j;
          if (!im.toCell(u + (v - u) * (double(q) / m), &i, &j) ||
              lane_blocked.at<uint8_t>(j, i) != 0)
            return false;
        }
        return true;
      };
      return laneSegmentFree(o, a) && laneSegmentFree(a, a + Eigen::Vector2d(0.0, p.lane_length_m));
    };
    const double route_side = goal_bearing_deg >= 0 ? 1.0 : -1.0;  // + = right
    const int n = static_cast<int>(std::floor(p.lane_max_shift_m / p.lane_step_m + 1e-9));
    std::optional<double> shift;
    for (int k = 0; k <= n && !shift; ++k)
      for (const double side : {route_side, -route_side}) {
        const double s = k * p.lane_step_m * side;
        if (laneFree(s)) {
          shift = s;
          break;
        }
        if (k == 0) break;
      }
    if (shift) {
      out.found = true;
      out.replanned = true;
      out.lane_shift_m = *shift;
      out.straight_free = *shift == 0.0;
      const Eigen::Vector2d a = o + Eigen::Vector2d(*shift, std::abs(*shift) * run);
      out.path = {start, o, a, a + Eigen::Vector2d(0.0, p.lane_length_m)};
      out.subgoal = out.path.back();
      out.heading_deg = *shift == 0.0 ? 0.0 : (*shift > 0 ? 1.0 : -1.0) * p.lane_angle_deg;
      out.cue = *shift == 0.0 ? LocalCue::kStraight
                : *shift > 0  ? LocalCue::kKeepRight
                              : LocalCue::kKeepLeft;
      im.last = out;
      return out;
    }
  }
  if (p.scan_first) {
    // Cost: the turn away from the route's direction, plus scan_side_deg for going round on
    // the other side than last time (no flip-flopping round an obstacle).
    const double last_side = im.last.found && std::abs(im.last.heading_deg) >= p.straight_deg
                                 ? (im.last.heading_deg > 0 ? 1.0 : -1.0)
                                 : 0.0;
    auto cost = [&](double h) {
      const double side = std::abs(h) >= p.straight_deg ? (h > 0 ? 1.0 : -1.0) : 0.0;
      return std::abs(h - goal_bearing_deg) +
             (last_side != 0 && side == -last_side ? p.scan_side_deg : 0.0);
    };
    std::optional<double> best;
    double len = p.scan_length_m;
    const int n = static_cast<int>(std::floor(p.scan_max_deg / p.scan_step_deg + 1e-9));
    for (const double l : {p.scan_length_m, 0.6 * p.scan_length_m}) {  // near: shorter
      for (int i = -n; i <= n; ++i) {
        const double h = i * p.scan_step_deg;
        if (best && cost(h) >= cost(*best)) continue;
        const double r = h * M_PI / 180.0;
        if (scanFree(l * Eigen::Vector2d(std::sin(r), std::cos(r)))) best = h;
      }
      if (best) {
        len = l;
        break;
      }
    }
    if (!best) {  // no free heading in view: stop (no frontier search in this mode)
      im.last = out;
      return out;
    }
    {
      const double r = *best * M_PI / 180.0;
      out.straight_free = *best == 0.0 || scanFree(Eigen::Vector2d(0.0, len));
      out.found = true;
      out.replanned = true;
      out.subgoal = len * Eigen::Vector2d(std::sin(r), std::cos(r));
      out.path = {start, *out.subgoal};
      out.heading_deg = *best;
      out.cue = std::abs(out.heading_deg) < p.straight_deg ? LocalCue::kStraight
                : out.heading_deg > 0                      ? LocalCue::kVeerRight
                                                           : LocalCue::kVeerLeft;
      im.last = out;
      return out;
    }
  }
  // Candidate subgoals: frontier centres by closeness in direction to the route's waypoint,
  // each moved to the nearest free grid cell.
  std::vector<std::pair<double, Eigen::Vector2d>> goals;
  for (const auto& f : out.frontiers) {
    if (f.centre.norm() < p.min_subgoal_range_m) continue;
    Eigen::Vector2d g = f.centre;
    if (!im.free(g)) {
      double best = 1e9;
      bool found = false;
      const int rad = static_cast<int>(std::ceil(1.0 / im.res));
      int gi, gj;
      im.toCell(g, &gi, &gj);
      for (int dj = -rad; dj <= rad; ++dj)
        for (int di = -rad; di <= rad; ++di) {
          const Eigen::Vector2d c = im.centre(gi + di, gj + dj);
          const double d = (c - f.centre).norm();
          if (d < best && im.free(c)) best = d, g = c, found = true;
        }
      // Beyond the grid or deep in unknown space: walk back along its bearing.
      for (double back = 0.1; !found && back < f.centre.norm() - p.min_subgoal_range_m;
           back += im.res) {
        const Eigen::Vector2d c = f.centre * (1.0 - back / f.centre.norm());
        if (im.free(c)) g = c, found = true;
      }
      if (!found) continue;
    }
    goals.emplace_back(angleDiffDeg(f.bearing_deg, goal_bearing_deg), g);
  }
  std::stable_sort(goals.begin(), goals.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });

  // Keep the previous path when it leads to about the same subgoal and is still free.
  if (im.last.found && !goals.empty() && im.last.subgoal &&
      (goals.front().second - *im.last.subgoal).norm() < p.subgoal_change_m) {
    bool ok = true;
    for (size_t s = 1; s < im.last.path.size() && ok; ++s)
      ok = segmentFree(im.last.path[s - 1], im.last.path[s]);
    if (ok) {
      LocalPlan kept = im.last;
      kept.frontiers = out.frontiers;
      kept.replanned = false;
      im.last = kept;
      return kept;
    }
  }

  auto space = std::make_shared<ob::RealVectorStateSpace>(2);
  ob::RealVectorBounds bounds(2);
  bounds.setLow(0, -im.extent);
  bounds.setHigh(0, im.extent);
  bounds.setLow(1, -1.0);
  bounds.setHigh(1, im.extent);
  space->setBounds(bounds);
  const double span = std::hypot(2 * im.extent, im.extent + 1.0);
  for (size_t gi = 0; gi < std::min<size_t>(goals.size(), p.max_subgoals) && !out.found; ++gi) {
    const Eigen::Vector2d goal = goals[gi].second;
    if (segmentFree(start, goal)) {  // straight line is free: no need to sample
      out.path = {start, goal};
    } else {
      og::SimpleSetup ss(space);
      ss.setStateValidityChecker([&im](const ob::State* s) {
        const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
        return im.free(Eigen::Vector2d(v->values[0], v->values[1]));
      });
      ss.getSpaceInformation()->setStateValidityCheckingResolution(0.5 * im.res / span);
      ob::ScopedState<> s0(space), s1(space);
      s0[0] = start.x(), s0[1] = start.y();
      s1[0] = goal.x(), s1[1] = goal.y();
      ss.setStartAndGoalStates(s0, s1, p.goal_tolerance_m);
      auto rrt = std::make_shared<og::RRT>(ss.getSpaceInformation());
      rrt->setRange(p.rrt_range_m);
      rrt->setGoalBias(p.goal_bias);
      ss.setPlanner(rrt);
      const ob::PlannerStatus status = ss.solve(p.solve_time_s);
      if (status != ob::PlannerStatus::EXACT_SOLUTION) continue;
      ss.simplifySolution(0.2 * p.solve_time_s);
      for (const ob::State* s : ss.getSolutionPath().getStates()) {
        const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
        out.path.emplace_back(v->values[0], v->values[1]);
      }
    }
    out.found = true;
    out.replanned = true;
    out.subgoal = goal;
  }
  if (out.found) {
    // Heading towards the path point at the lookahead arc length.
    Eigen::Vector2d target = out.path.back();
    double acc = 0;
    for (size_t s = 1; s < out.path.size(); ++s) {
      const double seg = (out.path[s] - out.path[s - 1]).norm();
      if (acc + seg >= p.lookahead_m) {
        target = out.path[s - 1] + (out.path[s] - out.path[s - 1]) * ((p.lookahead_m - acc) / seg);
        break;
      }
      acc += seg;
    }
    out.heading_deg = std::atan2(target.x(), target.y()) * 180.0 / M_PI;
    out.cue = std::abs(out.heading_deg) < p.straight_deg ? LocalCue::kStraight
              : out.heading_deg > 0                      ? LocalCue::kVeerRight
                                                         : LocalCue::kVeerLeft;
  }
  im.last = out;
  return out;
}

}  // namespace wayfinder::nav
