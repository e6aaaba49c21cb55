#include <wayfinder/nav/guide_localization.h>

#include <wayfinder/core/error.h>
#include <algorithm>
#include <cmath>
#include <vector>

namespace wayfinder::nav {

namespace {

Eigen::Vector2d rot(double a, const Eigen::Vector2d& v) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

}  // namespace

std::string GuideLocalizationParams::validate() const {
  if (auto e = filter.validate(); !e.empty()) return "filter: " + e;
  if (auto e = kalman.validate(); !e.empty()) return "kalman: " + e;
  if (!(min_fix_sigma_m > 0)) return "min_fix_sigma_m must be > 0";
  if (min_slam_depth_inliers < 0) return "min_slam_depth_inliers must be >= 0";
  if (!(max_door_range_m > 0)) return "max_door_range_m must be > 0";
  if (!(slam_step_tolerance_frac >= 0)) return "slam_step_tolerance_frac must be >= 0";
  if (!(camera_height_m > 0 && std::abs(camera_pitch_rad) < 1.2))
    return "need camera_height_m > 0 and |camera_pitch_rad| < 1.2";
  if (!(scan_max_height_m > scan_min_height_m && scan_max_range_m > 0 && scan_stride_px >= 1 &&
        scan_max_points >= 1))
    return "need scan_min_height_m < scan_max_height_m, scan_max_range_m > 0, scan_stride_px "
           ">= 1 and scan_max_points >= 1";
  return {};
}

PlanPose planarFromSlam(const SE3& T_slamworld_cam) {
  const Eigen::Vector3d t = T_slamworld_cam.translation();
  const Eigen::Vector3d f = T_slamworld_cam.so3() * Eigen::Vector3d(0, 0, 1);
  PlanPose p;
  p.p = {t.z(), -t.x()};
  p.yaw = std::atan2(-f.x(), f.z());
  return p;
}

Eigen::Vector2d bodyFromCamera(const Eigen::Vector3d& p_cam) { return {p_cam.z(), -p_cam.x()}; }

std::optional<Eigen::Vector2d> signInBody(const cv::Mat& depth_m, const cv::Rect& box,
                                          const PinholeCamera& camera) {
  const cv::Rect r = box & cv::Rect(0, 0, depth_m.cols, depth_m.rows);
  std::vector<float> v;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x)
      if (const float d = depth_m.at<float>(y, x); d > 0 && std::isfinite(d)) v.push_back(d);
  if (v.empty()) return std::nullopt;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  const Eigen::Vector2d c(box.x + box.width / 2.0, box.y + box.height / 2.0);
  return bodyFromCamera(camera.unproject(c, v[v.size() / 2]));
}

std::vector<Eigen::Vector2d> wallPointsFromDepth(const cv::Mat& depth_m, const PinholeCamera& cam,
                                                 double camera_height_m, double pitch,
                                                 double min_height_m, double max_height_m,
                                                 double max_range_m, int stride, int max_points) {
  if (depth_m.empty()) return {};
  if (depth_m.type() != CV_32F) throw InputError("wall points: depth must be CV_32F metres");
  // Camera axes on the world: forward f = cos(p) h + sin(p) up, down d = sin(p) h - cos(p) up
  // (h the horizontal heading), right = -left.
  const double cp = std::cos(pitch), sp = std::sin(pitch);
  std::vector<Eigen::Vector2d> all;
  for (int v = stride / 2; v < depth_m.rows; v += stride) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = stride / 2; u < depth_m.cols; u += stride) {
      const float z = row[u];
      if (!(z > 0) || !std::isfinite(z)) continue;
      const Eigen::Vector3d pc = cam.unproject(Eigen::Vector2d(u, v), z);
      const double fwd = pc.y() * sp + pc.z() * cp;
      const double up = -pc.y() * cp + pc.z() * sp;
      const double h = camera_height_m + up;
      if (h < min_height_m || h > max_height_m) continue;
      const Eigen::Vector2d b(fwd, -pc.x());
      if (b.norm() > max_range_m) continue;
      all.push_back(b);
    }
  }
  if (static_cast<int>(all.size()) <= max_points) return all;
  std::vector<Eigen::Vector2d> out;
  out.reserve(max_points);
  for (int i = 0; i < max_points; ++i)
    out.push_back(all[static_cast<size_t>(i) * all.size() / max_points]);
  return out;
}

GuideLocalization::GuideLocalization(const map::FloorPlan& plan, const PlanPose& start,
                                     const GuideLocalizationParams& params)
    : plan_(plan),
      start_(start),
      p_(params),
      filter_(plan, start.floor, params.filter),
      kalman_(params.kalman) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("guide localization params: " + e);
  pose_ = start;
}

PlanPose GuideLocalization::update(TimeNs t_ns, const PlanPose& slam_body, bool tracked,
                                   std::optional<double> imu_dyaw) {
  MotionCues cues;
  cues.gyro_dyaw_rad = imu_dyaw;
  return update(t_ns, slam_body, tracked, cues);
}

PlanPose GuideLocalization::update(TimeNs t_ns, const PlanPose& slam_body, bool tracked,
                                   const MotionCues& cues) {
  if (!started_) {
    started_ = true;
    t0_ = t_ns;
  }
  if (!first_slam_) first_slam_ = slam_body;
  const double slam_step = last_slam_ ? (slam_body.p - last_slam_->p).norm() : 0.0;
  // SLAM's step against the step counter's: far apart, SLAM's translation is not trusted.
  const bool step_disagrees =
      p_.slam_step_tolerance_m >= 0 && cues.step_m && last_slam_ && tracked &&
      std::abs(slam_step - *cues.step_m) >
          p_.slam_step_tolerance_m + p_.slam_step_tolerance_frac * *cues.step_m;
  step_disagreements_ += step_disagrees;
  dist_ += slam_step;
  last_slam_ = slam_body;
  // A frame SLAM did not track carries its motion-model guess (or the last pose): the
  // increment gets the filter's larger noise for predictions.
  const bool slam_translation =
      (cues.slam_depth_inliers < 0 || cues.slam_depth_inliers >= p_.min_slam_depth_inliers) &&
      !step_disagrees;
  filter_.update(t_ns, slam_body, cues.gyro_dyaw_rad, /*predicted_only=*/!tracked, cues.step_m,
                 slam_translation);
  if (p_.initialize_at_start && !filter_.localized()) {
    PlanPose s = start_;
    // The start pose is where the first SLAM pose was; carry it to the current one.
    const double dth = start_.yaw - first_slam_->yaw;
    s.p = start_.p + rot(dth, slam_body.p - first_slam_->p);
    s.yaw = wrap(slam_body.yaw + dth);
    filter_.initialize(s);
  }
  if (filter_.localized()) {
    if (!localized_after_s_) localized_after_s_ = nsToSeconds(t_ns - t0_);
    const PlanPose e = filter_.estimate();
    const double fs = std::max(p_.min_fix_sigma_m, filter_.positionSigma());
    pose_ = e;
    sigma_ = fs;
    if (p_.smooth) {
      kalman_.update(t_ns, e.p, fs);
      pose_.p = kalman_.position();
      sigma_ = kalman_.positionSigma();
    }
  } else {
    const double dth = start_.yaw - first_slam_->yaw;
    pose_.p = start_.p + rot(dth, slam_body.p - first_slam_->p);
    pose_.yaw = wrap(slam_body.yaw + dth);
    sigma_ = 0.1 * dist_;
  }
  pose_.floor = start_.floor;
  return pose_;
}

void GuideLocalization::resetOdometry() {
  filter_.resetOdometry();
  if (first_slam_) start_ = pose_;  // re-anchor dead reckoning where we are now
  first_slam_.reset();
  last_slam_.reset();
}

bool GuideLocalization::observeDoor(const std::string& number,
                                    std::optional<Eigen::Vector2d> p_body) {
  if (p_body && p_body->norm() > p_.max_door_range_m) return false;
  const bool used = filter_.observeDoor(number, p_body);
  doors_used_ += used;
  return used;
}

void GuideLocalization::observeWallDirection(double angle_body_rad) {
  if (filter_.localized()) filter_.observeWallDirection(angle_body_rad);
}

int GuideLocalization::observeDepth(const cv::Mat& depth_m, const PinholeCamera& camera) {
  if (!p_.scan || !filter_.localized()) return 0;
  const auto pts = wallPointsFromDepth(depth_m, camera, p_.camera_height_m, p_.camera_pitch_rad,
                                       p_.scan_min_height_m, p_.scan_max_height_m,
                                       p_.scan_max_range_m, p_.scan_stride_px, p_.scan_max_points);
  filter_.observeScan(pts);
  return static_cast<int>(pts.size());
}

}  // namespace wayfinder::nav
