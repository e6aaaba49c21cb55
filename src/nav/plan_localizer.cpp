#include <wayfinder/nav/plan_localizer.h>

#include <wayfinder/core/error.h>
#include <wayfinder/nav/wording.h>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace wayfinder::nav {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Vector2d rot(double a, const Eigen::Vector2d& v) {
  const double c = std::cos(a), s = std::sin(a);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

// Wraps to (-pi/2, pi/2]: directions of undirected lines.
double wrapHalf(double a) {
  a = std::fmod(a, std::numbers::pi);
  if (a <= -std::numbers::pi / 2) a += std::numbers::pi;
  if (a > std::numbers::pi / 2) a -= std::numbers::pi;
  return a;
}

}  // namespace

std::string PlanLocalizerParams::validate() const {
  if (particles < 10) return "particles must be >= 10";
  if (!(trans_noise_frac >= 0 && trans_noise_min_m >= 0 && rot_noise_frac >= 0 &&
        rot_noise_per_m_deg >= 0))
    return "odometry noise must be >= 0";
  if (!(imu_yaw_sigma_deg > 0 && door_sigma_m > 0 && door_read_range_m > 0 && wall_sigma_deg > 0 &&
        corner_sigma_m > 0))
    return "measurement sigmas must be > 0";
  if (!(sign_beside_door_m >= 0)) return "sign_beside_door_m must be >= 0";
  if (!(outlier_prob > 0 && outlier_prob < 1)) return "outlier_prob must be in (0, 1)";
  if (!(wall_hit_weight >= 0 && wall_hit_weight <= 1)) return "wall_hit_weight must be in [0, 1]";
  if (!(resample_ess > 0 && resample_ess <= 1)) return "resample_ess must be in (0, 1]";
  if (!(init_sigma_m >= 0 && init_yaw_sigma_deg >= 0 && bootstrap_tolerance_m > 0))
    return "initial spreads must be >= 0 and bootstrap_tolerance_m > 0";
  if (lost_after < 1) return "lost_after must be >= 1";
  if (!(scan_sigma_m > 0 && scan_max_dist_m > 0 && scan_effective_points > 0 &&
        scan_cell_m >= 0.01 && scan_cell_m <= 0.5))
    return "need scan_sigma_m, scan_max_dist_m, scan_effective_points > 0 and scan_cell_m in "
           "[0.01, 0.5]";
  if (!(scan_outlier_prob > 0 && scan_outlier_prob < 1))
    return "scan_outlier_prob must be in (0, 1)";
  if (!(lost_noise_scale >= 1)) return "lost_noise_scale must be >= 1";
  if (!(step_noise_frac >= 0)) return "step_noise_frac must be >= 0";
  if (!(imu_bias_sigma_deg_s >= 0 && imu_bias_walk_deg_s >= 0))
    return "imu_bias_sigma_deg_s and imu_bias_walk_deg_s must be >= 0";
  return {};
}

Eigen::Vector2d Rigid2::apply(const Eigen::Vector2d& p) const { return rot(theta, p) + t; }

PlanPose Rigid2::apply(const PlanPose& pose) const {
  PlanPose out = pose;
  out.p = apply(pose.p);
  out.yaw = wrapAngle(pose.yaw + theta);
  return out;
}

PlanLocalizer::PlanLocalizer(const map::FloorPlan& plan, int floor,
                             const PlanLocalizerParams& params)
    : plan_(plan), floor_(floor), p_(params), rng_(params.seed) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("plan localizer params: " + e);
  if (floor < 0 || floor >= static_cast<int>(plan.floors().size()))
    throw InputError("plan localizer: no floor index " + std::to_string(floor));
  for (const auto& seg : plan.wallSegments(floor)) {
    const Eigen::Vector2d d = seg.b - seg.a;
    if (d.norm() < 0.5) continue;
    const double a = wrapHalf(std::atan2(d.y(), d.x()));
    if (std::none_of(wall_dirs_.begin(), wall_dirs_.end(),
                     [&](double b) { return std::abs(wrapHalf(a - b)) < 1.0 * kDeg; }))
      wall_dirs_.push_back(a);
  }
}

double PlanLocalizer::gauss(double sigma) {
  if (sigma <= 0) return 0.0;
  return std::normal_distribution<double>(0.0, sigma)(rng_);
}

void PlanLocalizer::seed(const PlanPose& pose, double sigma_m, double sigma_yaw) {
  const double bias0 = gyroBias();  // a re-seed keeps what was learnt of the gyro
  particles_.assign(p_.particles, {});
  for (auto& pt : particles_) {
    pt.p = pose.p + Eigen::Vector2d(gauss(sigma_m), gauss(sigma_m));
    pt.yaw = wrapAngle(pose.yaw + gauss(sigma_yaw));
    pt.w = 1.0 / p_.particles;
    pt.gyro_bias = bias0 + gauss(p_.imu_bias_sigma_deg_s * kDeg);
  }
  localized_ = true;
}

void PlanLocalizer::initialize(const PlanPose& pose) {
  seed(pose, p_.init_sigma_m, p_.init_yaw_sigma_deg * kDeg);
  if (last_slam_) {
    T_plan_slam_.theta = wrapAngle(pose.yaw - last_slam_->yaw);
    T_plan_slam_.t = pose.p - rot(T_plan_slam_.theta, last_slam_->p);
  }
}

void PlanLocalizer::resetOdometry() {
  last_slam_.reset();
  if (!localized_) sightings_.clear();
}

void PlanLocalizer::update(TimeNs t_ns, const PlanPose& T_slam_body, std::optional<double> imu_dyaw,
                           bool predicted_only, std::optional<double> step_m,
                           bool slam_translation) {
  const std::optional<PlanPose> prev = last_slam_;
  last_slam_ = T_slam_body;
  const double dt = last_t_ ? std::max(0.0, nsToSeconds(t_ns - *last_t_)) : 0.0;
  last_t_ = t_ns;
  if (!localized_) return;
  // The step counter walks on where SLAM has no translation (lost, or no points with depth).
  const bool by_steps = step_m && (predicted_only || !slam_translation || !prev);
  if (!prev && !by_steps) return;
  // Increment in the previous body frame.
  Eigen::Vector2d d_body = prev ? rot(-prev->yaw, T_slam_body.p - prev->p) : Eigen::Vector2d(0, 0);
  double dyaw = prev ? wrapAngle(T_slam_body.yaw - prev->yaw) : 0.0;
  const double scale = predicted_only ? p_.lost_noise_scale : 1.0;
  double trans_sigma = scale * (p_.trans_noise_frac * d_body.norm() + p_.trans_noise_min_m);
  if (by_steps) {
    d_body = Eigen::Vector2d(std::max(0.0, *step_m), 0.0);
    trans_sigma = p_.step_noise_frac * d_body.x() + p_.trans_noise_min_m;
  }
  const double dist = d_body.norm();
  double yaw_sigma =
      scale * (p_.rot_noise_frac * std::abs(dyaw) + p_.rot_noise_per_m_deg * kDeg * dist);
  // SLAM's turn is a guess when it lost the frame, and suspect when it could not fix the
  // translation (part of the image motion taken for a turn): the gyro's alone. Otherwise
  // the two increments are fused by inverse variance; each particle takes its own bias off
  // the gyro's (imu_bias_sigma_deg_s).
  const bool gyro_alone = imu_dyaw && (predicted_only || !prev || !slam_translation);
  const double vi = std::pow(p_.imu_yaw_sigma_deg * kDeg, 2);
  const double vo = std::max(yaw_sigma * yaw_sigma, 1e-12);
  const double gyro_w = !imu_dyaw ? 0.0 : gyro_alone ? 1.0 : vo / (vi + vo);
  if (gyro_alone) {
    yaw_sigma = p_.imu_yaw_sigma_deg * kDeg;
  } else if (imu_dyaw) {
    yaw_sigma = std::sqrt(vi * vo / (vi + vo));
  }
  const bool biased = imu_dyaw && p_.imu_bias_sigma_deg_s > 0;
  const double bias_walk = p_.imu_bias_walk_deg_s * kDeg * std::sqrt(dt);
  for (auto& pt : particles_) {
    const Eigen::Vector2d d = d_body + Eigen::Vector2d(gauss(trans_sigma), gauss(trans_sigma));
    const Eigen::Vector2d np = pt.p + rot(pt.yaw, d);
    if (!plan_.lineOfSight(floor_, pt.p, np, /*through_doors=*/true)) pt.w *= p_.wall_hit_weight;
    pt.p = np;
    const double gyro = imu_dyaw ? *imu_dyaw - (biased ? pt.gyro_bias * dt : 0.0) : 0.0;
    const double turn = gyro_w * gyro + (1.0 - gyro_w) * dyaw;
    pt.yaw = wrapAngle(pt.yaw + turn + gauss(yaw_sigma));
    if (biased) pt.gyro_bias += gauss(bias_walk);
  }
  normalizeAndResample();
}

std::vector<const map::Door*> PlanLocalizer::doorsWithNumber(const std::string& number) const {
  std::vector<const map::Door*> out;
  for (const auto& d : plan_.floors()[floor_].doors)
    if (!d.sign_text.empty() && d.sign_text == number) out.push_back(&d);
  return out;
}

bool PlanLocalizer::tryBootstrap() {
  // Any pair of sightings whose separation matches the plan's doors fixes the transform.
  for (size_t j = sightings_.size(); j-- > 1;) {
    for (size_t i = 0; i < j; ++i) {
      const auto& a = sightings_[i];
      const auto& b = sightings_[j];
      const Eigen::Vector2d ds = b.p_slam - a.p_slam;
      if (ds.norm() < 1.0) continue;  // too close to fix the rotation
      for (const auto* da : doorsWithNumber(a.number)) {
        for (const auto* db : doorsWithNumber(b.number)) {
          const Eigen::Vector2d dp =
              signPosition(*db, p_.sign_beside_door_m) - signPosition(*da, p_.sign_beside_door_m);
          if (std::abs(dp.norm() - ds.norm()) > p_.bootstrap_tolerance_m) continue;
          T_plan_slam_.theta = wrapAngle(std::atan2(dp.y(), dp.x()) - std::atan2(ds.y(), ds.x()));
          // Midpoints match: spreads the error of both sightings.
          const Eigen::Vector2d mid_s = 0.5 * (a.p_slam + b.p_slam);
          const Eigen::Vector2d mid_p = 0.5 * (signPosition(*da, p_.sign_beside_door_m) +
                                               signPosition(*db, p_.sign_beside_door_m));
          T_plan_slam_.t = mid_p - rot(T_plan_slam_.theta, mid_s);
          seed(T_plan_slam_.apply(*last_slam_), p_.init_sigma_m, p_.init_yaw_sigma_deg * kDeg);
          sightings_.clear();
          return true;
        }
      }
    }
  }
  return false;
}

Eigen::Vector2d signPosition(const map::Door& d, double beside_door_m) {
  if (beside_door_m <= 0.0) return d.position;
  const Eigen::Vector2d n(std::cos(d.facing_rad), std::sin(d.facing_rad));
  const Eigen::Vector2d right(-n.y(), n.x());  // viewer's right when facing the door
  const double side = d.width_m / 2 + beside_door_m;
  if (d.sign_side == map::SignSide::Right) return d.position + side * right;
  if (d.sign_side == map::SignSide::Left) return d.position - side * right;
  return d.position;
}

bool PlanLocalizer::observeDoor(const std::string& number, std::optional<Eigen::Vector2d> p_body) {
  const auto doors = doorsWithNumber(number);
  if (doors.empty()) return false;
  if (!localized_) {
    if (!last_slam_) return true;  // no pose yet to place it
    const Eigen::Vector2d offset = p_body ? *p_body : Eigen::Vector2d(1.0, 0.0);
    DoorSighting s{number, last_slam_->p + rot(last_slam_->yaw, offset)};
    const bool seen = std::any_of(sightings_.begin(), sightings_.end(),
                                  [&](const DoorSighting& o) { return o.number == number; });
    if (!seen) sightings_.push_back(s);
    tryBootstrap();
    return true;
  }
  const double eps = p_.outlier_prob;
  double best_lik = 0.0, sum_inlier = 0.0;
  for (auto& pt : particles_) {
    double lik = 0.0;
    for (const auto* d : doors) {
      double l;
      if (p_body) {
        const Eigen::Vector2d pred = pt.p + rot(pt.yaw, *p_body);
        const double e = (pred - signPosition(*d, p_.sign_beside_door_m)).norm();
        l = std::exp(-0.5 * e * e / (p_.door_sigma_m * p_.door_sigma_m));
      } else {
        const double e = std::max(
            0.0, (pt.p - signPosition(*d, p_.sign_beside_door_m)).norm() - p_.door_read_range_m);
        l = std::exp(-0.5 * e * e / (p_.door_sigma_m * p_.door_sigma_m));
      }
      lik = std::max(lik, l);
    }
    best_lik = std::max(best_lik, lik);
    sum_inlier += pt.w * lik;
    pt.w *= (1.0 - eps) * lik + eps;
  }
  if (sum_inlier < 0.01) {
    // No particle agrees: a misread, or the filter is lost. Several in a row: re-seed
    // around the door that was read (its sign side is unknown, so heading keeps its value).
    ++inconsistent_total_;
    if (++inconsistent_in_row_ >= p_.lost_after && p_body && doors.size() == 1) {
      PlanPose e = estimate();
      PlanPose guess = e;
      guess.p = signPosition(*doors[0], p_.sign_beside_door_m) - rot(e.yaw, *p_body);
      seed(guess, p_.init_sigma_m, 20.0 * kDeg);
      ++reseeds_;
      inconsistent_in_row_ = 0;
      return true;
    }
  } else {
    inconsistent_in_row_ = 0;
  }
  normalizeAndResample();
  return true;
}

void PlanLocalizer::observeWallDirection(double angle_body) {
  if (!localized_ || wall_dirs_.empty()) return;
  const double s2 = std::pow(p_.wall_sigma_deg * kDeg, 2);
  for (auto& pt : particles_) {
    double e = std::numbers::pi;
    for (double d : wall_dirs_) e = std::min(e, std::abs(wrapHalf(pt.yaw + angle_body - d)));
    pt.w *= (1.0 - p_.outlier_prob) * std::exp(-0.5 * e * e / s2) + p_.outlier_prob;
  }
  normalizeAndResample();
}

void PlanLocalizer::observeCorner(const Eigen::Vector2d& p_body) {
  const auto& corners = plan_.floors()[floor_].corners;
  if (!localized_ || corners.empty()) return;
  const double s2 = p_.corner_sigma_m * p_.corner_sigma_m;
  for (auto& pt : particles_) {
    const Eigen::Vector2d pred = pt.p + rot(pt.yaw, p_body);
    double e2 = 1e18;
    for (const auto& c : corners) e2 = std::min(e2, (pred - c.position).squaredNorm());
    pt.w *= (1.0 - p_.outlier_prob) * std::exp(-0.5 * e2 / s2) + p_.outlier_prob;
  }
  normalizeAndResample();
}

void PlanLocalizer::buildScanField() const {
  // Exact distances (clamped) from every cell centre to the nearest wall segment or obstacle
  // edge: each segment updates the cells within scan_max_dist_m of it. Cells inside an
  // obstacle footprint are 0 (a table top seen from above is the obstacle too).
  const double c = p_.scan_cell_m, r = p_.scan_max_dist_m;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segs;
  for (const auto& seg : plan_.wallSegments(floor_)) segs.emplace_back(seg.a, seg.b);
  const auto& obstacles = plan_.floors()[floor_].obstacles;
  for (const auto& o : obstacles)
    for (size_t k = 0; k < o.footprint.size(); ++k)
      segs.emplace_back(o.footprint[k], o.footprint[(k + 1) % o.footprint.size()]);
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  for (const auto& [a, b] : segs) {
    lo = lo.cwiseMin(a).cwiseMin(b);
    hi = hi.cwiseMax(a).cwiseMax(b);
  }
  if (segs.empty()) {
    lo = hi = Eigen::Vector2d::Zero();
  }
  field_origin_ = lo - Eigen::Vector2d(r + c, r + c);
  field_w_ = static_cast<int>(std::ceil((hi.x() - lo.x() + 2 * (r + c)) / c)) + 1;
  field_h_ = static_cast<int>(std::ceil((hi.y() - lo.y() + 2 * (r + c)) / c)) + 1;
  field_.assign(static_cast<size_t>(field_w_) * field_h_, static_cast<float>(r));
  auto cellRange = [&](double a, double b, int n, double o) {
    const int i0 = std::max(0, static_cast<int>(std::floor((std::min(a, b) - r - o) / c)));
    const int i1 = std::min(n - 1, static_cast<int>(std::ceil((std::max(a, b) + r - o) / c)));
    return std::pair<int, int>(i0, i1);
  };
  for (const auto& [a, b] : segs) {
    const auto [x0, x1] = cellRange(a.x(), b.x(), field_w_, field_origin_.x());
    const auto [y0, y1] = cellRange(a.y(), b.y(), field_h_, field_origin_.y());
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d q = field_origin_ + Eigen::Vector2d((x + 0.5) * c, (y + 0.5) * c);
        float& f = field_[static_cast<size_t>(y) * field_w_ + x];
        f = std::min(f, static_cast<float>(map::pointSegmentDistance(q, a, b)));
      }
  }
  for (const auto& o : obstacles) {
    if (o.footprint.size() < 3) continue;
    Eigen::Vector2d olo(1e18, 1e18), ohi(-1e18, -1e18);
    for (const auto& v : o.footprint) {
      olo = olo.cwiseMin(v);
      ohi = ohi.cwiseMax(v);
    }
    const int x0 = std::max(0, static_cast<int>((olo.x() - field_origin_.x()) / c));
    const int x1 = std::min(field_w_ - 1, static_cast<int>((ohi.x() - field_origin_.x()) / c));
    const int y0 = std::max(0, static_cast<int>((olo.y() - field_origin_.y()) / c));
    const int y1 = std::min(field_h_ - 1, static_cast<int>((ohi.y() - field_origin_.y()) / c));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d q = field_origin_ + Eigen::Vector2d((x + 0.5) * c, (y + 0.5) * c);
        if (map::pointInPolygon(q, o.footprint)) field_[static_cast<size_t>(y) * field_w_ + x] = 0;
      }
  }
}

double PlanLocalizer::scanFieldDistance(const Eigen::Vector2d& p) const {
  if (field_.empty()) buildScanField();
  const int x = static_cast<int>(std::floor((p.x() - field_origin_.x()) / p_.scan_cell_m));
  const int y = static_cast<int>(std::floor((p.y() - field_origin_.y()) / p_.scan_cell_m));
  if (x < 0 || y < 0 || x >= field_w_ || y >= field_h_) return p_.scan_max_dist_m;
  return field_[static_cast<size_t>(y) * field_w_ + x];
}

void PlanLocalizer::observeScan(const std::vector<Eigen::Vector2d>& pts) {
  if (!localized_ || pts.empty()) return;
  if (field_.empty()) buildScanField();
  // Log-likelihood of each particle: a robust mixture per point, the sum tempered to
  // scan_effective_points (neighbouring points of one wall are not independent readings).
  const double s2 = p_.scan_sigma_m * p_.scan_sigma_m, eps = p_.scan_outlier_prob;
  const double temper = p_.scan_effective_points / static_cast<double>(pts.size());
  std::vector<double> ll(particles_.size());
  double best = -1e300;
  for (size_t i = 0; i < particles_.size(); ++i) {
    const Particle& pt = particles_[i];
    const double c = std::cos(pt.yaw), s = std::sin(pt.yaw);
    double sum = 0;
    for (const auto& q : pts) {
      const Eigen::Vector2d w(pt.p.x() + c * q.x() - s * q.y(), pt.p.y() + s * q.x() + c * q.y());
      const double d = scanFieldDistance(w);
      sum += std::log((1.0 - eps) * std::exp(-0.5 * d * d / s2) + eps);
    }
    ll[i] = temper * sum;
    best = std::max(best, ll[i]);
  }
  for (size_t i = 0; i < particles_.size(); ++i) particles_[i].w *= std::exp(ll[i] - best);
  normalizeAndResample();
}

void PlanLocalizer::normalizeAndResample() {
  double sum = 0;
  for (const auto& pt : particles_) sum += pt.w;
  if (!(sum > 0)) {
    for (auto& pt : particles_) pt.w = 1.0 / particles_.size();
    return;
  }
  double sum2 = 0;
  for (auto& pt : particles_) {
    pt.w /= sum;
    sum2 += pt.w * pt.w;
  }
  const double ess = 1.0 / sum2;
  if (ess >= p_.resample_ess * particles_.size()) return;
  // Systematic resampling.
  const size_t n = particles_.size();
  std::vector<Particle> out;
  out.reserve(n);
  const double step = 1.0 / n;
  double u = std::uniform_real_distribution<double>(0.0, step)(rng_);
  double c = particles_[0].w;
  size_t i = 0;
  for (size_t k = 0; k < n; ++k) {
    while (u > c && i + 1 < n) c += particles_[++i].w;
    out.push_back(particles_[i]);
    out.back().w = step;
    u += step;
  }
  particles_.swap(out);
}

PlanPose PlanLocalizer::estimate() const {
  PlanPose e;
  e.floor = floor_;
  double sx = 0, sy = 0;
  for (const auto& pt : particles_) {
    e.p += pt.w * pt.p;
    sx += pt.w * std::cos(pt.yaw);
    sy += pt.w * std::sin(pt.yaw);
  }
  e.yaw = std::atan2(sy, sx);
  return e;
}

double PlanLocalizer::gyroBias() const {
  double b = 0;
  for (const auto& pt : particles_) b += pt.w * pt.gyro_bias;
  return b;
}

double PlanLocalizer::positionSigma() const {
  if (particles_.empty()) return std::numeric_limits<double>::infinity();
  const Eigen::Vector2d m = estimate().p;
  double v = 0;
  for (const auto& pt : particles_) v += pt.w * (pt.p - m).squaredNorm();
  return std::sqrt(v / 2.0);
}

}  // namespace wayfinder::nav
