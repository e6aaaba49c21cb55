#pragma once
/// @file The guide's localization loop: SLAM poses in, a plan pose for the instruction engine
/// out. SLAM increments drive the floor-plan particle filter (PlanLocalizer) as odometry,
/// door numbers read on signs and wall directions correct it, and a constant-velocity Kalman
/// filter smooths its estimate. Until the filter is localized, the pose is SLAM dead
/// reckoning anchored at the route's start.
///
/// Frames: plan (x east, y north, m); SLAM world = the first camera frame (x right, y down,
/// z forward), whose floor plane is its x-z plane; body (x forward, y left). Angles rad CCW.

#include <opencv2/core.hpp>
#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/core/time.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/kalman.h>
#include <wayfinder/nav/plan_localizer.h>
#include <wayfinder/nav/route.h>
#include <optional>
#include <string>

namespace wayfinder::nav {

/// How the loop runs.
struct GuideLocalizationParams {
  PlanLocalizerParams filter;        ///< particle filter
  PositionKalmanParams kalman;       ///< smoother of the filter's estimate
  bool smooth = true;                ///< Kalman-smooth the filter's estimate
  bool initialize_at_start = false;  ///< trust the start pose (skip the door bootstrap)
  double min_fix_sigma_m = 0.15;     ///< floor on the fix sigma given to the Kalman filter, m
  double max_door_range_m = 4.0;     ///< ignore signs read farther than this (depth known), m
  /// Walls from depth (observeDepth): pixels on a grid of scan_stride_px whose point lies
  /// between scan_min_height_m and scan_max_height_m above the floor and within
  /// scan_max_range_m are projected to the floor (the camera at camera_height_m, pitched by
  /// camera_pitch_rad, negative down: known from the mount and gravity) and scored against
  /// the plan's walls (PlanLocalizer::observeScan). Off unless scan is set.
  bool scan = false;
  double camera_height_m = 1.6;
  double camera_pitch_rad = -0.08;
  double scan_min_height_m = 0.3;
  double scan_max_height_m = 2.0;
  double scan_max_range_m = 4.5;
  int scan_stride_px = 16;
  int scan_max_points = 80;
  /// SLAM frames tracked with fewer inliers with depth than this have no trusted translation
  /// (monocular in effect: far walls beyond the depth range, the estimated steps shrink to a
  /// fraction of the true ones); with a step counter (MotionCues::step_m) its distance moves
  /// the filter on those frames instead.
  int min_slam_depth_inliers = 40;
  /// With a step counter: a tracked SLAM step that differs from the counter's distance by more
  /// than slam_step_tolerance_m + slam_step_tolerance_frac x that distance has no trusted
  /// translation either (SLAM following people past a user who stands or walks slowly, a scale
  /// slip); the counter moves the filter and the gyro turns it. Negative: no such check.
  double slam_step_tolerance_m = -1.0;
  double slam_step_tolerance_frac = 0.5;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Planar body pose (plan-frame conventions) of a camera pose in the SLAM world frame
/// (camera and world: x right, y down, z forward): position (z, -x), heading of the optical
/// axis on the x-z plane.
PlanPose planarFromSlam(const SE3& T_slamworld_cam);
/// A sign seen by the camera at p_cam (camera frame, m) in the body frame (x forward, y left).
Eigen::Vector2d bodyFromCamera(const Eigen::Vector3d& p_cam);
/// Where a sign read inside `box` of the image lies in the body frame: the box centre
/// unprojected at the median valid depth inside the box (depth_m: CV_32F metres, 0 or
/// non-finite = no depth). Empty when the box holds no valid depth.
std::optional<Eigen::Vector2d> signInBody(const cv::Mat& depth_m, const cv::Rect& box,
                                          const PinholeCamera& camera);

/// Points on vertical surfaces in a depth image, projected to the floor in the body frame
/// (x forward, y left, m): the grid of pixels every stride_px whose point lies between
/// min_height_m and max_height_m above the floor and within max_range_m, for a camera
/// camera_height_m above the floor pitched by pitch_rad (negative: down); at most max_points,
/// spread evenly over the ones found. depth_m: CV_32F metres (0 / non-finite = none).
std::vector<Eigen::Vector2d> wallPointsFromDepth(const cv::Mat& depth_m,
                                                 const PinholeCamera& camera,
                                                 double camera_height_m, double pitch_rad,
                                                 double min_height_m, double max_height_m,
                                                 double max_range_m, int stride_px, int max_points);

/// What the phone's other sensors say about one frame's motion (all optional).
struct MotionCues {
  std::optional<double> gyro_dyaw_rad;  ///< gyro yaw change (about the vertical) since the last
  std::optional<double> step_m;         ///< step counter's distance walked since the last, m
  int slam_depth_inliers = -1;          ///< the SLAM frame's inliers with depth (-1: unknown)
};

/// Runs the loop. Not thread-safe; feed in time order. The plan must outlive it.
class GuideLocalization {
 public:
  /// start: the plan pose where the walk begins (anchor of dead reckoning and, with
  /// initialize_at_start, the filter's seed). Throws InputError on bad params.
  GuideLocalization(const map::FloorPlan& plan, const PlanPose& start,
                    const GuideLocalizationParams& params = {});

  /// One SLAM pose (planarFromSlam) at t_ns; tracked = SLAM trusted it. Returns the pose
  /// for the instruction engine (see pose()).
  /// imu_dyaw_rad: the gyro's yaw change (about the vertical) since the last call, if any.
  PlanPose update(TimeNs t_ns, const PlanPose& slam_body, bool tracked = true,
                  std::optional<double> imu_dyaw_rad = {});
  /// The same with the other sensors: the gyro's turn (as above), and a step counter's
  /// distance, which moves the filter where SLAM has no trusted translation (lost, or tracked
  /// on fewer than min_slam_depth_inliers inliers with depth).
  PlanPose update(TimeNs t_ns, const PlanPose& slam_body, bool tracked, const MotionCues& cues);
  /// SLAM restarted in a new frame (a new map after a loss): the next update() is the first
  /// pose of the new frame; dead reckoning continues from the current pose().
  void resetOdometry();
  /// A door number read on a sign (body-frame position from depth when known). Returns
  /// true when it was used (the floor has that number and it is within range).
  bool observeDoor(const std::string& number, std::optional<Eigen::Vector2d> p_body = {});
  /// A wall direction in the body frame (rad, modulo pi); used once localized.
  void observeWallDirection(double angle_body_rad);
  /// A depth frame (CV_32F metres) of the camera: with params.scan, its wall points
  /// (wallPointsFromDepth) correct the filter once localized. Returns the points used.
  int observeDepth(const cv::Mat& depth_m, const PinholeCamera& camera);

  /// The current pose: Kalman-smoothed filter estimate once localized, else dead reckoning.
  const PlanPose& pose() const { return pose_; }
  /// 1-sigma position uncertainty of pose(), m (dead reckoning: grows 10 % of distance).
  double sigma() const { return sigma_; }
  bool localized() const { return filter_.localized(); }
  /// Time from the first update to the first localized one, s (nullopt before).
  std::optional<double> localizedAfterS() const { return localized_after_s_; }
  int doorsUsed() const { return doors_used_; }
  /// Tracked frames whose SLAM step the step counter contradicted (slam_step_tolerance_m).
  int stepDisagreements() const { return step_disagreements_; }
  const PlanLocalizer& filter() const { return filter_; }

 private:
  const map::FloorPlan& plan_;
  PlanPose start_;
  GuideLocalizationParams p_;
  PlanLocalizer filter_;
  PositionKalman kalman_;
  std::optional<PlanPose> first_slam_;
  TimeNs t0_ = 0;
  bool started_ = false;
  double dist_ = 0;
  std::optional<PlanPose> last_slam_;
  PlanPose pose_;
  double sigma_ = 0;
  std::optional<double> localized_after_s_;
  int doors_used_ = 0;
  int step_disagreements_ = 0;
};

}  // namespace wayfinder::nav
