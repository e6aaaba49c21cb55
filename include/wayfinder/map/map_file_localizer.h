#pragma once
/// @file Localization against a fixed map file: for each frame, candidate keyframes from the
/// map's place index (the last localized keyframe first), ORB matches to the map points those
/// keyframes and their covisible neighbours observe, and a RANSAC PnP pose; with the frame's
/// depth, the pose is then optimized on the inliers with the depth (stereo) residual, as SLAM
/// tracking does. The map is never modified. Used by `wayfinder localize`.

#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/core/time.h>
#include <wayfinder/map/map_file.h>
#include <wayfinder/place/place_index.h>
#include <wayfinder/place/vocabulary.h>
#include <wayfinder/vision/orb_extractor.h>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace wayfinder::map {

/// Parameters of MapLocalizer.
struct MapLocalizerParams {
  place::PlaceRecognizerParams recognizer;  ///< BoW candidates
  int max_candidates = 4;                   ///< candidate keyframes tried per frame
  int covisible_neighbors = 4;              ///< neighbours whose points join a candidate's
  int max_hamming = 64;                     ///< descriptor match threshold, bits
  double ratio = 0.8;                       ///< best / second-best distance ratio
  int min_inliers = 25;                     ///< PnP inliers to accept a pose
  double reprojection_px = 4.0;             ///< RANSAC inlier threshold, pixels
  int ransac_iterations = 200;              ///< RANSAC iterations
  /// Features with depth (localize(Features)): optimize the PnP pose on its inliers with the
  /// depth residual. The extractor's parameters give the pyramid scale and the virtual
  /// stereo baseline and depth noise of that residual.
  bool use_depth = true;
  vision::OrbExtractorParams orb;
  /// Temporal consistency, for frames given with their time (localize(features, camera,
  /// t_ns)): while the last fix is at most prior_s old, a new fix must lie within gate_m +
  /// max_speed_mps * dt of it and turn at most gate_deg + max_turn_dps * dt; fixes outside
  /// are a look-alike place (the next identical door) and are not taken (counted in
  /// LocalizationResult::gated). The keyframes nearest the last fix (up to
  /// nearby_candidates, within nearby_m and nearby_deg of its pose) are tried too. A prior
  /// older than prior_s is dropped: the next fix is a cold start. prior_s = 0: off.
  double prior_s = 1.0;
  double gate_m = 0.5;
  double max_speed_mps = 2.0;
  double gate_deg = 20.0;
  double max_turn_dps = 120.0;
  /// A refused fix is taken all the same (and becomes the prior) when it has at least
  /// override_inliers inliers and override_ratio times those of the last fix: a weak fix at a
  /// look-alike place (a cold start on the next door) must not keep the gate shut.
  int override_inliers = 75;
  double override_ratio = 2.0;
  int nearby_candidates = 3;
  double nearby_m = 3.0;
  double nearby_deg = 60.0;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// One frame's answer.
struct LocalizationResult {
  bool localized = false;
  SE3 T_world_cam;        ///< valid when localized
  int64_t keyframe = -1;  ///< keyframe the pose was found through
  int matches = 0, inliers = 0;
  double score = 0;  ///< BoW score of that keyframe
  int gated = 0;     ///< fixes refused as too far from the last one (temporal consistency)
};

/// Holds the map (copied) and its place index. Not thread-safe (remembers the last fix).
class MapLocalizer {
 public:
  /// Throws InputError if the map has no vocabulary or places, or params are invalid.
  MapLocalizer(MapData map, const MapLocalizerParams& params = {});
  /// Localizes one frame from its ORB keypoints (distorted pixels) and descriptors.
  LocalizationResult localize(const std::vector<cv::KeyPoint>& keypoints,
                              const cv::Mat& descriptors, const PinholeCamera& camera);
  /// The same from extracted features; where they carry depth (and use_depth), the pose is
  /// refined with it. Features flagged dynamic (a slam::FeatureFilter: people) are left out.
  LocalizationResult localize(const vision::Features& features, const PinholeCamera& camera);
  /// The same for a frame of a sequence taken at t_ns (increasing): with the temporal
  /// consistency of MapLocalizerParams::prior_s (fixes far from the last one are refused).
  LocalizationResult localize(const vision::Features& features, const PinholeCamera& camera,
                              TimeNs t_ns);
  const MapData& map() const { return map_; }

 private:
  MapData map_;
  MapLocalizerParams params_;
  place::Vocabulary vocabulary_;
  place::PlaceIndex index_;
  std::map<int64_t, size_t> kf_index_;
  std::map<int64_t, std::vector<std::pair<int, int64_t>>> neighbours_;  ///< weight, id
  std::map<int64_t, size_t> point_index_;
  int64_t last_keyframe_ = -1;
  /// The last fix and its time (temporal consistency; only for frames given with a time).
  bool has_prior_ = false;
  SE3 prior_T_world_cam_;
  TimeNs prior_t_ns_ = 0;
  int prior_inliers_ = 0;
  std::vector<int64_t> covisible(int64_t id, int n) const;
  /// Keyframes within nearby_m and nearby_deg of a pose, nearest first, at most n.
  std::vector<int64_t> nearby(const SE3& T_world_cam, int n) const;
  LocalizationResult localize(const std::vector<cv::KeyPoint>& keypoints,
                              const cv::Mat& descriptors, const PinholeCamera& camera,
                              const vision::Features* features, std::optional<TimeNs> t_ns);
  /// Features without the ones flagged dynamic (a copy), or nullopt when none is flagged.
  static std::optional<vision::Features> staticOnly(const vision::Features& features);
  LocalizationResult tryKeyframe(int64_t kf, const std::vector<cv::KeyPoint>& keypoints,
                                 const cv::Mat& descriptors, const PinholeCamera& camera,
                                 const vision::Features* features) const;
  SE3 refineWithDepth(const SE3& T_cam_world, const std::vector<cv::Point3f>& obj,
                      const std::vector<int>& query, const std::vector<int>& inliers,
                      const vision::Features& f, const PinholeCamera& camera) const;
};

}  // namespace wayfinder::map
