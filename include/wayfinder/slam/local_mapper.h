#pragma once
/// @file Local mapping: keyframe insertion with depth points, triangulation with
/// neighbours, fusion, local BA and culling; on its own thread behind a bounded queue or
/// called sequentially (deterministic mode).

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>
#include <wayfinder/slam/bounded_queue.h>
#include <wayfinder/slam/frame.h>
#include <wayfinder/slam/map.h>
#include <wayfinder/slam/reprojection.h>
#include <wayfinder/slam/slam_params.h>

namespace wayfinder::slam {

/// Counters and timings of local mapping (milliseconds per keyframe, in order).
/// What the mapping of one keyframe did, for diagnosis.
struct KeyFrameMapping {
  KeyFrameId kf = 0;
  int frame = 0;        ///< the keyframe's frame index
  int frame_start = 0;  ///< the newest frame tracking had begun when the mapping started
  int frame_end = 0;    ///< ... and when it ended
  int culled = 0, triangulated = 0, fused = 0, ba_outliers = 0, keyframes_culled = 0;
  double ba_max_shift_m = 0;
};

struct MapperStats {
  int keyframes_processed = 0;
  int points_from_depth = 0;
  int points_triangulated = 0;
  int points_fused = 0;
  int points_culled = 0;
  int keyframes_culled = 0;
  int ba_outliers = 0;
  std::vector<double> insert_ms, triangulate_ms, fuse_ms, ba_ms, cull_ms;
  std::vector<KeyFrameMapping> per_keyframe;
};

/// Builds the map from keyframes.
/// Thread-safety: insertKeyFrame() and enqueue() are called from the tracking thread;
/// in threaded mode processing runs on the mapper's own thread; stats() and idle() may be
/// called from any thread. All map access goes through map.lock().
class LocalMapper {
 public:
  /// `level_sigma2[o]`: pixel variance of pyramid level o.
  LocalMapper(Map& map, const SlamParams& params, const StereoIntrinsics& K,
              std::vector<double> level_sigma2);
  ~LocalMapper();
  LocalMapper(const LocalMapper&) = delete;
  LocalMapper& operator=(const LocalMapper&) = delete;

  /// Makes a keyframe of a tracked frame: registers its matched points, creates points from
  /// depth for unmatched keypoints (closest first), updates covisibility, and writes the new
  /// point ids into frame->points. Returns the keyframe id. Locks the map.
  KeyFrameId insertKeyFrame(Frame* frame);
  /// Queues the rest of the work for a keyframe (threaded: blocks while the queue is full;
  /// sequential: runs it now).
  void enqueue(KeyFrameId kf);
  /// Starts the mapping thread (threaded mode). Idempotent.
  void start();
  /// Finishes queued keyframes and joins the thread. Idempotent.
  void shutdown();
  /// True when nothing is queued or running.
  bool idle() const;
  /// Blocks until idle() (returns at once in sequential mode or after shutdown()).
  void waitIdle();
  MapperStats stats() const;
  /// Tracking tells which frame it is on (for the per-keyframe mapping record).
  void noteFrame(int index) { frame_.store(index); }

  /// All work for one keyframe (culling, triangulation, fusion, BA, keyframe culling), then
  /// the keyframe hook.
  void process(KeyFrameId kf);
  /// Called with each keyframe after its local mapping, on the mapper's thread (threaded) or
  /// inline (sequential); the loop closer's entry. Set before start().
  void setKeyFrameHook(std::function<void(KeyFrameId)> hook) { hook_ = std::move(hook); }

 private:
  int cullRecentPoints(KeyFrameId kf);
  int triangulate(KeyFrameId kf);
  int fuse(KeyFrameId kf);
  int cullKeyFrames(KeyFrameId kf);
  void run();

  Map& map_;
  SlamParams params_;
  StereoIntrinsics K_;
  std::vector<double> level_sigma2_;
  BoundedQueue<KeyFrameId> queue_;
  std::thread thread_;
  std::atomic<int> busy_{0};
  std::atomic<int> frame_{0};
  std::mutex idle_mutex_;
  std::condition_variable idle_cv_;                            ///< notified when busy_ drops
  std::vector<std::pair<PointId, KeyFrameId>> recent_points_;  ///< mapper thread only
  mutable std::mutex stats_mutex_;
  MapperStats stats_;
  std::function<void(KeyFrameId)> hook_;
};

}  // namespace wayfinder::slam
