#pragma once
/// @file The map file (`.wfmap`): one SQLite database per map holding a schema version,
/// metadata, cameras, keyframes (pose, keypoints, descriptors, depths, JPEG thumbnail),
/// map points with their observations, covisibility, the place index (vocabulary and one
/// bag-of-words vector per keyframe) and the floor plan (JSON). Format: docs/map_file.md.
/// MapData is the file's own plain data model; the SLAM map converts to and from it.

#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/core/time.h>
#include <wayfinder/place/bow.h>
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

namespace wayfinder::map {

/// Schema version written by this build. Version 1 (no map segments) is still read, its
/// keyframes all in segment 0; other versions are refused.
constexpr int kMapSchemaVersion = 2;
constexpr int kOldestReadableMapSchemaVersion = 1;

/// A keyframe as stored. Index i of keypoints, descriptors rows, depths and point_ids all
/// refer to the same feature.
struct MapKeyframe {
  int64_t id = 0;                       ///< unique, >= 0
  TimeNs t_ns = 0;                      ///< image time
  int camera_id = 0;                    ///< index into MapData::cameras
  SE3 T_world_cam;                      ///< camera to world
  int64_t parent = -1;                  ///< spanning-tree parent keyframe, -1: none
  int segment = 0;                      ///< SLAM map segment (slam/map.h: re-initializations), >= 0
  bool segment_start = false;           ///< the first keyframe of a re-initialized segment
  std::vector<cv::KeyPoint> keypoints;  ///< distorted level-0 pixels (x, y, size, angle,
                                        ///< response, octave are stored; class_id is not)
  cv::Mat descriptors;                  ///< CV_8U, keypoints.size() x 32
  std::vector<float> depths;            ///< per keypoint, m; <= 0: none (empty: no depth)
  std::vector<int64_t> point_ids;       ///< per keypoint, observed MapPointData id or -1;
                                        ///< filled on load from the observations
  std::vector<uint8_t> thumbnail_jpeg;  ///< small JPEG of the image, may be empty
};

/// A 3D point and the keyframe features that observe it.
struct MapPointData {
  int64_t id = 0;                                     ///< unique, >= 0
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();  ///< position, world frame, m
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< mean viewing direction, world
  double min_distance = 0;                            ///< scale-invariance range, m
  double max_distance = 0;
  cv::Mat descriptor;                   ///< 1 x 32 CV_8U representative
  std::map<int64_t, int> observations;  ///< keyframe id -> keypoint index
};

/// Undirected covisibility edge (kf_a < kf_b).
struct CovisibilityEdge {
  int64_t kf_a = 0, kf_b = 0;
  int weight = 0;  ///< shared map points
};

/// One place of the place index: a keyframe's bag of words over MapData::vocabulary.
struct PlaceEntry {
  int64_t keyframe_id = 0;
  place::BowVector bow;
};

/// Everything a map file holds. Plain value type.
struct MapData {
  std::map<std::string, std::string> meta;  ///< free-form: name, dataset, created_utc, ...
  std::vector<PinholeCamera> cameras;       ///< keyframes refer to these by index
  std::vector<MapKeyframe> keyframes;       ///< saved in ascending id order
  std::vector<MapPointData> points;         ///< saved in ascending id order
  std::vector<CovisibilityEdge> covisibility;
  std::vector<uint8_t> vocabulary;  ///< place::Vocabulary::serialize(), may be empty
  std::vector<PlaceEntry> places;
  std::string floorplan_json;  ///< the floor plan document, may be empty

  /// Empty when consistent; otherwise the first problem (duplicate ids, references to
  /// missing keyframes, cameras or keypoints, size mismatches).
  std::string validate() const;
};

/// Options of saveMap.
struct MapSaveParams {
  int64_t max_pages = 0;  ///< SQLite page limit (4 KiB pages), 0: none; tests use it to
                          ///< simulate a full disk
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Writes `map` to `path` atomically: a temporary file `<path>.tmp-<pid>` in the same
/// directory is written, fsync'ed and renamed over `path`, so a crash or a full disk never
/// damages an existing map. Throws InputError if map.validate() fails, IoError on write
/// failure (the temporary is removed and `path` is untouched).
void saveMap(const std::string& path, const MapData& map, const MapSaveParams& params = {});

/// Reads a whole map. Throws IoError if the file is missing or unreadable, InputError if it
/// is not a map, damaged, truncated, of another schema version, or inconsistent.
MapData loadMap(const std::string& path);

/// What `wayfinder map info` prints, read without loading descriptors.
struct MapSummary {
  int schema_version = 0;  ///< of the file (1 or 2)
  int64_t segments = 0;    ///< distinct map segments among the keyframes
  int64_t file_bytes = 0;
  std::map<std::string, std::string> meta;
  int64_t cameras = 0, keyframes = 0, keypoints = 0, points = 0, observations = 0;
  int64_t covisibility_edges = 0, places = 0;
  int64_t vocabulary_bytes = 0;
  int64_t vocabulary_words = 0;  ///< from the vocabulary header, 0 if absent
  int64_t floorplan_bytes = 0;
  double route_length_m = 0;  ///< sum of distances between consecutive keyframes (by id)
  double duration_s = 0;      ///< last minus first keyframe time
  Eigen::Vector3d min_corner = Eigen::Vector3d::Zero();  ///< keyframe centres' bounding box
  Eigen::Vector3d max_corner = Eigen::Vector3d::Zero();
  /// Multi-line human-readable text.
  std::string toText() const;
};

/// Opens and checks a map (same errors as loadMap) and summarizes it.
MapSummary readMapSummary(const std::string& path);

/// Canonical text dump of every table, rows ordered by key, reals with 17 digits, blobs as
/// length + FNV-1a hash: equal dumps mean equal content. Same errors as loadMap.
std::string dumpMapTables(const std::string& path);

/// JPEG of `image` resized to `width` pixels wide (aspect kept), quality 0..100.
std::vector<uint8_t> makeThumbnail(const cv::Mat& image, int width = 160, int quality = 75);

}  // namespace wayfinder::map
