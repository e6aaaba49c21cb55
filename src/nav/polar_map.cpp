#include <wayfinder/nav/polar_map.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {
namespace {
constexpr double kRadToDeg = 180.0 / M_PI;
constexpr float kInf = std::numeric_limits<float>::infinity();

// atan2 in degrees to about 0.1 deg (the cells are 1 deg wide): a minimax polynomial of
// atan on [0, 1] and the octant folded back; several times faster than std::atan2.
inline double fastAtan2Deg(double y, double x) {
  const double ax = std::abs(x), ay = std::abs(y);
  const double mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0) return 0.0;
  const double a = mn / mx, s = a * a;
  double r = ((-0.0464964749 * s + 0.15931422) * s - 0.327622764) * s * a + a;
  if (ay > ax) r = 1.57079637 - r;
  if (x < 0) r = 3.14159274 - r;
  if (y < 0) r = -r;
  return r * kRadToDeg;
}
}  // namespace

std::string PolarMapParams::validate() const {
  if (!(bearing_max_deg > bearing_min_deg)) return "need bearing_min_deg < bearing_max_deg";
  if (bearing_min_deg < -180 || bearing_max_deg > 180) return "bearings must be in [-180, 180]";
  if (!(bearing_step_deg > 0)) return "bearing_step_deg must be > 0";
  if (!(range_step_m > 0 && max_range_m > range_step_m))
    return "need 0 < range_step_m < max_range_m";
  if (stride_px < 1) return "stride_px must be >= 1";
  if (!(max_depth_m > 0)) return "max_depth_m must be > 0";
  if (!(obstacle_min_height_m > 0 && obstacle_max_height_m > obstacle_min_height_m))
    return "need 0 < obstacle_min_height_m < obstacle_max_height_m";
  if (min_points < 1 || min_obstacle_points < 1) return "point minimums must be >= 1";
  if (!(step_min_height_m > 0 && step_min_height_m < obstacle_min_height_m))
    return "need 0 < step_min_height_m < obstacle_min_height_m";
  if (!(max_step_range_m > 0)) return "max_step_range_m must be > 0";
  if (step_max_gap_cells < 0 || drop_off_min_cells < 1 || min_step_bearings < 1)
    return "bad step cell counts";
  if (!(step_merge_m > 0)) return "step_merge_m must be > 0";
  if (!(step_up_max_height_m > step_min_height_m) || step_up_min_cells < 1)
    return "need step_up_max_height_m > step_min_height_m and step_up_min_cells >= 1";
  return {};
}

PolarHeightMap::PolarHeightMap(const PolarMapParams& params) : params_(params) {
  if (auto err = params.validate(); !err.empty()) throw InputError("PolarMapParams: " + err);
  nb_ = static_cast<int>(std::ceil(
      (params.bearing_max_deg - params.bearing_min_deg) / params.bearing_step_deg - 1e-9));
  nr_ = static_cast<int>(std::ceil(params.max_range_m / params.range_step_m - 1e-9));
  cells_.assign(static_cast<size_t>(nb_) * nr_, PolarCell{});
  level_sum_.assign(cells_.size(), Eigen::Vector3d::Zero());
}

double PolarHeightMap::bearingOf(int b) const {
  return params_.bearing_min_deg + (b + 0.5) * params_.bearing_step_deg;
}

std::optional<std::pair<int, int>> PolarHeightMap::binOf(const Eigen::Vector2d& q) const {
  const double range = q.norm();
  if (range >= params_.max_range_m) return std::nullopt;
  const double bearing = std::atan2(q.x(), q.y()) * kRadToDeg;
  const int b =
      static_cast<int>(std::floor((bearing - params_.bearing_min_deg) / params_.bearing_step_deg));
  if (b < 0 || b >= nb_) return std::nullopt;
  return std::make_pair(b, std::min(nr_ - 1, static_cast<int>(range / params_.range_step_m)));
}

void PolarHeightMap::build(const cv::Mat& depth_m, const PinholeCamera& camera,
                           const GroundPlane& floor, const cv::Mat& person_mask) {
  const PolarMapParams& p = params_;
  std::fill(cells_.begin(), cells_.end(), PolarCell{});
  std::fill(level_sum_.begin(), level_sum_.end(), Eigen::Vector3d::Zero());
  obstacle_sum_.assign(cells_.size(), 0.0);
  for (auto& c : cells_) {
    c.min_obstacle_range_m = kInf;
    c.min_raised_range_m = kInf;
  }
  valid_ = floor.valid && !depth_m.empty();
  if (!valid_) return;
  WF_ASSERT(depth_m.type() == CV_32FC1, "depth must be CV_32FC1 metres");
  WF_ASSERT(
      person_mask.empty() || (person_mask.type() == CV_8U && person_mask.size() == depth_m.size()),
      "person mask must be CV_8U of the depth image's size");
  const Eigen::Vector3d n = floor.normal, f = floor.forward(), rt = floor.right();
  const double h0 = floor.camera_height_m;
  const bool pinhole = camera.distortion.isZero();
  const double inv_b = 1.0 / p.bearing_step_deg, inv_r = 1.0 / p.range_step_m;
  const float max_range2 = static_cast<float>(p.max_range_m * p.max_range_m);

  for (int v = 0; v < depth_m.rows; v += p.stride_px) {
    const float* drow = depth_m.ptr<float>(v);
    const uint8_t* mrow = person_mask.empty() ? nullptr : person_mask.ptr<uint8_t>(v);
    const double yn = (v - camera.cy) / camera.fy;
    for (int u = 0; u < depth_m.cols; u += p.stride_px) {
      const float z = drow[u];
      if (!(z > 0.1f && z < p.max_depth_m)) continue;
      Eigen::Vector3d ray;
      if (pinhole)
        ray = Eigen::Vector3d((u - camera.cx) / camera.fx, yn, 1.0);
      else
        ray = camera.ray(Eigen::Vector2d(u, v));
      const Eigen::Vector3d q = ray * z;
      const double x = rt.dot(q), y = f.dot(q), h = n.dot(q) + h0;
      if (y <= 0.05 || h > p.obstacle_max_height_m) continue;
      const double range2 = x * x + y * y;
      if (range2 >= max_range2) continue;
      const double bearing = fastAtan2Deg(x, y);
      const int b = static_cast<int>(std::floor((bearing - p.bearing_min_deg) * inv_b));
      if (b < 0 || b >= nb_) continue;
      const float range = static_cast<float>(std::sqrt(range2));
      const int r = std::min(nr_ - 1, static_cast<int>(range * inv_r));
      PolarCell& c = at(b, r);
      if (h > p.obstacle_min_height_m) {
        if (mrow && mrow[u])
          ++c.person_points;
        else
          ++c.obstacle_points;
        c.max_height_m = std::max(c.max_height_m, static_cast<float>(h));
        c.min_obstacle_range_m = std::min(c.min_obstacle_range_m, range);
        if (!(mrow && mrow[u])) obstacle_sum_[static_cast<size_t>(b) * nr_ + r] += h;
      } else {
        ++c.ground_points;
        Eigen::Vector3d& sum = level_sum_[static_cast<size_t>(b) * nr_ + r];
        sum[0] += h;
        if (h >= p.step_min_height_m) {
          ++c.raised_points;
          sum[1] += h;
          c.min_raised_range_m = std::min(c.min_raised_range_m, range);
        } else if (h <= -p.step_min_height_m) {
          ++c.lower_points;
          sum[2] += h;
        } else {
          ++c.floor_points;
          c.max_floor_range_m = std::max(c.max_floor_range_m, range);
        }
      }
    }
  }

  for (int b = 0; b < nb_; ++b) {
    const double br = bearingOf(b) / kRadToDeg;
    for (int r = 0; r < nr_; ++r) {
      PolarCell& c = at(b, r);
      const Eigen::Vector3d pc =
          floor.toCamera(Eigen::Vector3d(rangeOf(r) * std::sin(br), rangeOf(r) * std::cos(br), 0));
      if (pc.z() > 0.1 && pc.z() < p.max_depth_m) {
        const auto px = camera.project(pc);
        c.floor_visible = px && camera.inImage(*px);
      }
      const Eigen::Vector3d& sum = level_sum_[static_cast<size_t>(b) * nr_ + r];
      if (c.ground_points > 0) c.level_m = static_cast<float>(sum[0] / c.ground_points);
      if (c.raised_points > 0) c.raised_level_m = static_cast<float>(sum[1] / c.raised_points);
      if (c.lower_points > 0) c.lower_level_m = static_cast<float>(sum[2] / c.lower_points);
      // A cell mostly on a person is the person's (mask edges leak a few points).
      if (c.person_points >= p.min_obstacle_points && c.person_points >= 2 * c.obstacle_points)
        c.state = CellState::kPerson;
      else if (c.obstacle_points >= p.min_obstacle_points)
        c.state = CellState::kObstacle;
      else if (c.person_points >= p.min_obstacle_points)
        c.state = CellState::kPerson;
      else if (c.ground_points >= p.min_points)
        c.state = c.floor_points >= std::max(c.raised_points, c.lower_points) ? CellState::kFree
                  : c.raised_points >= c.lower_points                         ? CellState::kRaised
                                                                              : CellState::kLower;
      else
        c.state = CellState::kUnknown;
    }
  }
  raiseStepUps();
}

void PolarHeightMap::raiseStepUps() {
  const PolarMapParams& p = params_;
  // A cell of a raised floor: obstacle points low on average (the floor past a step up as
  // high as the obstacle threshold, noisy far away), or floor-like points above the plane.
  auto low = [&](int b, int r) {
    const PolarCell& c = cell(b, r);
    if (c.state == CellState::kRaised) return true;
    if (c.state != CellState::kObstacle || c.person_points > 0) return false;
    const size_t i = static_cast<size_t>(b) * nr_ + r;
    const int n = c.raised_points + c.obstacle_points;
    return level_sum_[i][1] + obstacle_sum_[i] <= p.step_up_max_height_m * n;
  };
  auto raise = [&](int b, int r) {
    PolarCell& c = at(b, r);
    if (c.state != CellState::kObstacle) return false;
    const size_t i = static_cast<size_t>(b) * nr_ + r;
    const int n = c.raised_points + c.obstacle_points;
    c.state = CellState::kRaised;
    c.raised_level_m = static_cast<float>((level_sum_[i][1] + obstacle_sum_[i]) / n);
    c.min_raised_range_m = std::min(c.min_raised_range_m, c.min_obstacle_range_m);
    c.raised_points = n;
    return true;
  };
  // Runs of low cells along each bearing (unknown cells inside allowed: the riser's shadow),
  // each with whether it is followed by floor at the user's level (an object on the floor).
  std::vector<char> candidate(cells_.size(), 0);  // 1: low, not followed by floor
  std::vector<std::pair<int, int>> raised;
  for (int b = 0; b < nb_; ++b) {
    int r = 0;
    while (r < nr_) {
      if (!low(b, r)) {
        ++r;
        continue;
      }
      int end = r, lows = 0;
      for (int k = r; k < nr_; ++k) {
        if (low(b, k)) {
          ++lows;
          end = k + 1;
        } else if (cell(b, k).state != CellState::kUnknown || k - end >= p.step_max_gap_cells) {
          break;
        }
      }
      bool floor_after = false;
      for (int k = end; k < std::min(nr_, end + p.step_max_gap_cells + 1) && !floor_after; ++k)
        floor_after = cell(b, k).state == CellState::kFree;
      for (int k = r; k < end && !floor_after; ++k) {
        if (!low(b, k)) continue;
        candidate[static_cast<size_t>(b) * nr_ + k] = 1;
        if (lows >= p.step_up_min_cells) raised.emplace_back(b, k);
      }
      r = end;
    }
  }
  // Raise the long runs, then their low neighbours across bearings (the run cut short by
  // the edge of the view), spreading while there are any.
  for (size_t q = 0; q < raised.size(); ++q) {
    const auto [b, r] = raised[q];
    if (!raise(b, r) && cell(b, r).state != CellState::kRaised) continue;
    for (int db : {-1, 1})
      for (int dr = -1; dr <= 1; ++dr) {
        const int bb = b + db, rr = r + dr;
        if (bb < 0 || bb >= nb_ || rr < 0 || rr >= nr_) continue;
        char& cand = candidate[static_cast<size_t>(bb) * nr_ + rr];
        if (cand == 1 && cell(bb, rr).state == CellState::kObstacle) {
          cand = 2;
          raised.emplace_back(bb, rr);
        }
      }
  }
}

std::vector<Hazard> PolarHeightMap::hazards() const {
  std::vector<Hazard> out;
  if (!valid_) return out;
  const PolarMapParams& p = params_;
  auto floorPoint = [&](int b, double range) {
    const double br = bearingOf(b) / kRadToDeg;
    return Eigen::Vector2d(range * std::sin(br), range * std::cos(br));
  };

  const int b_ahead = static_cast<int>(std::floor(-p.bearing_min_deg / p.bearing_step_deg));
  // Obstacles: 8-connected components of obstacle cells.
  std::vector<int> label(cells_.size(), -1);
  for (int b0 = 0; b0 < nb_; ++b0) {
    for (int r0 = 0; r0 < nr_; ++r0) {
      const size_t i0 = static_cast<size_t>(b0) * nr_ + r0;
      if (cells_[i0].state != CellState::kObstacle || label[i0] >= 0) continue;
      std::vector<std::pair<int, int>> stack{{b0, r0}}, members;
      label[i0] = 1;
      while (!stack.empty()) {
        auto [b, r] = stack.back();
        stack.pop_back();
        members.emplace_back(b, r);
        for (int db = -1; db <= 1; ++db)
          for (int dr = -1; dr <= 1; ++dr) {
            const int bb = b + db, rr = r + dr;
            if (bb < 0 || bb >= nb_ || rr < 0 || rr >= nr_) continue;
            const size_t j = static_cast<size_t>(bb) * nr_ + rr;
            if (cells_[j].state == CellState::kObstacle && label[j] < 0) {
              label[j] = 1;
              stack.emplace_back(bb, rr);
            }
          }
      }
      Hazard h;
      h.kind = HazardKind::kObstacle;
      h.distance_m = std::numeric_limits<double>::infinity();
      int bmin = nb_, bmax = -1;
      std::vector<double> nearest(static_cast<size_t>(nb_),
                                  std::numeric_limits<double>::infinity());
      for (auto [b, r] : members) {
        const PolarCell& c = cell(b, r);
        bmin = std::min(bmin, b);
        bmax = std::max(bmax, b);
        h.height_m = std::max(h.height_m, static_cast<double>(c.max_height_m));
        nearest[b] = std::min(nearest[b], static_cast<double>(c.min_obstacle_range_m));
        if (c.min_obstacle_range_m < h.distance_m) {
          h.distance_m = c.min_obstacle_range_m;
          h.bearing_deg = bearingOf(b);
        }
      }
      for (int b = bmin; b <= bmax; ++b)
        if (std::isfinite(nearest[b])) h.points.push_back(floorPoint(b, nearest[b]));
      // Across the walking direction (a wall, a sofa): say it where it is straight ahead.
      if (b_ahead >= bmin && b_ahead <= bmax && std::isfinite(nearest[b_ahead])) {
        h.distance_m = nearest[b_ahead];
        h.bearing_deg = 0.0;
      }
      h.width_deg = (bmax - bmin + 1) * p.bearing_step_deg;
      out.push_back(std::move(h));
    }
  }

  // Steps: along each bearing, a change of floor level after free floor; a drop-off where
  // the floor should be visible but no reading comes back.
  struct Edge {
    int b;
    HazardKind kind;
    double distance, height;
  };
  std::vector<Edge> edges;
  const int r_max = std::min(nr_, static_cast<int>(std::ceil(p.max_step_range_m / p.range_step_m)));
  for (int b = 0; b < nb_; ++b) {
    int last_free = -1, unknown_run = 0;
    for (int r = 0; r < r_max; ++r) {
      const PolarCell& c = cell(b, r);
      if (c.state == CellState::kObstacle || c.state == CellState::kPerson) break;
      if (c.state == CellState::kFree) {
        last_free = r;
        unknown_run = 0;
        continue;
      }
      if (c.state == CellState::kUnknown) {
        if (last_free < 0) continue;
        if (!c.floor_visible) break;
        if (++unknown_run >= p.drop_off_min_cells) {
          edges.push_back({b, HazardKind::kStepDown, cell(b, last_free).max_floor_range_m, 0.0});
          break;
        }
        continue;
      }
      // kLower or kRaised: after free floor (a gap of unknown cells allowed), or as the first
      // known cell when it holds floor-level points too (the edge lies inside it).
      const bool mixed_first = last_free < 0 && c.floor_points >= p.min_points;
      if (!mixed_first && (last_free < 0 || r - last_free - 1 > p.step_max_gap_cells)) break;
      const PolarCell& lf = mixed_first ? c : cell(b, last_free);
      if (c.state == CellState::kLower) {
        edges.push_back({b, HazardKind::kStepDown, lf.max_floor_range_m, c.lower_level_m});
      } else {
        double d = c.min_raised_range_m;
        if (lf.raised_points >= p.min_points) d = std::min<double>(d, lf.min_raised_range_m);
        edges.push_back({b, HazardKind::kStepUp, d, c.raised_level_m});
      }
      break;
    }
  }
  // Merge edges of adjacent bearings into step hazards.
  std::vector<bool> used(edges.size(), false);
  for (size_t i = 0; i < edges.size(); ++i) {
    if (used[i]) continue;
    std::vector<size_t> group{i};
    used[i] = true;
    for (size_t j = i + 1; j < edges.size(); ++j) {
      const Edge& last = edges[group.back()];
      if (edges[j].b > last.b + 1) break;
      if (used[j] || edges[j].b != last.b + 1 || edges[j].kind != last.kind ||
          std::abs(edges[j].distance - last.distance) > p.step_merge_m)
        continue;
      group.push_back(j);
      used[j] = true;
    }
    if (static_cast<int>(group.size()) < p.min_step_bearings) continue;
    Hazard h;
    h.kind = edges[i].kind;
    h.distance_m = std::numeric_limits<double>::infinity();
    double hsum = 0;
    for (size_t k : group) {
      const Edge& e = edges[k];
      h.points.push_back(floorPoint(e.b, e.distance));
      hsum += e.height;
      if (e.distance < h.distance_m) {
        h.distance_m = e.distance;
        h.bearing_deg = bearingOf(e.b);
      }
    }
    for (size_t k : group)
      if (edges[k].b == b_ahead) {  // a step across the walking direction: straight ahead
        h.distance_m = edges[k].distance;
        h.bearing_deg = 0.0;
      }
    h.height_m = hsum / static_cast<double>(group.size());
    h.width_deg = static_cast<double>(group.size()) * p.bearing_step_deg;
    out.push_back(std::move(h));
  }
  return out;
}

}  // namespace wayfinder::nav
