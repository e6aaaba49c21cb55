#pragma once
/// @file Localization against a fixed map file: for each frame, candidate keyframes from the
/// map's place index (the last localized keyframe first), ORB matches to the map points those
/// keyframes and their covisible neighbours observe, and a RANSAC PnP pose; with the frame's
/// depth, the pose is then optimized on the inliers with the depth (stereo) residual, as SLAM
/// tracking does. The map is never modified. Used by `wayfinder localize`.

#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/map/map_file.h>
#include <wayfinder/place/place_index.h>
#include <wayfinder/place/vocabulary.h>
#include <wayfinder/vision/orb_extractor.h>
#include <cstdint>
#include <map>
#include <memory>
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
  /// refined with it.
  LocalizationResult localize(const vision::Features& features, const PinholeCamera& camera);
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
  std::vector<int64_t> covisible(int64_t id, int n) const;
  LocalizationResult localize(const std::vector<cv::KeyPoint>& keypoints,
                              const cv::Mat& descriptors, const PinholeCamera& camera,
                              const vision::Features* features);
  LocalizationResult tryKeyframe(int64_t kf, const std::vector<cv::KeyPoint>& keypoints,
                                 const cv::Mat& descriptors, const PinholeCamera& camera,
                                 const vision::Features* features) const;
  SE3 refineWithDepth(const SE3& T_cam_world, const std::vector<cv::Point3f>& obj,
                      const std::vector<int>& query, const std::vector<int>& inliers,
                      const vision::Features& f, const PinholeCamera& camera) const;
};

}  // namespace wayfinder::map
