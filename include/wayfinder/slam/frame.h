#pragma once
/// @file One input frame as seen by tracking: features, pose, map-point associations.

#include <cstdint>
#include <optional>
#include <opencv2/core/mat.hpp>
#include <vector>
#include <wayfinder/core/se3.h>
#include <wayfinder/core/time.h>
#include <wayfinder/slam/map.h>
#include <wayfinder/vision/feature_matcher.h>
#include <wayfinder/vision/orb_extractor.h>

namespace wayfinder::slam {

/// Input to the SLAM system for one RGB-D frame.
struct FrameInput {
  TimeNs t_ns = 0;       ///< colour image time
  cv::Mat rgb;           ///< CV_8UC3 BGR or CV_8UC1 grey
  cv::Mat depth_m;       ///< CV_32FC1 metres registered to rgb; 0 or NaN = no depth; may be empty
  cv::Mat dynamic_mask;  ///< optional CV_8UC1, non-zero = pixel on a moving object
  /// Optional gyroscope prior: the camera's rotation from the previous input frame to this
  /// one (R_prev_cur, the current camera's axes in the previous camera's frame), integrated
  /// from the rate samples between the two (the gyro rigidly on the camera, its bias as known).
  /// With TrackerParams::use_gyro, tracking predicts the orientation from it instead of the
  /// constant-velocity model, and frames it loses turn by it.
  std::optional<SO3> gyro_R_prev_cur;
};

/// A frame being tracked. Plain struct, owned by the Tracker.
struct Frame {
  int64_t index = 0;  ///< input order, from 0
  TimeNs t_ns = 0;
  vision::Features features;
  vision::FeatureGrid grid;
  SE3 T_cam_world;               ///< estimated pose (world to camera)
  std::vector<PointId> points;   ///< per keypoint: matched map point or kNoId
  std::vector<uint8_t> outlier;  ///< per keypoint: rejected by pose optimization
  cv::Mat global_descriptor;     ///< appearance descriptor (see Relocalizer)
  KeyFrameId ref_kf = kNoId;     ///< reference keyframe (most shared points)
  bool new_segment = false;      ///< its keyframe starts a new map segment (re-initialization)
  /// The feature filter's mask (CV_8U image size, non-zero on moving objects), or empty, and
  /// the frame's depth (CV_32F metres, may be empty): a map point that projects onto the mask
  /// behind the moving object's surface is occluded, not missing (see occludedByDynamic).
  cv::Mat dynamic_mask, depth_m;

  /// Number of keypoints with a map point that is not an outlier.
  int numInliers() const;
  /// True when pixel (u, v) is on dynamic_mask and a moving surface there (depth within 4 px
  /// on the mask) is nearer than depth z by more than max(margin_m, 5 % of z): a static point
  /// at depth z is hidden behind it. Without depth (or margin_m < 0), the mask alone decides. A
  /// point on the masked surface itself (e.g. mapped on a person who has since moved) is not
  /// occluded.
  bool occludedByDynamic(double u, double v, double z, double margin_m) const;
  /// Clears associations (keeps features).
  void resetMatches();
};

/// Pluggable per-keypoint dynamic-object flags, applied after extraction and before
/// tracking and mapping (features flagged dynamic are neither matched nor mapped).
/// Thread-safety: called from the tracking thread only.
class FeatureFilter {
 public:
  virtual ~FeatureFilter() = default;
  /// Called before extraction: CV_8U, non-zero where no features should be extracted (moving
  /// objects), or empty (the default) to extract everywhere. flagDynamic follows for the same
  /// frame.
  virtual cv::Mat dynamicMask(const FrameInput& input) {
    (void)input;
    return {};
  }
  /// Sets features->dynamic[i] = 1 for keypoints on moving objects.
  virtual void flagDynamic(const FrameInput& input, vision::Features* features) = 0;
};

/// Flags keypoints that fall on non-zero pixels of FrameInput::dynamic_mask.
class MaskFeatureFilter : public FeatureFilter {
 public:
  void flagDynamic(const FrameInput& input, vision::Features* features) override;
};

}  // namespace wayfinder::slam
