#include <wayfinder/sim/sign_truth.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

namespace wayfinder::sim {

std::vector<SignInView> signsInView(const Scene& scene, const SE3& T_world_cam,
                                    const PinholeCamera& camera, const cv::Mat& depth,
                                    double max_range_m, double border_px) {
  std::vector<SignInView> out;
  const SE3 T_cam_world = T_world_cam.inverse();
  const Eigen::Vector3d eye = T_world_cam.translation();
  const auto& signs = scene.signs();
  for (size_t i = 0; i < signs.size(); ++i) {
    const SignPlacement& s = signs[i];
    const Eigen::Vector3d to_cam = eye - s.centre;
    const double range = to_cam.norm();
    if (range > max_range_m || range < 1e-3 || to_cam.dot(s.facing) <= 0) continue;
    // Plate axes as the scene lays them out: the right of a viewer facing the plate, and up.
    const Eigen::Vector3d right(-s.facing.y(), s.facing.x(), 0), up(0, 0, 1);
    auto at = [&](double u, double v) {  // u, v in [-1, 1]: left..right, bottom..top
      return s.centre + 0.5 * s.width_m * u * right + 0.5 * s.height_m * v * up;
    };
    const Eigen::Vector3d world_corners[4] = {at(-1, 1), at(1, 1), at(1, -1), at(-1, -1)};
    SignInView v;
    bool inside = true;
    for (const auto& w : world_corners) {
      const auto px = camera.project(T_cam_world * w);
      if (!px) {
        inside = false;
        break;
      }
      v.corners.emplace_back(static_cast<float>(px->x()), static_cast<float>(px->y()));
    }
    // The printed text (the middle 85 % of the width, 60 % of the height) must be in the
    // image; the plate's outline may be cut by the image border.
    for (double u : {-0.85, 0.85})
      for (double w : {-0.6, 0.6}) {
        const auto px = camera.project(T_cam_world * at(u, w));
        inside = inside && px && camera.inImage(*px, border_px);
      }
    if (!inside) continue;
    int visible = 0;
    for (double u : {-0.7, 0.0, 0.7})
      for (double w : {-0.5, 0.0, 0.5}) {
        const Eigen::Vector3d pc = T_cam_world * at(u, w);
        const auto px = camera.project(pc);
        if (!px) continue;
        const int x = static_cast<int>(std::lround(px->x())),
                  y = static_cast<int>(std::lround(px->y()));
        if (x < 0 || y < 0 || x >= depth.cols || y >= depth.rows) continue;
        const float d = depth.at<float>(y, x);
        visible += d > 0 && std::abs(d - pc.z()) < 0.05;
      }
    if (visible < 8) continue;
    auto dist = [](const cv::Point2f& a, const cv::Point2f& b) {
      return std::hypot(a.x - b.x, a.y - b.y);
    };
    v.text = s.text;
    v.index = static_cast<int>(i);
    v.range_m = range;
    v.angle_deg =
        std::acos(std::clamp(to_cam.dot(s.facing) / range, -1.0, 1.0)) * 180.0 / std::numbers::pi;
    v.width_px = 0.5 * (dist(v.corners[0], v.corners[1]) + dist(v.corners[3], v.corners[2]));
    v.height_px = 0.5 * (dist(v.corners[0], v.corners[3]) + dist(v.corners[1], v.corners[2]));
    v.box = cv::boundingRect(v.corners) & cv::Rect(0, 0, camera.width, camera.height);
    out.push_back(std::move(v));
  }
  return out;
}

}  // namespace wayfinder::sim
