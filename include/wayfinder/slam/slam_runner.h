#pragma once
/// @file Runs the SLAM system, and the OpenCV RgbdOdometry baseline, over a TUM-format
/// dataset folder. Used by `wayfinder slam` and its --bench mode.

#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/slam_params.h>
#include <wayfinder/slam/slam_system.h>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace wayfinder::slam {

/// How to run over a dataset.
struct RunOptions {
  int64_t max_frames = -1;  ///< stop after this many frames (< 0: all)
  bool progress = true;     ///< progress line on a terminal (silent otherwise)
  /// Frames decoded ahead on a loader thread (joined before runSlam returns); 0: decode
  /// inline on the tracking thread. The frames and their order are the same either way.
  size_t prefetch = 4;
  /// Decode every frame before the run starts, as a camera driver hands over decoded
  /// frames; `prefetch` is then unused, SlamRun::wall_s excludes the decoding (that is
  /// load_ms_total) and no loader thread competes with tracking and mapping for the cores.
  /// Holds the whole sequence in memory (~2 MiB per 640x480 frame).
  bool preload = false;
  LogSink log;                            ///< state-change lines
  std::shared_ptr<FeatureFilter> filter;  ///< optional dynamic-feature filter (crowds)
};

/// Result of runSlam.
struct SlamRun {
  io::Trajectory trajectory;  ///< one pose per input frame
  io::Trajectory keyframes;   ///< keyframe poses
  SlamStats stats;
  double wall_s = 0;              ///< whole run, including image loading unless preloaded, s
  double load_ms_total = 0;       ///< image loading (decoding), ms, on whichever thread did it
  double load_wait_ms_total = 0;  ///< prefetch only: time the tracking thread waited for frames, ms
};

/// Runs SLAM over every associated frame of `dataset`. Throws InputError / IoError.
SlamRun runSlam(const io::TumDataset& dataset, const SlamParams& params,
                const RunOptions& options = {});

/// Result of the RgbdOdometry baseline.
struct BaselineRun {
  io::Trajectory trajectory;         ///< chained frame-to-frame poses (identity on failure steps)
  std::vector<double> frame_ms;      ///< odometry time per frame (excluding loading), wall
  std::vector<double> frame_cpu_ms;  ///< the same in process CPU time
  int failures = 0;                  ///< frames where the odometry reported failure
  double wall_s = 0;
};

/// OpenCV contrib cv::rgbd::RgbdOdometry, frame to frame, default parameters.
BaselineRun runRgbdOdometry(const io::TumDataset& dataset, const RunOptions& options = {});

/// Median of a list (0 if empty).
double median(std::vector<double> v);
/// Peak resident set size of this process so far, MiB.
double peakRssMiB();

}  // namespace wayfinder::slam
