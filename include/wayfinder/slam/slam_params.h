#pragma once
/// @file Parameters of every SLAM stage, plain structs with defaults and validate().

#include <string>
#include <wayfinder/slam/loop_closer_params.h>
#include <wayfinder/vision/orb_extractor.h>

namespace wayfinder::slam {

/// Motion-only (pose) optimization.
struct PoseOptimizerParams {
  int rounds = 4;               ///< optimize / reclassify-outliers rounds
  int iterations = 10;          ///< Levenberg-Marquardt iterations per round
  double huber_mono = 2.448;    ///< Huber width for 2-D residuals (sqrt of chi2 5.991), sigma
  double huber_stereo = 2.796;  ///< Huber width for 3-D residuals (sqrt of chi2 7.815), sigma
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Frame-to-local-map tracking.
struct TrackerParams {
  /// Keypoints with depth needed to start the map (as min_reinit_points for a new segment).
  /// 300 before: the extractor reserves 30 % of 1000 features for keypoints with depth when
  /// a frame is short of them, and such frames (a library whose shelves lie beyond the
  /// sensor's range) gave 277-299, so the map waited for a person to walk close.
  int min_init_points = 200;
  double motion_window_px = 15.0;     ///< search radius from the constant-velocity guess, px
  double local_map_window_px = 4.0;   ///< search radius when projecting the local map, px
  int max_descriptor_distance = 100;  ///< Hamming bits accepted when projecting
  int min_motion_matches = 20;        ///< fewer: widen the window, then fall back
  int min_pose_inliers = 10;          ///< after motion-model or reference tracking
  int min_local_map_inliers = 30;     ///< to call a frame tracked
  int max_local_keyframes = 60;       ///< size cap of the local map
  int reloc_probation_frames = 3;     ///< frames in `relocalizing` before `ok`
  double close_depth_m = 3.0;         ///< points nearer than this are "close" (depth trust), m
  int keyframe_max_frames = 30;       ///< force a keyframe after this many frames
  double keyframe_ref_ratio = 0.75;   ///< new keyframe when inliers < ratio * reference's points
  int keyframe_close_tracked = 100;   ///< ... or fewer tracked close points than this
  int keyframe_close_untracked = 70;  ///< ... while this many close ones are untracked
  /// Map points projecting onto the frame's dynamic mask behind the moving surface there (by
  /// more than occlusion_margin_m or 5 % of their depth) are occluded: searched as usual, but
  /// counted as visible only when found (else, in a crowd, the static points behind people
  /// lose their found ratio and are culled). Points on the masked surface itself (mapped on a
  /// person who moved) still count against themselves. false: every point counted as visible.
  /// occlusion_margin_m < 0: the mask alone decides (any point projecting onto it).
  bool occlusion_aware = true;
  double occlusion_margin_m = 0.10;
  /// Threaded mode: while a map segment has at most this many keyframes, tracking waits for
  /// each keyframe's mapping (culling, triangulation, fusion, local BA) before the next
  /// frame, as in sequential mode. A young map is too thin to track against before its newest
  /// keyframe is mapped, and the timing of that race otherwise reshapes the whole map (TUM
  /// clip, threaded: ATE 0.0077-0.0103 m over runs with 0, 0.0091-0.0095 with 6). 0: never.
  int sync_keyframes = 8;
  /// Re-initialization after a loss in unmapped space: when relocalization has failed on
  /// reinit_after_frames lost frames with at least min_reinit_points non-dynamic keypoints
  /// with depth, or for reinit_after_s seconds since the first of them (whichever comes
  /// first), such a frame starts a new map segment at the predicted pose.
  /// reinit = false: stay lost until relocalization.
  bool reinit = true;
  int reinit_after_frames = 5;
  double reinit_after_s = 0.3;
  int min_reinit_points = 200;
  /// Lost frames get the constant-velocity prediction from the last tracked motion for at
  /// most this long after the loss, then the pose holds, s.
  double max_predict_s = 1.0;
  /// Frames carrying a gyroscope prior (FrameInput::gyro_R_prev_cur): the motion model takes
  /// the orientation from it (the position still from the constant velocity), so the
  /// projection search finds the points again in fast turns, and lost frames turn by it.
  /// false: the prior is ignored (constant velocity alone, as without a gyro).
  bool use_gyro = true;
  /// While lost with a gyro prior, for max_predict_s after the loss: each frame is first
  /// searched against the last tracked frame's points from the predicted pose (window
  /// resume_window_px, scaled per level like motion_window_px) and tracking resumes in the
  /// same map, without a jump, when the local map confirms it (as after relocalization,
  /// >= 50 inliers). false: only relocalization by appearance or a new segment.
  bool resume_from_prediction = true;
  double resume_window_px = 30.0;
  /// The recent tracked poses and the prediction across a loss follow the reference
  /// keyframe when BA or a loop closure moves it (false: they stay in the old frame, as before
  /// Round 8, so a segment restarted after a loss right after a loop starts where the loop
  /// had moved the map away from).
  bool history_follows_map = true;
  /// Relocalization gate: while lost for at most reloc_gate_s, a relocalized pose more than
  /// reloc_gate_m + reloc_gate_speed_mps x (time since the last tracked frame) from that
  /// frame's position is a look-alike place (office_loop, `map --dynamic both`: lost 1.4 s at a
  /// corner, then "relocalized" 20 m away facing the opposite corridor), not the camera: it is
  /// refused and the frame stays lost (a new segment may start there; loop closing can merge
  /// it later). Longer losses relocalize anywhere. reloc_gate_m = 0: off (every relocalization
  /// is taken).
  double reloc_gate_m = 0.0;
  double reloc_gate_speed_mps = 2.0;
  double reloc_gate_s = 10.0;
  PoseOptimizerParams pose;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Local mapping: points, local bundle adjustment, culling.
struct LocalMapperParams {
  int max_new_depth_points = 1000;    ///< depth points per keyframe (closest first)
  int min_depth_points = 100;         ///< always make at least this many, even beyond close depth
  int triangulation_neighbours = 8;   ///< covisible keyframes searched for triangulation
  int ba_window = 12;                 ///< covisible keyframes optimized in local BA
  int ba_iterations_first = 5;        ///< iterations before dropping outliers
  int ba_iterations_second = 8;       ///< iterations after
  int final_ba_iterations = 20;       ///< global BA when the run finishes (0: none)
  double culling_found_ratio = 0.25;  ///< recent points found less often are culled
  int culling_min_observations = 3;   ///< recent points need this observation weight
                                      ///< (RGB-D observations count 2, see Map)
  double redundant_ratio = 0.9;       ///< keyframe culled when this share of its points is
                                      ///< seen by 3 others at similar scale
  bool fuse = true;                   ///< merge duplicate points with neighbours
  /// Points triangulated from two keyframes nearer than this to either camera are dropped, m
  /// (0: kept, as before). A point that near moves by tens of pixels per centimetre of camera
  /// translation, so a mismatched one (repeated texture, the edge of a passing person) holds
  /// the translation to where it stays in the image; real surfaces that near are rare at
  /// walking height, and a depth camera reads most of them from ~0.4-0.5 m. On walking_xyz
  /// three points on a door sign 6 m away were triangulated 0.1-0.15 m in front of the camera
  /// and the track drifted 0.45 m (docs/crowds.md, Round 9).
  double min_triangulation_depth_m = 0.5;
  int queue_capacity = 8;  ///< bounded keyframe queue (threaded mode)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Relocalization after loss.
struct RelocalizerParams {
  int candidates = 5;                   ///< keyframes tried, best appearance first
  double min_similarity = 0.3;          ///< global-descriptor correlation to try a keyframe
  int recent_candidates = 2;            ///< most recent keyframes also tried, whatever their score
  int min_matches = 15;                 ///< descriptor matches needed to run PnP
  int ransac_iterations = 200;          ///< PnP RANSAC iterations
  double ransac_reprojection_px = 4.0;  ///< inlier threshold, px
  int min_inliers = 30;                 ///< after pose optimization
  int min_features = 50;                ///< frames with fewer features are not tried
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Everything the SLAM system needs.
struct SlamParams {
  vision::OrbExtractorParams orb;
  TrackerParams tracker;
  LocalMapperParams mapper;
  RelocalizerParams reloc;
  LoopCloserParams loop;  ///< used only when SlamSystem is given a LoopDetector
  bool threaded = false;  ///< mapping on its own thread; false: sequential, deterministic
  /// When the run finishes, re-optimize each tracked non-keyframe frame's pose against the
  /// final map (the points it matched, after every BA) for trajectory(); the poses returned
  /// while tracking are not changed. Keeps each tracked frame's matches until then (~40 bytes
  /// per match, ~12 KiB per frame).
  bool refine_trajectory = true;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

}  // namespace wayfinder::slam
