// Camera trajectories. The walk is parameterized by arc length along a corner-smoothed
// polyline; speed ramps at both ends; head bob and turns are smooth functions of time.
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <random>
#include <wayfinder/core/error.h>
#include <wayfinder/sim/camera_path.h>

namespace wayfinder::sim {

using map::Vec2;

std::string WalkParams::validate() const {
  if (!(speed_mps > 0.05 && speed_mps < 5)) return "speed_mps must be in (0.05, 5)";
  if (!(eye_height_m > 0.1 && eye_height_m < 2.5)) return "eye_height_m must be in (0.1, 2.5)";
  if (bob_m < 0 || sway_m < 0 || head_turn_rad < 0) return "amplitudes must be >= 0";
  if (!(step_hz > 0)) return "step_hz must be > 0";
  if (corner_radius_m < 0) return "corner_radius_m must be >= 0";
  if (!(accel_mps2 > 0)) return "accel_mps2 must be > 0";
  if (!(laps >= 1)) return "laps must be >= 1";
  if (!(zigzag_m >= 0 && zigzag_m <= 2)) return "zigzag_m must be in [0, 2]";
  if (!(zigzag_period_m >= 1)) return "zigzag_period_m must be >= 1";
  if (speed_min_mps != 0 &&
      !(speed_min_mps > 0.05 && speed_max_mps >= speed_min_mps && speed_max_mps < 5))
    return "speed range must satisfy 0.05 < speed_min_mps <= speed_max_mps < 5";
  return {};
}

SO3 lookRotation(double yaw, double pitch, double roll) {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(std::sin(yaw), -std::cos(yaw), 0);  // right
  R.col(1) = Eigen::Vector3d(0, 0, -1);                          // down
  R.col(2) = Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0);   // forward
  const Eigen::Matrix3d Rp = Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Rr = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return SO3(Eigen::Matrix3d(R * Rp * Rr));
}

WalkParams robotWalkParams() {
  WalkParams p;
  p.speed_mps = 0.5;
  p.eye_height_m = 0.8;
  p.bob_m = 0;
  p.sway_m = 0;
  p.head_turn_rad = 0;
  p.pitch_rad = 0;
  p.corner_radius_m = 0.8;
  p.accel_mps2 = 0.4;
  return p;
}

namespace {

// A polyline with arc-length lookup.
class Polyline {
 public:
  explicit Polyline(std::vector<Vec2> pts) : pts_(std::move(pts)) {
    cum_.push_back(0);
    for (size_t i = 1; i < pts_.size(); ++i)
      cum_.push_back(cum_.back() + (pts_[i] - pts_[i - 1]).norm());
  }
  double length() const { return cum_.back(); }
  Vec2 at(double s) const {
    if (pts_.size() == 1) return pts_[0];
    s = std::clamp(s, 0.0, length());
    const size_t i = std::min<size_t>(std::upper_bound(cum_.begin(), cum_.end(), s) - cum_.begin(),
                                      cum_.size() - 1);
    const size_t a = i - 1;
    const double seg = cum_[i] - cum_[a];
    const double u = seg > 0 ? (s - cum_[a]) / seg : 0.0;
    return pts_[a] + u * (pts_[i] - pts_[a]);
  }

 private:
  std::vector<Vec2> pts_;
  std::vector<double> cum_;
};

class WalkPath : public CameraPath {
 public:
  WalkPath(std::vector<Vec2> route, double floor_z, const WalkParams& p, uint64_t seed,
           const FloorLevelFn& level)
      : line_(expand(route, p)), z_(floor_z), p_(p) {
    const double L = line_.length();
    if (level)  // floor level along the route, every kLevelStep metres of arc
      for (double s = 0; s <= L + kLevelStep; s += kLevelStep) level_.push_back(level(line_.at(s)));
    // Trapezoidal speed profile: ramp up, cruise, ramp down.
    ramp_ = std::min(0.5 * p.speed_mps * p.speed_mps / p.accel_mps2, 0.5 * L);
    const double vmax = std::sqrt(2 * p.accel_mps2 * ramp_);
    t_ramp_ = vmax / p.accel_mps2;
    vmax_ = vmax;
    t_total_ = 2 * t_ramp_ + (L - 2 * ramp_) / std::max(vmax, 1e-6);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0, 1);
    for (int i = 0; i < 6; ++i)
      turn_freq_.push_back(0.05 + 0.25 * U(rng)), turn_phase_.push_back(6.28 * U(rng));
    if (p.speed_min_mps > 0) buildSpeedTable(rng);
  }
  double duration() const override { return t_total_; }
  SE3 pose(double t) const override {
    t = std::clamp(t, 0.0, t_total_);
    const double s = arc(t);
    const double r = std::max(0.05, p_.corner_radius_m);
    // Corner smoothing: average the polyline around s.
    Vec2 pos = Vec2::Zero();
    constexpr int K = 9;
    for (int k = 0; k < K; ++k) pos += line_.at(s + r * (2.0 * k / (K - 1) - 1.0));
    pos /= K;
    const Vec2 ahead = line_.at(s + 0.5 + r) - line_.at(std::max(0.0, s - 0.2 - r));
    double yaw = std::atan2(ahead.y(), ahead.x());
    const double speed = speedAt(t) / std::max(p_.speed_mps, 1e-6);
    const double ph = 2 * M_PI * p_.step_hz * t;
    const Vec2 left(-std::sin(yaw), std::cos(yaw));
    pos += left * (p_.sway_m * speed * std::sin(0.5 * ph));
    if (p_.zigzag_m > 0) {
      // Weave across the route, faded in and out over 2 m; face along the weave.
      const double L = line_.length(), k = 2 * M_PI / p_.zigzag_period_m;
      const double fade = std::clamp(std::min(s, L - s) / 2.0, 0.0, 1.0);
      pos += left * (p_.zigzag_m * fade * std::sin(k * s));
      yaw += std::atan(p_.zigzag_m * fade * k * std::cos(k * s));
    }
    const double z = z_ + levelAt(s) + p_.eye_height_m + p_.bob_m * speed * std::cos(ph);
    double turn = 0;
    for (size_t i = 0; i < turn_freq_.size(); ++i)
      turn += std::sin(2 * M_PI * turn_freq_[i] * t + turn_phase_[i]);
    turn = p_.head_turn_rad * std::tanh(turn / 2.0);
    const double pitch = p_.pitch_rad + 0.3 * p_.bob_m * std::sin(ph);
    const double roll = 0.2 * p_.sway_m * std::sin(0.5 * ph);
    return SE3(lookRotation(yaw + turn, pitch, roll), Eigen::Vector3d(pos.x(), pos.y(), z));
  }

 private:
  static std::vector<Vec2> expand(const std::vector<Vec2>& route, const WalkParams& p) {
    std::vector<Vec2> pts = route;
    if (p.closed && route.size() > 1) {
      const int whole = static_cast<int>(std::ceil(p.laps));
      for (int l = 0; l < whole; ++l) {
        if (l > 0) pts.insert(pts.end(), route.begin() + 1, route.end());
        pts.push_back(route.front());
      }
    }
    return pts;
  }
  // Varying speed: a smooth random target speed in [min, max] (sum of slow sines), limited
  // by the acceleration at both ends; arc length integrated every kTableDt seconds.
  void buildSpeedTable(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> U(0, 1);
    double f[3], ph[3];
    for (int i = 0; i < 3; ++i) f[i] = 0.03 + 0.07 * U(rng), ph[i] = 6.28 * U(rng);
    const double L = line_.length(), lo = p_.speed_min_mps, hi = p_.speed_max_mps;
    double s = 0, t = 0, v = 0;
    table_s_.push_back(0);
    table_v_.push_back(0);
    while (s < L && t < 3600) {
      double w = 0;
      for (int i = 0; i < 3; ++i) w += std::sin(2 * M_PI * f[i] * t + ph[i]);
      const double target = lo + (hi - lo) * (0.5 + 0.5 * std::tanh(w));
      const double stop = std::sqrt(2 * p_.accel_mps2 * std::max(0.0, L - s));
      v = std::min({target, v + p_.accel_mps2 * kTableDt, stop});
      v = std::max(v, std::min(0.05, stop));  // never stall before the end
      s = std::min(L, s + v * kTableDt);
      t += kTableDt;
      table_s_.push_back(s);
      table_v_.push_back(v);
    }
    t_total_ = t;
  }
  double tableAt(const std::vector<double>& tab, double t) const {
    const double u = std::clamp(t / kTableDt, 0.0, static_cast<double>(tab.size() - 1));
    const size_t i = std::min(static_cast<size_t>(u), tab.size() - 1);
    const size_t j = std::min(i + 1, tab.size() - 1);
    return tab[i] + (u - i) * (tab[j] - tab[i]);
  }
  double speedAt(double t) const {
    if (!table_s_.empty()) return tableAt(table_v_, t);
    if (t < t_ramp_) return p_.accel_mps2 * t;
    if (t > t_total_ - t_ramp_) return p_.accel_mps2 * std::max(0.0, t_total_ - t);
    return vmax_;
  }
  double arc(double t) const {
    if (!table_s_.empty()) return tableAt(table_s_, t);
    const double L = line_.length();
    if (t < t_ramp_) return 0.5 * p_.accel_mps2 * t * t;
    if (t > t_total_ - t_ramp_) {
      const double d = std::max(0.0, t_total_ - t);
      return L - 0.5 * p_.accel_mps2 * d * d;
    }
    return ramp_ + vmax_ * (t - t_ramp_);
  }
  // Floor level under the walker, averaged over one stride (the head goes down a step
  // over about half a metre of walking, not at once), m.
  double levelAt(double s) const {
    if (level_.empty()) return 0.0;
    constexpr int K = 13;
    constexpr double kHalfStride = 0.3;
    double sum = 0;
    for (int k = 0; k < K; ++k) {
      const double u = s + kHalfStride * (2.0 * k / (K - 1) - 1.0);
      const long i = std::lround(u / kLevelStep);
      sum += level_[std::clamp<long>(i, 0, static_cast<long>(level_.size()) - 1)];
    }
    return sum / K;
  }
  static constexpr double kLevelStep = 0.05;
  static constexpr double kTableDt = 0.005;
  std::vector<double> table_s_, table_v_;
  Polyline line_;
  double z_;
  std::vector<double> level_;
  WalkParams p_;
  double ramp_ = 0, t_ramp_ = 0, vmax_ = 0, t_total_ = 0;
  std::vector<double> turn_freq_, turn_phase_;
};

class MotionPath : public CameraPath {
 public:
  MotionPath(std::string kind, Eigen::Vector3d c, double yaw, double dur, uint64_t seed)
      : kind_(std::move(kind)), c_(c), yaw_(yaw), dur_(dur) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0, 1);
    for (double& p : ph_) p = 6.283 * U(rng);
  }
  double duration() const override { return dur_; }
  SE3 pose(double t) const override {
    t = std::clamp(t, 0.0, dur_);
    const Eigen::Vector3d fwd(std::cos(yaw_), std::sin(yaw_), 0),
        left(-std::sin(yaw_), std::cos(yaw_), 0);
    const Eigen::Vector3d up(0, 0, 1);
    auto osc = [&](double hz, int i) { return std::sin(2 * M_PI * hz * t + ph_[i]); };
    if (kind_ == "static") {
      const Eigen::Vector3d p =
          c_ + 0.004 * (osc(0.31, 0) * fwd + osc(0.23, 1) * left + osc(0.17, 2) * up);
      return SE3(lookRotation(yaw_ + 0.01 * osc(0.13, 3), -0.05 + 0.008 * osc(0.19, 4),
                              0.005 * osc(0.11, 5)),
                 p);
    }
    if (kind_ == "xyz") {
      const Eigen::Vector3d p =
          c_ + 0.25 * osc(0.12, 0) * left + 0.15 * osc(0.09, 1) * up + 0.2 * osc(0.07, 2) * fwd;
      return SE3(
          lookRotation(yaw_ + 0.03 * osc(0.1, 3), -0.05 + 0.02 * osc(0.13, 4), 0.01 * osc(0.2, 5)),
          p);
    }
    if (kind_ == "rpy") {
      const Eigen::Vector3d p = c_ + 0.02 * (osc(0.2, 0) * fwd + osc(0.15, 1) * left);
      return SE3(
          lookRotation(yaw_ + 0.45 * osc(0.08, 2), -0.05 + 0.25 * osc(0.11, 3), 0.3 * osc(0.09, 4)),
          p);
    }
    // halfsphere: radius 1 m around a target 1.8 m ahead, azimuth sweeping +-70 deg.
    const Eigen::Vector3d target = c_ + 1.8 * fwd - 0.2 * up;
    const double az = 1.2 * osc(0.05, 0), el = 0.35 + 0.3 * osc(0.07, 1);
    const Eigen::Vector3d dir =
        std::cos(el) * (std::cos(az) * (-fwd) + std::sin(az) * left) + std::sin(el) * up;
    const Eigen::Vector3d p = target + 1.0 * dir;
    const Eigen::Vector3d look = target - p;
    const double yaw = std::atan2(look.y(), look.x());
    const double pitch = std::atan2(look.z(), look.head<2>().norm());
    return SE3(lookRotation(yaw, pitch, 0.05 * osc(0.1, 2)), p);
  }

 private:
  std::string kind_;
  Eigen::Vector3d c_;
  double yaw_, dur_;
  double ph_[6];
};

}  // namespace

std::unique_ptr<CameraPath> makeWalkPath(const std::vector<Vec2>& route, double floor_z,
                                         const WalkParams& params, uint64_t seed,
                                         const FloorLevelFn& floor_level) {
  if (std::string e = params.validate(); !e.empty()) throw InputError("walk: " + e);
  if (route.size() < 2) throw InputError("walk: a route needs at least 2 points");
  return std::make_unique<WalkPath>(route, floor_z, params, seed, floor_level);
}

std::unique_ptr<CameraPath> makeMotionPath(const std::string& kind, const Eigen::Vector3d& centre,
                                           double yaw, double duration_s, uint64_t seed) {
  if (kind != "static" && kind != "xyz" && kind != "rpy" && kind != "halfsphere") return nullptr;
  return std::make_unique<MotionPath>(kind, centre, yaw, duration_s, seed);
}

std::vector<Vec2> routeThrough(const map::FloorPlan& plan, const std::vector<int>& nodes) {
  std::vector<Vec2> out;
  const int n = static_cast<int>(plan.nodes().size());
  for (size_t k = 0; k + 1 < nodes.size(); ++k) {
    const int src = nodes[k], dst = nodes[k + 1];
    std::vector<double> dist(n, std::numeric_limits<double>::infinity());
    std::vector<int> prev(n, -1);
    using QE = std::pair<double, int>;
    std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
    dist[src] = 0;
    q.push({0, src});
    while (!q.empty()) {
      auto [d, u] = q.top();
      q.pop();
      if (d > dist[u]) continue;
      if (u == dst) break;
      for (int e : plan.incidentEdges(u)) {
        if (plan.edges()[e].kind != map::EdgeKind::Walk) continue;  // one floor per route
        const int v = plan.otherEnd(e, u);
        const double nd = d + plan.edges()[e].length_m;
        if (nd < dist[v]) {
          dist[v] = nd;
          prev[v] = u;
          q.push({nd, v});
        }
      }
    }
    if (!std::isfinite(dist[dst]))
      throw InputError("route: no walking path from node '" + plan.nodes()[src].id + "' to '" +
                       plan.nodes()[dst].id + "' on one floor");
    std::vector<Vec2> seg;
    for (int v = dst; v != -1; v = prev[v]) seg.push_back(plan.nodes()[v].position);
    std::reverse(seg.begin(), seg.end());
    if (!out.empty()) seg.erase(seg.begin());
    out.insert(out.end(), seg.begin(), seg.end());
  }
  return out;
}

}  // namespace wayfinder::sim
