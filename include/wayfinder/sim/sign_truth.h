#pragma once
/// @file Ground truth for door-sign reading: which sign plates of a scene a rendered camera
/// sees, how far, how obliquely and how large (the OCR bench and the trials' per-frame
/// sign figures).

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/sim/scene.h>

namespace wayfinder::sim {

/// One sign plate seen in one frame.
struct SignInView {
  std::string text;                    ///< printed text
  int index = -1;                      ///< index in Scene::signs()
  double range_m = 0;                  ///< camera centre to plate centre, m
  double angle_deg = 0;                ///< between the plate's normal and the way to the camera
  double width_px = 0, height_px = 0;  ///< projected plate size (mean of opposite edges), px
  std::vector<cv::Point2f> corners;    ///< plate corners (tl, tr, br, bl), px; may lie outside
  cv::Rect box;                        ///< bounding box of the corners within the image, px
};

/// The plates whose text (the middle 85 % of the width and 60 % of the height) projects
/// inside the image (with `border_px`; the outline may be cut by the border), that face
/// the camera, lie within `max_range_m` and are not hidden: at least 8 of 9 points on
/// the text have a rendered depth (`depth`, CV_32F camera z, exact buffer) within 5 cm of
/// the plate's. Ordered as in the scene.
std::vector<SignInView> signsInView(const Scene& scene, const SE3& T_world_cam,
                                    const PinholeCamera& camera, const cv::Mat& depth,
                                    double max_range_m = 6.0, double border_px = 1.0);

}  // namespace wayfinder::sim
