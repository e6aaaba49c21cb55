#pragma once
/// @file The floor from depth: a RANSAC plane in the region ahead, tracked over frames.
/// Camera frame: x right, y down, z forward. Floor frame (the user's local frame): origin
/// on the floor below the camera, x right, y forward (horizontal), z up; bearings are
/// degrees clockwise from forward (positive = right).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <opencv2/core/mat.hpp>
#include <string>
#include <wayfinder/core/camera.h>
#include <wayfinder/core/time.h>

namespace wayfinder::nav {

/// A floor plane in the camera frame: height(p) = normal . p + camera_height_m.
struct GroundPlane {
  Eigen::Vector3d normal{0, -1, 0};  ///< unit, camera frame, pointing up (towards the camera)
  double camera_height_m = 1.4;      ///< camera height above the floor, m
  int inliers = 0;                   ///< RANSAC inliers of the last fit (0 when coasting)
  int frames_since_fit = 0;          ///< 0 if fitted on this frame
  bool valid = false;                ///< false until a floor has been found

  /// Signed height of a camera-frame point above the floor, m.
  double height(const Eigen::Vector3d& p_cam) const { return normal.dot(p_cam) + camera_height_m; }
  /// Horizontal forward axis in the camera frame (the optical axis projected on the floor).
  Eigen::Vector3d forward() const;
  /// Horizontal right axis in the camera frame.
  Eigen::Vector3d right() const { return forward().cross(normal); }
  /// Camera-frame point to the floor frame (x right, y forward, z up), m.
  Eigen::Vector3d toFloor(const Eigen::Vector3d& p_cam) const;
  /// Floor-frame point to the camera frame.
  Eigen::Vector3d toCamera(const Eigen::Vector3d& p_floor) const;
  /// Camera pitch below the horizon, degrees (positive = looking down).
  double pitchDownDeg() const;
};

/// How the floor is fitted and tracked.
struct GroundPlaneParams {
  int stride_px = 4;                  ///< sample every stride-th pixel in rows and columns
  double roi_top_fraction = 0.4;      ///< rows above this fraction of the height are not sampled
  double min_range_m = 0.4;           ///< depth readings nearer than this are ignored, m
  double max_range_m = 5.0;           ///< depth readings farther than this are ignored, m
  int ransac_iterations = 200;        ///< hypotheses per fit
  double inlier_threshold_m = 0.008;  ///< point-plane distance of an inlier at depth 0, m ...
  double inlier_threshold_per_m2 = 0.002;  ///< ... plus this times depth^2 (noise), m / m^2
  int min_inliers = 150;                   ///< fewer inliers: no floor on this frame
  double min_camera_height_m = 0.5;        ///< plausible camera heights, m
  double max_camera_height_m = 2.2;
  double max_tilt_deg = 40.0;              ///< max angle between the normal and the up prior, deg
  double track_max_change_deg = 3.0;       ///< tracked: reject fits that turn more than this, deg
  double track_max_height_change_m = 0.2;  ///< tracked: reject height jumps larger than this, m
  double smoothing = 0.5;                  ///< weight of the new fit when tracking, (0, 1]
  int max_coast_frames = 15;               ///< keep the last plane this many frames without a fit
  /// The camera's height above the floor the user stands on, when known (a chest camera
  /// worn at a calibrated height), m; 0 = unknown. Fits farther than
  /// camera_height_tolerance_m from it are rejected: up close to a sofa the floor leaves
  /// the view, and a fresh search took the seat (0.45 m) for the floor (so the sofa vanished
  /// and the floor beyond it became a step down), or the lower floor past a step for this one
  double camera_height_m = 0.0;
  double camera_height_tolerance_m = 0.1;  ///< m
  unsigned seed = 1;                       ///< RANSAC random seed (deterministic)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Fits and tracks the floor. Not thread-safe; one per camera stream.
class GroundPlaneTracker {
 public:
  /// Throws InputError if params are invalid.
  explicit GroundPlaneTracker(const GroundPlaneParams& params = {});

  /// Fits the floor in a depth image (CV_32FC1 metres, 0 = none) and updates the track.
  /// @param up_prior  gravity "up" in the camera frame (e.g. from an accelerometer), if known;
  ///                  otherwise the last plane, else -y (camera held level) is the prior.
  /// Returns the current plane (valid = false when no floor is known).
  const GroundPlane& update(const cv::Mat& depth_m, const PinholeCamera& camera,
                            const std::optional<Eigen::Vector3d>& up_prior = std::nullopt);
  /// The current plane.
  const GroundPlane& plane() const { return plane_; }
  /// Forgets the track.
  void reset();

  /// One RANSAC + least-squares fit without tracking; empty if no floor found.
  std::optional<GroundPlane> fit(const cv::Mat& depth_m, const PinholeCamera& camera,
                                 const Eigen::Vector3d& up_prior, double max_tilt_deg);

 private:
  GroundPlaneParams params_;
  GroundPlane plane_;
  unsigned frame_ = 0;
};

}  // namespace wayfinder::nav
