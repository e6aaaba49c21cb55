#include <wayfinder/place/route.h>

#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/vision/orb_extractor.h>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <opencv2/imgproc.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace wayfinder::place {

std::string RouteViewParams::validate() const {
  if (!(view_fraction > 0.0 && view_fraction <= 1.0)) return "view_fraction must be in (0, 1]";
  if (desc_width < 8) return "desc_width must be >= 8 px";
  if (thumb_width < 4) return "thumb_width must be >= 4 px";
  if (patch_size < 1) return "patch_size must be >= 1 px";
  if (!(hfov_deg > 1.0 && hfov_deg < 179.0)) return "hfov_deg must be in (1, 179) degrees";
  return hog.validate();
}

std::string RouteRecordParams::validate() const {
  if (!(spacing_m > 0.0) || !std::isfinite(spacing_m)) return "spacing must be > 0 m";
  if (every_nth < 0) return "every_nth must be >= 0";
  if (features < 0) return "features must be >= 0";
  if (!(feature_scale > 0.0 && feature_scale <= 1.0)) return "feature_scale must be in (0, 1]";
  return view.validate();
}

RouteGeometry makeRouteGeometry(int width, int height, double fx, const RouteViewParams& p) {
  if (const std::string why = p.validate(); !why.empty()) throw InputError(why);
  if (width < 8 || height < 8) throw InputError("images are too small for a route view");
  RouteGeometry g;
  g.image_width = width;
  g.image_height = height;
  g.view_width = std::max(8, static_cast<int>(std::lround(p.view_fraction * width)));
  g.fx = fx > 0.0 ? fx : 0.5 * width / std::tan(0.5 * p.hfov_deg * M_PI / 180.0);
  g.fy = g.fx;
  g.cx = 0.5 * width;
  g.cy = 0.5 * height;
  const double aspect = static_cast<double>(height) / g.view_width;
  g.desc_width = p.desc_width;
  g.desc_height = std::max(1, static_cast<int>(std::lround(p.desc_width * aspect)));
  g.thumb_width = p.thumb_width;
  g.thumb_height = std::max(1, static_cast<int>(std::lround(p.thumb_width * aspect)));
  g.patch_size = p.patch_size;
  g.hog = p.hog;
  if (g.desc_height < p.hog.cell_size || g.desc_width < p.hog.cell_size) {
    throw InputError("route view " + std::to_string(g.desc_width) + "x" +
                     std::to_string(g.desc_height) + " holds no HOG cell");
  }
  g.hog_dim = (g.desc_width / p.hog.cell_size) * (g.desc_height / p.hog.cell_size) * p.hog.bins;
  return g;
}

namespace {

cv::Mat toGrey(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

}  // namespace

int viewWarpLevel(double yaw_deg) {
  // Magnification of the query at the view's centre, relative to its axis: 1/cos^2 across,
  // 1/cos along the height; their geometric mean picks a level of half octaves.
  const double mag = std::pow(std::max(std::abs(std::cos(yaw_deg * M_PI / 180.0)), 0.05), -1.5);
  return std::clamp(static_cast<int>(std::lround(2.0 * std::log2(mag))), 0, 4);
}

ViewWarp makeViewWarp(const RouteGeometry& g, const PinholeCamera& query, int width, int height,
                      const std::vector<double>& yaw_deg, bool thumb) {
  if (!(query.fx > 0.0 && query.fy > 0.0 && query.width > 0 && query.height > 0)) {
    throw InputError("query camera has no valid intrinsics");
  }
  if (width < 8 || height < 8) throw InputError("query image is too small");
  ViewWarp w;
  w.query_width = width;
  w.query_height = height;
  // Query intrinsics at the size of the image actually given.
  const double qsx = static_cast<double>(width) / query.width;
  const double qsy = static_cast<double>(height) / query.height;
  const double qfx = query.fx * qsx, qfy = query.fy * qsy;
  const double qcx = (query.cx + 0.5) * qsx - 0.5, qcy = (query.cy + 0.5) * qsy - 0.5;
  w.qfx = qfx;
  w.qfy = qfy;
  w.qcx = qcx;
  w.qcy = qcy;
  // The recorded view: a centred cut of view_width, resized by s (x) and sy (y).
  const int vw = thumb ? g.thumb_width : g.desc_width;
  const int vh = thumb ? g.thumb_height : g.desc_height;
  const double s = static_cast<double>(vw) / g.view_width;
  const double sy = static_cast<double>(vh) / g.image_height;
  const double x0s = std::lround((0.5 * g.image_width - 0.5 * g.view_width) * s);
  const int pad = thumb ? 0 : 1;
  w.out_width = vw + 2 * pad;
  w.out_height = vh;
  w.pre_scale = std::min(1.0, g.fx * s / qfx);
  const double limit_x = width - 0.5, limit_y = height - 0.5;
  for (double yaw : yaw_deg) {
    const double a = yaw * M_PI / 180.0, ca = std::cos(a), sa = std::sin(a);
    const int level = viewWarpLevel(yaw);
    const double p = w.pre_scale * std::pow(2.0, -0.5 * level);
    w.level.push_back(level);
    cv::Mat mx(w.out_height, w.out_width, CV_32F), my(w.out_height, w.out_width, CV_32F);
    bool fits = true;
    for (int v = 0; v < w.out_height && fits; ++v) {
      const double y = (v + 0.5) / sy - 0.5;
      const double ry = (y - g.cy) / g.fy;
      for (int u = 0; u < w.out_width; ++u) {
        const double x = (u - pad + x0s + 0.5) / s - 0.5;
        const double rx = (x - g.cx) / g.fx;
        // Turn the recorded ray right by yaw about the camera's y axis (down).
        const double qx = ca * rx + sa, qz = -sa * rx + ca;
        if (qz <= 1e-6) {
          fits = false;
          break;
        }
        const double xq = qfx * qx / qz + qcx, yq = qfy * ry / qz + qcy;
        const bool border = u >= pad && u < w.out_width - pad;  // padding may leave
        if (border && (xq < -0.5 || xq > limit_x || yq < -0.5 || yq > limit_y)) {
          fits = false;
          break;
        }
        mx.at<float>(v, u) = static_cast<float>((xq + 0.5) * p - 0.5);
        my.at<float>(v, u) = static_cast<float>((yq + 0.5) * p - 0.5);
      }
    }
    w.map_x.push_back(fits ? mx : cv::Mat());
    w.map_y.push_back(fits ? my : cv::Mat());
  }
  return w;
}

namespace {

// Taps of area averaging from n source samples to m <= n: output d averages the source over
// [d * n / m, (d + 1) * n / m) (cv::INTER_AREA's weights).
struct AreaTaps {
  std::vector<int> first, count;  // per output: first source index, number of taps
  std::vector<float> weight;      // all taps in order
};
AreaTaps areaTaps(int n, int m) {
  AreaTaps t;
  const double scale = static_cast<double>(n) / m;
  for (int d = 0; d < m; ++d) {
    const double a = d * scale, b = std::min((d + 1) * scale, static_cast<double>(n));
    const int i0 = static_cast<int>(std::floor(a));
    const int i1 = std::min(n, static_cast<int>(std::ceil(b - 1e-9)));
    t.first.push_back(i0);
    int c = 0;
    for (int i = i0; i < i1; ++i, ++c) {
      t.weight.push_back(static_cast<float>(
          (std::min(b, i + 1.0) - std::max(a, static_cast<double>(i))) / (b - a)));
    }
    t.count.push_back(c);
  }
  return t;
}

// Area averaging of an 8-bit grey image to a smaller size (the result of cv::resize with
// INTER_AREA up to rounding): separable taps, several times faster than OpenCV's generic path
// for non-integer factors (2 ms for 640x480 -> 371x278 there).
cv::Mat areaDownscale(const cv::Mat& src, cv::Size size) {
  WF_ASSERT(src.type() == CV_8UC1, "area downscale of an 8-bit grey image");
  if (size.width > src.cols || size.height > src.rows) {
    cv::Mat out;
    cv::resize(src, out, size, 0, 0, cv::INTER_AREA);
    return out;
  }
  const AreaTaps tx = areaTaps(src.cols, size.width), ty = areaTaps(src.rows, size.height);
  // Rows first (whole rows at a time, vectorized), then columns of the fewer rows.
  cv::Mat vert(size.height, src.cols, CV_32F);
  const float* w = ty.weight.data();
  for (int d = 0; d < size.height; ++d) {
    float* acc = vert.ptr<float>(d);
    std::fill(acc, acc + src.cols, 0.0f);
    for (int k = 0; k < ty.count[d]; ++k) {
      const uint8_t* in = src.ptr<uint8_t>(ty.first[d] + k);
      const float wk = w[k];
      int x = 0;
#if defined(__SSE2__)
      // 16 pixels per step (-O2 leaves the scalar loop unvectorized).
      const __m128 vw = _mm_set1_ps(wk);
      const __m128i zero = _mm_setzero_si128();
      for (; x + 16 <= src.cols; x += 16) {
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + x));
        const __m128i lo = _mm_unpacklo_epi8(b, zero), hi = _mm_unpackhi_epi8(b, zero);
        const __m128i q[4] = {_mm_unpacklo_epi16(lo, zero), _mm_unpackhi_epi16(lo, zero),
                              _mm_unpacklo_epi16(hi, zero), _mm_unpackhi_epi16(hi, zero)};
        for (int j = 0; j < 4; ++j) {
          float* a = acc + x + 4 * j;
          _mm_storeu_ps(a, _mm_add_ps(_mm_loadu_ps(a), _mm_mul_ps(vw, _mm_cvtepi32_ps(q[j]))));
        }
      }
#endif
      for (; x < src.cols; ++x) acc[x] += wk * static_cast<float>(in[x]);
    }
    w += ty.count[d];
  }
  cv::Mat out(size, CV_8UC1);
  const int m = size.width;
  int m4 = 0;  // outputs [0, m4) of each row by SSE2, the rest by the scalar loop
#if defined(__SSE2__)
  // Columns four outputs at a time: each output's taps padded to the most taps of any (zero
  // weights on an in-row index), the same sums in the same order as the scalar loop below.
  m4 = m / 4 * 4;
  const int kmax = *std::max_element(tx.count.begin(), tx.count.end());
  std::vector<int> idx(static_cast<size_t>(kmax) * m);
  std::vector<float> wts(static_cast<size_t>(kmax) * m, 0.0f);
  {
    const float* wx = tx.weight.data();
    for (int d = 0; d < m; ++d) {
      for (int k = 0; k < kmax; ++k) {
        idx[static_cast<size_t>(k) * m + d] = std::min(tx.first[d] + k, src.cols - 1);
        if (k < tx.count[d]) wts[static_cast<size_t>(k) * m + d] = wx[k];
      }
      wx += tx.count[d];
    }
  }
#endif
  // Tap weights of the scalar outputs start after those of the first m4.
  const float* wx0 = tx.weight.data();
  for (int d = 0; d < m4; ++d) wx0 += tx.count[d];
  for (int y = 0; y < size.height; ++y) {
    const float* in = vert.ptr<float>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
#if defined(__SSE2__)
    for (int d = 0; d < m4; d += 4) {
      __m128 acc = _mm_setzero_ps();
      for (int k = 0; k < kmax; ++k) {
        const int* ik = &idx[static_cast<size_t>(k) * m + d];
        const __m128 v = _mm_set_ps(in[ik[3]], in[ik[2]], in[ik[1]], in[ik[0]]);
        acc = _mm_add_ps(acc, _mm_mul_ps(_mm_loadu_ps(&wts[static_cast<size_t>(k) * m + d]), v));
      }
      const __m128i i32 = _mm_cvtps_epi32(acc);
      const __m128i u8 = _mm_packus_epi16(_mm_packs_epi32(i32, i32), _mm_setzero_si128());
      const int32_t four = _mm_cvtsi128_si32(u8);
      std::memcpy(o + d, &four, 4);
    }
#endif
    const float* wx = wx0;
    for (int d = m4; d < m; ++d) {
      float acc = 0.0f;
      const float* p = in + tx.first[d];
      for (int k = 0; k < tx.count[d]; ++k) acc += wx[k] * p[k];
      wx += tx.count[d];
      o[d] = cv::saturate_cast<uint8_t>(acc);
    }
  }
  return out;
}

}  // namespace

QueryLevels::QueryLevels(const cv::Mat& image, const ViewWarp& warp)
    : grey_(toGrey(image)), pre_scale_(warp.pre_scale), levels_(5), votes_(5), packed_(5) {
  WF_ASSERT(image.cols == warp.query_width && image.rows == warp.query_height,
            "view warp was made for another image size");
}

const cv::Mat& QueryLevels::at(int l) {
  WF_ASSERT(l >= 0 && l < static_cast<int>(levels_.size()), "query level out of range");
  // Each level from the one above it (area averaging), so only level 0 reads the full image.
  if (levels_[l].empty()) {
    const double p = pre_scale_ * std::pow(2.0, -0.5 * l);
    if (p > 0.999) {
      levels_[l] = grey_;
    } else {
      const cv::Mat& src = l == 0 ? grey_ : at(l - 1);
      const cv::Size size(std::max(1, static_cast<int>(std::lround(grey_.cols * p))),
                          std::max(1, static_cast<int>(std::lround(grey_.rows * p))));
      if (src.type() == CV_8UC1) {
        levels_[l] = areaDownscale(src, size);
      } else {
        cv::resize(src, levels_[l], size, 0, 0, cv::INTER_AREA);
      }
    }
  }
  return levels_[l];
}

const vision::HogGradients& QueryLevels::votes(int l, const vision::HogParams& hog) {
  WF_ASSERT(l >= 0 && l < static_cast<int>(votes_.size()), "query level out of range");
  if (votes_[l].width == 0) votes_[l] = vision::computeHogGradients(at(l), hog);
  WF_ASSERT(votes_[l].bins == hog.bins, "query votes were taken with other bins");
  return votes_[l];
}

const LevelVotes& QueryLevels::packedVotes(int l, const vision::HogParams& hog, cv::Rect need) {
  WF_ASSERT(l >= 0 && l < static_cast<int>(packed_.size()), "query level out of range");
  const cv::Mat& im = at(l);
  LevelVotes& v = packed_[l];
  if (!v.v) {
    v.width = im.cols;
    v.height = im.rows;
    v.bins = hog.bins;
    // Not initialized: only `valid` is ever read.
    v.v.reset(new PackedVote[static_cast<size_t>(im.cols) * im.rows]);
    v.valid = cv::Rect();
  }
  WF_ASSERT(v.bins == hog.bins, "query votes were taken with other bins");
  const cv::Rect level(0, 0, im.cols, im.rows);
  need &= level;
  if (need.empty() || (v.valid & need) == need) return v;
  // Grow to the union with a margin (each computation has a fixed cost); only the new strips
  // are computed, each from the level's pixels one beyond it (their neighbours), so that the
  // votes equal those of the whole level.
  constexpr int kMargin = 8;
  cv::Rect r = v.valid.empty() ? need : (v.valid | need);
  r = cv::Rect(r.x - kMargin, r.y - kMargin, r.width + 2 * kMargin, r.height + 2 * kMargin) & level;
  auto compute = [&](const cv::Rect& part_rect) {
    if (part_rect.empty()) return;
    const cv::Rect src =
        cv::Rect(part_rect.x - 1, part_rect.y - 1, part_rect.width + 2, part_rect.height + 2) &
        level;
    const vision::HogGradients part = vision::computeHogGradients(im(src), hog);
    for (int y = part_rect.y; y < part_rect.y + part_rect.height; ++y) {
      const size_t in = static_cast<size_t>(y - src.y) * src.width + (part_rect.x - src.x);
      PackedVote* out = v.v.get() + static_cast<size_t>(y) * im.cols + part_rect.x;
      for (int x = 0; x < part_rect.width; ++x) {
        out[x] = PackedVote{part.w0[in + x], part.w1[in + x], part.b0[in + x], part.b1[in + x]};
      }
    }
  };
  const cv::Rect o = v.valid;
  if (o.empty()) {
    compute(r);
  } else {
    // r contains o: the strips above and below o (r's width), then left and right of it.
    compute(cv::Rect(r.x, r.y, r.width, o.y - r.y));
    compute(cv::Rect(r.x, o.br().y, r.width, r.br().y - o.br().y));
    compute(cv::Rect(r.x, o.y, o.x - r.x, o.height));
    compute(cv::Rect(o.br().x, o.y, r.br().x - o.br().x, o.height));
  }
  v.valid = r;
  return v;
}

namespace {

// Each fitting offset resampled from the query's levels.
std::vector<cv::Mat> warpedViews(QueryLevels& levels, const ViewWarp& w) {
  std::vector<cv::Mat> out(w.map_x.size());
  for (size_t k = 0; k < out.size(); ++k) {
    if (w.map_x[k].empty()) continue;
    cv::remap(levels.at(w.level[k]), out[k], w.map_x[k], w.map_y[k], cv::INTER_LINEAR,
              cv::BORDER_REPLICATE);
  }
  return out;
}

std::vector<float> hogOfView(const cv::Mat& view, const RouteGeometry& g) {
  const vision::HogGradients grad = vision::computeHogGradients(view, g.hog);
  return vision::hogWindow(grad, 1, 0, g.desc_width, g.desc_height, g.hog).values;
}

}  // namespace

std::vector<std::vector<float>> routeHogsWarped(QueryLevels& levels, const RouteGeometry& g,
                                                const ViewWarp& w,
                                                const std::vector<uint8_t>* want) {
  WF_ASSERT(!want || want->size() == w.map_x.size(), "one want flag per warp offset");
  std::vector<std::vector<float>> out(w.map_x.size());
  cv::Mat view;
  for (size_t k = 0; k < out.size(); ++k) {
    if (w.map_x[k].empty() || (want && !(*want)[k])) continue;
    cv::remap(levels.at(w.level[k]), view, w.map_x[k], w.map_y[k], cv::INTER_LINEAR,
              cv::BORDER_REPLICATE);
    out[k] = hogOfView(view, g);
  }
  return out;
}

std::vector<std::vector<float>> routeHogsWarped(const cv::Mat& image, const RouteGeometry& g,
                                                const ViewWarp& w) {
  if (image.empty()) return std::vector<std::vector<float>>(w.map_x.size());
  QueryLevels levels(image, w);
  return routeHogsWarped(levels, g, w);
}

std::string ParallaxScanParams::validate() const {
  if (lateral_m.empty() || forward_m.empty()) return "parallax scan needs offsets to try";
  for (double v : lateral_m) {
    if (!std::isfinite(v) || std::abs(v) > 5.0)
      return "parallax lateral offsets must be in [-5, 5] m";
  }
  for (double v : forward_m) {
    if (!std::isfinite(v) || std::abs(v) > 5.0)
      return "parallax forward offsets must be in [-5, 5] m";
  }
  if (!(yaw_half_range_deg >= 0.0 && yaw_half_range_deg <= 60.0)) {
    return "parallax yaw range must be in [0, 60] degrees";
  }
  if (!(yaw_step_deg > 0.0)) return "parallax yaw step must be > 0";
  if (refine < 0 || refine > 8) return "parallax refine rounds must be in [0, 8]";
  if (!(soft_yaw >= 0.0 && soft_yaw <= 10.0)) return "parallax soft yaw must be in [0, 10]";
  if (!(lateral_step_m >= 0.0 && lateral_step_m <= 2.0))
    return "parallax lateral step must be in [0, 2] m";
  for (double v : multi_forward_m) {
    if (!std::isfinite(v) || std::abs(v) > 5.0)
      return "parallax multi-view forward offsets must be in [-5, 5] m";
  }
  if (multi_top < 0) return "parallax multi_top must be >= 0";
  return "";
}

namespace {

// One candidate of the parallax scan: the camera turned by (ca, sa) and moved by (lateral,
// forward); query intrinsics; level scale p; the query's pixel bounds.
struct RowProjection {
  float ca, sa, lateral, forward, fx, cx, cy, p, limit_x, limit_y;
};

// Level coordinates (mx, my) of one row of the recorded view's pixels (rays rx, inverse depths
// iz, fy * ray y = fry) seen from the candidate camera; false if any leaves the query.
// bounds = {smallest mx, largest mx, smallest my, largest my} are widened by the row's.
bool projectRow(const RowProjection& k, const float* rx, const float* iz, float fry, int n,
                float* mx, float* my, float* bounds) {
  int u = 0;
  bool bad = false;
  float xlo = bounds[0], xhi = bounds[1], lo = bounds[2], hi = bounds[3];
#if defined(__SSE2__)
  // Four pixels per step (x86-64 always has SSE2; -O2 does not vectorize the scalar loop).
  const __m128 ca = _mm_set1_ps(k.ca), sa = _mm_set1_ps(k.sa), fl = _mm_set1_ps(k.lateral);
  const __m128 ff = _mm_set1_ps(k.forward), fx = _mm_set1_ps(k.fx), cx = _mm_set1_ps(k.cx);
  const __m128 cy = _mm_set1_ps(k.cy), p = _mm_set1_ps(k.p), vfry = _mm_set1_ps(fry);
  const __m128 lx = _mm_set1_ps(k.limit_x), ly = _mm_set1_ps(k.limit_y);
  const __m128 one = _mm_set1_ps(1.0f), half = _mm_set1_ps(0.5f), mhalf = _mm_set1_ps(-0.5f);
  const __m128 eps = _mm_set1_ps(1e-6f);
  __m128 badv = _mm_setzero_ps();
  __m128 vlo = _mm_set1_ps(lo), vhi = _mm_set1_ps(hi);
  __m128 vxlo = _mm_set1_ps(xlo), vxhi = _mm_set1_ps(xhi);
  for (; u + 4 <= n; u += 4) {
    const __m128 z = _mm_loadu_ps(iz + u);
    const __m128 X = _mm_sub_ps(_mm_loadu_ps(rx + u), _mm_mul_ps(fl, z));
    const __m128 Z = _mm_sub_ps(one, _mm_mul_ps(ff, z));
    const __m128 qx = _mm_add_ps(_mm_mul_ps(ca, X), _mm_mul_ps(sa, Z));
    const __m128 qz = _mm_sub_ps(_mm_mul_ps(ca, Z), _mm_mul_ps(sa, X));
    const __m128 iq = _mm_div_ps(one, _mm_max_ps(qz, eps));
    const __m128 xq = _mm_add_ps(_mm_mul_ps(_mm_mul_ps(fx, qx), iq), cx);
    const __m128 yq = _mm_add_ps(_mm_mul_ps(vfry, iq), cy);
    badv = _mm_or_ps(badv, _mm_or_ps(_mm_cmple_ps(qz, eps), _mm_cmplt_ps(xq, mhalf)));
    badv = _mm_or_ps(badv, _mm_or_ps(_mm_cmpgt_ps(xq, lx), _mm_cmplt_ps(yq, mhalf)));
    badv = _mm_or_ps(badv, _mm_cmpgt_ps(yq, ly));
    const __m128 xl = _mm_sub_ps(_mm_mul_ps(_mm_add_ps(xq, half), p), half);
    _mm_storeu_ps(mx + u, xl);
    vxlo = _mm_min_ps(vxlo, xl);
    vxhi = _mm_max_ps(vxhi, xl);
    const __m128 yl = _mm_sub_ps(_mm_mul_ps(_mm_add_ps(yq, half), p), half);
    _mm_storeu_ps(my + u, yl);
    vlo = _mm_min_ps(vlo, yl);
    vhi = _mm_max_ps(vhi, yl);
  }
  bad = _mm_movemask_ps(badv) != 0;
  float l4[4], h4[4], xl4[4], xh4[4];
  _mm_storeu_ps(l4, vlo);
  _mm_storeu_ps(h4, vhi);
  _mm_storeu_ps(xl4, vxlo);
  _mm_storeu_ps(xh4, vxhi);
  for (int j = 0; j < 4; ++j) {
    lo = std::min(lo, l4[j]), hi = std::max(hi, h4[j]);
    xlo = std::min(xlo, xl4[j]), xhi = std::max(xhi, xh4[j]);
  }
#endif
  for (; u < n; ++u) {
    // The pixel's point (divided by its depth) seen from the moved, turned camera.
    const float X = rx[u] - k.lateral * iz[u], Z = 1.0f - k.forward * iz[u];
    const float qx = k.ca * X + k.sa * Z, qz = k.ca * Z - k.sa * X;
    const float iq = 1.0f / std::max(qz, 1e-6f);
    const float xq = k.fx * qx * iq + k.cx, yq = fry * iq + k.cy;
    bad = bad || qz <= 1e-6f || xq < -0.5f || xq > k.limit_x || yq < -0.5f || yq > k.limit_y;
    mx[u] = (xq + 0.5f) * k.p - 0.5f;
    my[u] = (yq + 0.5f) * k.p - 0.5f;
    lo = std::min(lo, my[u]);
    hi = std::max(hi, my[u]);
    xlo = std::min(xlo, mx[u]);
    xhi = std::max(xhi, mx[u]);
  }
  bounds[0] = xlo;
  bounds[1] = xhi;
  bounds[2] = lo;
  bounds[3] = hi;
  return !bad;
}

}  // namespace

namespace {
// A pose search's best so far (ParallaxHeading, PhotometricHeading): takes (yaw, lat, fwd)
// when its cost `c` is finite and lower.
template <class Best>
void keepIfBetter(Best* best, float c, double yaw, double lat, double fwd) {
  if (!std::isfinite(c) || (best->valid && c >= best->cost)) return;
  best->valid = true;
  best->cost = c;
  best->yaw_deg = yaw;
  best->lateral_m = lat;
  best->forward_m = fwd;
}
}  // namespace

ParallaxHeading parallaxHeading(QueryLevels& levels, const RouteGeometry& g, const ViewWarp& w,
                                const float* place_hog, const float* place_inv_depth,
                                double yaw0_deg, const ParallaxScanParams& params) {
  return parallaxHeading(levels, g, w, {ParallaxView{place_hog, place_inv_depth}}, yaw0_deg,
                         params);
}

ParallaxHeading parallaxHeading(QueryLevels& levels, const RouteGeometry& g, const ViewWarp& w,
                                const std::vector<ParallaxView>& views, double yaw0_deg,
                                const ParallaxScanParams& params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  WF_ASSERT(!views.empty(), "parallax scan needs a view");
  // Inverse depth at the HOG view's pixels (plus its padding columns), per view.
  std::vector<cv::Mat> izs;
  for (const ParallaxView& pv : views) {
    WF_ASSERT(g.depth_dim() > 0 && pv.inv_depth != nullptr && pv.hog != nullptr,
              "parallax scan needs depth");
    const cv::Mat grid(g.depth_height, g.depth_width, CV_32F, const_cast<float*>(pv.inv_depth));
    cv::Mat z;
    cv::resize(grid, z, cv::Size(g.desc_width, g.desc_height), 0, 0, cv::INTER_LINEAR);
    cv::copyMakeBorder(z, z, 0, 0, 1, 1, cv::BORDER_REPLICATE);
    izs.push_back(z);
  }
  const cv::Mat* iz_cur = &izs[0];
  const float* place_hog = views[0].hog;
  const int ow = w.out_width, oh = w.out_height;
  WF_ASSERT(ow == izs[0].cols && oh == izs[0].rows, "parallax scan: warp is not for HOG views");
  // Rays of the recorded view's pixels (as in makeViewWarp).
  const double s = static_cast<double>(g.desc_width) / g.view_width;
  const double sy = static_cast<double>(g.desc_height) / g.image_height;
  const double x0s = std::lround((0.5 * g.image_width - 0.5 * g.view_width) * s);
  std::vector<float> rx(ow), ry(oh);
  for (int u = 0; u < ow; ++u)
    rx[u] = static_cast<float>((((u - 1 + x0s + 0.5) / s - 0.5) - g.cx) / g.fx);
  for (int v = 0; v < oh; ++v) ry[v] = static_cast<float>((((v + 0.5) / sy - 0.5) - g.cy) / g.fy);
  const float limit_x = static_cast<float>(w.query_width - 0.5);
  const float limit_y = static_cast<float>(w.query_height - 0.5);
  const size_t d = static_cast<size_t>(g.hog_dim);
  cv::Mat mx(oh, ow, CV_32F), my(oh, ow, CV_32F), view;
  const int cs = g.hog.cell_size, nb = g.hog.bins;
  const int cell_rows = g.desc_height / cs, cell_cols = g.desc_width / cs;
  std::vector<float> hist;     // sampled votes: a candidate's cell histograms
  std::vector<int32_t> index;  // ... and the level pixel of each view pixel of a row
  ParallaxHeading best;
  // Projection of one candidate's view pixels into its level (mx, my); false when the moved
  // view leaves the query. *level and the sampled level pixels' rectangle are set.
  auto project = [&](double yaw, double lat, double fwd, int* level, cv::Rect* rect) {
    const float a = static_cast<float>(yaw * M_PI / 180.0), ca = std::cos(a), sa = std::sin(a);
    *level = viewWarpLevel(yaw);
    const float p = static_cast<float>(w.pre_scale * std::pow(2.0, -0.5 * *level));
    const float fx = static_cast<float>(w.qfx), fy = static_cast<float>(w.qfy);
    const float cx = static_cast<float>(w.qcx), cy = static_cast<float>(w.qcy);
    const float fl = static_cast<float>(lat), ff = static_cast<float>(fwd);
    const RowProjection rp{ca, sa, fl, ff, fx, cx, cy, p, limit_x, limit_y};
    const float inf = std::numeric_limits<float>::infinity();
    float bounds[4] = {inf, -inf, inf, -inf};
    for (int v = 0; v < oh; ++v) {
      if (!projectRow(rp, rx.data(), iz_cur->ptr<float>(v), fy * ry[v], ow, mx.ptr<float>(v),
                      my.ptr<float>(v), bounds)) {
        return false;
      }
    }
    // Nearest level pixels of the samples (x + 0.5 truncated, as in the gather below).
    const int x0 = static_cast<int>(bounds[0] + 0.5f), x1 = static_cast<int>(bounds[1] + 0.5f);
    const int y0 = static_cast<int>(bounds[2] + 0.5f), y1 = static_cast<int>(bounds[3] + 0.5f);
    *rect = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
    return true;
  };
  // Level-pixel rectangles of the grid's extreme candidates, per level, computed before the
  // grid (the projection is monotonic in yaw and offsets, so they nearly bound every
  // candidate; a candidate that reaches further grows the votes itself).
  {
    const int half = static_cast<int>(std::floor(params.yaw_half_range_deg / params.yaw_step_deg));
    const double ya = yaw0_deg - half * params.yaw_step_deg - params.yaw_step_deg;
    const double yb = yaw0_deg + half * params.yaw_step_deg + params.yaw_step_deg;
    const auto [la, lb] = std::minmax_element(params.lateral_m.begin(), params.lateral_m.end());
    const auto [fa, fb] = std::minmax_element(params.forward_m.begin(), params.forward_m.end());
    std::vector<cv::Rect> need(5);
    for (double yaw : {ya, yaw0_deg, yb}) {
      for (double lat : {*la, *lb}) {
        for (double fwd : {*fa, *fb}) {
          int level = 0;
          cv::Rect r;
          if (project(yaw, lat, fwd, &level, &r))
            need[level] = need[level].empty() ? r : (need[level] | r);
        }
      }
    }
    for (int l = 0; l < 5; ++l) {
      if (!need[l].empty() && params.sampled_votes) levels.packedVotes(l, g.hog, need[l]);
    }
  }
  // Cost of one candidate for the current view; infinity when the moved view leaves the query.
  auto view_cost = [&](double yaw, double lat, double fwd) {
    int level = 0;
    cv::Rect rect;
    if (!project(yaw, lat, fwd, &level, &rect)) return std::numeric_limits<float>::infinity();
    ++best.candidates;
    std::vector<float> h;
    if (params.sampled_votes) {
      // The level's votes at each view pixel's nearest level pixel, into the view's cells
      // (the view's padding columns are not part of any cell).
      const LevelVotes& lv = levels.packedVotes(level, g.hog, rect);
      const int lw = lv.width, lh = lv.height;
      const PackedVote* votes = lv.v.get();
      hist.assign(static_cast<size_t>(cell_rows) * cell_cols * nb, 0.0f);
      const int row_px = cell_cols * cs;
      index.resize(static_cast<size_t>(row_px));
      for (int v = 0; v < cell_rows * cs; ++v) {
        const float* mxr = mx.ptr<float>(v) + 1;
        const float* myr = my.ptr<float>(v) + 1;
        // Nearest level pixel of each view pixel (x + 0.5 truncated, clamped to the level).
        int u = 0;
#if defined(__SSE2__)
        const __m128 hf = _mm_set1_ps(0.5f), vlw = _mm_set1_ps(static_cast<float>(lw));
        const __m128i xmax = _mm_set1_epi32(lw - 1), ymax = _mm_set1_epi32(lh - 1);
        for (; u + 4 <= row_px; u += 4) {
          __m128i xi = _mm_cvttps_epi32(_mm_add_ps(_mm_loadu_ps(mxr + u), hf));
          __m128i yi = _mm_cvttps_epi32(_mm_add_ps(_mm_loadu_ps(myr + u), hf));
          const __m128i xo = _mm_cmpgt_epi32(xi, xmax), yo = _mm_cmpgt_epi32(yi, ymax);
          xi = _mm_or_si128(_mm_andnot_si128(xo, xi), _mm_and_si128(xo, xmax));
          yi = _mm_or_si128(_mm_andnot_si128(yo, yi), _mm_and_si128(yo, ymax));
          // y * lw + x in floats: exact below 2^24 pixels.
          const __m128 f = _mm_add_ps(_mm_mul_ps(_mm_cvtepi32_ps(yi), vlw), _mm_cvtepi32_ps(xi));
          _mm_storeu_si128(reinterpret_cast<__m128i*>(&index[u]), _mm_cvttps_epi32(f));
        }
#endif
        for (; u < row_px; ++u) {
          const int xi = std::min(static_cast<int>(mxr[u] + 0.5f), lw - 1);
          const int yi = std::min(static_cast<int>(myr[u] + 0.5f), lh - 1);
          index[u] = yi * lw + xi;
        }
        float* cells = &hist[static_cast<size_t>(v / cs) * cell_cols * nb];
        const int32_t* ix = index.data();
        for (int c = 0; c < cell_cols; ++c, cells += nb, ix += cs) {
          for (int k = 0; k < cs; ++k) {
            const PackedVote& pv = votes[ix[k]];
            cells[pv.b0] += pv.w0;
            cells[pv.b1] += pv.w1;
          }
        }
      }
      h = vision::normalizeHogCells(std::move(hist), cell_rows, cell_cols, g.hog).values;
    } else {
      cv::remap(levels.at(level), view, mx, my, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      h = hogOfView(view, g);
    }
    return vision::meanAbsDiff(h.data(), place_hog, d);
  };
  // Cost of a candidate pose in the first view's frame: the mean over the views of each view's
  // cost at the pose seen from its camera (c0: the first view's, when known); infinity when
  // the first view leaves the query.
  auto cost = [&](double yaw, double lat, double fwd, float c0 = -1.0f) {
    iz_cur = &izs[0];
    place_hog = views[0].hog;
    if (c0 < 0.0f) c0 = view_cost(yaw, lat, fwd);
    if (views.size() == 1 || !std::isfinite(c0)) return c0;
    double sum = c0;
    int n = 1;
    for (size_t k = 1; k < views.size(); ++k) {
      const ParallaxView& pv = views[k];
      const double a = pv.yaw_deg * M_PI / 180.0, ca = std::cos(a), sa = std::sin(a);
      const double dx = lat - pv.x_m, dz = fwd - pv.z_m;
      iz_cur = &izs[k];
      place_hog = pv.hog;
      const float c = view_cost(yaw + pv.yaw_deg, ca * dx - sa * dz, sa * dx + ca * dz);
      if (std::isfinite(c)) sum += c, ++n;
    }
    iz_cur = &izs[0];
    place_hog = views[0].hog;
    return static_cast<float>(sum / n);
  };
  auto consider = [&](double yaw, double lat, double fwd) {
    const float c = cost(yaw, lat, fwd);
    keepIfBetter(&best, c, yaw, lat, fwd);
    return c;
  };
  const int half = static_cast<int>(std::floor(params.yaw_half_range_deg / params.yaw_step_deg));
  std::vector<float> profile(2 * half + 1, std::numeric_limits<float>::infinity());
  if (views.size() == 1) {
    for (double fwd : params.forward_m) {
      for (double lat : params.lateral_m) {
        for (int k = -half; k <= half; ++k) {
          const float c = consider(yaw0_deg + k * params.yaw_step_deg, lat, fwd);
          if (std::isfinite(c)) profile[k + half] = std::min(profile[k + half], c);
        }
      }
    }
  } else {
    // Several views: the grid on the first view alone, then the views' mean cost at each
    // offset's best yaw and its two neighbours (the first view's cost is ambiguous along
    // yaw-offset valleys; the others tell the offsets apart), about a third of the grid.
    // With multi_top, only the cheapest grid rows (at their best yaw) go on; with
    // multi_forward_m, each goes on at those forward offsets (the first view's cost there is
    // computed as needed).
    struct Row {
      float c0best;
      double lat, fwd;
      int kbest;
      std::vector<float> c0;
    };
    std::vector<Row> rows;
    for (double fwd : params.forward_m) {
      for (double lat : params.lateral_m) {
        Row row{0.0f, lat, fwd, 0, std::vector<float>(2 * half + 1)};
        bool found = false;
        iz_cur = &izs[0];
        place_hog = views[0].hog;
        for (int k = -half; k <= half; ++k) {
          const float c = view_cost(yaw0_deg + k * params.yaw_step_deg, lat, fwd);
          row.c0[k + half] = c;
          if (std::isfinite(c) && (!found || c < row.c0best)) {
            row.kbest = k;
            row.c0best = c;
            found = true;
          }
        }
        if (found) rows.push_back(std::move(row));
      }
    }
    if (params.multi_top > 0 && static_cast<int>(rows.size()) > params.multi_top) {
      std::stable_sort(rows.begin(), rows.end(),
                       [](const Row& a, const Row& b) { return a.c0best < b.c0best; });
      rows.resize(params.multi_top);
    }
    for (const Row& row : rows) {
      const std::vector<double> fwds =
          params.multi_forward_m.empty() ? std::vector<double>{row.fwd} : params.multi_forward_m;
      for (double fwd : fwds) {
        for (int k = std::max(-half, row.kbest - 1); k <= std::min(half, row.kbest + 1); ++k) {
          const bool grid = fwd == row.fwd;
          if (grid && !std::isfinite(row.c0[k + half])) continue;
          const double yaw = yaw0_deg + k * params.yaw_step_deg;
          const float c = cost(yaw, row.lat, fwd, grid ? row.c0[k + half] : -1.0f);
          keepIfBetter(&best, c, yaw, row.lat, fwd);
          if (std::isfinite(c)) profile[k + half] = std::min(profile[k + half], c);
        }
      }
    }
  }
  if (!best.valid) return best;
  if (params.soft_yaw > 0.0) {
    // Lateral and forward offsets are nuisances: the soft minimum over the yaw profile is
    // less noisy than the single best candidate's yaw.
    const double t = params.soft_yaw * best.cost;
    double sw = 0.0, sy = 0.0;
    for (int k = -half; k <= half; ++k) {
      if (!std::isfinite(profile[k + half])) continue;
      const double wk = std::exp(-(profile[k + half] - best.cost) / std::max(t, 1e-12));
      sw += wk;
      sy += wk * (yaw0_deg + k * params.yaw_step_deg);
    }
    best.yaw_deg = sy / sw;
    return best;
  }
  // Refinement: the 8 neighbours in (yaw, lateral) at halving steps.
  double ystep = 0.5 * params.yaw_step_deg, lstep = params.lateral_step_m;
  for (int r = 0; r < params.refine; ++r, ystep *= 0.5, lstep *= 0.5) {
    const double y0 = best.yaw_deg, l0 = best.lateral_m, f0 = best.forward_m;
    for (int a = -1; a <= 1; ++a) {
      for (int b = -1; b <= 1; ++b) {
        if (a != 0 || b != 0) consider(y0 + a * ystep, l0 + b * lstep, f0);
      }
    }
  }
  // Parabolic sub-step in yaw at the best offset.
  const float cm = cost(best.yaw_deg - ystep * 2.0, best.lateral_m, best.forward_m);
  const float cp = cost(best.yaw_deg + ystep * 2.0, best.lateral_m, best.forward_m);
  const double den = static_cast<double>(cm) - 2.0 * best.cost + cp;
  if (std::isfinite(cm) && std::isfinite(cp) && den > 1e-12) {
    best.yaw_deg += std::clamp(0.5 * (cm - cp) / den, -0.5, 0.5) * ystep * 2.0;
  }
  return best;
}

std::string PhotometricRefineParams::validate() const {
  if (!(yaw_half_range_deg >= 0.0 && yaw_half_range_deg <= 30.0))
    return "photometric yaw range must be in [0, 30] degrees";
  if (!(yaw_step_deg > 0.0 && yaw_step_deg <= 10.0))
    return "photometric yaw step must be in (0, 10] degrees";
  if (grid_forward_m.empty()) return "photometric grid needs a forward offset";
  for (const auto* list : {&lateral_m, &forward_m, &grid_lateral_m, &grid_forward_m}) {
    for (double v : *list) {
      if (!std::isfinite(v) || std::abs(v) > 2.0) return "photometric offsets must be in [-2, 2] m";
    }
  }
  return "";
}

namespace {

// Mean absolute difference between `view` (w x h grey values) patch-normalized in patch x
// patch blocks (as patchNormalize) and the stored patch-normalized thumbnail `ref`.
float patchNormalizedDiff(const float* view, const float* ref, int w, int h, int patch) {
  double total = 0.0;
  for (int y0 = 0; y0 < h; y0 += patch) {
    const int bh = std::min(patch, h - y0);
    for (int x0 = 0; x0 < w; x0 += patch) {
      const int bw = std::min(patch, w - x0);
      double s = 0.0, ss = 0.0;
      for (int y = y0; y < y0 + bh; ++y) {
        const float* r = view + static_cast<size_t>(y) * w + x0;
        for (int x = 0; x < bw; ++x) s += r[x], ss += static_cast<double>(r[x]) * r[x];
      }
      const double n = static_cast<double>(bw) * bh;
      const double m = s / n, var = std::max(0.0, ss / n - m * m), sd = std::sqrt(var);
      const bool flat = sd < 1e-6;
      const float fm = static_cast<float>(m), inv = flat ? 0.0f : static_cast<float>(1.0 / sd);
      float acc = 0.0f;
      for (int y = y0; y < y0 + bh; ++y) {
        const float* r = view + static_cast<size_t>(y) * w + x0;
        const float* t = ref + static_cast<size_t>(y) * w + x0;
        for (int x = 0; x < bw; ++x) acc += std::abs((r[x] - fm) * inv - t[x]);
      }
      total += acc;
    }
  }
  return static_cast<float>(total / (static_cast<double>(w) * h));
}

}  // namespace

PhotometricHeading photometricHeading(QueryLevels& levels, const RouteGeometry& g,
                                      const ViewWarp& w, const float* place_thumb,
                                      const float* place_inv_depth, double yaw0_deg,
                                      double lateral0_m, double forward0_m,
                                      const PhotometricRefineParams& params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  WF_ASSERT(g.depth_dim() > 0 && place_inv_depth != nullptr && place_thumb != nullptr,
            "photometric refinement needs the place's thumbnail and depth");
  const int tw = g.thumb_width, th = g.thumb_height;
  // Inverse depth at the thumbnail's pixels (it covers the same cut as the HOG view).
  const cv::Mat grid(g.depth_height, g.depth_width, CV_32F, const_cast<float*>(place_inv_depth));
  cv::Mat iz;
  cv::resize(grid, iz, cv::Size(tw, th), 0, 0, cv::INTER_LINEAR);
  // Rays of the thumbnail's pixels (as in makeViewWarp with thumb = true).
  const double s = static_cast<double>(tw) / g.view_width;
  const double sy = static_cast<double>(th) / g.image_height;
  const double x0s = std::lround((0.5 * g.image_width - 0.5 * g.view_width) * s);
  std::vector<float> rx(tw), ry(th);
  for (int u = 0; u < tw; ++u)
    rx[u] = static_cast<float>((((u + x0s + 0.5) / s - 0.5) - g.cx) / g.fx);
  for (int v = 0; v < th; ++v) ry[v] = static_cast<float>((((v + 0.5) / sy - 0.5) - g.cy) / g.fy);
  // The levels were made for the HOG view's resolution; the thumbnail's differs by this.
  const double thumb_scale = static_cast<double>(tw) / g.desc_width;
  const float limit_x = static_cast<float>(w.query_width - 0.5);
  const float limit_y = static_cast<float>(w.query_height - 0.5);
  std::vector<float> mx(tw), my(tw), view(static_cast<size_t>(tw) * th);
  PhotometricHeading best;
  auto cost = [&](double yaw, double lat, double fwd) {
    const float a = static_cast<float>(yaw * M_PI / 180.0), ca = std::cos(a), sa = std::sin(a);
    const int level = viewWarpLevel(yaw);
    const float p =
        static_cast<float>(std::min(1.0, w.pre_scale * thumb_scale) * std::pow(2.0, -0.5 * level));
    const RowProjection rp{ca,
                           sa,
                           static_cast<float>(lat),
                           static_cast<float>(fwd),
                           static_cast<float>(w.qfx),
                           static_cast<float>(w.qcx),
                           static_cast<float>(w.qcy),
                           p,
                           limit_x,
                           limit_y};
    const cv::Mat& im = levels.at(level);
    const float fy = static_cast<float>(w.qfy);
    const int lw = im.cols, lh = im.rows;
    const float inf = std::numeric_limits<float>::infinity();
    for (int v = 0; v < th; ++v) {
      float bounds[4] = {inf, -inf, inf, -inf};
      if (!projectRow(rp, rx.data(), iz.ptr<float>(v), fy * ry[v], tw, mx.data(), my.data(),
                      bounds)) {
        return inf;
      }
      // Bilinear samples of the level (clamped to it).
      float* out = view.data() + static_cast<size_t>(v) * tw;
      for (int u = 0; u < tw; ++u) {
        const float x = std::clamp(mx[u], 0.0f, static_cast<float>(lw - 1));
        const float y = std::clamp(my[u], 0.0f, static_cast<float>(lh - 1));
        const int xi = std::min(static_cast<int>(x), lw - 2 < 0 ? 0 : lw - 2);
        const int yi = std::min(static_cast<int>(y), lh - 2 < 0 ? 0 : lh - 2);
        const float fx = x - xi, fyy = y - yi;
        const uint8_t* r0 = im.ptr<uint8_t>(yi) + xi;
        const uint8_t* r1 = im.ptr<uint8_t>(std::min(yi + 1, lh - 1)) + xi;
        const int dx = xi + 1 < lw ? 1 : 0;
        const float top = r0[0] + fx * (static_cast<float>(r0[dx]) - r0[0]);
        const float bot = r1[0] + fx * (static_cast<float>(r1[dx]) - r1[0]);
        out[u] = top + fyy * (bot - top);
      }
    }
    ++best.candidates;
    return patchNormalizedDiff(view.data(), place_thumb, tw, th, g.patch_size);
  };
  auto consider = [&](double yaw, double lat, double fwd) {
    const float c = cost(yaw, lat, fwd);
    keepIfBetter(&best, c, yaw, lat, fwd);
    return c;
  };
  // 1: yaw at the estimate's offsets.
  const double step = params.yaw_step_deg;
  const int half = static_cast<int>(std::floor(params.yaw_half_range_deg / step + 1e-9));
  if (params.grid_lateral_m.empty()) {
    for (int k = -half; k <= half; ++k) consider(yaw0_deg + k * step, lateral0_m, forward0_m);
  } else {
    for (double fwd : params.grid_forward_m) {
      for (double lat : params.grid_lateral_m) {
        for (int k = -half; k <= half; ++k) consider(yaw0_deg + k * step, lat, fwd);
      }
    }
    lateral0_m = best.lateral_m;
    forward0_m = best.forward_m;
  }
  if (!best.valid) return best;
  // 2: the offsets at the best yaw.
  const double y1 = best.yaw_deg;
  for (double dl : params.lateral_m) consider(y1, lateral0_m + dl, forward0_m);
  const double l1 = best.lateral_m;
  for (double df : params.forward_m) consider(y1, l1, forward0_m + df);
  // 3: yaw at half the step around the best (one more half step out while the best moves
  // to an end), then a parabola through the best and its two neighbours.
  const double hs = 0.5 * step;
  const double l2 = best.lateral_m, f2 = best.forward_m;
  double yc = best.yaw_deg;
  float c0 = best.cost, cm = cost(yc - hs, l2, f2), cp = cost(yc + hs, l2, f2);
  for (int moves = 0; moves < 2 && std::isfinite(c0); ++moves) {
    if (std::isfinite(cm) && cm < c0 && !(std::isfinite(cp) && cp < cm)) {
      yc -= hs, cp = c0, c0 = cm, cm = cost(yc - hs, l2, f2);
    } else if (std::isfinite(cp) && cp < c0) {
      yc += hs, cm = c0, c0 = cp, cp = cost(yc + hs, l2, f2);
    } else {
      break;
    }
  }
  best.yaw_deg = yc;
  best.cost = c0;
  if (std::isfinite(cm) && std::isfinite(cp)) {
    const double den = static_cast<double>(cm) - 2.0 * c0 + cp;
    if (den > 1e-12) best.yaw_deg += std::clamp(0.5 * (cm - cp) / den, -0.5, 0.5) * hs;
  }
  return best;
}

std::vector<std::vector<float>> routeThumbsWarped(const cv::Mat& image, const RouteGeometry& g,
                                                  const ViewWarp& w) {
  std::vector<std::vector<float>> out(w.map_x.size());
  if (image.empty()) return out;
  QueryLevels levels(image, w);
  const std::vector<cv::Mat> views = warpedViews(levels, w);
  for (size_t k = 0; k < views.size(); ++k) {
    if (views[k].empty()) continue;
    cv::Mat f;
    views[k].convertTo(f, CV_32F, 1.0 / 255.0);
    patchNormalize(f, g.patch_size);
    out[k].assign(f.begin<float>(), f.end<float>());
  }
  return out;
}

std::vector<std::vector<float>> routeHogsAt(const cv::Mat& image, const RouteGeometry& g,
                                            const std::vector<double>& centres_x) {
  // Resize the whole image so that the view maps to desc_width, take gradients once, then
  // cut one HOG window per centre (queries and recordings go the same way).
  std::vector<std::vector<float>> out(centres_x.size());
  if (image.empty()) return out;
  const double s = static_cast<double>(g.desc_width) / g.view_width;
  const int w = std::max(g.desc_width, static_cast<int>(std::lround(image.cols * s)));
  cv::Mat small;
  cv::resize(image, small, cv::Size(w, g.desc_height), 0, 0, cv::INTER_AREA);
  const vision::HogGradients grad = vision::computeHogGradients(small, g.hog);
  for (size_t k = 0; k < centres_x.size(); ++k) {
    const double left = centres_x[k] - 0.5 * g.view_width;
    if (left < -0.5 || left + g.view_width > image.cols + 0.5) continue;
    const int x0 = std::clamp(static_cast<int>(std::lround(left * s)), 0, w - g.desc_width);
    out[k] = vision::hogWindow(grad, x0, 0, g.desc_width, g.desc_height, g.hog).values;
  }
  return out;
}

std::vector<float> routeHogAt(const cv::Mat& image, const RouteGeometry& g, double centre_x) {
  return std::move(routeHogsAt(image, g, {centre_x})[0]);
}

void patchNormalize(cv::Mat& im, int patch) {
  for (int y0 = 0; y0 < im.rows; y0 += patch) {
    for (int x0 = 0; x0 < im.cols; x0 += patch) {
      cv::Mat block =
          im(cv::Rect(x0, y0, std::min(patch, im.cols - x0), std::min(patch, im.rows - y0)));
      cv::Scalar mean, stddev;
      cv::meanStdDev(block, mean, stddev);
      if (stddev[0] < 1e-6) {
        block.setTo(0.0f);
      } else {
        block.convertTo(block, CV_32F, 1.0 / stddev[0], -mean[0] / stddev[0]);
      }
    }
  }
}

std::vector<std::vector<float>> routeThumbsAt(const cv::Mat& image, const RouteGeometry& g,
                                              const std::vector<double>& centres_x) {
  std::vector<std::vector<float>> out(centres_x.size());
  if (image.empty()) return out;
  const double s = static_cast<double>(g.thumb_width) / g.view_width;
  const int w = std::max(g.thumb_width, static_cast<int>(std::lround(image.cols * s)));
  cv::Mat grey = image;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  cv::Mat small;
  cv::resize(grey, small, cv::Size(w, g.thumb_height), 0, 0, cv::INTER_AREA);
  for (size_t k = 0; k < centres_x.size(); ++k) {
    const double left = centres_x[k] - 0.5 * g.view_width;
    if (left < -0.5 || left + g.view_width > image.cols + 0.5) continue;
    const int x0 = std::clamp(static_cast<int>(std::lround(left * s)), 0, w - g.thumb_width);
    cv::Mat f;
    small(cv::Rect(x0, 0, g.thumb_width, g.thumb_height)).convertTo(f, CV_32F, 1.0 / 255.0);
    patchNormalize(f, g.patch_size);
    out[k].assign(f.begin<float>(), f.end<float>());
  }
  return out;
}

std::vector<float> routeThumbAt(const cv::Mat& image, const RouteGeometry& g, double centre_x) {
  return std::move(routeThumbsAt(image, g, {centre_x})[0]);
}

std::vector<float> routeInvDepthAt(const cv::Mat& depth_m, const RouteGeometry& g) {
  WF_ASSERT(depth_m.type() == CV_32FC1, "depth must be CV_32FC1 metres");
  WF_ASSERT(g.depth_dim() > 0, "route geometry has no depth grid");
  cv::Mat inv(depth_m.size(), CV_32F);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* d = depth_m.ptr<float>(y);
    float* o = inv.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) o[x] = d[x] > 0.05f ? 1.0f / d[x] : 0.0f;
  }
  // The same cut as the HOG view (routeHogsAt), then area-averaged to the grid.
  const double s = static_cast<double>(g.desc_width) / g.view_width;
  const int w = std::max(g.desc_width, static_cast<int>(std::lround(depth_m.cols * s)));
  cv::Mat small, grid;
  cv::resize(inv, small, cv::Size(w, g.desc_height), 0, 0, cv::INTER_AREA);
  const double left = 0.5 * depth_m.cols - 0.5 * g.view_width;
  const int x0 = std::clamp(static_cast<int>(std::lround(left * s)), 0, w - g.desc_width);
  cv::resize(small(cv::Rect(x0, 0, g.desc_width, g.desc_height)), grid,
             cv::Size(g.depth_width, g.depth_height), 0, 0, cv::INTER_AREA);
  return std::vector<float>(grid.begin<float>(), grid.end<float>());
}

void addPlaceFeatures(const vision::OrbExtractor& orb, const cv::Mat& image, const cv::Mat& depth,
                      const RouteRecordParams& params, Route* route) {
  if (route->feature_start.empty()) route->feature_start.push_back(0);
  WF_ASSERT(route->feature_start.size() == route->places.size(),
            "addPlaceFeatures: one call per place, after the place is added");
  const double scale = params.feature_scale;
  const bool keep_far = params.far_features;
  const RouteGeometry& g = route->geom;
  PinholeCamera cam;
  cam.fx = g.fx * scale;
  cam.fy = g.fy * scale;
  cam.cx = (g.cx + 0.5) * scale - 0.5;
  cam.cy = (g.cy + 0.5) * scale - 0.5;
  cv::Mat im = image, dm = depth;
  if (scale != 1.0) {
    const cv::Size size(std::max(1, static_cast<int>(std::lround(image.cols * scale))),
                        std::max(1, static_cast<int>(std::lround(image.rows * scale))));
    cv::resize(image, im, size, 0, 0, cv::INTER_AREA);
    cv::resize(depth, dm, size, 0, 0, cv::INTER_NEAREST);
  }
  cam.width = im.cols;
  cam.height = im.rows;
  const vision::Features f = orb.extract(im, dm, cam);
  for (size_t i = 0; i < f.size(); ++i) {
    const cv::Point2f& px = f.keypoints[i].pt;
    // A feature without depth is kept as its ray at kFarFeatureM (beyond the sensor's range:
    // far walls, which fix the rotation whatever the walker's offset).
    const bool far = !(f.depth[i] > 0.0f);
    if (far && !keep_far) continue;
    Eigen::Vector3d p = cam.unproject(Eigen::Vector2d(px.x, px.y), far ? 1.0 : f.depth[i]);
    if (far) p = p.normalized() * kFarFeatureM;
    for (int k = 0; k < 3; ++k) route->feature_xyz.push_back(static_cast<float>(p[k]));
    const uint8_t* d = f.descriptors.ptr<uint8_t>(static_cast<int>(i));
    route->feature_desc.insert(route->feature_desc.end(), d, d + 32);
  }
  route->feature_start.push_back(static_cast<uint32_t>(route->feature_xyz.size() / 3));
}

vision::OrbExtractor routeFeatureExtractor(const RouteRecordParams& params) {
  vision::OrbExtractorParams op;
  op.num_features = std::max(10, params.features);
  op.min_depth_share = params.feature_depth_share;
  op.upright = params.upright_features;
  return vision::OrbExtractor(op);
}

Route recordRoute(const io::ImageFolder& seq, const RouteRecordParams& params, bool show_progress) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  Route route;
  route.source = seq.directory();
  // By distance when any frame has a pose; frames without one cannot be placed and are skipped.
  const bool by_distance =
      params.every_nth == 0 &&
      std::any_of(seq.frames().begin(), seq.frames().end(),
                  [](const io::ImageFrame& f) { return f.T_world_cam_gt.has_value(); });
  const int nth = params.every_nth > 0 ? params.every_nth : 1;
  // RGB-D folders: each view's depth too (for the parallax-aware heading scan).
  std::optional<io::TumDataset> rgbd;
  if (seq.isTum() && params.with_depth) rgbd.emplace(io::TumDataset::open(seq.directory()));
  std::optional<vision::OrbExtractor> orb;
  if (rgbd && params.features > 0) orb.emplace(routeFeatureExtractor(params));
  std::optional<ProgressReporter> progress;
  if (show_progress) progress.emplace("route record", static_cast<int64_t>(seq.size()));
  double travelled = 0.0, since_kept = 0.0;
  std::optional<Eigen::Vector3d> prev;
  for (size_t i = 0; i < seq.size(); ++i) {
    const io::ImageFrame& fr = seq.frames()[i];
    std::optional<Eigen::Vector3d> p;
    if (fr.T_world_cam_gt) p = fr.T_world_cam_gt->translation();
    if (p && prev) {
      const double step = (*p - *prev).norm();
      travelled += step;
      since_kept += step;
    }
    if (p) prev = p;
    bool keep;
    if (by_distance && !p) {
      keep = false;
    } else if (by_distance) {
      keep = route.places.empty() || since_kept >= params.spacing_m;
    } else {
      keep = (i % static_cast<size_t>(nth)) == 0;
    }
    if (progress) progress->update(static_cast<int64_t>(i + 1));
    if (!keep) continue;
    since_kept = 0.0;
    const cv::Mat im = seq.load(i);
    if (route.places.empty()) {
      const double fx = seq.camera() ? seq.camera()->fx : 0.0;
      route.geom = makeRouteGeometry(im.cols, im.rows, fx, params.view);
      if (seq.camera() && seq.camera()->width == im.cols && seq.camera()->height == im.rows) {
        route.geom.fy = seq.camera()->fy;
        route.geom.cx = seq.camera()->cx;
        route.geom.cy = seq.camera()->cy;
      }
      if (rgbd) {
        route.geom.depth_width = std::max(1, route.geom.desc_width / 2);
        route.geom.depth_height = std::max(1, route.geom.desc_height / 2);
      }
    } else if (im.cols != route.geom.image_width || im.rows != route.geom.image_height) {
      throw InputError(fr.path + ": image size differs from the first image of the route");
    }
    const double cx = 0.5 * im.cols;
    const std::vector<float> h = routeHogAt(im, route.geom, cx);
    const std::vector<float> t = routeThumbAt(im, route.geom, cx);
    RoutePlace place;
    place.t_ns = fr.t_ns;
    place.source_index = fr.index;
    place.p_world = p;
    if (fr.T_world_cam_gt) place.q_world_cam = fr.T_world_cam_gt->quaternion();
    place.distance_m = travelled;
    route.places.push_back(place);
    route.hog.insert(route.hog.end(), h.begin(), h.end());
    route.thumbs.insert(route.thumbs.end(), t.begin(), t.end());
    if (rgbd) {
      WF_ASSERT(fr.index >= 0 && static_cast<size_t>(fr.index) < rgbd->frames().size(),
                "route frame index outside its RGB-D folder");
      const cv::Mat depth = rgbd->loadDepth(static_cast<size_t>(fr.index));
      if (depth.cols != im.cols || depth.rows != im.rows) {
        throw InputError(fr.path + ": depth image size differs from the colour image");
      }
      const std::vector<float> z = routeInvDepthAt(depth, route.geom);
      route.inv_depth.insert(route.inv_depth.end(), z.begin(), z.end());
      if (orb) addPlaceFeatures(*orb, im, depth, params, &route);
    }
  }
  if (progress) progress->finish();
  return route;
}

// ---- file format ----------------------------------------------------------------------
// "WFROUTE\0", u32 version, then little-endian fields as written below, then "END\0".

namespace {

constexpr char kMagic[8] = {'W', 'F', 'R', 'O', 'U', 'T', 'E', '\0'};
// 2 added fy, cx, cy; 3 the per-place inverse-depth grids; 4 the per-place ORB features.
// Versions 1 to 3 are still read.
constexpr uint32_t kVersion = 4;
constexpr char kTrailer[4] = {'E', 'N', 'D', '\0'};

class Writer {
 public:
  explicit Writer(const std::string& path) : path_(path), out_(path, std::ios::binary) {
    if (!out_) throw IoError(path + ": cannot open for writing");
  }
  template <typename T>
  void put(const T& v) {
    out_.write(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void bytes(const void* p, size_t n) { out_.write(static_cast<const char*>(p), n); }
  void str(const std::string& s) {
    put(static_cast<uint32_t>(s.size()));
    bytes(s.data(), s.size());
  }
  void close() {
    out_.close();
    if (!out_) throw IoError(path_ + ": write failed");
  }

 private:
  std::string path_;
  std::ofstream out_;
};

class Reader {
 public:
  Reader(const std::string& path, std::vector<char> data) : path_(path), data_(std::move(data)) {}
  template <typename T>
  T get(const char* what) {
    T v;
    bytes(&v, sizeof(T), what);
    return v;
  }
  void bytes(void* p, size_t n, const char* what) {
    if (n > data_.size() - pos_) {
      throw InputError(path_ + ": truncated route file (while reading " + what + ")");
    }
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
  }
  std::string str(const char* what) {
    const auto n = get<uint32_t>(what);
    if (n > data_.size() - pos_) throw InputError(path_ + ": truncated route file (" + what + ")");
    std::string s(data_.data() + pos_, n);
    pos_ += n;
    return s;
  }
  size_t remaining() const { return data_.size() - pos_; }
  [[noreturn]] void fail(const std::string& msg) const { throw InputError(path_ + ": " + msg); }

 private:
  std::string path_;
  std::vector<char> data_;
  size_t pos_ = 0;
};

}  // namespace

void writeRoute(const std::string& path, const Route& r) {
  const RouteGeometry& g = r.geom;
  WF_ASSERT(r.hog.size() == r.size() * g.hog_dim, "route hog size mismatch");
  WF_ASSERT(r.thumbs.size() == r.size() * g.thumb_dim(), "route thumbnail size mismatch");
  WF_ASSERT(r.inv_depth.empty() || r.inv_depth.size() == r.size() * g.depth_dim(),
            "route depth size mismatch");
  Writer w(path);
  w.bytes(kMagic, sizeof(kMagic));
  w.put(kVersion);
  for (int v :
       {g.image_width, g.image_height, g.view_width, g.desc_width, g.desc_height, g.thumb_width,
        g.thumb_height, g.patch_size, g.hog.cell_size, g.hog.bins, g.hog_dim}) {
    w.put(static_cast<int32_t>(v));
  }
  w.put(g.fx);
  w.put(g.fy);
  w.put(g.cx);
  w.put(g.cy);
  w.put(g.hog.clip);
  w.put(g.hog.epsilon);
  w.str(r.source);
  w.put(static_cast<uint64_t>(r.size()));
  for (const RoutePlace& p : r.places) {
    w.put(static_cast<int64_t>(p.t_ns));
    w.put(static_cast<int32_t>(p.source_index));
    w.put(p.distance_m);
    const uint8_t flags = (p.p_world ? 1 : 0) | (p.q_world_cam ? 2 : 0);
    w.put(flags);
    if (p.p_world) {
      for (int k = 0; k < 3; ++k) w.put((*p.p_world)[k]);
    }
    if (p.q_world_cam) {
      for (double v :
           {p.q_world_cam->w(), p.q_world_cam->x(), p.q_world_cam->y(), p.q_world_cam->z()}) {
        w.put(v);
      }
    }
  }
  w.bytes(r.hog.data(), r.hog.size() * sizeof(float));
  w.bytes(r.thumbs.data(), r.thumbs.size() * sizeof(float));
  const bool depth = r.hasDepth();
  w.put(static_cast<int32_t>(depth ? g.depth_width : 0));
  w.put(static_cast<int32_t>(depth ? g.depth_height : 0));
  if (depth) w.bytes(r.inv_depth.data(), r.inv_depth.size() * sizeof(float));
  // Version 4: u8 has features; then per place u32 count, then all points, all descriptors.
  const bool feats = r.hasFeatures();
  w.put(static_cast<uint8_t>(feats ? 1 : 0));
  if (feats) {
    WF_ASSERT(r.feature_xyz.size() == 3 * static_cast<size_t>(r.feature_start.back()) &&
                  r.feature_desc.size() == 32 * static_cast<size_t>(r.feature_start.back()),
              "route feature size mismatch");
    for (size_t i = 0; i < r.size(); ++i) w.put(static_cast<uint32_t>(r.featureCount(i)));
    w.bytes(r.feature_xyz.data(), r.feature_xyz.size() * sizeof(float));
    w.bytes(r.feature_desc.data(), r.feature_desc.size());
  }
  w.bytes(kTrailer, sizeof(kTrailer));
  w.close();
}

Route readRoute(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open route file");
  std::vector<char> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Reader rd(path, std::move(data));
  char magic[8];
  if (rd.remaining() < sizeof(magic)) rd.fail("not a wayfinder route file (too short)");
  rd.bytes(magic, sizeof(magic), "magic");
  if (std::memcmp(magic, kMagic, sizeof(magic)) != 0) rd.fail("not a wayfinder route file");
  const auto version = rd.get<uint32_t>("version");
  if (version < 1 || version > kVersion) {
    rd.fail("route file version " + std::to_string(version) + " is not supported (expected 1 to " +
            std::to_string(kVersion) + ")");
  }
  Route r;
  RouteGeometry& g = r.geom;
  int* fields[] = {&g.image_width,   &g.image_height, &g.view_width,   &g.desc_width,
                   &g.desc_height,   &g.thumb_width,  &g.thumb_height, &g.patch_size,
                   &g.hog.cell_size, &g.hog.bins,     &g.hog_dim};
  for (int* f : fields) *f = rd.get<int32_t>("header");
  g.fx = rd.get<double>("header");
  if (version >= 2) {
    g.fy = rd.get<double>("header");
    g.cx = rd.get<double>("header");
    g.cy = rd.get<double>("header");
  } else {
    g.fy = g.fx;
    g.cx = 0.5 * g.image_width;
    g.cy = 0.5 * g.image_height;
  }
  g.hog.clip = rd.get<float>("header");
  g.hog.epsilon = rd.get<float>("header");
  for (int* f : fields) {
    if (*f <= 0 || *f > 1'000'000) rd.fail("corrupt route header");
  }
  if (!(g.fx > 0.0) || !(g.fy > 0.0) || !std::isfinite(g.cx) || !std::isfinite(g.cy) ||
      !g.hog.validate().empty() ||
      g.hog_dim !=
          (g.desc_width / g.hog.cell_size) * (g.desc_height / g.hog.cell_size) * g.hog.bins ||
      g.view_width > g.image_width) {
    rd.fail("corrupt route header");
  }
  r.source = rd.str("source");
  const auto n = rd.get<uint64_t>("place count");
  const uint64_t per_place_floats = static_cast<uint64_t>(g.hog_dim) + g.thumb_dim();
  if (n == 0 || n > rd.remaining() / (per_place_floats * sizeof(float))) {
    rd.fail(n == 0 ? "route has no places" : "truncated route file (place count too large)");
  }
  r.places.resize(n);
  for (RoutePlace& p : r.places) {
    p.t_ns = rd.get<int64_t>("place");
    p.source_index = rd.get<int32_t>("place");
    p.distance_m = rd.get<double>("place");
    const auto flags = rd.get<uint8_t>("place");
    if (flags & ~3u) rd.fail("corrupt place record");
    if (flags & 1) {
      Eigen::Vector3d v;
      for (int k = 0; k < 3; ++k) v[k] = rd.get<double>("place position");
      p.p_world = v;
    }
    if (flags & 2) {
      double q[4];
      for (double& v : q) v = rd.get<double>("place orientation");
      p.q_world_cam = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    }
  }
  r.hog.resize(n * g.hog_dim);
  rd.bytes(r.hog.data(), r.hog.size() * sizeof(float), "descriptors");
  r.thumbs.resize(n * g.thumb_dim());
  rd.bytes(r.thumbs.data(), r.thumbs.size() * sizeof(float), "thumbnails");
  if (version >= 3) {
    g.depth_width = rd.get<int32_t>("depth grid size");
    g.depth_height = rd.get<int32_t>("depth grid size");
    if (g.depth_width < 0 || g.depth_height < 0 || g.depth_width > g.desc_width ||
        g.depth_height > g.desc_height || (g.depth_width == 0) != (g.depth_height == 0)) {
      rd.fail("corrupt route file (depth grid size)");
    }
    if (g.depth_dim() > 0) {
      const uint64_t floats = n * static_cast<uint64_t>(g.depth_dim());
      if (floats > rd.remaining() / sizeof(float)) rd.fail("truncated route file (depth)");
      r.inv_depth.resize(floats);
      rd.bytes(r.inv_depth.data(), r.inv_depth.size() * sizeof(float), "depth");
    }
  }
  if (version >= 4) {
    const auto feats = rd.get<uint8_t>("feature flag");
    if (feats > 1) rd.fail("corrupt route file (feature flag)");
    if (feats) {
      if (n > rd.remaining() / sizeof(uint32_t)) rd.fail("truncated route file (features)");
      r.feature_start.assign(1, 0);
      uint64_t total = 0;
      for (uint64_t i = 0; i < n; ++i) {
        total += rd.get<uint32_t>("feature count");
        if (total > rd.remaining() / 44) rd.fail("truncated route file (features)");
        r.feature_start.push_back(static_cast<uint32_t>(total));
      }
      r.feature_xyz.resize(3 * total);
      rd.bytes(r.feature_xyz.data(), r.feature_xyz.size() * sizeof(float), "feature points");
      r.feature_desc.resize(32 * total);
      rd.bytes(r.feature_desc.data(), r.feature_desc.size(), "feature descriptors");
      for (float v : r.feature_xyz) {
        if (!std::isfinite(v)) rd.fail("corrupt route file (feature point)");
      }
    }
  }
  char trailer[4];
  rd.bytes(trailer, sizeof(trailer), "end marker");
  if (std::memcmp(trailer, kTrailer, sizeof(trailer)) != 0 || rd.remaining() != 0) {
    rd.fail("corrupt route file (bad end marker)");
  }
  return r;
}

}  // namespace wayfinder::place
