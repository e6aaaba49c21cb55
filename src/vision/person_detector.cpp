#include <wayfinder/vision/person_detector.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <wayfinder/core/error.h>

namespace wayfinder::vision {

std::string PersonMaskParams::validate() const {
  if (!(min_depth_m >= 0 && max_depth_m > min_depth_m))
    return "need 0 <= min_depth_m < max_depth_m";
  if (!(depth_tolerance_m > 0)) return "depth_tolerance_m must be > 0";
  if (!(core_fraction > 0 && core_fraction <= 1)) return "core_fraction must be in (0, 1]";
  if (min_mask_pixels < 1) return "min_mask_pixels must be >= 1";
  return {};
}

std::string HogPersonParams::validate() const {
  if (!(image_scale > 0 && image_scale <= 1)) return "image_scale must be in (0, 1]";
  if (win_stride_px < 1) return "win_stride_px must be >= 1";
  if (padding_px < 0) return "padding_px must be >= 0";
  if (!(pyramid_scale > 1)) return "pyramid_scale must be > 1";
  if (group_threshold < 0) return "group_threshold must be >= 0";
  if (!svm.empty() && svm.size() != 3781)
    return "svm must hold 3781 values (3780 HOG weights + bias), not " + std::to_string(svm.size());
  return mask.validate();
}

void refinePersonMask(const cv::Mat& depth_m, const PinholeCamera& camera,
                      const PersonMaskParams& p, PersonDetection* det) {
  WF_ASSERT(det != nullptr, "null detection");
  det->has_depth = false;
  det->mask.release();
  det->mask_pixels = 0;
  if (depth_m.empty()) return;
  WF_ASSERT(depth_m.type() == CV_32FC1, "depth must be CV_32FC1 metres");
  const cv::Rect box = det->box & cv::Rect(0, 0, depth_m.cols, depth_m.rows);
  if (box.area() <= 0) return;
  det->box = box;
  const cv::Mat roi = depth_m(box);

  // Person depth: median of the valid readings in the box core (upper-centre: the torso).
  const int cw = std::max(1, static_cast<int>(box.width * p.core_fraction));
  const int ch = std::max(1, static_cast<int>(box.height * p.core_fraction));
  const cv::Rect core((box.width - cw) / 2, (box.height - ch) / 3, cw, ch);
  std::vector<float> vals;
  vals.reserve(static_cast<size_t>(core.area()));
  for (int r = core.y; r < core.y + core.height; ++r) {
    const float* row = roi.ptr<float>(r);
    for (int c = core.x; c < core.x + core.width; ++c)
      if (row[c] > p.min_depth_m && row[c] < p.max_depth_m) vals.push_back(row[c]);
  }
  if (static_cast<int>(vals.size()) < p.min_mask_pixels / 4 + 1) return;
  // The nearest large mode, not the plain median: the background shows through the core
  // between arms; take the median of the nearer half when the spread is large.
  // The quartiles and the median by selection (a box core holds up to ~10^4 readings).
  const auto q1 = vals.begin() + vals.size() / 4, q2 = vals.begin() + vals.size() / 2,
             q3 = vals.begin() + vals.size() * 3 / 4;
  std::nth_element(vals.begin(), q2, vals.end());
  std::nth_element(vals.begin(), q1, q2);
  std::nth_element(q2, q3, vals.end());
  double person_depth = *q2;
  if (*q3 - *q1 > 2 * p.depth_tolerance_m) person_depth = *q1;

  cv::Mat band(roi.size(), CV_8U);
  for (int r = 0; r < roi.rows; ++r) {
    const float* d = roi.ptr<float>(r);
    uint8_t* b = band.ptr<uint8_t>(r);
    for (int c = 0; c < roi.cols; ++c)
      b[c] =
          (d[c] > p.min_depth_m && std::abs(d[c] - person_depth) < p.depth_tolerance_m) ? 255 : 0;
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(band, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_overlap = 0;
  for (int l = 1; l < n; ++l) {
    int overlap = 0;
    for (int r = core.y; r < core.y + core.height; ++r) {
      const int* lr = labels.ptr<int>(r);
      for (int c = core.x; c < core.x + core.width; ++c) overlap += (lr[c] == l);
    }
    if (overlap > best_overlap) best_overlap = overlap, best = l;
  }
  if (best < 0 || stats.at<int>(best, cv::CC_STAT_AREA) < p.min_mask_pixels) return;

  det->mask = (labels == best);
  std::vector<float> mask_depths;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int r = 0; r < roi.rows; ++r) {
    const uint8_t* m = det->mask.ptr<uint8_t>(r);
    const float* d = roi.ptr<float>(r);
    for (int c = 0; c < roi.cols; ++c) {
      if (!m[c]) continue;
      mask_depths.push_back(d[c]);
      sum += camera.unproject(Eigen::Vector2d(box.x + c, box.y + r), d[c]);
    }
  }
  det->mask_pixels = static_cast<int>(mask_depths.size());
  std::nth_element(mask_depths.begin(), mask_depths.begin() + mask_depths.size() / 2,
                   mask_depths.end());
  det->depth_m = mask_depths[mask_depths.size() / 2];
  det->p_cam = sum / det->mask_pixels;
  det->has_depth = true;
}

struct HogPersonDetector::Impl {
  cv::HOGDescriptor hog;
};

HogPersonDetector::HogPersonDetector(const HogPersonParams& params)
    : params_(params), impl_(std::make_unique<Impl>()) {
  if (auto err = params.validate(); !err.empty()) throw InputError("HogPersonParams: " + err);
  impl_->hog.setSVMDetector(params.svm.empty() ? cv::HOGDescriptor::getDefaultPeopleDetector()
                                               : params.svm);
}

HogPersonDetector::~HogPersonDetector() = default;

std::vector<PersonDetection> HogPersonDetector::detect(const cv::Mat& bgr, const cv::Mat& depth_m,
                                                       const PinholeCamera& camera) {
  WF_ASSERT(!bgr.empty() && bgr.type() == CV_8UC3, "detect needs a CV_8UC3 image");
  cv::Mat gray, small;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const double s = params_.image_scale;
  if (s < 1.0)
    cv::resize(gray, small, cv::Size(), s, s, cv::INTER_AREA);
  else
    small = gray;
  std::vector<cv::Rect> boxes;
  std::vector<double> weights;
  const cv::Size stride(params_.win_stride_px, params_.win_stride_px);
  const cv::Size pad(params_.padding_px, params_.padding_px);
  impl_->hog.detectMultiScale(small, boxes, weights, params_.hit_threshold, stride, pad,
                              params_.pyramid_scale, params_.group_threshold);
  std::vector<PersonDetection> out;
  const cv::Rect image(0, 0, bgr.cols, bgr.rows);
  for (size_t i = 0; i < boxes.size(); ++i) {
    const double w = i < weights.size() ? weights[i] : 0.0;
    if (w < params_.min_score) continue;
    PersonDetection det;
    const cv::Rect& b = boxes[i];
    det.box =
        cv::Rect(cvRound(b.x / s), cvRound(b.y / s), cvRound(b.width / s), cvRound(b.height / s)) &
        image;
    if (det.box.area() <= 0) continue;
    det.score = w;
    refinePersonMask(depth_m, camera, params_.mask, &det);
    out.push_back(std::move(det));
  }
  std::sort(out.begin(), out.end(),
            [](const PersonDetection& a, const PersonDetection& b) { return a.score > b.score; });
  return out;
}

std::unique_ptr<PersonDetector> makePersonDetector(const std::string& name,
                                                   const HogPersonParams& hog) {
  if (name == "hog") return std::make_unique<HogPersonDetector>(hog);
  throw InputError("unknown person detector '" + name + "' (known: hog)");
}

}  // namespace wayfinder::vision
