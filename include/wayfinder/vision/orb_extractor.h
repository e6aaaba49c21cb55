#pragma once
/// @file ORB features on an image pyramid, spread over a grid, with undistorted
/// coordinates and registered depth attached where valid.

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <opencv2/features2d.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>

namespace wayfinder::vision {

/// Parameters of OrbExtractor.
struct OrbExtractorParams {
  int num_features = 1000;     ///< features kept per frame (target)
  double scale_factor = 1.2;   ///< pyramid scale between levels (> 1)
  int num_levels = 8;          ///< pyramid levels
  int fast_threshold = 20;     ///< FAST intensity threshold, grey levels
  int fast_min_threshold = 7;  ///< threshold in cells where fast_threshold finds nothing
  int fast_cell_px = 32;       ///< size of those cells in level pixels
  int grid_cols = 16;          ///< grid columns used to spread features
  int grid_rows = 12;          ///< grid rows used to spread features
  double oversample = 2.5;     ///< candidates detected per kept feature (>= 1)
  double min_depth_m = 0.1;    ///< depth readings below this are no depth, m
  double max_depth_m = 8.0;    ///< depth readings above this are no depth, m
  double baseline_fx = 40.0;   ///< virtual stereo baseline times fx, for u_right, m*px
  /// Share of the features reserved for keypoints with a depth reading when a depth image is
  /// given (0: none). When most texture lies beyond the sensor's range, the strongest corners
  /// are all far and tracking turns monocular: translation and scale then drift (a simulated
  /// library, its bookshelves beyond 5 m, lost 0.5 m in 3 s). Cells holding depth but no
  /// corner with depth are also searched at fast_min_threshold.
  double min_depth_share = 0.3;
  /// Depth noise of the sensor: std sigma_z = depth_sigma_1m * z^2, m (0: unknown; the
  /// pose and BA residuals then weight depth like a pixel). 0.0017: Kinect-type random error
  /// 1.5 mm at 1 m (Khoshelham & Elberink 2012) plus 1/8 px disparity quantization (0.8 mm).
  double depth_sigma_1m = 0.0017;
  /// Descriptors of the unrotated patch (angle 0) instead of the intensity-centroid
  /// orientation: for cameras kept upright (route views matched across viewpoints, where the
  /// orientation estimate of a coarse patch is itself a source of mismatches). Off: ORB.
  bool upright = false;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// ORB features of one image. Plain value; index i refers to the same keypoint everywhere.
struct Features {
  std::vector<cv::KeyPoint> keypoints;  ///< as detected (distorted, level-0 pixel coordinates)
  std::vector<Eigen::Vector2d> undist;  ///< undistorted pixel coordinates
  std::vector<float> depth;             ///< metres along the optical axis; <= 0: no depth
  std::vector<float> u_right;           ///< virtual right-camera x, px; < 0: no depth
  cv::Mat descriptors;                  ///< CV_8U, one 32-byte row per keypoint
  std::vector<uint8_t> dynamic;         ///< 1 if flagged dynamic by a FeatureFilter, else 0
  size_t size() const { return keypoints.size(); }
};

/// Detects ORB keypoints over a pyramid and keeps the strongest per grid cell.
/// Thread-safety: extract() is const but keeps scratch state (the pyramid); use one
/// extractor per thread.
class OrbExtractor {
 public:
  /// Throws InputError if params are invalid.
  explicit OrbExtractor(const OrbExtractorParams& params = {});

  /// Extracts features from a grey (CV_8UC1) or BGR image. `depth_m` (CV_32FC1, metres,
  /// registered to the colour image) may be empty. `mask` (CV_8UC1, 0 = ignore) may be empty.
  Features extract(const cv::Mat& image, const cv::Mat& depth_m, const PinholeCamera& camera,
                   const cv::Mat& mask = cv::Mat()) const;

  const OrbExtractorParams& params() const { return params_; }
  /// Scale of a pyramid level relative to level 0 (scale_factor^level).
  double levelScale(int level) const { return level_scale_.at(level); }
  /// Variance factor of a level (levelScale^2), for measurement covariances.
  double levelSigma2(int level) const { return level_scale_.at(level) * level_scale_.at(level); }

 private:
  /// FAST corners of every pyramid level (level-0 coordinates, octave set), the strongest by
  /// Harris response per level in proportion to its area; builds pyramid_. `has_depth`
  /// (CV_8UC1, level 0, may be empty) marks pixels with a depth reading; those corners get
  /// at least min_depth_share of each level's budget, and `with_depth[i]` says which they are.
  std::vector<cv::KeyPoint> detectCandidates(const cv::Mat& gray, const cv::Mat& mask,
                                             const cv::Mat& has_depth,
                                             std::vector<uint8_t>* with_depth) const;
  /// Orientation (degrees) of the patch around level pixel (x, y) by intensity centroid.
  double icAngle(const cv::Mat& img, int x, int y) const;

  OrbExtractorParams params_;
  /// One single-level cv::ORB per pyramid level, for descriptors only (rotated BRIEF on the
  /// level image, which it blurs); separate objects because levels are described in parallel.
  std::vector<cv::Ptr<cv::ORB>> level_orb_;
  std::vector<double> level_scale_;
  std::vector<int> umax_;                 ///< half-width of the orientation patch per row
  mutable std::vector<cv::Mat> pyramid_;  ///< scratch: level images of the last extract()
};

/// Hamming distance between two 32-byte ORB descriptors (the popcnt instruction where the CPU
/// has it, chosen at start-up: the baseline x86-64 target has none).
int descriptorDistance(const uint8_t* a, const uint8_t* b);

}  // namespace wayfinder::vision
