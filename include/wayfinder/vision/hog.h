#pragma once
/// @file HOG global descriptor of a whole (small) image: gradient-orientation histograms
/// over square cells, each cell normalized by the energy of its 3x3 cell neighbourhood.
/// Compared by sum of absolute differences (the view-based navigation seed).

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace wayfinder::vision {

/// Parameters of computeHog().
struct HogParams {
  int cell_size = 8;      ///< cell side, pixels (of the image given to computeHog)
  int bins = 9;           ///< orientation bins over 0..180 degrees (unsigned gradients)
  float clip = 0.2f;      ///< clip of normalized bin values (Dalal-Triggs L2-Hys), > 0
  float epsilon = 0.01f;  ///< normalization floor per pixel, gradient units (grey 0..1)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// HOG cells of one image, row-major over cells, bins innermost. Plain value type.
struct HogDescriptor {
  int rows = 0;               ///< cell rows
  int cols = 0;               ///< cell columns
  int bins = 0;               ///< bins per cell
  std::vector<float> values;  ///< rows * cols * bins values, each in [0, clip]
  size_t size() const { return values.size(); }
};

/// HOG of a grey (CV_8UC1) or BGR (CV_8UC3) image; pixels past the last whole cell are
/// ignored. Throws InputError if the image holds no whole cell or params are invalid.
/// Thread-safe (pure function).
HogDescriptor computeHog(const cv::Mat& image, const HogParams& params = {});

/// Per-pixel orientation votes of an image (two bins with their weights), so that HOG of
/// many windows of one image (the heading scan) costs one gradient pass. Plain value type.
struct HogGradients {
  int width = 0, height = 0, bins = 0;  ///< image size, px; orientation bins
  std::vector<uint8_t> b0, b1;          ///< the two nearest bins of each pixel
  std::vector<float> w0, w1;            ///< their magnitude-weighted votes
};
/// Gradients of a grey or BGR image (central differences, borders replicated). Throws
/// InputError on an empty image or bad params. Thread-safe.
HogGradients computeHogGradients(const cv::Mat& image, const HogParams& params = {});
/// HOG of the window [x0, x0 + width) x [y0, y0 + height) of precomputed gradients; the
/// window must lie inside the image. Throws InputError if it holds no whole cell.
HogDescriptor hogWindow(const HogGradients& gradients, int x0, int y0, int width, int height,
                        const HogParams& params = {});

/// HOG from cell histograms (rows * cols * bins votes, row-major, bins innermost): each cell
/// normalized by the energy of its 3x3-cell neighbourhood and clipped (hogWindow's last step;
/// for callers that gather votes themselves). Throws InputError if params are invalid.
HogDescriptor normalizeHogCells(std::vector<float> hist, int rows, int cols,
                                const HogParams& params = {});

/// Mean absolute difference of two equally long vectors (0 for empty ones).
float meanAbsDiff(const float* a, const float* b, size_t n);

/// HOG values (in [0, clip]) quantized to bytes, round(v / clip * 255), for fast comparison
/// of many descriptors (sumAbsDiffU8; one step is clip / 255).
std::vector<uint8_t> quantizeHog(const float* values, size_t n, float clip);
/// Sum of absolute differences of two equally long byte vectors (SSE2 psadbw: 16 per step).
uint32_t sumAbsDiffU8(const uint8_t* a, const uint8_t* b, size_t n);

}  // namespace wayfinder::vision
