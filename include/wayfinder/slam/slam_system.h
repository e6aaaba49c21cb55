#pragma once
/// @file The SLAM facade used by apps: frames in, poses and statistics out.

#include <memory>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/slam/bundle_adjuster.h>
#include <wayfinder/slam/frame.h>
#include <wayfinder/slam/local_mapper.h>
#include <wayfinder/slam/loop_closer.h>
#include <wayfinder/slam/map.h>
#include <wayfinder/slam/slam_params.h>
#include <wayfinder/slam/tracker.h>

namespace wayfinder::slam {

/// Summary of a run, for the stats JSON.
struct SlamStats {
  int frames = 0;
  int frames_tracked = 0;
  int frames_lost = 0;  ///< frames whose pose was not estimated from their features
  int keyframes_made = 0;
  int keyframes_in_map = 0;
  int points_in_map = 0;
  int state_changes = 0;
  int reinitializations = 0;        ///< new map segments started after losses in unmapped space
  int relocalizations = 0;          ///< losses ended by finding the map again
  int relocalizations_refused = 0;  ///< by the gate (TrackerParams::reloc_gate_m): too far
  int segments_in_map = 0;          ///< distinct segments left (loops between segments merge them)
  int longest_loss = 0;             ///< most consecutive lost frames
  double mean_features = 0, mean_matches = 0, mean_inliers = 0;
  MapperStats mapper;
  LocalBaReport final_ba;              ///< the global BA at the end (zeros when off)
  int frames_refined = 0;              ///< poses re-optimized against the final map
  LoopStats loops;                     ///< empty without a LoopDetector
  std::vector<FrameResult> per_frame;  ///< one entry per input frame, in order
};

/// RGB-D SLAM: Tracker on the caller's thread, LocalMapper on its own thread (threaded) or
/// inline (sequential, deterministic). Thread-safety: call process()/finish() from one thread.
class SlamSystem {
 public:
  /// Throws InputError when params or camera are invalid. With a `loop_detector` (and
  /// params.loop.enabled) a LoopCloser runs after each keyframe's local mapping.
  SlamSystem(const SlamParams& params, const PinholeCamera& camera, LogSink log = {},
             std::shared_ptr<FeatureFilter> filter = nullptr,
             std::shared_ptr<LoopDetector> loop_detector = nullptr);
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  /// Tracks one frame. Throws InputError when t_ns does not increase, or the images do not
  /// match the camera size.
  FrameResult process(const FrameInput& input);
  /// Waits for mapping to finish the queued keyframes and stops its thread; then, with
  /// params.mapper.final_ba_iterations > 0, bundle-adjusts the whole map once (the frame
  /// trajectory follows, as frames are kept relative to their reference keyframes), and with
  /// params.refine_trajectory re-optimizes the frames' poses against the final map.
  void finish();

  /// A pose (T_world_cam) for every processed frame, through the current keyframe poses.
  io::Trajectory trajectory() const;
  /// The poses of the keyframes now in the map.
  io::Trajectory keyFrameTrajectory() const;
  SlamStats stats() const;
  TrackingState state() const { return tracker_->state(); }
  const Map& map() const { return map_; }
  const Tracker& tracker() const { return *tracker_; }

 private:
  SlamParams params_;
  PinholeCamera camera_;
  LogSink log_;
  Map map_;
  std::unique_ptr<LoopCloser> loop_closer_;
  std::unique_ptr<LocalMapper> mapper_;
  std::unique_ptr<Tracker> tracker_;
  std::vector<FrameResult> results_;
  /// One tracked frame's match of a map point, kept for the refinement in finish().
  struct FrameMatch {
    PointId point;
    Eigen::Vector2d uv;  ///< undistorted keypoint, px
    float u_right;       ///< < 0: no depth
    float sigma2;        ///< pixel variance of the keypoint's level
  };
  void refineTrajectory();

  std::vector<double> level_sigma2_;                    ///< pixel variance per pyramid level
  std::vector<std::vector<FrameMatch>> frame_matches_;  ///< per frame (refine_trajectory)
  int frames_refined_ = 0;
  LocalBaReport final_ba_;  ///< the global BA run by finish()
  int state_changes_ = 0;
  bool finished_ = false;
};

}  // namespace wayfinder::slam
