#pragma once
/// @file Labelled person / background HOG windows cut from a run by the tracker's own motion
/// evidence (MotionConsistency): the semi-supervised labels that adapt the person detector to
/// the site (vision/person_adaptation.h, EER-ASSL). See docs/crowds.md.

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <random>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/slam/dynamic_filter.h>
#include <wayfinder/vision/person_adaptation.h>

namespace wayfinder::slam {

/// Parameters of SiteSampleCollector.
struct SiteSampleParams {
  MotionConsistencyParams motion;    ///< the motion evidence
  int min_region_height_px = 80;     ///< moving regions shorter than this give no positive, px
  int min_region_pixels = 1500;      ///< ... or smaller than this, px
  double max_region_aspect = 1.2;    ///< ... or wider than this times their height (groups)
  int max_positives_per_frame = 4;   ///< largest regions first
  int negatives_per_frame = 4;       ///< random windows free of motion
  int min_negative_height_px = 128;  ///< negative window heights are drawn from here ..
  uint64_t seed = 1;                 ///< negative windows
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Feeds frames in order; cuts positives around grown moving regions (person-shaped windows,
/// 1:2, the region filling the central 3/4 of the height) and negatives at random windows
/// holding no moving pixel. No labels before the motion evidence is valid. Not thread-safe.
class SiteSampleCollector {
 public:
  /// Throws InputError on invalid params or camera.
  SiteSampleCollector(const SiteSampleParams& params, const PinholeCamera& camera);
  /// One frame (BGR CV_8UC3, depth CV_32F metres); returns the samples cut from it.
  std::vector<vision::PersonSample> add(const cv::Mat& bgr, const cv::Mat& depth_m, int frame);
  /// The moving mask of the last frame (CV_8U, 255 = moving); empty before the first.
  const cv::Mat& lastMovingMask() const { return moving_; }

 private:
  SiteSampleParams p_;
  MotionConsistency motion_;
  std::mt19937_64 rng_;
  cv::Mat moving_;
};

}  // namespace wayfinder::slam
