#pragma once
/// @file Building map files from SLAM: runs slam::SlamSystem over a TUM-format recording and
/// converts its map (keyframes, points, covisibility) plus the place index (our vocabulary)
/// into MapData. Used by `wayfinder map --dataset D --out M.wfmap`.

#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/map/map_file.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/place/bow_loop_detector.h>
#include <wayfinder/place/vocabulary.h>
#include <wayfinder/slam/frame.h>
#include <wayfinder/slam/loop_closer.h>
#include <wayfinder/slam/map.h>
#include <wayfinder/slam/slam_params.h>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace wayfinder::map {

/// Parameters of buildMapFromDataset.
struct MapBuildParams {
  slam::SlamParams slam;      ///< tracking and mapping (threaded = false: deterministic)
  int thumbnail_width = 160;  ///< keyframe thumbnail width, px (0: no thumbnails)
  int64_t max_frames = -1;    ///< stop after this many frames (< 0: all)
  bool progress = true;       ///< progress line on a terminal
  bool loop_closing = true;   ///< close loops (needs a vocabulary; slam.loop tunes it)
  place::BowLoopDetectorParams loop_detector;   ///< candidates for loop closing
  std::shared_ptr<slam::FeatureFilter> filter;  ///< dynamic-feature filter (may be null)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// What the build did.
struct MapBuildReport {
  int frames = 0, frames_tracked = 0;
  double wall_s = 0;
  io::Trajectory trajectory;  ///< every frame's final pose (T_world_cam, map frame)
  slam::LoopStats loops;      ///< loop closing (empty when off)
};

/// Converts a SLAM map. The caller must hold map.lock(). Keyframe thumbnails are looked up
/// by the keyframe's input frame index in `thumbnails` (may be empty). With a vocabulary,
/// fills MapData::vocabulary and one place per keyframe.
MapData mapDataFromSlam(const slam::Map& map, const PinholeCamera& camera,
                        const place::Vocabulary* vocabulary,
                        const std::map<int64_t, std::vector<uint8_t>>& thumbnails = {});

/// Runs SLAM over `dataset` and converts the final map. Throws InputError / IoError.
MapData buildMapFromDataset(const io::TumDataset& dataset, const place::Vocabulary* vocabulary,
                            const MapBuildParams& params, MapBuildReport* report = nullptr);

}  // namespace wayfinder::map
