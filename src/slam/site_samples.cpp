#include <wayfinder/slam/site_samples.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <wayfinder/core/error.h>

namespace wayfinder::slam {

std::string SiteSampleParams::validate() const {
  if (const auto e = motion.validate(); !e.empty()) return e;
  if (min_region_height_px < 16 || min_region_pixels < 1) return "region minimums too small";
  if (!(max_region_aspect > 0)) return "max_region_aspect must be > 0";
  if (max_positives_per_frame < 0 || negatives_per_frame < 0) return "counts must be >= 0";
  if (min_negative_height_px < 32) return "min_negative_height_px must be >= 32";
  return {};
}

SiteSampleCollector::SiteSampleCollector(const SiteSampleParams& params,
                                         const PinholeCamera& camera)
    : p_(params), motion_(params.motion, camera), rng_(params.seed) {
  if (const auto e = p_.validate(); !e.empty()) throw InputError("site samples: " + e);
}

std::vector<vision::PersonSample> SiteSampleCollector::add(const cv::Mat& bgr,
                                                           const cv::Mat& depth_m, int frame) {
  if (bgr.empty() || bgr.type() != CV_8UC3) throw InputError("site samples: need a BGR image");
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  const MotionResult mr = motion_.update(grey, depth_m, moving_);
  moving_ = mr.valid ? mr.moving_mask : cv::Mat::zeros(grey.size(), CV_8U);
  std::vector<vision::PersonSample> out;
  if (!mr.valid) return out;
  const cv::Rect image(0, 0, grey.cols, grey.rows);

  // Positives: person-shaped windows over the grown moving regions.
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(moving_, labels, stats, centroids, 8, CV_32S);
  std::vector<int> order;
  for (int l = 1; l < n; ++l) {
    const int h = stats.at<int>(l, cv::CC_STAT_HEIGHT), w = stats.at<int>(l, cv::CC_STAT_WIDTH);
    if (h < p_.min_region_height_px || stats.at<int>(l, cv::CC_STAT_AREA) < p_.min_region_pixels ||
        w > p_.max_region_aspect * h)
      continue;
    order.push_back(l);
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return stats.at<int>(a, cv::CC_STAT_AREA) > stats.at<int>(b, cv::CC_STAT_AREA);
  });
  if (static_cast<int>(order.size()) > p_.max_positives_per_frame)
    order.resize(p_.max_positives_per_frame);
  for (int l : order) {
    const int x = stats.at<int>(l, cv::CC_STAT_LEFT), y = stats.at<int>(l, cv::CC_STAT_TOP);
    const int w = stats.at<int>(l, cv::CC_STAT_WIDTH), h = stats.at<int>(l, cv::CC_STAT_HEIGHT);
    const int wh = std::min(grey.rows, h * 4 / 3), ww = wh / 2;
    const int cx = x + w / 2, cy = y + h / 2;
    cv::Rect win(cx - ww / 2, cy - wh / 2, ww, wh);
    win.x = std::clamp(win.x, 0, grey.cols - ww);
    win.y = std::clamp(win.y, 0, grey.rows - wh);
    if ((win & image) != win || ww < 16) continue;
    vision::PersonSample s;
    s.hog = vision::personWindowHog(grey, win);
    s.label = 1;
    s.frame = frame;
    s.box = win;
    out.push_back(std::move(s));
  }

  // Negatives: random windows with no moving pixel (static background by the same evidence).
  cv::Mat integral;
  cv::integral(moving_ > 0, integral, CV_32S);
  const int hmin = std::min(p_.min_negative_height_px, grey.rows);
  std::uniform_int_distribution<int> hd(hmin, grey.rows);
  int made = 0;
  for (int attempt = 0; attempt < 20 * p_.negatives_per_frame && made < p_.negatives_per_frame;
       ++attempt) {
    const int wh = hd(rng_), ww = wh / 2;
    std::uniform_int_distribution<int> xd(0, grey.cols - ww), yd(0, grey.rows - wh);
    const cv::Rect win(xd(rng_), yd(rng_), ww, wh);
    const int moving = integral.at<int>(win.y + wh, win.x + ww) -
                       integral.at<int>(win.y, win.x + ww) - integral.at<int>(win.y + wh, win.x) +
                       integral.at<int>(win.y, win.x);
    if (moving > 0) continue;
    vision::PersonSample s;
    s.hog = vision::personWindowHog(grey, win);
    s.label = -1;
    s.frame = frame;
    s.box = win;
    out.push_back(std::move(s));
    ++made;
  }
  return out;
}

}  // namespace wayfinder::slam
