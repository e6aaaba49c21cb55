#pragma once
/// @file Parameters of loop closing (slam/loop_closer.h), kept apart so that SlamParams can
/// hold them without pulling in the loop closer.

#include <string>

namespace wayfinder::slam {

/// Loop closing: geometric verification of a detector's candidates, the sanity check on the
/// size of the correction, pose-graph optimization, point fusion and local BA.
struct LoopCloserParams {
  bool enabled = true;                  ///< close loops when the system has a LoopDetector
  int min_matches = 20;                 ///< descriptor matches with the candidate to try PnP
  int max_descriptor_distance = 64;     ///< Hamming bits accepted in verification matching
  int ransac_iterations = 300;          ///< PnP RANSAC iterations
  double ransac_reprojection_px = 4.0;  ///< PnP inlier threshold, px
  int min_pnp_inliers = 15;             ///< RANSAC inliers to go on
  int min_inliers = 40;                 ///< inliers after the guided search of the loop side
  int loop_neighbours = 10;             ///< covisible keyframes of the candidate (loop side)
  double search_radius_px = 8.0;        ///< guided search radius at pyramid level 0, px
  double max_correction_m = 1.0;        ///< position correction always accepted, m
  double max_correction_ratio = 0.15;   ///< ... or this share of the shortest way from the
                                        ///< candidate through the map (trajectory,
                                        ///< covisibility, earlier loops)
  int drift_min_weight = 15;            ///< shared points for a covisibility link in that way
  double max_correction_deg = 30.0;     ///< largest accepted rotation correction, deg
  /// A loop closes a way that left a place and came back: the path along the trajectory from
  /// the candidate must be at least this many times the verified distance between the two
  /// keyframes. A look-alike seen ahead on a straight walk (a repeated corridor whose
  /// tracking slipped by one door) is no loop, however well its geometry fits (0: off).
  /// Loops between two map segments are exempt (their path crosses a prediction).
  double min_path_to_separation = 3.0;
  /// ... and the camera must have turned away: to face the same place again after leaving
  /// it, a walker turns around or goes round a loop, so somewhere on the way between the two
  /// keyframes the camera faced at least this far from the candidate's orientation, deg
  /// (a lap: ~180 deg; there and back: ~180). Tracking that slipped back by one door of a
  /// repeated corridor moves the estimate back without turning it away (0: off). This is the
  /// largest rotation from the candidate along the way, not a sum of keyframe-to-keyframe
  /// rotations: sway and jitter do not add up in it.
  double min_turn_deg = 90.0;
  /// Consecutive keyframes: a loop is closed only when this many keyframes before the
  /// keyframe (of its segment, nearest first) also verify against the candidate's place
  /// (the candidate, its covisible neighbours or its neighbours along the trajectory) and ask
  /// for the same correction (within confirm_agree_m at their centres and confirm_agree_deg).
  /// A single keyframe matching a look-alike is not enough (0: off, one keyframe).
  int confirm_keyframes = 2;
  /// ... for a loop between two map segments (whose pose across the loss was a prediction,
  /// so the correction bound hardly protects it).
  int merge_confirm_keyframes = 3;
  double confirm_agree_m = 0.3;
  double confirm_agree_deg = 3.0;
  /// Bridging a loss: the first bridge_keyframes keyframes of a re-initialized segment are
  /// also tried against the keyframes tracking was last relative to before the loss (the
  /// segment start's parent, its covisible neighbours and the keyframes just before it),
  /// which the detector skips as too recent. Such a candidate is no loop (the way and turn
  /// checks do not apply); it must pass the geometry, the correction bound of a merge, the
  /// ambiguity check and merge_confirm_keyframes. 0: off.
  int bridge_keyframes = 0;
  /// Ambiguity: when two candidates (of one map segment) pass every check at one keyframe
  /// but put it more than ambiguity_m or ambiguity_deg apart, they are look-alikes of each
  /// other and neither is closed (0 m: off; the first passing candidate is closed).
  double ambiguity_m = 1.0;
  double ambiguity_deg = 10.0;
  /// A loop between two map segments is closed only once confirmed: an earlier candidate
  /// between the same segments, from a keyframe at least merge_confirm_m back along the
  /// trajectory, asked for the same correction (within merge_agree_m at the keyframe and
  /// merge_agree_deg). 0: off (the first passing merge is closed).
  double merge_confirm_m = 0.0;
  double merge_agree_m = 0.3;
  double merge_agree_deg = 3.0;
  int essential_min_weight = 100;  ///< covisibility edges kept in the pose graph (points)
  double loop_edge_weight = 10.0;  ///< information of a loop edge relative to odometry
  /// Between two map segments (slam/map.h) the newer one's pose is a prediction across the
  /// loss, so a loop between them may correct this much more, and the link from a segment's
  /// first keyframe to its parent (the predicted motion) has this weight in the pose graph.
  double segment_extra_m = 1.0;
  double segment_extra_deg = 30.0;
  double segment_link_weight = 0.01;
  int pose_graph_iterations = 50;  ///< Levenberg-Marquardt iterations
  int cooldown_keyframes = 5;      ///< keyframes after a closed loop with no detection
  bool local_ba = true;            ///< local BA around the keyframe after closing
  /// Global BA (every keyframe and point) after closing instead of the local BA, with this
  /// many iterations (0: local BA only). Runs where the loop closer runs (the mapper's
  /// thread, or inline in sequential mode); it optimizes with the map unlocked.
  int global_ba_iterations = 0;
  /// A loop that merges two segments releases the newer one's first keyframe as a BA anchor.
  bool release_merged_anchors = false;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

}  // namespace wayfinder::slam
