#pragma once
/// @file Reprojection residuals for RGB-D with analytic Jacobians, and the SE3 pose
/// parameterization for Ceres. A pose block is T_cam_world as [tx ty tz qx qy qz qw];
/// its tangent update is delta = [rho; phi]: R' = Exp(phi) R, t' = Exp(phi) t + rho.

#include <Eigen/Core>
#include <ceres/ceres.h>
#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/vision/orb_extractor.h>

namespace wayfinder::slam {

/// Intrinsics of the undistorted pinhole camera plus the virtual stereo baseline.
struct StereoIntrinsics {
  double fx = 535.4, fy = 539.2, cx = 320.1, cy = 247.6;  ///< pixels
  double bf = 40.0;               ///< baseline times fx, m*px (u_right = u - bf / z)
  int width = 640, height = 480;  ///< image size, pixels
  /// Std of the measured depth expressed as the disparity bf / z, px. With depth noise
  /// sigma_z = k z^2 (structured-light sensors) this is the constant bf * k. > 0: the third
  /// residual is the disparity bf/z - bf/z_measured over this sigma, independent of (u, v);
  /// 0: it is u_right over the keypoint's pixel sigma (ORB-SLAM2's RGB-D residual).
  double disparity_sigma_px = 0.0;
};

/// The intrinsics the SLAM stages use for `camera` and the extractor's virtual baseline and
/// depth noise model.
StereoIntrinsics stereoIntrinsics(const PinholeCamera& camera,
                                  const vision::OrbExtractorParams& orb);

/// Writes T_cam_world into a 7-double pose block.
void poseToBlock(const SE3& T_cam_world, double* block);
/// Reads a 7-double pose block.
SE3 blockToPose(const double* block);

/// Projects a camera-frame point: (u, v, u_right).
Eigen::Vector3d projectStereo(const StereoIntrinsics& K, const Eigen::Vector3d& p_cam);

/// Whitened residual of an RGB-D observation `observed` = (u, v, u_right) given the projection
/// `proj` = projectStereo(K, p_cam): (u, v) times `sqrt_info` (1 / the keypoint's pixel sigma),
/// the depth term as described at StereoIntrinsics::disparity_sigma_px. Its squared norm is
/// the chi-square value of the observation (3 degrees of freedom).
Eigen::Vector3d whitenedStereoResidual(const StereoIntrinsics& K, const Eigen::Vector3d& proj,
                                       const Eigen::Vector3d& observed, double sqrt_info);

/// Ceres manifold for pose blocks (7 ambient, 6 tangent). Costs below report ambient
/// Jacobians whose first six columns are the tangent Jacobian and whose last column is zero,
/// and PlusJacobian is [I6; 0], so Ceres sees exactly the tangent Jacobian.
class PoseManifold : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;
};

/// Residual of one observation of a fixed world point, for motion-only optimization.
/// N = 2: (u, v), residual = sqrt_info * (projection - observed); N = 3: observed (u, v,
/// u_right), residual whitenedStereoResidual.
template <int N>
class PoseOnlyCost : public ceres::SizedCostFunction<N, 7> {
 public:
  PoseOnlyCost(const StereoIntrinsics& K, const Eigen::Vector3d& p_world,
               const Eigen::Matrix<double, N, 1>& observed, double sqrt_info)
      : K_(K), p_world_(p_world), obs_(observed), sqrt_info_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  StereoIntrinsics K_;
  Eigen::Vector3d p_world_;
  Eigen::Matrix<double, N, 1> obs_;
  double sqrt_info_;
};

/// Residual of one observation in bundle adjustment: parameters pose (7) and point (3).
template <int N>
class BundleCost : public ceres::SizedCostFunction<N, 7, 3> {
 public:
  BundleCost(const StereoIntrinsics& K, const Eigen::Matrix<double, N, 1>& observed,
             double sqrt_info)
      : K_(K), obs_(observed), sqrt_info_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  StereoIntrinsics K_;
  Eigen::Matrix<double, N, 1> obs_;
  double sqrt_info_;
};

/// Chi-square thresholds at 95% for 2 and 3 degrees of freedom.
constexpr double kChi2Mono = 5.991;
constexpr double kChi2Stereo = 7.815;

}  // namespace wayfinder::slam
