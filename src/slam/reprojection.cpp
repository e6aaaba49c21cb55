#include <wayfinder/slam/reprojection.h>

#include <Eigen/Geometry>
#include <wayfinder/core/so3.h>

namespace wayfinder::slam {

void poseToBlock(const SE3& T, double* b) {
  const Eigen::Vector3d& t = T.translation();
  const Eigen::Quaterniond& q = T.quaternion();
  b[0] = t.x();
  b[1] = t.y();
  b[2] = t.z();
  b[3] = q.x();
  b[4] = q.y();
  b[5] = q.z();
  b[6] = q.w();
}

SE3 blockToPose(const double* b) {
  return SE3(Eigen::Quaterniond(b[6], b[3], b[4], b[5]), Eigen::Vector3d(b[0], b[1], b[2]));
}

Eigen::Vector3d projectStereo(const StereoIntrinsics& K, const Eigen::Vector3d& p) {
  const double iz = 1.0 / p.z();
  const double u = K.fx * p.x() * iz + K.cx;
  return {u, K.fy * p.y() * iz + K.cy, u - K.bf * iz};
}

StereoIntrinsics stereoIntrinsics(const PinholeCamera& c, const vision::OrbExtractorParams& orb) {
  StereoIntrinsics K;
  K.fx = c.fx;
  K.fy = c.fy;
  K.cx = c.cx;
  K.cy = c.cy;
  K.bf = orb.baseline_fx;
  K.width = c.width;
  K.height = c.height;
  K.disparity_sigma_px = orb.baseline_fx * orb.depth_sigma_1m;
  return K;
}

Eigen::Vector3d whitenedStereoResidual(const StereoIntrinsics& K, const Eigen::Vector3d& proj,
                                       const Eigen::Vector3d& obs, double sqrt_info) {
  Eigen::Vector3d r = sqrt_info * (proj - obs);
  // Disparity bf / z is u - u_right, so its error is the u_right error minus the u error.
  if (K.disparity_sigma_px > 0)
    r.z() = ((proj.x() - proj.z()) - (obs.x() - obs.z())) / K.disparity_sigma_px;
  return r;
}

bool PoseManifold::Plus(const double* x, const double* delta, double* out) const {
  const Eigen::Map<const Eigen::Vector3d> rho(delta);
  const Eigen::Map<const Eigen::Vector3d> phi(delta + 3);
  const SO3 dR = SO3::exp(phi);
  const SE3 T = blockToPose(x);
  poseToBlock(SE3(dR * T.so3(), dR * T.translation() + rho), out);
  return true;
}

bool PoseManifold::PlusJacobian(const double*, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.topRows<6>().setIdentity();
  return true;
}

bool PoseManifold::Minus(const double* y, const double* x, double* out) const {
  const SE3 Ty = blockToPose(y);
  const SE3 Tx = blockToPose(x);
  const SO3 dR = Ty.so3() * Tx.so3().inverse();
  const Eigen::Vector3d phi = dR.log();
  const Eigen::Vector3d rho = Ty.translation() - dR * Tx.translation();
  for (int i = 0; i < 3; ++i) {
    out[i] = rho[i];
    out[3 + i] = phi[i];
  }
  return true;
}

bool PoseManifold::MinusJacobian(const double*, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.leftCols<6>().setIdentity();
  return true;
}

namespace {

// d(u, v[, u_right]) / d p_cam.
template <int N>
Eigen::Matrix<double, N, 3> projectionJacobian(const StereoIntrinsics& K,
                                               const Eigen::Vector3d& p) {
  const double iz = 1.0 / p.z();
  const double iz2 = iz * iz;
  Eigen::Matrix<double, N, 3> J;
  J(0, 0) = K.fx * iz;
  J(0, 1) = 0.0;
  J(0, 2) = -K.fx * p.x() * iz2;
  J(1, 0) = 0.0;
  J(1, 1) = K.fy * iz;
  J(1, 2) = -K.fy * p.y() * iz2;
  if constexpr (N == 3) {
    J(2, 0) = J(0, 0);
    J(2, 1) = 0.0;
    J(2, 2) = J(0, 2) + K.bf * iz2;
  }
  return J;
}

// The Jacobian of the whitened residual.
template <int N>
Eigen::Matrix<double, N, 3> whitenedJacobian(const StereoIntrinsics& K, const Eigen::Vector3d& p,
                                             double sqrt_info) {
  Eigen::Matrix<double, N, 3> J = sqrt_info * projectionJacobian<N>(K, p);
  if constexpr (N == 3) {
    if (K.disparity_sigma_px > 0) {
      const double iz = 1.0 / p.z();
      J.row(2) << 0.0, 0.0, -K.bf * iz * iz / K.disparity_sigma_px;  // d(bf / z) / dp
    }
  }
  return J;
}

template <int N>
bool evaluateResidual(const StereoIntrinsics& K, const Eigen::Vector3d& p_cam,
                      const Eigen::Matrix<double, N, 1>& obs, double sqrt_info, double* r) {
  if (!(p_cam.z() > 1e-6)) return false;
  const Eigen::Vector3d proj = projectStereo(K, p_cam);
  Eigen::Map<Eigen::Matrix<double, N, 1>> res(r);
  if constexpr (N == 3)
    res = whitenedStereoResidual(K, proj, obs, sqrt_info);
  else
    res = sqrt_info * (proj.head<N>() - obs);
  return true;
}

}  // namespace

template <int N>
bool PoseOnlyCost<N>::Evaluate(double const* const* parameters, double* residuals,
                               double** jacobians) const {
  const SE3 T = blockToPose(parameters[0]);
  const Eigen::Vector3d p_cam = T * p_world_;
  if (!evaluateResidual<N>(K_, p_cam, obs_, sqrt_info_, residuals)) return false;
  if (jacobians && jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, N, 7, Eigen::RowMajor>> J(jacobians[0]);
    const Eigen::Matrix<double, N, 3> Jp = whitenedJacobian<N>(K_, p_cam, sqrt_info_);
    J.template leftCols<3>() = Jp;
    J.template middleCols<3>(3) = -Jp * SO3::hat(p_cam);
    J.col(6).setZero();
  }
  return true;
}

template <int N>
bool BundleCost<N>::Evaluate(double const* const* parameters, double* residuals,
                             double** jacobians) const {
  const SE3 T = blockToPose(parameters[0]);
  const Eigen::Map<const Eigen::Vector3d> p_world(parameters[1]);
  const Eigen::Vector3d p_cam = T * p_world;
  if (!evaluateResidual<N>(K_, p_cam, obs_, sqrt_info_, residuals)) return false;
  if (jacobians) {
    const Eigen::Matrix<double, N, 3> Jp = whitenedJacobian<N>(K_, p_cam, sqrt_info_);
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, N, 7, Eigen::RowMajor>> J(jacobians[0]);
      J.template leftCols<3>() = Jp;
      J.template middleCols<3>(3) = -Jp * SO3::hat(p_cam);
      J.col(6).setZero();
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, N, 3, Eigen::RowMajor>> J(jacobians[1]);
      J = Jp * T.rotationMatrix();
    }
  }
  return true;
}

template class PoseOnlyCost<2>;
template class PoseOnlyCost<3>;
template class BundleCost<2>;
template class BundleCost<3>;

}  // namespace wayfinder::slam
