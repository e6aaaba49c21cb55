#include <wayfinder/slam/pose_optimizer.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <wayfinder/core/so3.h>

namespace wayfinder::slam {

double observationChi2(const SE3& T, const PoseObservation& o, const StereoIntrinsics& K) {
  const Eigen::Vector3d p = T * o.p_world;
  if (!(p.z() > 1e-6)) return 1e12;
  const Eigen::Vector3d proj = projectStereo(K, p);
  if (o.has_right)
    return whitenedStereoResidual(K, proj, Eigen::Vector3d(o.uv.x(), o.uv.y(), o.u_right),
                                  1.0 / std::sqrt(o.sigma2))
        .squaredNorm();
  return (proj.head<2>() - o.uv).squaredNorm() / o.sigma2;
}

PoseOptimizationResult optimizePose(const SE3& init, const std::vector<PoseObservation>& obs,
                                    const StereoIntrinsics& K, const PoseOptimizerParams& params) {
  PoseOptimizationResult res;
  res.T_cam_world = init;
  res.inlier.assign(obs.size(), 1);
  res.num_inliers = static_cast<int>(obs.size());
  if (obs.size() < 3) return res;
  // Points behind the initial camera cannot be evaluated; they start as outliers.
  for (size_t i = 0; i < obs.size(); ++i)
    if ((init * obs[i].p_world).z() <= 1e-6) res.inlier[i] = 0;
  double block[7];
  poseToBlock(init, block);
  ceres::HuberLoss huber_mono(params.huber_mono);
  ceres::HuberLoss huber_stereo(params.huber_stereo);
  for (int round = 0; round < params.rounds; ++round) {
    ceres::Problem::Options popts;
    popts.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    popts.manifold_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(popts);
    problem.AddParameterBlock(block, 7, new PoseManifold);
    int added = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      if (!res.inlier[i]) continue;
      const PoseObservation& o = obs[i];
      const double si = 1.0 / std::sqrt(o.sigma2);
      if (o.has_right) {
        problem.AddResidualBlock(
            new PoseOnlyCost<3>(K, o.p_world, Eigen::Vector3d(o.uv.x(), o.uv.y(), o.u_right), si),
            &huber_stereo, block);
      } else {
        problem.AddResidualBlock(new PoseOnlyCost<2>(K, o.p_world, o.uv, si), &huber_mono, block);
      }
      ++added;
    }
    if (added < 3) break;
    ceres::Solver::Options opts;
    opts.linear_solver_type = ceres::DENSE_QR;
    opts.max_num_iterations = params.iterations;
    opts.num_threads = 1;
    opts.logging_type = ceres::SILENT;
    opts.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(opts, &problem, &summary);
    const SE3 T = blockToPose(block);
    int n = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      const double thr = obs[i].has_right ? kChi2Stereo : kChi2Mono;
      res.inlier[i] = observationChi2(T, obs[i], K) <= thr ? 1 : 0;
      n += res.inlier[i];
    }
    res.num_inliers = n;
    res.T_cam_world = T;
    if (n < 10) break;
  }
  return res;
}

PnpResult solvePnpRansac(const std::vector<Eigen::Vector3d>& p_world,
                         const std::vector<Eigen::Vector2d>& uv, const StereoIntrinsics& K,
                         int iterations, double threshold_px, int min_inliers) {
  PnpResult res;
  if (p_world.size() < 6 || p_world.size() != uv.size()) return res;
  std::vector<cv::Point3f> obj(p_world.size());
  std::vector<cv::Point2f> img(uv.size());
  for (size_t i = 0; i < p_world.size(); ++i) {
    obj[i] = cv::Point3f(static_cast<float>(p_world[i].x()), static_cast<float>(p_world[i].y()),
                         static_cast<float>(p_world[i].z()));
    img[i] = cv::Point2f(static_cast<float>(uv[i].x()), static_cast<float>(uv[i].y()));
  }
  const cv::Matx33d Km(K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const bool ok =
      cv::solvePnPRansac(obj, img, Km, cv::noArray(), rvec, tvec, false, iterations,
                         static_cast<float>(threshold_px), 0.99, inliers, cv::SOLVEPNP_EPNP);
  if (!ok || static_cast<int>(inliers.size()) < min_inliers) return res;
  Eigen::Vector3d r, t;
  cv::cv2eigen(cv::Mat(rvec).reshape(1, 3), r);
  cv::cv2eigen(cv::Mat(tvec).reshape(1, 3), t);
  res.ok = true;
  res.T_cam_world = SE3(SO3::exp(r), t);
  res.inliers = std::move(inliers);
  return res;
}

}  // namespace wayfinder::slam
