#pragma once
/// @file The SLAM map: keyframes and map points owned by id, observations and the
/// covisibility graph. Nothing outside the map holds pointers into it beyond one call.

#include <Eigen/Core>
#include <cstdint>
#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <unordered_map>
#include <vector>
#include <wayfinder/core/se3.h>
#include <wayfinder/core/time.h>
#include <wayfinder/vision/feature_matcher.h>
#include <wayfinder/vision/orb_extractor.h>

namespace wayfinder::slam {

using KeyFrameId = int64_t;
using PointId = int64_t;
constexpr int64_t kNoId = -1;

/// A keyframe: features, pose, and which map point each keypoint observes.
struct KeyFrame {
  KeyFrameId id = kNoId;
  int64_t frame_index = 0;  ///< index of the input frame it was made from
  TimeNs t_ns = 0;
  SE3 T_cam_world;  ///< maps world to camera coordinates
  vision::Features features;
  vision::FeatureGrid grid;
  std::vector<PointId> points;             ///< per keypoint: observed map point or kNoId
  cv::Mat global_descriptor;               ///< appearance descriptor for relocalization (CV_32F)
  std::map<KeyFrameId, int> covisibility;  ///< neighbour -> number of shared points
  KeyFrameId parent = kNoId;               ///< spanning-tree parent (strongest older neighbour)
  /// Map segment: 0 from the first frame; a new one each time tracking re-initializes after
  /// a loss in unmapped space (its first keyframe is placed at the predicted pose, and its
  /// parent is the keyframe tracking was last relative to). A loop between two segments
  /// merges them (the newer takes the older's id).
  int segment = 0;
  bool segment_start = false;  ///< the first keyframe of a re-initialized segment
  /// Neighbours ordered by decreasing weight, at most n (n < 0: all).
  std::vector<KeyFrameId> bestCovisible(int n, int min_weight = 0) const;
  Eigen::Vector3d centre() const { return T_cam_world.inverse().translation(); }
};

/// A 3D point with the keyframes that observe it.
struct MapPoint {
  PointId id = kNoId;
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();  ///< position, world frame, m
  cv::Mat descriptor;  ///< representative ORB descriptor (1x32 CV_8U)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< mean viewing direction, world
  double min_distance = 0.0;                          ///< scale-invariance range, m
  double max_distance = 1e9;
  std::map<KeyFrameId, int> observations;  ///< keyframe -> keypoint index
  KeyFrameId first_kf = kNoId;             ///< keyframe that created it
  int visible = 1;                         ///< times predicted to be visible in a tracked frame
  int found = 1;                           ///< times matched as an inlier in a tracked frame
  double foundRatio() const { return static_cast<double>(found) / std::max(1, visible); }
  /// Pyramid level at which the point should appear when seen from `dist` m (its scale
  /// range, with log_scale_factor = log(pyramid scale factor)), clamped to [0, num_levels).
  int predictLevel(double dist, double log_scale_factor, int num_levels) const {
    const int l = static_cast<int>(std::ceil(std::log(max_distance / dist) / log_scale_factor));
    return std::clamp(l, 0, num_levels - 1);
  }
};

/// Keyframes and points by id.
/// Thread-safety: every method requires the caller to hold the lock returned by lock()
/// (one mutex owned by this map; Tracker and LocalMapper share it).
class Map {
 public:
  Map() = default;
  Map(const Map&) = delete;
  Map& operator=(const Map&) = delete;

  /// Locks the map for a group of calls.
  std::unique_lock<std::mutex> lock() const { return std::unique_lock<std::mutex>(mutex_); }

  /// Adds a keyframe (its id is assigned here) and returns the id. Observations in
  /// kf.points are not registered; call addObservation.
  KeyFrameId addKeyFrame(KeyFrame kf);
  /// Adds a point (id assigned) and returns the id.
  PointId addPoint(MapPoint p);
  KeyFrame* keyFrame(KeyFrameId id);
  const KeyFrame* keyFrame(KeyFrameId id) const;
  MapPoint* point(PointId id);
  const MapPoint* point(PointId id) const;

  /// Records that keypoint `idx` of keyframe `kf` observes point `p`.
  void addObservation(PointId p, KeyFrameId kf, int idx);
  /// Removes that observation; erases the point when no observation remains.
  void eraseObservation(PointId p, KeyFrameId kf);
  /// Removes a point and every observation of it.
  void erasePoint(PointId p);
  /// Removes a keyframe; remembers its pose relative to its parent for trajectories.
  void eraseKeyFrame(KeyFrameId id);
  /// Replaces point `old_p` by `new_p` in every keyframe observing it (fusion).
  void replacePoint(PointId old_p, PointId new_p);

  /// Recomputes covisibility weights of `id` and its neighbours; sets the parent.
  void updateConnections(KeyFrameId id);
  /// Recomputes descriptor (median of observations), normal and distance range.
  void updatePointAppearance(PointId id, double scale_factor, int num_levels);

  /// Observation count with RGB-D observations counted twice (as a stereo pair would be),
  /// the measure culling and keyframe decisions use.
  int observationWeight(PointId id) const;

  /// Pose of a keyframe, also of one that was erased (through its parent chain).
  std::optional<SE3> keyFramePose(KeyFrameId id) const;

  std::vector<KeyFrameId> keyFrameIds() const;
  size_t numKeyFrames() const { return keyframes_.size(); }
  size_t numPoints() const { return points_.size(); }
  /// The first keyframe (fixed gauge), or kNoId.
  KeyFrameId originKeyFrame() const { return origin_kf_; }
  /// The origin or the first keyframe of a segment: held fixed by local BA (the gauge of
  /// its segment) and never culled.
  bool isAnchor(KeyFrameId id) const;
  /// A new segment id (1, 2, ...).
  int newSegment() { return ++last_segment_; }
  /// Distinct segments among the keyframes now in the map.
  int numSegments() const;
  const std::unordered_map<PointId, MapPoint>& points() const { return points_; }

 private:
  mutable std::mutex mutex_;
  std::unordered_map<KeyFrameId, KeyFrame> keyframes_;
  std::unordered_map<PointId, MapPoint> points_;
  struct ErasedKeyFrame {
    KeyFrameId parent;
    SE3 T_cam_parent;  ///< erased camera from parent camera
  };
  std::unordered_map<KeyFrameId, ErasedKeyFrame> erased_;
  KeyFrameId next_kf_ = 0;
  PointId next_point_ = 0;
  KeyFrameId origin_kf_ = kNoId;
  int last_segment_ = 0;
};

}  // namespace wayfinder::slam
