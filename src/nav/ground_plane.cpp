#include <wayfinder/nav/ground_plane.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>
#include <vector>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// Weighted least-squares plane through points (PCA); normal oriented towards `up`.
bool fitLeastSquares(const std::vector<Eigen::Vector3d>& pts, const std::vector<double>& w,
                     const Eigen::Vector3d& up, Eigen::Vector3d* n, double* d) {
  if (pts.size() < 3) return false;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  double wsum = 0;
  for (size_t i = 0; i < pts.size(); ++i) mean += w[i] * pts[i], wsum += w[i];
  mean /= wsum;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < pts.size(); ++i)
    cov += w[i] * (pts[i] - mean) * (pts[i] - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Vector3d normal = es.eigenvectors().col(0);
  if (normal.dot(up) < 0) normal = -normal;
  *n = normal;
  *d = -normal.dot(mean);
  return true;
}

}  // namespace

Eigen::Vector3d GroundPlane::forward() const {
  Eigen::Vector3d f = Eigen::Vector3d::UnitZ() - normal.z() * normal;
  if (f.norm() < 1e-6) f = Eigen::Vector3d::UnitY().cross(normal);  // looking straight down
  return f.normalized();
}

Eigen::Vector3d GroundPlane::toFloor(const Eigen::Vector3d& p_cam) const {
  const Eigen::Vector3d f = forward();
  return {f.cross(normal).dot(p_cam), f.dot(p_cam), height(p_cam)};
}

Eigen::Vector3d GroundPlane::toCamera(const Eigen::Vector3d& p_floor) const {
  const Eigen::Vector3d f = forward();
  return p_floor.x() * f.cross(normal) + p_floor.y() * f + (p_floor.z() - camera_height_m) * normal;
}

double GroundPlane::pitchDownDeg() const {
  // The optical axis (0,0,1) against the horizontal: its "up" component is normal.z().
  return -std::asin(std::clamp(normal.z(), -1.0, 1.0)) / kDegToRad;
}

std::string GroundPlaneParams::validate() const {
  if (stride_px < 1) return "stride_px must be >= 1";
  if (!(roi_top_fraction >= 0 && roi_top_fraction < 1)) return "roi_top_fraction must be in [0, 1)";
  if (!(min_range_m >= 0 && max_range_m > min_range_m))
    return "need 0 <= min_range_m < max_range_m";
  if (ransac_iterations < 1) return "ransac_iterations must be >= 1";
  if (!(inlier_threshold_m > 0)) return "inlier_threshold_m must be > 0";
  if (!(inlier_threshold_per_m2 >= 0)) return "inlier_threshold_per_m2 must be >= 0";
  if (min_inliers < 3) return "min_inliers must be >= 3";
  if (!(min_camera_height_m > 0 && max_camera_height_m > min_camera_height_m))
    return "need 0 < min_camera_height_m < max_camera_height_m";
  if (!(max_tilt_deg > 0 && max_tilt_deg <= 90)) return "max_tilt_deg must be in (0, 90]";
  if (!(track_max_change_deg > 0)) return "track_max_change_deg must be > 0";
  if (!(track_max_height_change_m > 0)) return "track_max_height_change_m must be > 0";
  if (!(smoothing > 0 && smoothing <= 1)) return "smoothing must be in (0, 1]";
  if (max_coast_frames < 0) return "max_coast_frames must be >= 0";
  if (!(camera_height_m >= 0) || !(camera_height_tolerance_m > 0))
    return "camera_height_m must be >= 0 and camera_height_tolerance_m > 0";
  return {};
}

GroundPlaneTracker::GroundPlaneTracker(const GroundPlaneParams& params) : params_(params) {
  if (auto err = params.validate(); !err.empty()) throw InputError("GroundPlaneParams: " + err);
}

void GroundPlaneTracker::reset() {
  plane_ = GroundPlane{};
  frame_ = 0;
}

std::optional<GroundPlane> GroundPlaneTracker::fit(const cv::Mat& depth_m,
                                                   const PinholeCamera& camera,
                                                   const Eigen::Vector3d& up_prior,
                                                   double max_tilt_deg) {
  WF_ASSERT(depth_m.type() == CV_32FC1, "depth must be CV_32FC1 metres");
  const GroundPlaneParams& p = params_;
  const Eigen::Vector3d up = up_prior.normalized();
  // Samples on a grid (for local hypotheses), with weights 1 / z^2: the floor nearest the
  // user decides, not a larger surface farther away (the floor past a step down).
  const int r0 = static_cast<int>(depth_m.rows * p.roi_top_fraction);
  const int gr = (depth_m.rows - r0 + p.stride_px - 1) / p.stride_px;
  const int gc = (depth_m.cols + p.stride_px - 1) / p.stride_px;
  std::vector<int> grid(static_cast<size_t>(gr) * gc, -1);  // index into pts, -1 = none
  std::vector<Eigen::Vector3d> pts;
  std::vector<float> weight;
  std::vector<float> inv_tau2;  // 1 / threshold^2; the threshold grows with depth like the noise
  const double sx = camera.width > 0 ? double(depth_m.cols) / camera.width : 1.0;
  for (int i = 0; i < gr; ++i) {
    const int r = r0 + i * p.stride_px;
    const float* row = depth_m.ptr<float>(r);
    for (int j = 0; j < gc; ++j) {
      const int c = j * p.stride_px;
      const float z = row[c];
      if (!(z > p.min_range_m && z < p.max_range_m)) continue;
      grid[static_cast<size_t>(i) * gc + j] = static_cast<int>(pts.size());
      pts.push_back(camera.unproject(Eigen::Vector2d(c / sx, r / sx), z));
      weight.push_back(1.0f / (z * z));
      const double tau = p.inlier_threshold_m + p.inlier_threshold_per_m2 * z * z;
      inv_tau2.push_back(static_cast<float>(1.0 / (tau * tau)));
    }
  }
  if (static_cast<int>(pts.size()) < p.min_inliers) return std::nullopt;
  std::vector<std::pair<int, int>> where;  // grid cell of each point
  where.reserve(pts.size());
  for (int i = 0; i < gr; ++i)
    for (int j = 0; j < gc; ++j)
      if (grid[static_cast<size_t>(i) * gc + j] >= 0) where.emplace_back(i, j);

  // Hypotheses from three nearby points (one surface, not a plane bridging two floors),
  // scored on at most ~3000 points; the winner is refined on all.
  const size_t score_step = std::max<size_t>(1, pts.size() / 3000);
  const double cos_tilt = std::cos(max_tilt_deg * kDegToRad);
  std::mt19937 rng(p.seed + 7919u * frame_);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  const int reach = std::max(3, 100 / p.stride_px);  // neighbourhood, grid cells
  std::uniform_int_distribution<int> offset(-reach, reach);
  auto near = [&](size_t i0) -> int {
    for (int tries = 0; tries < 20; ++tries) {
      const int i = where[i0].first + offset(rng), j = where[i0].second + offset(rng);
      if (i < 0 || j < 0 || i >= gr || j >= gc) continue;
      const int k = grid[static_cast<size_t>(i) * gc + j];
      if (k >= 0 && static_cast<size_t>(k) != i0) return k;
    }
    return -1;
  };
  Eigen::Vector3d best_n = up;
  double best_d = 0;
  double best_score = -1;
  for (int it = 0; it < p.ransac_iterations; ++it) {
    const size_t ia = pick(rng);
    const int ib = near(ia), ic = near(ia);
    if (ib < 0 || ic < 0 || ib == ic) continue;
    const Eigen::Vector3d& a = pts[ia];
    const Eigen::Vector3d& b = pts[ib];
    const Eigen::Vector3d& c = pts[ic];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    if (n.dot(up) < 0) n = -n;
    if (n.dot(up) < cos_tilt) continue;
    const double d = -n.dot(a);  // camera height above this plane
    if (d < p.min_camera_height_m || d > p.max_camera_height_m) continue;
    // MSAC: inliers count by how well they fit, so a plane bridging two floor levels
    // (a thin band of each) loses to the exact plane of the near floor.
    double score = 0;
    for (size_t i = 0; i < pts.size(); i += score_step) {
      const double res = n.dot(pts[i]) + d;
      const double e = res * res * inv_tau2[i];
      if (e < 1.0) score += weight[i] * (1.0 - e);
    }
    if (score > best_score) best_score = score, best_n = n, best_d = d;
  }
  if (best_score < 0) return std::nullopt;

  Eigen::Vector3d n = best_n;
  double d = best_d;
  // Refine on the inliers, then on the nearer half of them, a few times: a plane bridging
  // the near floor and a lower floor past a step tilts, and its near half pulls it back
  // onto the floor the user stands on; on a flat floor the near half agrees with the rest.
  std::vector<Eigen::Vector3d> inliers;
  std::vector<double> w;
  std::vector<float> depths;
  for (int refine = 0; refine < 5; ++refine) {
    inliers.clear();
    w.clear();
    depths.clear();
    for (size_t i = 0; i < pts.size(); ++i) {
      const double res = n.dot(pts[i]) + d;
      if (res * res * inv_tau2[i] < 1.0) {
        inliers.push_back(pts[i]);
        w.push_back(inv_tau2[i]);
        depths.push_back(static_cast<float>(pts[i].z()));
      }
    }
    if (static_cast<int>(inliers.size()) < p.min_inliers) return std::nullopt;
    if (refine >= 2) {  // keep the nearer half
      std::vector<float> sorted = depths;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      const float median = sorted[sorted.size() / 2];
      size_t k = 0;
      for (size_t i = 0; i < inliers.size(); ++i)
        if (depths[i] <= median) inliers[k] = inliers[i], w[k] = w[i], ++k;
      inliers.resize(k);
      w.resize(k);
    }
    if (!fitLeastSquares(inliers, w, up, &n, &d)) return std::nullopt;
  }
  int count = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double res = n.dot(pts[i]) + d;
    count += res * res * inv_tau2[i] < 1.0;
  }
  if (count < p.min_inliers || n.dot(up) < cos_tilt || d < p.min_camera_height_m ||
      d > p.max_camera_height_m)
    return std::nullopt;
  GroundPlane out;
  out.normal = n;
  out.camera_height_m = d;
  out.inliers = count;
  out.frames_since_fit = 0;
  out.valid = true;
  return out;
}

const GroundPlane& GroundPlaneTracker::update(const cv::Mat& depth_m, const PinholeCamera& camera,
                                              const std::optional<Eigen::Vector3d>& up_prior) {
  ++frame_;
  const bool tracking = plane_.valid && plane_.frames_since_fit <= params_.max_coast_frames;
  std::optional<GroundPlane> fitted;
  // Not the floor the user stands on: too far from the known camera height.
  auto off_height = [&](const GroundPlane& g) {
    return params_.camera_height_m > 0 && std::abs(g.camera_height_m - params_.camera_height_m) >
                                              params_.camera_height_tolerance_m;
  };
  if (tracking) {
    fitted = fit(depth_m, camera, plane_.normal, params_.track_max_change_deg);
    if (fitted && (std::abs(fitted->camera_height_m - plane_.camera_height_m) >
                       params_.track_max_height_change_m ||
                   off_height(*fitted)))
      fitted.reset();
  }
  if (!fitted && !tracking) {
    const Eigen::Vector3d up = up_prior ? *up_prior : Eigen::Vector3d(0, -1, 0);
    fitted = fit(depth_m, camera, up, params_.max_tilt_deg);
    if (fitted && off_height(*fitted)) fitted.reset();
    if (fitted) {
      plane_ = *fitted;
      return plane_;
    }
  }
  if (fitted) {
    const double s = params_.smoothing;
    plane_.normal = (s * fitted->normal + (1 - s) * plane_.normal).normalized();
    plane_.camera_height_m = s * fitted->camera_height_m + (1 - s) * plane_.camera_height_m;
    plane_.inliers = fitted->inliers;
    plane_.frames_since_fit = 0;
    plane_.valid = true;
  } else if (plane_.valid) {
    plane_.inliers = 0;
    if (++plane_.frames_since_fit > params_.max_coast_frames) plane_.valid = false;
  }
  return plane_;
}

}  // namespace wayfinder::nav
