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
  if (!(max_door_range_m > 0)) return "max_door_range_m must be > 0";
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

PlanPose GuideLocalization::update(TimeNs t_ns, const PlanPose& slam_body, bool tracked) {
  if (!started_) {
    started_ = true;
    t0_ = t_ns;
  }
  if (!first_slam_) first_slam_ = slam_body;
  if (last_slam_) dist_ += (slam_body.p - last_slam_->p).norm();
  last_slam_ = slam_body;
  // A lost SLAM frame repeats the last pose: no increment, so the filter just waits.
  filter_.update(t_ns, slam_body);
  if (p_.initialize_at_start && !filter_.localized()) {
    PlanPose s = start_;
    // The start pose is where the first SLAM pose was; carry it to the current one.
    const double dth = start_.yaw - first_slam_->yaw;
    s.p = start_.p + rot(dth, slam_body.p - first_slam_->p);
    s.yaw = wrap(slam_body.yaw + dth);
    filter_.initialize(s);
  }
  (void)tracked;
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

}  // namespace wayfinder::nav
