#include <gtest/gtest.h>
#include <wayfinder/core/so3.h>
#include <wayfinder/slam/reprojection.h>

using namespace wayfinder;
using namespace wayfinder::slam;

namespace {

SE3 somePose() {
  return SE3(SO3::exp(Eigen::Vector3d(0.1, -0.2, 0.05)), Eigen::Vector3d(0.3, -0.1, 0.2));
}

// Central differences of a cost over the pose tangent (through PoseManifold::Plus) and over
// the point, compared with the analytic Jacobians.
template <int N, class Cost>
void checkJacobians(const Cost& cost, double* pose, double* point) {
  const int nblocks = point ? 2 : 1;
  double* params[2] = {pose, point};
  Eigen::Matrix<double, N, 1> r;
  Eigen::Matrix<double, N, 7, Eigen::RowMajor> Jpose;
  Eigen::Matrix<double, N, 3, Eigen::RowMajor> Jpoint;
  double* jac[2] = {Jpose.data(), Jpoint.data()};
  ASSERT_TRUE(cost.Evaluate(params, r.data(), jac));
  EXPECT_TRUE(Jpose.col(6).isZero());
  PoseManifold m;
  const double eps = 1e-6;
  for (int k = 0; k < 6; ++k) {
    double d[6] = {0, 0, 0, 0, 0, 0};
    double plus[7], minus[7];
    d[k] = eps;
    m.Plus(pose, d, plus);
    d[k] = -eps;
    m.Plus(pose, d, minus);
    Eigen::Matrix<double, N, 1> rp, rm;
    double* pp[2] = {plus, point};
    double* pm[2] = {minus, point};
    ASSERT_TRUE(cost.Evaluate(pp, rp.data(), nullptr));
    ASSERT_TRUE(cost.Evaluate(pm, rm.data(), nullptr));
    const Eigen::Matrix<double, N, 1> num = (rp - rm) / (2 * eps);
    EXPECT_LT((num - Jpose.col(k)).norm(), 1e-4 * (1.0 + num.norm())) << "pose column " << k;
  }
  if (nblocks == 2) {
    for (int k = 0; k < 3; ++k) {
      double plus[3] = {point[0], point[1], point[2]}, minus[3] = {point[0], point[1], point[2]};
      plus[k] += eps;
      minus[k] -= eps;
      Eigen::Matrix<double, N, 1> rp, rm;
      double* pp[2] = {pose, plus};
      double* pm[2] = {pose, minus};
      ASSERT_TRUE(cost.Evaluate(pp, rp.data(), nullptr));
      ASSERT_TRUE(cost.Evaluate(pm, rm.data(), nullptr));
      const Eigen::Matrix<double, N, 1> num = (rp - rm) / (2 * eps);
      EXPECT_LT((num - Jpoint.col(k)).norm(), 1e-4 * (1.0 + num.norm())) << "point column " << k;
    }
  }
}

}  // namespace

TEST(Reprojection, PoseOnlyJacobiansMatchNumeric) {
  StereoIntrinsics K;
  double pose[7];
  poseToBlock(somePose(), pose);
  const Eigen::Vector3d pw(0.4, -0.3, 2.5);
  checkJacobians<2>(PoseOnlyCost<2>(K, pw, Eigen::Vector2d(300, 200), 0.7), pose, nullptr);
  checkJacobians<3>(PoseOnlyCost<3>(K, pw, Eigen::Vector3d(300, 200, 290), 1.0 / 1.2), pose,
                    nullptr);
}

TEST(Reprojection, BundleJacobiansMatchNumeric) {
  StereoIntrinsics K;
  double pose[7];
  poseToBlock(somePose(), pose);
  double point[3] = {-0.5, 0.2, 3.0};
  checkJacobians<2>(BundleCost<2>(K, Eigen::Vector2d(250, 260), 1.0), pose, point);
  checkJacobians<3>(BundleCost<3>(K, Eigen::Vector3d(250, 260, 240), 0.5), pose, point);
}

TEST(Reprojection, DisparityResidualJacobiansMatchNumeric) {
  StereoIntrinsics K;
  K.disparity_sigma_px = 0.068;
  double pose[7];
  poseToBlock(somePose(), pose);
  double point[3] = {-0.5, 0.2, 3.0};
  checkJacobians<3>(BundleCost<3>(K, Eigen::Vector3d(250, 260, 240), 0.5), pose, point);
  checkJacobians<3>(PoseOnlyCost<3>(K, Eigen::Vector3d(0.4, -0.3, 2.5),
                                    Eigen::Vector3d(300, 200, 290), 1.0 / 1.2),
                    pose, nullptr);
}

TEST(Reprojection, DisparityResidualSeparatesDepthFromPixelError) {
  StereoIntrinsics K;
  K.disparity_sigma_px = 0.05;
  const Eigen::Vector3d p(0.2, -0.1, 2.0);
  const Eigen::Vector3d proj = projectStereo(K, p);
  // A 2 px error in u with the depth right: only the u term, the disparity term stays 0.
  const Eigen::Vector3d shifted(proj.x() + 2.0, proj.y(), proj.z() + 2.0);
  const Eigen::Vector3d r = whitenedStereoResidual(K, proj, shifted, 0.5);
  EXPECT_NEAR(r.x(), -1.0, 1e-12);
  EXPECT_NEAR(r.z(), 0.0, 1e-12);
  // Depth 1 cm off at 2 m: disparity bf/z changes by 0.1 px, i.e. 2 sigma.
  const Eigen::Vector3d far(proj.x(), proj.y(), proj.x() - K.bf / 2.01);
  EXPECT_NEAR(whitenedStereoResidual(K, proj, far, 0.5).z(), (K.bf / 2.0 - K.bf / 2.01) / 0.05,
              1e-9);
  // Without a depth noise model the third term is u_right over the pixel sigma.
  K.disparity_sigma_px = 0.0;
  EXPECT_NEAR(whitenedStereoResidual(K, proj, shifted, 0.5).z(), -1.0, 1e-12);
}

TEST(Reprojection, ResidualIsZeroAtTheTrueProjectionAndFailsBehindCamera) {
  StereoIntrinsics K;
  const SE3 T = somePose();
  const Eigen::Vector3d pw(0.1, 0.2, 2.0);
  const Eigen::Vector3d obs = projectStereo(K, T * pw);
  EXPECT_NEAR(obs.x() - obs.z(), K.bf / (T * pw).z(), 1e-9);
  double pose[7];
  poseToBlock(T, pose);
  PoseOnlyCost<3> cost(K, pw, obs, 1.0);
  double* params[1] = {pose};
  Eigen::Vector3d r;
  ASSERT_TRUE(cost.Evaluate(params, r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-9);
  PoseOnlyCost<2> behind(K, Eigen::Vector3d(0, 0, -5), Eigen::Vector2d(0, 0), 1.0);
  double id[7];
  poseToBlock(SE3(), id);
  double* p2[1] = {id};
  EXPECT_FALSE(behind.Evaluate(p2, r.data(), nullptr));
}

TEST(Reprojection, ManifoldPlusMinusRoundTrip) {
  PoseManifold m;
  double x[7], y[7], d[6];
  poseToBlock(somePose(), x);
  const double delta[6] = {0.01, -0.02, 0.03, 0.05, -0.04, 0.02};
  ASSERT_TRUE(m.Plus(x, delta, y));
  ASSERT_TRUE(m.Minus(y, x, d));
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(d[i], delta[i], 1e-9);
  const SE3 a = blockToPose(x);
  const SE3 b = blockToPose(y);
  EXPECT_NEAR((b * a.inverse()).so3().log().norm(), Eigen::Vector3d(0.05, -0.04, 0.02).norm(),
              1e-9);
}
