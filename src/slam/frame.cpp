#include <wayfinder/slam/frame.h>

#include <algorithm>
#include <cmath>

namespace wayfinder::slam {

int Frame::numInliers() const {
  int n = 0;
  for (size_t i = 0; i < points.size(); ++i)
    if (points[i] != kNoId && !outlier[i]) ++n;
  return n;
}

bool Frame::occludedByDynamic(double u, double v, double z, double margin_m) const {
  if (dynamic_mask.empty()) return false;
  const int x = static_cast<int>(u), y = static_cast<int>(v);
  if (x < 0 || y < 0 || x >= dynamic_mask.cols || y >= dynamic_mask.rows ||
      !dynamic_mask.at<uint8_t>(y, x))
    return false;
  if (margin_m < 0 || depth_m.size() != dynamic_mask.size() || depth_m.type() != CV_32FC1)
    return true;
  // The window reaches past the mask's dilation onto the moving surface itself.
  const float nearer = static_cast<float>(z - std::max(margin_m, 0.05 * z));
  for (int yy = std::max(0, y - 4); yy <= std::min(depth_m.rows - 1, y + 4); yy += 2) {
    const float* d = depth_m.ptr<float>(yy);
    const uint8_t* m = dynamic_mask.ptr<uint8_t>(yy);
    for (int xx = std::max(0, x - 4); xx <= std::min(depth_m.cols - 1, x + 4); xx += 2)
      if (m[xx] && d[xx] > 0 && d[xx] < nearer) return true;  // NaN compares false
  }
  return false;
}

void Frame::resetMatches() {
  points.assign(features.size(), kNoId);
  outlier.assign(features.size(), 0);
}

void MaskFeatureFilter::flagDynamic(const FrameInput& input, vision::Features* f) {
  const cv::Mat& m = input.dynamic_mask;
  if (m.empty()) return;
  for (size_t i = 0; i < f->size(); ++i) {
    const int x = std::clamp(static_cast<int>(std::lround(f->keypoints[i].pt.x)), 0, m.cols - 1);
    const int y = std::clamp(static_cast<int>(std::lround(f->keypoints[i].pt.y)), 0, m.rows - 1);
    if (m.at<uint8_t>(y, x) != 0) f->dynamic[i] = 1;
  }
}

}  // namespace wayfinder::slam
