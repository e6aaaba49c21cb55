#pragma once
/// @file RGB-D sensor realism, each part switchable and seeded: depth noise growing with the
/// square of range, disparity quantization, missing depth at edges, on dark or glossy
/// surfaces and past the range limit; image noise, per-run exposure, motion blur.

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <wayfinder/core/camera.h>
#include <wayfinder/sim/raster.h>

namespace wayfinder::sim {

/// Depth sensor model (Kinect-like structured light).
struct DepthNoiseParams {
  bool enabled = true;               ///< false: exact depth (still 1/5000 m steps)
  double sigma_at_1m = 0.0015;       ///< noise std at 1 m, m; std = sigma_at_1m * z^2
  bool quantize = true;              ///< quantize in disparity
  double baseline_m = 0.075;         ///< projector-camera baseline, m
  double disparity_step_px = 0.125;  ///< disparity resolution, px
  bool edge_dropout = true;          ///< drop pixels at depth discontinuities
  double edge_jump = 0.06;           ///< relative depth jump that counts as an edge (6 %)
  bool dark_dropout = true;          ///< drop on very dark surfaces
  int dark_threshold = 18;           ///< grey level below which depth may be lost
  double dark_drop_prob = 0.8;       ///< probability of loss on a dark pixel
  bool glossy_dropout = true;        ///< drop patches on glossy surfaces
  double glossy_drop_prob = 0.25;    ///< share of 8x8 blocks lost on glossy surfaces
  double min_range_m = 0.4;          ///< closer than this: no reading, m
  double max_range_m = 5.0;          ///< readings fade out around this range, m
  double range_fade_m = 0.5;         ///< width of the fade, m
  double depth_scale = 5000.0;       ///< PNG value per metre
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Colour camera model.
struct ImageNoiseParams {
  bool enabled = true;             ///< false: the rendered colour unchanged
  double sigma = 2.5;              ///< additive noise std, grey levels
  bool exposure = true;            ///< per-run gain (and a slow drift within the run)
  double exposure_range = 0.2;     ///< per-run gain in [1 - r, 1 + r]
  double exposure_gain = 0.0;      ///< fixed per-run gain instead (0: random in the range)
  bool motion_blur = true;         ///< blur along the image motion
  double exposure_time_s = 0.012;  ///< shutter time for the blur, s
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Applies the models to rendered frames. Deterministic in (seed, frame index); const and
/// thread-safe.
class SensorModel {
 public:
  SensorModel(const PinholeCamera& camera, const DepthNoiseParams& depth,
              const ImageNoiseParams& image, uint64_t seed);
  /// 16-bit depth PNG image (value = metres * depth_scale, 0 = no reading).
  cv::Mat depthImage(const FrameBuffers& fb, int64_t frame) const;
  /// 8-bit colour after blur, exposure and noise. `pixel_motion` is the image motion during
  /// the frame at the centre, px/s (x, y).
  cv::Mat colorImage(const FrameBuffers& fb, int64_t frame, double t_s,
                     const Eigen::Vector2d& pixel_motion) const;
  /// Per-run exposure gain.
  double gain() const { return gain_; }

 private:
  PinholeCamera cam_;
  DepthNoiseParams dp_;
  ImageNoiseParams ip_;
  uint64_t seed_;
  double gain_ = 1.0;
  std::vector<float> gauss_;  // standard normal table
  static constexpr int kNoiseMargin = 64;
  cv::Mat noise_;  // CV_8S colour noise field, (H + margin) x 3 (W + margin)
};

/// SplitMix64 step: a fast, seedable generator for per-pixel noise.
inline uint64_t splitmix64(uint64_t& s) {
  uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace wayfinder::sim
