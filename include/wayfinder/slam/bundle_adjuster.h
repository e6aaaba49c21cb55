#pragma once
/// @file Local bundle adjustment with Ceres over a keyframe's covisible window.

#include <vector>
#include <wayfinder/slam/map.h>
#include <wayfinder/slam/reprojection.h>
#include <wayfinder/slam/slam_params.h>

namespace wayfinder::slam {

/// What one local BA did.
struct LocalBaReport {
  int keyframes = 0;  ///< optimized keyframes
  int fixed = 0;      ///< keyframes held constant (observe the points, outside the window)
  int points = 0;
  int observations = 0;
  int outliers = 0;        ///< observations removed (chi2 above the 95% threshold)
  double max_shift_m = 0;  ///< largest change of an optimized keyframe's centre
  double ms = 0;           ///< wall time, ms
};

/// Optimizes the poses of `kf` and its best `params.ba_window` covisible keyframes and all the
/// points they see; drops outlier observations. Copies in and out under map.lock() and
/// optimizes unlocked, so tracking can continue meanwhile. `level_sigma2[o]` is the pixel
/// variance of pyramid level o. Deterministic (single-threaded Ceres).
LocalBaReport localBundleAdjust(Map& map, KeyFrameId kf, const StereoIntrinsics& K,
                                const LocalMapperParams& params,
                                const std::vector<double>& level_sigma2, double scale_factor);

/// Bundle adjustment over every keyframe of the map and every point, e.g. once at the end of
/// a run. The anchors (origin, first keyframe of each segment) stay fixed.
/// `iterations` are split between the solves before and after dropping outliers. Locks like
/// localBundleAdjust.
LocalBaReport globalBundleAdjust(Map& map, const StereoIntrinsics& K, int iterations,
                                 const std::vector<double>& level_sigma2, double scale_factor);

}  // namespace wayfinder::slam
