#include <wayfinder/vision/orb_extractor.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <numeric>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <wayfinder/core/error.h>

namespace wayfinder::vision {

namespace {
constexpr int kEdge = 19;       // level-image border left free (descriptor patch + blur), px
constexpr int kHalfPatch = 15;  // radius of the orientation patch, px
}  // namespace

std::string OrbExtractorParams::validate() const {
  std::ostringstream os;
  if (num_features < 10) os << "num_features must be >= 10 (got " << num_features << "); ";
  if (!(scale_factor > 1.0 && scale_factor < 2.0))
    os << "scale_factor must be in (1, 2) (got " << scale_factor << "); ";
  if (num_levels < 1 || num_levels > 16) os << "num_levels must be in [1, 16]; ";
  if (fast_threshold < 1 || fast_threshold > 100) os << "fast_threshold must be in [1, 100]; ";
  if (fast_min_threshold < 1 || fast_min_threshold > fast_threshold)
    os << "fast_min_threshold must be in [1, fast_threshold]; ";
  if (fast_cell_px < 8) os << "fast_cell_px must be >= 8; ";
  if (grid_cols < 1 || grid_rows < 1) os << "grid_cols and grid_rows must be >= 1; ";
  if (!(oversample >= 1.0)) os << "oversample must be >= 1; ";
  if (!(min_depth_share >= 0.0 && min_depth_share <= 1.0))
    os << "min_depth_share must be in [0, 1]; ";
  if (!(min_depth_m >= 0.0 && max_depth_m > min_depth_m))
    os << "need 0 <= min_depth_m < max_depth_m; ";
  if (!(baseline_fx > 0.0)) os << "baseline_fx must be > 0; ";
  if (!(depth_sigma_1m >= 0.0)) os << "depth_sigma_1m must be >= 0; ";
  return os.str();
}

OrbExtractor::OrbExtractor(const OrbExtractorParams& params) : params_(params) {
  if (const auto err = params_.validate(); !err.empty()) throw InputError("orb extractor: " + err);
  const int candidates = static_cast<int>(std::ceil(params_.num_features * params_.oversample));
  // One single-level cv::ORB per pyramid level: descriptors only, on our level images.
  for (int l = 0; l < params_.num_levels; ++l)
    level_orb_.push_back(cv::ORB::create(candidates, 1.2f, 1, kEdge, 0, 2, cv::ORB::HARRIS_SCORE,
                                         31, params_.fast_threshold));
  level_scale_.resize(params_.num_levels);
  for (int l = 0; l < params_.num_levels; ++l) level_scale_[l] = std::pow(params_.scale_factor, l);
  // Half-widths of the circular orientation patch per row.
  umax_.resize(kHalfPatch + 1);
  for (int v = 0; v <= kHalfPatch; ++v)
    umax_[v] = static_cast<int>(std::lround(std::sqrt(kHalfPatch * kHalfPatch - v * v)));
}

namespace {

// Harris corner response over a 7x7 window of 3x3 Sobel derivatives (grey levels^4).
float harrisResponse(const cv::Mat& img, int x, int y) {
  double a = 0, b = 0, c = 0;
  for (int v = -3; v <= 3; ++v) {
    const uint8_t* up = img.ptr<uint8_t>(y + v - 1) + x;
    const uint8_t* row = img.ptr<uint8_t>(y + v) + x;
    const uint8_t* down = img.ptr<uint8_t>(y + v + 1) + x;
    for (int u = -3; u <= 3; ++u) {
      const int ix =
          2 * (row[u + 1] - row[u - 1]) + (up[u + 1] - up[u - 1]) + (down[u + 1] - down[u - 1]);
      const int iy = 2 * (down[u] - up[u]) + (down[u - 1] - up[u - 1]) + (down[u + 1] - up[u + 1]);
      a += ix * ix;
      b += iy * iy;
      c += ix * iy;
    }
  }
  return static_cast<float>(a * b - c * c - 0.04 * (a + b) * (a + b));
}
}  // namespace

double OrbExtractor::icAngle(const cv::Mat& img, int x, int y) const {
  // Intensity centroid over the circular patch of radius kHalfPatch.
  const uint8_t* centre = img.ptr<uint8_t>(y) + x;
  const int step = static_cast<int>(img.step1());
  int m01 = 0, m10 = 0;
  for (int u = -kHalfPatch; u <= kHalfPatch; ++u) m10 += u * centre[u];
  for (int v = 1; v <= kHalfPatch; ++v) {
    int v_sum = 0;
    const int d = umax_[v];
    for (int u = -d; u <= d; ++u) {
      const int plus = centre[u + v * step], minus = centre[u - v * step];
      v_sum += plus - minus;
      m10 += u * (plus + minus);
    }
    m01 += v * v_sum;
  }
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
}

// Keeps the n strongest of `kps` by response, but at least `n_depth` of those with depth
// (`depth_of(kp)`) when there are that many.
template <class DepthOf>
void keepStrongest(std::vector<cv::KeyPoint>* kps, int n, int n_depth, const DepthOf& depth_of) {
  const auto by_response = [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    return a.response > b.response;
  };
  if (static_cast<int>(kps->size()) <= n) return;
  std::nth_element(kps->begin(), kps->begin() + n, kps->end(), by_response);
  const auto in_top = std::count_if(kps->begin(), kps->begin() + n, depth_of);
  if (in_top >= n_depth || in_top == std::count_if(kps->begin(), kps->end(), depth_of)) {
    kps->resize(n);  // enough with depth among the strongest anyway
    return;
  }
  // Depth corners first, strongest first; then the rest compete for what is left.
  auto mid = std::stable_partition(kps->begin(), kps->end(), depth_of);
  const int nd = static_cast<int>(mid - kps->begin());
  std::sort(kps->begin(), mid, by_response);
  const int reserved = std::min({nd, n_depth, n});
  std::sort(kps->begin() + reserved, kps->end(), by_response);
  kps->resize(n);
}

std::vector<cv::KeyPoint> OrbExtractor::detectCandidates(const cv::Mat& gray, const cv::Mat& mask,
                                                         const cv::Mat& has_depth,
                                                         std::vector<uint8_t>* with_depth) const {
  const int levels = params_.num_levels;
  pyramid_.resize(levels);
  pyramid_[0] = gray;
  for (int l = 1; l < levels; ++l) {
    const cv::Size sz(cvRound(gray.cols / level_scale_[l]), cvRound(gray.rows / level_scale_[l]));
    if (sz.width <= 2 * kEdge || sz.height <= 2 * kEdge) {
      pyramid_[l] = cv::Mat();
      continue;
    }
    cv::resize(pyramid_[l - 1], pyramid_[l], sz, 0, 0, cv::INTER_LINEAR);
  }
  // Candidate budget per level in proportion to its area, as cv::ORB distributes it.
  const double total = std::ceil(params_.num_features * params_.oversample);
  const double factor = 1.0 / params_.scale_factor;
  double per_level = total * (1 - factor) / (1 - std::pow(factor, levels));
  const bool use_mask = !mask.empty();
  if (use_mask)
    WF_ASSERT(mask.type() == CV_8UC1 && mask.size() == gray.size(),
              "mask must be CV_8UC1 of the image size");
  const bool use_depth = !has_depth.empty() && params_.min_depth_share > 0;
  std::vector<double> level_budget(levels);
  for (int l = 0; l < levels; ++l, per_level *= factor) level_budget[l] = per_level;
  // The levels are independent: detected in parallel (on the other core when the mapper is
  // idle), each into its own list, then joined in level order, so the result is the same.
  std::vector<std::vector<cv::KeyPoint>> level_out(levels);
  std::vector<std::vector<uint8_t>> level_depth(levels);
  const auto detect_level = [&](int l) {
    const cv::Mat& img = pyramid_[l];
    if (img.empty()) return;
    std::vector<cv::KeyPoint> level_kps;
    const double s = level_scale_[l];
    // Whether level pixel (x, y) has a depth reading (level-0 pixel under it).
    const auto depth_at = [&](double x, double y) {
      if (!use_depth) return false;
      const int x0 = std::min(static_cast<int>(x * s), has_depth.cols - 1);
      const int y0 = std::min(static_cast<int>(y * s), has_depth.rows - 1);
      return has_depth.at<uint8_t>(y0, x0) != 0;
    };
    const auto kp_depth = [&](const cv::KeyPoint& kp) { return depth_at(kp.pt.x, kp.pt.y); };
    const int budget = static_cast<int>(std::lround(level_budget[l]));
    if (budget <= 0) return;
    const int depth_budget =
        use_depth ? static_cast<int>(std::ceil(params_.min_depth_share * budget)) : 0;
    const cv::Rect inner(kEdge - 3, kEdge - 3, img.cols - 2 * (kEdge - 3),
                         img.rows - 2 * (kEdge - 3));
    level_kps.clear();
    cv::FAST(img(inner), level_kps, params_.fast_threshold, true);
    if (params_.fast_min_threshold < params_.fast_threshold) {
      // Cells without a corner at the main threshold are searched again at the low one, so
      // weak texture still gets features without paying the low threshold everywhere.
      const int cell = params_.fast_cell_px;
      const int gc = (inner.width + cell - 1) / cell, gr = (inner.height + cell - 1) / cell;
      std::vector<uint8_t> occupied(static_cast<size_t>(gc) * gr, 0);
      // With depth: 1 = a corner, 2 = a corner with depth; cells with depth but no corner
      // with depth are searched again, keeping only the new corners with depth.
      std::vector<uint8_t> cell_has_depth(static_cast<size_t>(gc) * gr, 0);
      for (const auto& kp : level_kps) {
        uint8_t& o = occupied[std::min(gr - 1, static_cast<int>(kp.pt.y) / cell) * gc +
                              std::min(gc - 1, static_cast<int>(kp.pt.x) / cell)];
        o = std::max<uint8_t>(o, depth_at(kp.pt.x + inner.x, kp.pt.y + inner.y) ? 2 : 1);
      }
      // Only when the level is short of corners with depth (else nothing changes).
      const bool starved =
          use_depth && std::count_if(level_kps.begin(), level_kps.end(), [&](const auto& kp) {
                         return depth_at(kp.pt.x + inner.x, kp.pt.y + inner.y);
                       }) < 2 * depth_budget;
      if (starved)
        for (int r = 0; r < gr; ++r)
          for (int c = 0; c < gc; ++c) {
            // A coarse look (every 4th level pixel) is enough to know a cell has depth.
            for (int y = r * cell;
                 y < std::min((r + 1) * cell, inner.height) && !cell_has_depth[r * gc + c]; y += 4)
              for (int x = c * cell; x < std::min((c + 1) * cell, inner.width); x += 4)
                if (depth_at(x + inner.x, y + inner.y)) {
                  cell_has_depth[r * gc + c] = 1;
                  break;
                }
          }
      std::vector<cv::KeyPoint> cell_kps;
      for (int r = 0; r < gr; ++r) {
        for (int c = 0; c < gc; ++c) {
          const bool depth_search = cell_has_depth[r * gc + c] && occupied[r * gc + c] < 2;
          if (occupied[r * gc + c] && !depth_search) continue;
          // FAST needs 3 px around a corner: search the cell grown by 3 px, keep its inside.
          const cv::Rect own(c * cell, r * cell, std::min(cell, inner.width - c * cell),
                             std::min(cell, inner.height - r * cell));
          const cv::Rect grown =
              (own + cv::Size(6, 6) - cv::Point(3, 3)) & cv::Rect(0, 0, inner.width, inner.height);
          if (grown.width < 7 || grown.height < 7) continue;
          cell_kps.clear();
          cv::FAST(img(inner)(grown), cell_kps, params_.fast_min_threshold, true);
          for (auto& kp : cell_kps) {
            kp.pt.x += grown.x;
            kp.pt.y += grown.y;
            if (!own.contains(cv::Point(static_cast<int>(kp.pt.x), static_cast<int>(kp.pt.y))))
              continue;
            if (occupied[r * gc + c] && !depth_at(kp.pt.x + inner.x, kp.pt.y + inner.y)) continue;
            level_kps.push_back(kp);
          }
        }
      }
    }
    std::erase_if(level_kps, [&](cv::KeyPoint& kp) {
      kp.pt.x += inner.x;
      kp.pt.y += inner.y;
      const bool border = kp.pt.x < kEdge || kp.pt.y < kEdge || kp.pt.x >= img.cols - kEdge ||
                          kp.pt.y >= img.rows - kEdge;
      if (border) return true;
      if (!use_mask) return false;
      const int x0 = std::min(static_cast<int>(kp.pt.x * s), mask.cols - 1);
      const int y0 = std::min(static_cast<int>(kp.pt.y * s), mask.rows - 1);
      return mask.at<uint8_t>(y0, x0) == 0;
    });
    // Strongest by FAST score first, then ranked by Harris response (fewer edge responses).
    keepStrongest(&level_kps, 2 * budget, 2 * depth_budget, kp_depth);
    for (auto& kp : level_kps)
      kp.response = harrisResponse(img, static_cast<int>(kp.pt.x), static_cast<int>(kp.pt.y));
    keepStrongest(&level_kps, budget, depth_budget, kp_depth);
    for (auto& kp : level_kps) {
      level_depth[l].push_back(kp_depth(kp) ? 1 : 0);
      kp.pt.x = static_cast<float>(kp.pt.x * s);
      kp.pt.y = static_cast<float>(kp.pt.y * s);
      kp.octave = l;
      kp.size = static_cast<float>(31 * s);
    }
    level_out[l] = std::move(level_kps);
  };
  cv::parallel_for_(cv::Range(0, levels), [&](const cv::Range& r) {
    for (int l = r.start; l < r.end; ++l) detect_level(l);
  });
  std::vector<cv::KeyPoint> out;
  for (int l = 0; l < levels; ++l) {
    out.insert(out.end(), level_out[l].begin(), level_out[l].end());
    if (with_depth)
      with_depth->insert(with_depth->end(), level_depth[l].begin(), level_depth[l].end());
  }
  return out;
}

Features OrbExtractor::extract(const cv::Mat& image, const cv::Mat& depth_m,
                               const PinholeCamera& camera, const cv::Mat& mask) const {
  Features out;
  if (image.empty()) return out;
  cv::Mat gray;
  if (image.channels() == 3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else
    gray = image;

  const bool has_depth = !depth_m.empty();
  if (has_depth)
    WF_ASSERT(depth_m.type() == CV_32FC1 && depth_m.size() == gray.size(),
              "depth must be CV_32FC1 of the image size");
  cv::Mat depth_valid;
  if (has_depth && params_.min_depth_share > 0)
    cv::inRange(depth_m, params_.min_depth_m, params_.max_depth_m, depth_valid);  // NaN: out
  std::vector<uint8_t> with_depth;
  std::vector<cv::KeyPoint> candidates = detectCandidates(gray, mask, depth_valid, &with_depth);
  if (candidates.empty()) return out;

  // Spread: each grid cell first gets an equal quota of its strongest candidates, then the
  // remaining budget goes to the strongest leftovers anywhere.
  const int cells = params_.grid_cols * params_.grid_rows;
  const double cell_w = static_cast<double>(gray.cols) / params_.grid_cols;
  const double cell_h = static_cast<double>(gray.rows) / params_.grid_rows;
  std::vector<int> order(candidates.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return candidates[a].response > candidates[b].response; });
  const int quota = std::max(1, params_.num_features / cells);
  std::vector<int> cell_count(cells, 0);
  std::vector<uint8_t> taken(candidates.size(), 0);
  std::vector<cv::KeyPoint> kept;
  kept.reserve(params_.num_features);
  const auto cellOf = [&](const cv::KeyPoint& kp) {
    const int cx = std::clamp(static_cast<int>(kp.pt.x / cell_w), 0, params_.grid_cols - 1);
    const int cy = std::clamp(static_cast<int>(kp.pt.y / cell_h), 0, params_.grid_rows - 1);
    return cy * params_.grid_cols + cx;
  };
  const int reserve =
      depth_valid.empty() ? 0 : static_cast<int>(params_.min_depth_share * params_.num_features);
  const auto select = [&](bool reserve_depth) {
    kept.clear();
    std::fill(cell_count.begin(), cell_count.end(), 0);
    std::fill(taken.begin(), taken.end(), 0);
    // First the reserved share for keypoints with depth, spread over the grid the same way.
    for (int round = 0; reserve_depth && round < 2 && static_cast<int>(kept.size()) < reserve;
         ++round)
      for (int idx : order) {
        if (static_cast<int>(kept.size()) >= reserve) break;
        if (!with_depth[idx] || taken[idx]) continue;
        int& c = cell_count[cellOf(candidates[idx])];
        if (round == 0 && c >= quota) continue;
        ++c;
        taken[idx] = 1;
        kept.push_back(candidates[idx]);
      }
    for (int idx : order) {
      if (taken[idx]) continue;
      const auto& kp = candidates[idx];
      int& c = cell_count[cellOf(kp)];
      if (c < quota) {
        ++c;
        taken[idx] = 1;
        kept.push_back(kp);
      }
    }
    for (int idx : order) {
      if (static_cast<int>(kept.size()) >= params_.num_features) break;
      if (taken[idx]) continue;
      taken[idx] = 1;
      kept.push_back(candidates[idx]);
    }
    if (static_cast<int>(kept.size()) > params_.num_features) kept.resize(params_.num_features);
  };
  select(false);
  // The reserve only when the plain selection is short of keypoints with depth.
  if (reserve > 0) {
    int n_depth = 0;
    for (int idx = 0; idx < static_cast<int>(candidates.size()); ++idx)
      n_depth += taken[idx] && with_depth[idx];
    if (n_depth < reserve) select(true);
  }
  // Per level, in parallel: orientation by intensity centroid on the (unblurred) level image,
  // as ORB defines it, then rotated BRIEF on the same level image, which cv::ORB blurs; the
  // level images are ours, so no second pyramid is built.
  const int levels = params_.num_levels;
  std::vector<std::vector<int>> of_level(levels);
  for (int i = 0; i < static_cast<int>(kept.size()); ++i)
    of_level[std::clamp(kept[i].octave, 0, levels - 1)].push_back(i);
  std::vector<cv::Mat> level_desc(levels);
  cv::parallel_for_(cv::Range(0, levels), [&](const cv::Range& range) {
    for (int l = range.start; l < range.end; ++l) {
      if (of_level[l].empty()) continue;
      const double s = level_scale_[l];
      std::vector<cv::KeyPoint> at_level;
      at_level.reserve(of_level[l].size());
      for (int i : of_level[l]) {
        cv::KeyPoint& kp = kept[i];
        // Detected at integer level pixels: the division recovers them exactly.
        const int x = static_cast<int>(std::lround(kp.pt.x / s));
        const int y = static_cast<int>(std::lround(kp.pt.y / s));
        kp.angle = params_.upright ? 0.0f : static_cast<float>(icAngle(pyramid_[l], x, y));
        at_level.emplace_back(static_cast<float>(x), static_cast<float>(y), 31.0f, kp.angle,
                              kp.response, 0);
      }
      level_orb_[l]->compute(pyramid_[l], at_level, level_desc[l]);
      WF_ASSERT(at_level.size() == of_level[l].size() &&
                    level_desc[l].rows == static_cast<int>(at_level.size()),
                "cv::ORB dropped a keypoint inside the level border");
    }
  });
  // Level by level, in the selection's order within a level (the order cv::ORB::compute gave).
  out.descriptors.create(static_cast<int>(kept.size()), 32, CV_8U);
  out.keypoints.reserve(kept.size());
  for (int l = 0; l < levels; ++l) {
    if (of_level[l].empty()) continue;
    level_desc[l].copyTo(
        out.descriptors.rowRange(static_cast<int>(out.keypoints.size()),
                                 static_cast<int>(out.keypoints.size() + of_level[l].size())));
    for (int i : of_level[l]) out.keypoints.push_back(kept[i]);
  }
  const size_t n = out.keypoints.size();
  out.undist.resize(n);
  out.depth.assign(n, 0.0f);
  out.u_right.assign(n, -1.0f);
  out.dynamic.assign(n, 0);
  const bool distorted = !camera.distortion.isZero();
  for (size_t i = 0; i < n; ++i) {
    const cv::Point2f& p = out.keypoints[i].pt;
    // cv::ORB scales level coordinates by s, but the centre of pixel x at a level resized by
    // 1/s lies at (x + 0.5) s - 0.5 in level 0: shift by 0.5 (s - 1) to remove the bias.
    const double shift =
        0.5 * (level_scale_[std::clamp(out.keypoints[i].octave, 0, params_.num_levels - 1)] - 1.0);
    const Eigen::Vector2d px(p.x + shift, p.y + shift);
    out.undist[i] = distorted ? camera.undistortPixel(px) : px;
    if (!has_depth) continue;
    const int x = std::clamp(static_cast<int>(std::lround(p.x)), 0, depth_m.cols - 1);
    const int y = std::clamp(static_cast<int>(std::lround(p.y)), 0, depth_m.rows - 1);
    const float d = depth_m.at<float>(y, x);
    if (std::isfinite(d) && d >= params_.min_depth_m && d <= params_.max_depth_m) {
      out.depth[i] = d;
      out.u_right[i] = static_cast<float>(out.undist[i].x() - params_.baseline_fx / d);
    }
  }
  return out;
}

namespace {

// Hamming distance of two 32-byte descriptors; the popcnt instruction where the CPU has it
// (the baseline x86-64 target has none, and std::popcount then calls libgcc).
int hammingPortable(const uint8_t* a, const uint8_t* b) {
  int d = 0;
  for (int i = 0; i < 32; i += 8) {
    uint64_t x, y;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    uint64_t v = x ^ y;
    v = v - ((v >> 1) & 0x5555555555555555ull);
    v = (v & 0x3333333333333333ull) + ((v >> 2) & 0x3333333333333333ull);
    v = (v + (v >> 4)) & 0x0f0f0f0f0f0f0f0full;
    d += static_cast<int>((v * 0x0101010101010101ull) >> 56);
  }
  return d;
}
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("popcnt"))) int hammingPopcnt(const uint8_t* a, const uint8_t* b) {
  int d = 0;
  for (int i = 0; i < 32; i += 8) {
    uint64_t x, y;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    d += __builtin_popcountll(x ^ y);
  }
  return d;
}
using HammingFn = int (*)(const uint8_t*, const uint8_t*);
const HammingFn kHamming = __builtin_cpu_supports("popcnt") ? hammingPopcnt : hammingPortable;
#else
constexpr int (*kHamming)(const uint8_t*, const uint8_t*) = hammingPortable;
#endif

}  // namespace

int descriptorDistance(const uint8_t* a, const uint8_t* b) { return kHamming(a, b); }

}  // namespace wayfinder::vision
