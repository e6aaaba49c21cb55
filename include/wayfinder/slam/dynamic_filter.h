#pragma once
/// @file Rejection of features on moving people and objects (crowds): person detection
/// (HOG boxes refined by depth), motion consistency (LK flow, RANSAC fundamental matrix,
/// epipolar distance and depth predicted from the camera motion, moving regions grown over
/// depth) and their fusion into FeatureFilter flags. See docs/crowds.md.

#include <deque>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <unordered_map>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/frame.h>
#include <wayfinder/vision/person_detector.h>

namespace wayfinder::slam {

/// Which evidence makes a feature dynamic.
enum class DynamicMode {
  kOff,       ///< nothing is flagged
  kDetect,    ///< every detected person (depth mask, else box)
  kGeometry,  ///< motion consistency only
  kBoth       ///< moving people (detection + motion evidence) and inconsistent regions
};
/// "off" | "detect" | "geometry" | "both"; throws InputError otherwise.
DynamicMode parseDynamicMode(const std::string& s);
const char* toString(DynamicMode m);

/// Parameters of MotionConsistency.
struct MotionConsistencyParams {
  int max_corners = 300;             ///< Shi-Tomasi corners tracked per frame
  double corner_quality = 0.005;     ///< goodFeaturesToTrack quality level
  int corner_min_distance_px = 12;   ///< minimum corner spacing, px
  int lk_window_px = 11;             ///< LK window side, px
  int lk_levels = 3;                 ///< LK pyramid levels above the base
  int lk_iterations = 10;            ///< LK iterations per level at most ...
  double lk_epsilon_px = 0.03;       ///< ... or until the update is smaller than this, px
  double fb_max_px = 1.0;            ///< forward-backward LK error above this: track dropped, px
  double ransac_px = 1.0;            ///< RANSAC inlier threshold for F, px
  double epipolar_px = 1.5;          ///< distance to the epipolar line above this: moving, px
  double reproj_px = 2.5;            ///< reprojection under the camera motion above this, px
  double pnp_ransac_px = 1.0;        ///< PnP RANSAC inlier threshold (camera motion), px
  double depth_rel = 0.06;           ///< |measured - predicted depth| / depth above this: moving
  double depth_abs_m = 0.05;         ///< ... and above this absolute margin: moving, m
  int min_static_points = 20;        ///< fewer likely-static tracks: no decision this frame
  double flow_scale = 0.0;           ///< epipolar / reprojection thresholds >= this x median flow
  double max_moving_fraction = 1.0;  ///< more tracks inconsistent: no decision this frame
  double grow_tolerance_m = 0.25;    ///< region growing: |depth - seed depth| at most this, m
  double grow_radius_m = 0.5;        ///< region growing: window half-size at the seed's depth, m
  int min_seeds = 2;                 ///< moving seeds needed within a grown region to keep it
  double region_moving_fraction = 0.4;  ///< ... and this share of the region's tracks, or:
  /// ... min_seeds moving tracks off depth edges (failing the reprojection or depth check, not
  /// only the epipolar one) and this share. A walking person's torso often moves too little per
  /// frame and only limbs fail the checks: with the 0.4 share alone such people were dropped
  /// (walking_halfsphere mask recall 0.63 -> ~0.9, docs/crowds.md Round 7); occlusion-edge
  /// tracks of a static object fail the epipolar check only, so they do not count here.
  double region_strong_fraction = 0.05;
  int work_width_px = 320;  ///< images are resized to this width for flow and growing
  /// Dense check: a pixel whose surface lies in front of what the previous frame saw along its
  /// ray (camera motion from the static tracks) is on a moving object; its components seed
  /// region growing like moving tracks.
  bool dense_check = true;
  double dense_abs_m = 0.10;           ///< in front by more than this ...
  double dense_rel = 0.05;             ///< ... and this share of the previous depth
  int dense_min_px = 30;               ///< smaller components (work pixels) are noise
  int dense_min_tracks = 4;            ///< a dense region with this many tracks is judged by them:
  double dense_moving_fraction = 0.2;  ///< kept if this share of its tracks is moving
  /// Tracks that start on a moving region keep it moving for this many frames after the last
  /// fresh evidence (people who stop; frames where a walker's motion looks consistent).
  int carry_frames = 10;
  double carry_radius_m = 0.5;  ///< a carried track keeps the region this far around it, m
  /// ... but only where the previous frame's region was, moved by that track's flow, give or
  /// take this many work pixels (-1: anywhere within carry_radius_m, as before). Without the
  /// bound a carried region regrew 0.5 m around each of its tracks every frame and spread over
  /// any surface at its depth: a plain wall close to the camera was covered from 12 to 94 % of
  /// the frame in 10 frames with no moving track, and SLAM lost every match (the demo's
  /// office survey, frames 87-97).
  int carry_slack_px = 0;
  /// A track that passed every check and did not start on a moving region clears the mask
  /// within this radius (full-resolution px; 0: off). Off: 12 px (with carry_radius_m 0.15)
  /// made walking_halfsphere and the TUM clip worse.
  double veto_radius_px = 0;
  /// The dense check also runs against the frame this many frames back (<= 1: off), where a
  /// person walking towards the camera has come closer by far more than the depth noise.
  /// Off: with 6 (and dense_moving_fraction 0) mask recall rose (walking_halfsphere pixel
  /// recall 0.57 -> 0.67) but precision fell and station_crowd lost more frames.
  int dense_gap_frames = 0;
  /// The camera motion is the PnP consensus whose inliers spread over more of the image: the
  /// tracks left out of the largest consensus get a second hypothesis (a textured person near
  /// the camera can hold most corners); spread = over spread_cells x (3/4 spread_cells) cells,
  /// each cell's inliers counted up to spread_cap. 0: the largest consensus, as before.
  int spread_cells = 8;
  int spread_cap = 3;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Result of MotionConsistency::update for one frame (full-resolution pixels).
struct MotionResult {
  bool valid = false;               ///< false on the first frame or too few static tracks
  std::vector<cv::Point2f> points;  ///< tracked points in the current frame
  std::vector<uint8_t> moving;      ///< per point: failed epipolar or depth consistency
  cv::Mat moving_mask;              ///< CV_8U full size, 255 on grown moving regions
  int static_used = 0;              ///< tracks that estimated F and the motion
  int by_epipolar = 0, by_reprojection = 0, by_depth = 0;  ///< tracks failing each check
  int on_edge = 0;            ///< tracks on a depth edge (epipolar check only)
  int appeared_px = 0;        ///< work pixels in front of what the previous frame saw
  int second_hypothesis = 0;  ///< 1 when the camera motion came from the second PnP consensus
};

/// Frame-to-frame motion-consistency checker. Not thread-safe (keeps the previous frame).
class MotionConsistency {
 public:
  /// Throws InputError if params or camera are invalid.
  MotionConsistency(const MotionConsistencyParams& params, const PinholeCamera& camera);
  /// Tracks the previous frame's corners into `grey` (CV_8U) and checks them.
  /// `prior_dynamic` (CV_8U full size, may be empty) marks pixels of the previous frame
  /// that are likely dynamic; their tracks do not estimate F or the motion.
  MotionResult update(const cv::Mat& grey, const cv::Mat& depth_m,
                      const cv::Mat& prior_dynamic = cv::Mat());

 private:
  MotionConsistencyParams p_;
  PinholeCamera cam_;
  double scale_ = 1.0;
  cv::Mat prev_grey_, prev_depth_;
  cv::Mat prev_moving_, prev_age_;  ///< work resolution: last moving regions, frames since evidence
  struct PastDepth {
    cv::Mat lo;     ///< depth min-filtered 5x5, work resolution
    cv::Matx33d R;  ///< that camera to the current one
    cv::Vec3d t;
  };
  std::deque<PastDepth> past_;  ///< the last dense_gap_frames frames before the current
  std::vector<cv::Mat> prev_pyr_, cur_pyr_;  ///< LK pyramids (with derivatives)
};

/// Parameters of DynamicFeatureFilter.
struct DynamicFilterParams {
  DynamicMode mode = DynamicMode::kBoth;
  MotionConsistencyParams motion;
  vision::HogPersonParams hog;  ///< person detector
  double detect_scale = 0.5;    ///< overrides hog.image_scale (speed), (0, 1]
  int detect_every = 3;  ///< HOG on every Nth frame; between, the last boxes re-refined by depth
  double person_moving_fraction = 0.15;  ///< moving share of tracks on a person: person moves
  int person_min_tracks = 3;             ///< fewer tracks on a person: moving by default
  int hold_frames = 5;                   ///< a moving person stays dynamic this many frames
  int dilate_px = 4;                     ///< final mask dilation, px
  /// The tracker extracts features only off the dynamic mask (FeatureFilter::dynamicMask), so
  /// the feature budget goes to the static scene instead of being spent on people and then
  /// discarded; when false, features are extracted everywhere and only flagged.
  bool mask_extraction = true;
  std::string debug_dir;  ///< when set: masks/ PNGs and stats.csv written here
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Sets one parameter from "name=value" (the field names of DynamicFilterParams and, for the
/// motion check, of MotionConsistencyParams, e.g. "carry_frames=20"); throws InputError for an
/// unknown name or a value that is not a number. Validation happens when the filter is built.
void setDynamicParam(DynamicFilterParams* p, const std::string& name_value);

/// Per-frame statistics of DynamicFeatureFilter.
struct DynamicFrameStats {
  int features = 0, flagged = 0;                      ///< keypoints, and those flagged dynamic
  int people = 0, people_moving = 0;                  ///< detections, and those judged moving
  int tracks = 0, tracks_moving = 0;                  ///< LK tracks, and those failing consistency
  double detect_ms = 0, motion_ms = 0, total_ms = 0;  ///< wall time, ms
  double detect_cpu_ms = 0, motion_cpu_ms = 0, total_cpu_ms = 0;        ///< thread CPU time, ms
  int by_epipolar = 0, by_reprojection = 0, by_depth = 0, on_edge = 0;  ///< see MotionResult
  int appeared_px = 0;                                                  ///< see MotionResult
  int second_hypothesis = 0;                                            ///< see MotionResult
};

/// FeatureFilter fusing person detection and motion consistency: a feature is dynamic if it
/// lies on a moving person or in an inconsistent (moving) region. A person whose tracks stay
/// consistent (sitting still) keeps its features. Not thread-safe (tracking thread only).
class DynamicFeatureFilter : public FeatureFilter {
 public:
  /// Throws InputError if params or camera are invalid; IoError if debug_dir fails.
  DynamicFeatureFilter(const DynamicFilterParams& params, const PinholeCamera& camera);
  ~DynamicFeatureFilter() override;
  /// Computes this frame's mask; returns it when mask_extraction is set, else empty.
  cv::Mat dynamicMask(const FrameInput& input) override;
  /// Flags features on this frame's mask (computed here unless dynamicMask() just did).
  void flagDynamic(const FrameInput& input, vision::Features* features) override;
  /// The dynamic mask of the last frame (CV_8U, 255 = dynamic); empty before the first.
  const cv::Mat& lastMask() const { return mask_; }
  const std::vector<DynamicFrameStats>& stats() const { return stats_; }
  /// Replaces the person detector (detect/both modes), e.g. by a DNN or a test double.
  void setDetector(std::unique_ptr<vision::PersonDetector> d) { detector_ = std::move(d); }

 private:
  struct Held {
    cv::Rect box;
    int frames_left = 0;
  };
  DynamicFilterParams p_;
  PinholeCamera cam_;
  std::unique_ptr<vision::PersonDetector> detector_;
  std::unique_ptr<MotionConsistency> motion_;
  cv::Mat mask_;
  std::vector<Held> held_;
  std::vector<vision::PersonDetection> last_people_;  ///< of the last frame HOG ran on
  std::vector<DynamicFrameStats> stats_;
  int64_t frame_ = 0;
  DynamicFrameStats pending_;  ///< of the mask computed for pending_t_, not yet flagged
  TimeNs pending_t_ = 0;
  bool has_pending_ = false;
  void computeMask(const FrameInput& input);
};

/// Flags keypoints on the simulator's ground-truth person masks (`<dataset>/masks/<rgb
/// stem>.png`, non-zero = a person, dilated by `dilate_px`): the ceiling any filter can
/// reach, for diagnosis (`wayfinder slam --dynamic truth`). Real cameras have no such masks.
class TruthMaskFilter : public FeatureFilter {
 public:
  /// Throws InputError when the dataset has no masks/ folder.
  explicit TruthMaskFilter(const io::TumDataset& dataset, int dilate_px = 0);
  /// The frame's person mask (255 = person), read once per frame (flagDynamic reuses it).
  /// Throws IoError when it is missing or unreadable.
  cv::Mat dynamicMask(const FrameInput& input) override;
  void flagDynamic(const FrameInput& input, vision::Features* features) override;

 private:
  std::unordered_map<TimeNs, std::string> paths_;
  int dilate_px_ = 0;
  cv::Mat last_mask_;  ///< of the last frame read (dynamicMask then flagDynamic read it once)
  TimeNs last_t_ = 0;
  bool has_last_ = false;
};

/// Builds the filter for a mode; nullptr for kOff.
std::shared_ptr<DynamicFeatureFilter> makeDynamicFilter(const DynamicFilterParams& params,
                                                        const PinholeCamera& camera);

}  // namespace wayfinder::slam
