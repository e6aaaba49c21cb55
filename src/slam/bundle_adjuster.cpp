#include <wayfinder/slam/bundle_adjuster.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <unordered_map>

namespace wayfinder::slam {

namespace {

struct BaObservation {
  size_t pose;   // index into poses
  size_t point;  // index into points
  KeyFrameId kf;
  PointId pid;
  Eigen::Vector3d meas;  // u, v, u_right
  bool stereo;
  double sigma2;
  ceres::ResidualBlockId block = nullptr;
};

double chi2(const StereoIntrinsics& K, const SE3& T, const Eigen::Vector3d& p,
            const BaObservation& o) {
  const Eigen::Vector3d pc = T * p;
  if (!(pc.z() > 1e-6)) return 1e12;
  const Eigen::Vector3d proj = projectStereo(K, pc);
  if (o.stereo)
    return whitenedStereoResidual(K, proj, o.meas, 1.0 / std::sqrt(o.sigma2)).squaredNorm();
  return (proj - o.meas).head<2>().squaredNorm() / o.sigma2;
}

// Bundle adjustment of the keyframes `window` returns (called under the map lock; the first
// one must exist, else nothing is done) and every point they see; other observers are held
// fixed, and so are the anchors (the origin and each segment's first keyframe: the gauge).
LocalBaReport adjust(Map& map, const std::function<std::vector<KeyFrameId>()>& window,
                     const StereoIntrinsics& K, int iterations_first, int iterations_second,
                     const std::vector<double>& level_sigma2, double scale_factor) {
  const auto t0 = std::chrono::steady_clock::now();
  LocalBaReport rep;
  std::vector<KeyFrameId> pose_ids;
  std::vector<std::array<double, 7>> poses;
  std::vector<uint8_t> pose_fixed;
  std::vector<PointId> point_ids;
  std::vector<Eigen::Vector3d> points;
  std::vector<BaObservation> obs;
  {
    auto lk = map.lock();
    const std::vector<KeyFrameId> ids = window();
    if (ids.empty() || !map.keyFrame(ids.front())) return rep;
    std::unordered_map<KeyFrameId, size_t> pose_index;
    auto addPose = [&](const KeyFrame& k, bool fixed) {
      pose_index[k.id] = poses.size();
      pose_ids.push_back(k.id);
      std::array<double, 7> b;
      poseToBlock(k.T_cam_world, b.data());
      poses.push_back(b);
      pose_fixed.push_back(fixed || map.isAnchor(k.id) ? 1 : 0);
    };
    for (KeyFrameId id : ids)
      if (const KeyFrame* k = map.keyFrame(id); k && !pose_index.count(id)) addPose(*k, false);
    rep.keyframes = static_cast<int>(poses.size());
    std::unordered_map<PointId, size_t> point_index;
    for (size_t pi = 0; pi < static_cast<size_t>(rep.keyframes); ++pi) {
      const KeyFrame* k = map.keyFrame(pose_ids[pi]);
      for (PointId p : k->points) {
        if (p == kNoId || point_index.count(p)) continue;
        const MapPoint* mp = map.point(p);
        if (!mp) continue;
        point_index[p] = points.size();
        point_ids.push_back(p);
        points.push_back(mp->p_world);
      }
    }
    // Every observation of those points; keyframes outside the window are held fixed.
    for (size_t qi = 0; qi < point_ids.size(); ++qi) {
      const MapPoint* mp = map.point(point_ids[qi]);
      for (const auto& [okf, idx] : mp->observations) {
        const KeyFrame* k = map.keyFrame(okf);
        if (!k) continue;
        auto it = pose_index.find(okf);
        if (it == pose_index.end()) {
          addPose(*k, true);
          ++rep.fixed;
          it = pose_index.find(okf);
        }
        BaObservation o;
        o.pose = it->second;
        o.point = qi;
        o.kf = okf;
        o.pid = point_ids[qi];
        const auto& f = k->features;
        o.stereo = f.depth[idx] > 0;
        o.meas = {f.undist[idx].x(), f.undist[idx].y(), o.stereo ? f.u_right[idx] : 0.0};
        o.sigma2 = level_sigma2.at(f.keypoints[idx].octave);
        obs.push_back(o);
      }
    }
  }
  rep.points = static_cast<int>(points.size());
  rep.observations = static_cast<int>(obs.size());
  if (obs.empty()) return rep;

  ceres::Problem::Options popts;
  popts.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popts.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popts.enable_fast_removal = true;
  ceres::Problem problem(popts);
  PoseManifold manifold;
  ceres::HuberLoss huber_mono(std::sqrt(kChi2Mono));
  ceres::HuberLoss huber_stereo(std::sqrt(kChi2Stereo));
  for (size_t i = 0; i < poses.size(); ++i) {
    problem.AddParameterBlock(poses[i].data(), 7, &manifold);
    if (pose_fixed[i]) problem.SetParameterBlockConstant(poses[i].data());
  }
  std::vector<uint8_t> outlier(obs.size(), 0);
  for (size_t i = 0; i < obs.size(); ++i) {
    auto& o = obs[i];
    // A point behind a camera cannot be evaluated (Ceres would reject the whole problem).
    if ((blockToPose(poses[o.pose].data()) * points[o.point]).z() <= 1e-6) {
      outlier[i] = 1;
      continue;
    }
    const double si = 1.0 / std::sqrt(o.sigma2);
    if (o.stereo)
      o.block = problem.AddResidualBlock(new BundleCost<3>(K, o.meas, si), &huber_stereo,
                                         poses[o.pose].data(), points[o.point].data());
    else
      o.block = problem.AddResidualBlock(new BundleCost<2>(K, o.meas.head<2>(), si), &huber_mono,
                                         poses[o.pose].data(), points[o.point].data());
  }
  ceres::Solver::Options opts;
  opts.linear_solver_type = ceres::SPARSE_SCHUR;
  if (!ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) &&
      !ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE))
    opts.linear_solver_type = ceres::DENSE_SCHUR;
  opts.num_threads = 1;
  opts.logging_type = ceres::SILENT;
  opts.minimizer_progress_to_stdout = false;
  auto classify = [&]() {
    for (size_t i = 0; i < obs.size(); ++i) {
      if (outlier[i]) continue;
      const auto& o = obs[i];
      const double thr = o.stereo ? kChi2Stereo : kChi2Mono;
      if (chi2(K, blockToPose(poses[o.pose].data()), points[o.point], o) > thr) outlier[i] = 1;
    }
  };
  ceres::Solver::Summary summary;
  if (iterations_first > 0) {
    opts.max_num_iterations = iterations_first;
    ceres::Solve(opts, &problem, &summary);
  }
  classify();
  for (size_t i = 0; i < obs.size(); ++i)
    if (outlier[i] && obs[i].block) {
      problem.RemoveResidualBlock(obs[i].block);
      obs[i].block = nullptr;
    }
  if (iterations_second > 0) {
    opts.max_num_iterations = iterations_second;
    ceres::Solve(opts, &problem, &summary);
  }
  classify();

  auto lk = map.lock();
  for (size_t i = 0; i < poses.size(); ++i) {
    if (pose_fixed[i]) continue;
    if (KeyFrame* k = map.keyFrame(pose_ids[i])) {
      const SE3 T = blockToPose(poses[i].data());
      rep.max_shift_m = std::max(rep.max_shift_m, (T.inverse().translation() - k->centre()).norm());
      k->T_cam_world = T;
    }
  }
  for (size_t i = 0; i < obs.size(); ++i) {
    if (!outlier[i]) continue;
    map.eraseObservation(obs[i].pid, obs[i].kf);
    ++rep.outliers;
  }
  const int levels = static_cast<int>(level_sigma2.size());
  for (size_t i = 0; i < point_ids.size(); ++i) {
    if (MapPoint* mp = map.point(point_ids[i])) {
      mp->p_world = points[i];
      map.updatePointAppearance(point_ids[i], scale_factor, levels);
    }
  }
  rep.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace

LocalBaReport localBundleAdjust(Map& map, KeyFrameId kf_id, const StereoIntrinsics& K,
                                const LocalMapperParams& params,
                                const std::vector<double>& level_sigma2, double scale_factor) {
  auto window = [&]() {
    std::vector<KeyFrameId> ids;
    const KeyFrame* kf = map.keyFrame(kf_id);
    if (!kf) return ids;
    ids.push_back(kf_id);
    for (KeyFrameId n : kf->bestCovisible(params.ba_window)) ids.push_back(n);
    return ids;
  };
  return adjust(map, window, K, params.ba_iterations_first, params.ba_iterations_second,
                level_sigma2, scale_factor);
}

LocalBaReport globalBundleAdjust(Map& map, const StereoIntrinsics& K, int iterations,
                                 const std::vector<double>& level_sigma2, double scale_factor) {
  auto window = [&]() { return map.keyFrameIds(); };
  return adjust(map, window, K, iterations / 2, iterations - iterations / 2, level_sigma2,
                scale_factor);
}

}  // namespace wayfinder::slam
