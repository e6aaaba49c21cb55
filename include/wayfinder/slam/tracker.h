#pragma once
/// @file Tracking: constant-velocity prediction, projection matching against the last frame
/// and the local map, PnP fallback, motion-only optimization, keyframe decision and the
/// ok / lost / relocalizing state machine.

#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <wayfinder/core/camera.h>
#include <wayfinder/slam/frame.h>
#include <wayfinder/slam/local_mapper.h>
#include <wayfinder/slam/map.h>
#include <wayfinder/slam/relocalizer.h>
#include <wayfinder/slam/slam_params.h>
#include <wayfinder/vision/orb_extractor.h>

namespace wayfinder::slam {

/// Tracking state of the latest frame.
enum class TrackingState { kNotInitialized, kOk, kLost, kRelocalizing };
/// "not_initialized", "ok", "lost", "relocalizing".
const char* toString(TrackingState s);

/// Receives one human-readable line per notable event (state changes, initialization).
using LogSink = std::function<void(const std::string&)>;

/// What tracking did with one frame.
struct FrameResult {
  int64_t index = 0;
  TimeNs t_ns = 0;
  TrackingState state = TrackingState::kNotInitialized;
  bool tracked = false;       ///< pose estimated from this frame's own features
  SE3 T_cam_world;            ///< estimate at tracking time (before later BA)
  KeyFrameId ref_kf = kNoId;  ///< reference keyframe
  SE3 T_cam_ref;              ///< pose relative to the reference keyframe
  int features = 0;
  int matches = 0;           ///< map-point matches before the final optimization
  int inliers = 0;           ///< after it
  int depth_features = 0;    ///< features with a depth reading
  int depth_inliers = 0;     ///< inliers whose feature has depth
  bool keyframe = false;     ///< a keyframe was made from this frame
  bool relocalized = false;  ///< found again in the map after a loss (the pose may jump)
  bool resumed = false;      ///< tracked again after a loss from the predicted pose (no jump)
  bool reinit = false;       ///< a new map segment started here (pose predicted, not tracked)
  int segment = 0;           ///< map segment of the reference keyframe
  double extract_ms = 0;     ///< ORB extraction
  double motion_ms = 0;      ///< prediction / reference / relocalization stage
  double local_map_ms = 0;   ///< local-map projection and optimization
  double keyframe_ms = 0;    ///< keyframe insertion (sequential mode includes mapping)
  double total_ms = 0;       ///< all of tracking for this frame (wall clock)
  double total_cpu_ms = 0;   ///< the same in CPU time of the tracking thread
};

/// Tracks frames against the map. Thread-safety: call track() from one thread.
class Tracker {
 public:
  Tracker(Map& map, LocalMapper& mapper, const SlamParams& params, const PinholeCamera& camera,
          LogSink log = {}, std::shared_ptr<FeatureFilter> filter = nullptr);

  /// Tracks one frame; inserts keyframes into the mapper as needed.
  FrameResult track(const FrameInput& input);
  TrackingState state() const { return state_; }
  /// New map segments started after losses in unmapped space.
  int reinitializations() const { return reinits_; }
  /// Relocalizations refused by the gate (TrackerParams::reloc_gate_m) as too far away.
  int relocalizationsRefused() const { return relocs_refused_; }
  const vision::OrbExtractor& extractor() const { return extractor_; }
  /// The frame track() handled last (its pose, matched points and features).
  const Frame& lastFrame() const { return last_; }
  /// Stereo-like intrinsics used by every residual.
  const StereoIntrinsics& intrinsics() const { return K_; }

 private:
  /// Projects the matched points of `from` into f from f's pose and matches them.
  int searchLastFrame(const Frame& from, Frame* f, double window);
  bool trackMotionModel(Frame* f, const std::optional<SO3>& R_last_cur);
  bool trackReferenceKeyFrame(Frame* f);
  /// While lost: f from the predicted pose against the last tracked frame (resume_...).
  bool resumeFromPrediction(Frame* f);
  /// after_reloc: after a relocalization or resumption (wider windows, >= 50 inliers).
  bool trackLocalMap(Frame* f, int* matches, bool after_reloc);
  int optimizeAndDiscard(Frame* f);
  bool needKeyFrame(const Frame& f) const;
  int depthFeatures(const Frame& f) const;
  /// Hands a new keyframe to the mapper; waits for its mapping while the segment is young.
  void enqueueKeyFrame(KeyFrameId kf);
  /// At a loss: the motion model for the lost frames from the recent tracked poses.
  void startPrediction();
  /// Pose of a lost frame at t_ns: the constant-velocity prediction (for max_predict_s, then
  /// held), turned by the gyro since the last tracked frame when known.
  SE3 predictLostPose(TimeNs t_ns) const;
  /// Lost frame: predicted pose; after the relocalization window, a new segment.
  void handleLoss(Frame* f, FrameResult* r, bool was_lost, const std::string& why);
  void setState(TrackingState s, const Frame& f, const std::string& why);

  Map& map_;
  LocalMapper& mapper_;
  SlamParams params_;
  PinholeCamera camera_;
  StereoIntrinsics K_;
  vision::OrbExtractor extractor_;
  Relocalizer relocalizer_;
  LogSink log_;
  std::shared_ptr<FeatureFilter> filter_;
  std::vector<double> level_sigma2_;

  TrackingState state_ = TrackingState::kNotInitialized;
  Frame last_;
  bool has_last_ = false;
  bool last_tracked_ = false;
  SE3 last_kf_pose_;  ///< pose of last_.ref_kf when last_ was stored
  bool has_velocity_ = false;
  SE3 velocity_;  ///< T_cur_last of the last tracked step
  KeyFrameId ref_kf_ = kNoId;
  int64_t next_index_ = 0;
  int64_t last_kf_index_ = -1;  ///< frame index of the last keyframe
  int64_t last_reloc_index_ = -1000;
  int probation_left_ = 0;
  int segment_keyframes_ = 0;  ///< keyframes made since the last (re-)initialization
  // While lost:
  int lost_frames_ = 0;       ///< lost frames so far, this one included
  int mappable_lost_ = 0;     ///< of them, with min_reinit_points keypoints with depth
  TimeNs mappable_t_ns_ = 0;  ///< time of the first of those
  struct TrackedPose {
    TimeNs t_ns;
    SE3 T_cam_world;
  };
  std::deque<TrackedPose> history_;  ///< the last tracked frames (cleared on relocalization)
  /// Gyro rotation from the last tracked frame to the current one (R_good_cur); empty when
  /// a frame since came without a gyro prior.
  std::optional<SO3> gyro_since_good_;
  Frame good_;  ///< the last tracked frame, kept while lost (resume_from_prediction)
  bool has_good_ = false;
  bool has_prediction_ = false;
  TimeNs predict_base_t_ns_ = 0;
  SE3 predict_base_;        ///< the last tracked pose that moved like the ones before it
  Vector6d predict_twist_;  ///< mean velocity over the history (left-multiplied), per s
  int reinits_ = 0;
  int relocs_refused_ = 0;
  /// False when reloc_gate_m is set and the relocalized pose in `f` is farther from the last
  /// tracked frame than the camera could have moved while lost (logged and counted).
  bool plausibleRelocalization(const Frame& f);
};

}  // namespace wayfinder::slam
