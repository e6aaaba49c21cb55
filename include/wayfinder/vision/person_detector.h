#pragma once
/// @file People in colour images, refined to person-shaped masks with depth.
/// PersonDetector is the small swappable interface (HOG now, a DNN later); the crowd
/// (dynamic-rejection) and obstacle layers both consume PersonDetection.

#include <Eigen/Core>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>

namespace wayfinder::vision {

/// One detected person. Pixel coordinates of the full image.
struct PersonDetection {
  cv::Rect box;          ///< detector box, pixels (clipped to the image)
  double score = 0.0;    ///< detector confidence (HOG: SVM margin), higher is surer
  cv::Mat mask;          ///< CV_8U, box-sized, 255 on the person; empty without depth
  int mask_pixels = 0;   ///< non-zero pixels of mask
  double depth_m = 0.0;  ///< median depth of the mask (or of the box centre), m; 0 if unknown
  Eigen::Vector3d p_cam = Eigen::Vector3d::Zero();  ///< mask centroid, camera frame, m
  bool has_depth = false;                           ///< depth_m / p_cam / mask are valid
};

/// How a box is refined to the connected region at the person's depth.
struct PersonMaskParams {
  double min_depth_m = 0.3;         ///< depth readings below this are ignored, m
  double max_depth_m = 8.0;         ///< depth readings above this are ignored, m
  double depth_tolerance_m = 0.35;  ///< |depth - person depth| for a pixel to belong, m
  double core_fraction = 0.5;       ///< central part of the box (width and height) that seeds it
  int min_mask_pixels = 50;         ///< fewer pixels than this: no depth for the detection
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Parameters of OpenCV's HOG people detector (Dalal-Triggs 64x128 window).
struct HogPersonParams {
  double image_scale = 1.0;      ///< image resized by this before detection (speed), (0, 1]
  double hit_threshold = 0.0;    ///< SVM margin a window must exceed
  int win_stride_px = 8;         ///< window stride in the resized image, pixels
  int padding_px = 16;           ///< padding around the image, pixels
  double pyramid_scale = 1.05;   ///< scale step between pyramid levels (> 1)
  double group_threshold = 1.0;  ///< grouping of overlapping windows (OpenCV's finalThreshold)
  double min_score = 0.0;        ///< detections below this weight are dropped
  PersonMaskParams mask;         ///< depth refinement
  /// Linear HOG SVM, 3780 weights + bias (e.g. adapted to the site, person_adaptation.h);
  /// empty = OpenCV's default people detector.
  std::vector<float> svm;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Finds people in a colour image. Implementations are not thread-safe (one per thread).
class PersonDetector {
 public:
  virtual ~PersonDetector() = default;
  /// @param bgr      CV_8UC3 colour image
  /// @param depth_m  CV_32FC1 depth in metres registered to bgr (0 = none), or empty
  /// @param camera   intrinsics of bgr (for p_cam)
  virtual std::vector<PersonDetection> detect(const cv::Mat& bgr, const cv::Mat& depth_m,
                                              const PinholeCamera& camera) = 0;
  /// Short name, as given to makePersonDetector.
  virtual std::string name() const = 0;
};

/// OpenCV HOGDescriptor with its default people SVM, boxes refined by depth.
class HogPersonDetector : public PersonDetector {
 public:
  /// Throws InputError if params are invalid.
  explicit HogPersonDetector(const HogPersonParams& params = {});
  ~HogPersonDetector() override;
  std::vector<PersonDetection> detect(const cv::Mat& bgr, const cv::Mat& depth_m,
                                      const PinholeCamera& camera) override;
  std::string name() const override { return params_.svm.empty() ? "hog" : "hog-adapted"; }

 private:
  struct Impl;
  HogPersonParams params_;
  std::unique_ptr<Impl> impl_;
};

/// A detector by name ("hog"). Throws InputError for an unknown name.
std::unique_ptr<PersonDetector> makePersonDetector(const std::string& name,
                                                   const HogPersonParams& hog = {});

/// Refines a detection box to the connected region at the person's depth: the depth of the
/// box core (median), pixels within tolerance of it, the connected component that overlaps
/// the core most. Fills mask, mask_pixels, depth_m, p_cam, has_depth of `det`.
/// Leaves has_depth false if the box has too few depth readings.
void refinePersonMask(const cv::Mat& depth_m, const PinholeCamera& camera,
                      const PersonMaskParams& params, PersonDetection* det);

}  // namespace wayfinder::vision
