#pragma once
/// @file Loop closing (issue 6 item 3): a LoopDetector proposes older keyframes that look like
/// a new one (bag of words, covisibility groups, consistency over consecutive keyframes: see
/// place/bow_loop_detector.h); LoopCloser verifies each geometrically (descriptor matches,
/// EPnP RANSAC, pose optimization with depth, guided search over the candidate's covisible
/// neighbourhood), refuses corrections larger than the drift the path since the candidate
/// can explain and candidates the keyframes just before it do not verify with the same
/// correction (consecutive keyframes), then adds a loop edge, optimizes the pose graph (Ceres) over
/// the essential graph (spanning tree, strong covisibility, earlier loops), moves the points with
/// their keyframes, fuses duplicated points and runs local bundle adjustment.

#include <memory>
#include <mutex>
#include <set>
#include <utility>
#include <vector>
#include <wayfinder/core/se3.h>
#include <wayfinder/slam/loop_closer_params.h>
#include <wayfinder/slam/map.h>
#include <wayfinder/slam/reprojection.h>
#include <wayfinder/slam/slam_params.h>

namespace wayfinder::slam {

/// Proposes loop candidates for new keyframes (swappable: the place layer's bag-of-words
/// detector is the real one). Thread-safety: called only from the loop closer's thread.
class LoopDetector {
 public:
  virtual ~LoopDetector() = default;
  /// Adds keyframe `kf` to the detector's index and returns older keyframes that are
  /// consistent loop candidates for it, best first (usually none). The caller holds
  /// map.lock(); the detector may read the map but not change it.
  virtual std::vector<KeyFrameId> detect(const Map& map, KeyFrameId kf) = 0;
  /// Told after a loop was closed at `kf` (e.g. to forget the consistency history).
  virtual void loopClosed(KeyFrameId kf) { (void)kf; }
};

/// One accepted loop.
struct LoopEvent {
  KeyFrameId keyframe = kNoId;   ///< the new keyframe
  KeyFrameId candidate = kNoId;  ///< the old keyframe it closed with
  int inliers = 0;               ///< verified point matches
  double correction_m = 0;       ///< how far the new keyframe moved, m
  double correction_deg = 0;     ///< how far it turned, deg
  double path_m = 0;             ///< path length between candidate and keyframe, m
  double drift_path_m = 0;       ///< shortest way between them through the map (driftPath), m
  double separation_m = 0;       ///< verified distance between the two keyframes, m
  double turn_deg = 0;           ///< largest rotation from the candidate along the way, deg
  double turn_sum_deg = 0;       ///< rotation summed keyframe to keyframe along it, deg
  int confirmed_by = 0;          ///< keyframes before it that verified the same correction
  bool bridge = false;   ///< a segment's young keyframe against the keyframes before its loss
  int points_fused = 0;  ///< duplicated points merged or observations added
  bool merged_segments = false;  ///< the loop joined two map segments (the newer was moved)
  TimeNs t_keyframe_ns = 0;      ///< the keyframes' times (to compare with ground truth)
  TimeNs t_candidate_ns = 0;
  SE3 T_cand_kf;         ///< the verified relative pose (loop edge), cand <- kf
  SE3 T_cand_kf_before;  ///< the same relative pose from the estimates before closing
  double ms = 0;         ///< verification + closing + BA, wall clock
};

/// Counters of loop closing.
struct LoopStats {
  int keyframes_checked = 0;
  int candidates = 0;                   ///< consistent candidates from the detector
  int rejected_geometry = 0;            ///< too few matches or inliers
  int rejected_correction = 0;          ///< geometry held but the correction was implausibly large
  int rejected_no_loop = 0;             ///< geometry held but the path was too short to be a loop
  int rejected_ambiguous = 0;           ///< passed every check, but so did a candidate elsewhere
  int accepted = 0;                     ///< loops closed
  int segments_merged = 0;              ///< of them, loops between two map segments
  std::vector<LoopEvent> loops;         ///< in order
  std::vector<LoopEvent> refused;       ///< verified candidates the correction check refused
  std::vector<LoopEvent> no_loops;      ///< verified candidates too close along the path
  std::vector<LoopEvent> ambiguous;     ///< passing candidates refused as ambiguous
  int rejected_inconsistent = 0;        ///< passed, but the keyframes before it did not agree
  std::vector<LoopEvent> inconsistent;  ///< those candidates (confirmed_by: how many agreed)
  int rejected_unconfirmed = 0;         ///< merges of two segments waiting for a confirmation
  std::vector<LoopEvent> unconfirmed;   ///< those candidates
  std::vector<double> detect_ms;        ///< per keyframe checked, wall clock
};

/// Closes loops in the map. Thread-safety: process() runs on one thread (the local mapper's,
/// after the keyframe's local mapping, or inline in sequential mode); stats() from any.
/// The closer locks the map itself; it holds the lock while it verifies and while it moves
/// keyframes and points, so tracking pauses for that time (tens of ms), and the tracker's
/// last frame follows its reference keyframe's correction.
class LoopCloser {
 public:
  /// `level_sigma2[o]`: pixel variance of pyramid level o. Asserts that detector is set.
  LoopCloser(Map& map, const SlamParams& params, const StereoIntrinsics& K,
             std::vector<double> level_sigma2, std::shared_ptr<LoopDetector> detector);

  /// Looks for a loop at keyframe `kf` and closes it. Returns true when a loop was closed.
  bool process(KeyFrameId kf);
  LoopStats stats() const;

  /// Verified relation of a keyframe to a loop candidate (exposed for tests).
  struct Verification {
    bool ok = false;
    SE3 T_cam_world;                               ///< the keyframe's pose in the loop frame
    std::vector<std::pair<int, PointId>> matches;  ///< keyframe keypoint -> loop-side point
  };
  /// Geometric check of `kf` against `candidate`. Caller holds map.lock().
  Verification verify(KeyFrameId kf, KeyFrameId candidate) const;
  /// Shortest way from one keyframe to another through the map (along the trajectory, across
  /// covisibility links and closed loops), m: the path over which drift between them can have
  /// grown, which bounds the correction a loop between them may ask for. Caller holds
  /// map.lock().
  double driftPath(KeyFrameId from, KeyFrameId to) const;

 private:
  int closeLoop(KeyFrameId kf, KeyFrameId candidate, const Verification& v);
  int fuseInto(KeyFrameId target, const std::vector<PointId>& loop_points);
  /// Length of the trajectory between two keyframes, m; `turn_deg` gets the largest rotation
  /// from the first of them along it, `turn_sum_deg` the rotation summed keyframe to keyframe.
  double pathLength(KeyFrameId from, KeyFrameId to, double* turn_deg = nullptr,
                    double* turn_sum_deg = nullptr) const;
  /// How many of the `n` keyframes before `kf` in its segment (nearest first, stopping at the
  /// first that fails) verify against the place of `cand` with the same correction (old world
  /// -> new world) as `kf`. Caller holds map.lock().
  int confirmedBy(KeyFrameId kf, KeyFrameId cand, const SE3& correction, int n) const;
  /// For a keyframe among the first bridge_keyframes of a re-initialized segment: the
  /// keyframes tracking was last relative to before its loss (bridge candidates); else none.
  std::vector<KeyFrameId> bridgeCandidates(KeyFrameId kf) const;

  Map& map_;
  SlamParams params_;
  StereoIntrinsics K_;
  std::vector<double> level_sigma2_;
  std::shared_ptr<LoopDetector> detector_;
  struct LoopEdge {
    KeyFrameId from, to;
    SE3 T_from_to;
  };
  std::vector<LoopEdge> loop_edges_;  ///< closed loops, kept in later pose graphs
  /// Keyframes that started a segment: their parent link is a predicted motion (weak).
  std::set<KeyFrameId> predicted_links_;
  /// Merges of two segments seen once (merge_confirm_m): the correction of the keyframe's
  /// segment they asked for.
  struct PendingMerge {
    int segment_a, segment_b;
    KeyFrameId keyframe;
    SE3 correction;  ///< old world -> new world at the keyframe
  };
  std::vector<PendingMerge> pending_merges_;
  KeyFrameId last_loop_kf_ = -1000000;
  mutable std::mutex stats_mutex_;
  LoopStats stats_;
};

}  // namespace wayfinder::slam
