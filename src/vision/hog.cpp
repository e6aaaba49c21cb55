#include <wayfinder/vision/hog.h>

#include <wayfinder/core/error.h>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgproc.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace wayfinder::vision {

std::string HogParams::validate() const {
  if (cell_size < 2) return "hog cell_size must be >= 2 pixels";
  if (bins < 2 || bins > 36) return "hog bins must be in 2..36";
  if (!(clip > 0.0f)) return "hog clip must be > 0";
  if (!(epsilon > 0.0f)) return "hog epsilon must be > 0";
  return "";
}

HogGradients computeHogGradients(const cv::Mat& image, const HogParams& params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  if (image.empty()) throw InputError("hog: empty image");
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 1) {
    grey = image;
  } else {
    throw InputError("hog: image must be grey or BGR");
  }
  cv::Mat g;
  grey.convertTo(g, CV_32F, grey.depth() == CV_8U ? 1.0 / 255.0 : 1.0);
  HogGradients out;
  out.width = g.cols;
  out.height = g.rows;
  out.bins = params.bins;
  const size_t n = static_cast<size_t>(g.cols) * g.rows;
  out.b0.resize(n);
  out.b1.resize(n);
  out.w0.resize(n);
  out.w1.resize(n);
  const int nb = params.bins;
  const float bin_width = static_cast<float>(M_PI) / static_cast<float>(nb);
  // Central differences with replicated borders (direct loops: cv::filter2D's set-up costs
  // more than the filtering on the small views of the heading scan), then magnitude and
  // angle in one vectorized pass (cv::cartToPolar: angle accurate to about 0.3 degrees, far
  // below a bin).
  const int w = g.cols, h = g.rows;
  cv::Mat gx(h, w, CV_32F), gy(h, w, CV_32F), mag, ang;
  for (int y = 0; y < h; ++y) {
    const float* r = g.ptr<float>(y);
    const float* up = g.ptr<float>(std::max(y - 1, 0));
    const float* dn = g.ptr<float>(std::min(y + 1, h - 1));
    float* ox = gx.ptr<float>(y);
    float* oy = gy.ptr<float>(y);
    ox[0] = r[std::min(1, w - 1)] - r[0];
    int x = 1;
#if defined(__SSE2__)
    // Four pixels per step (-O2 leaves these loops scalar).
    for (; x + 5 <= w; x += 4) {
      _mm_storeu_ps(ox + x, _mm_sub_ps(_mm_loadu_ps(r + x + 1), _mm_loadu_ps(r + x - 1)));
    }
#endif
    for (; x + 1 < w; ++x) ox[x] = r[x + 1] - r[x - 1];
    if (w > 1) ox[w - 1] = r[w - 1] - r[w - 2];
    x = 0;
#if defined(__SSE2__)
    for (; x + 4 <= w; x += 4) {
      _mm_storeu_ps(oy + x, _mm_sub_ps(_mm_loadu_ps(dn + x), _mm_loadu_ps(up + x)));
    }
#endif
    for (; x < w; ++x) oy[x] = dn[x] - up[x];
  }
  cv::cartToPolar(gx, gy, mag, ang, false);
  const float pi = static_cast<float>(M_PI);
  for (int y = 0; y < h; ++y) {
    const float* m = mag.ptr<float>(y);
    const float* a = ang.ptr<float>(y);
    const size_t row = static_cast<size_t>(y) * w;
    int x = 0;
#if defined(__SSE2__)
    // The scalar loop below, four pixels per step, with the same float operations (so the
    // same votes bit for bit).
    const __m128 vpi = _mm_set1_ps(pi), vbw = _mm_set1_ps(bin_width);
    const __m128 half = _mm_set1_ps(0.5f), one = _mm_set1_ps(1.0f), zero_ps = _mm_setzero_ps();
    const __m128i vnb = _mm_set1_epi32(nb), ione = _mm_set1_epi32(1);
    const __m128i izero = _mm_setzero_si128();
    for (; x + 4 <= w; x += 4) {
      const size_t i = row + x;
      const __m128 mv = _mm_loadu_ps(m + x);
      __m128 an = _mm_loadu_ps(a + x);
      an = _mm_sub_ps(an, _mm_and_ps(_mm_cmpge_ps(an, vpi), vpi));
      an = _mm_andnot_ps(_mm_cmpge_ps(an, vpi), an);
      const __m128 pos = _mm_sub_ps(_mm_div_ps(an, vbw), half);
      const __m128i b0 = _mm_sub_epi32(_mm_cvttps_epi32(_mm_add_ps(pos, one)), ione);
      const __m128 frac = _mm_sub_ps(pos, _mm_cvtepi32_ps(b0));
      const __m128 keep = _mm_cmpgt_ps(mv, zero_ps);  // !zero
      const __m128i keepi = _mm_castps_si128(keep);
      // b0 < 0 ? b0 + nb : b0; b0 + 1 >= nb ? b0 + 1 - nb : b0 + 1.
      const __m128i b0w = _mm_add_epi32(b0, _mm_and_si128(_mm_cmplt_epi32(b0, izero), vnb));
      const __m128i b1 = _mm_add_epi32(b0, ione);
      const __m128i b1w = _mm_sub_epi32(b1, _mm_andnot_si128(_mm_cmplt_epi32(b1, vnb), vnb));
      const __m128i p0 = _mm_and_si128(b0w, keepi), p1 = _mm_and_si128(b1w, keepi);
      const __m128i bytes = _mm_packus_epi16(_mm_packs_epi32(p0, p1), izero);
      const int32_t lo = _mm_cvtsi128_si32(bytes), hi = _mm_cvtsi128_si32(_mm_srli_si128(bytes, 4));
      std::memcpy(&out.b0[i], &lo, 4);
      std::memcpy(&out.b1[i], &hi, 4);
      _mm_storeu_ps(&out.w0[i], _mm_and_ps(keep, _mm_mul_ps(mv, _mm_sub_ps(one, frac))));
      _mm_storeu_ps(&out.w1[i], _mm_and_ps(keep, _mm_mul_ps(mv, frac)));
    }
#endif
    for (; x < w; ++x) {
      const size_t i = row + x;
      float an = a[x];  // [0, 2 pi) -> unsigned orientation in [0, pi)
      an = an >= pi ? an - pi : an;
      an = an >= pi ? 0.0f : an;
      // Linear interpolation between the two nearest bin centres (circular); pos >= -0.5,
      // so truncation of pos + 1 is the floor.
      const float pos = an / bin_width - 0.5f;
      const int b0 = static_cast<int>(pos + 1.0f) - 1;
      const float frac = pos - static_cast<float>(b0);
      const bool zero = !(m[x] > 0.0f);
      out.b0[i] = static_cast<uint8_t>(zero ? 0 : (b0 < 0 ? b0 + nb : b0));
      out.b1[i] = static_cast<uint8_t>(zero ? 0 : (b0 + 1 >= nb ? b0 + 1 - nb : b0 + 1));
      out.w0[i] = zero ? 0.0f : m[x] * (1.0f - frac);
      out.w1[i] = zero ? 0.0f : m[x] * frac;
    }
  }
  return out;
}

HogDescriptor hogWindow(const HogGradients& g, int x0, int y0, int width, int height,
                        const HogParams& params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  WF_ASSERT(g.bins == params.bins, "hog gradients were computed with other bins");
  const int cs = params.cell_size;
  HogDescriptor d;
  d.rows = height / cs;
  d.cols = width / cs;
  d.bins = params.bins;
  if (d.rows < 1 || d.cols < 1) {
    throw InputError("hog: window " + std::to_string(width) + "x" + std::to_string(height) +
                     " is smaller than one " + std::to_string(cs) + "-pixel cell");
  }
  WF_ASSERT(x0 >= 0 && y0 >= 0 && x0 + d.cols * cs <= g.width && y0 + d.rows * cs <= g.height,
            "hog window leaves the image");
  const int nb = params.bins;
  std::vector<float> hist(static_cast<size_t>(d.rows) * d.cols * nb, 0.0f);
  for (int y = 0; y < d.rows * cs; ++y) {
    const size_t row = static_cast<size_t>(y0 + y) * g.width + x0;
    float* cells = &hist[static_cast<size_t>(y / cs) * d.cols * nb];
    for (int c = 0; c < d.cols; ++c, cells += nb) {
      for (size_t i = row + static_cast<size_t>(c) * cs, e = i + cs; i < e; ++i) {
        cells[g.b0[i]] += g.w0[i];
        cells[g.b1[i]] += g.w1[i];
      }
    }
  }
  return normalizeHogCells(std::move(hist), d.rows, d.cols, params);
}

HogDescriptor normalizeHogCells(std::vector<float> hist, int rows, int cols,
                                const HogParams& params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  const int cs = params.cell_size;
  const int nb = params.bins;
  WF_ASSERT(rows >= 1 && cols >= 1 && hist.size() == static_cast<size_t>(rows) * cols * nb,
            "hog cell histograms have the wrong size");
  HogDescriptor d;
  d.rows = rows;
  d.cols = cols;
  d.bins = nb;
  // Energy per cell, then normalize each cell by the energy of its 3x3 neighbourhood.
  std::vector<float> energy(static_cast<size_t>(d.rows) * d.cols, 0.0f);
  for (size_t c = 0; c < energy.size(); ++c) {
    float e = 0.0f;
    for (int b = 0; b < nb; ++b) e += hist[c * nb + b] * hist[c * nb + b];
    energy[c] = e;
  }
  d.values.assign(hist.size(), 0.0f);
  const float eps2 = params.epsilon * params.epsilon * static_cast<float>(cs * cs * cs * cs);
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) {
      float e = 0.0f;
      int n = 0;
      for (int rr = std::max(r - 1, 0); rr <= std::min(r + 1, d.rows - 1); ++rr) {
        for (int cc = std::max(c - 1, 0); cc <= std::min(c + 1, d.cols - 1); ++cc) {
          e += energy[static_cast<size_t>(rr) * d.cols + cc];
          ++n;
        }
      }
      // Scale as if the neighbourhood were 3x3 so border cells are not brighter.
      const float norm = std::sqrt(e * 9.0f / static_cast<float>(n) + eps2);
      const size_t base = (static_cast<size_t>(r) * d.cols + c) * nb;
      for (int b = 0; b < nb; ++b) {
        d.values[base + b] = std::min(hist[base + b] / norm, params.clip);
      }
    }
  }
  return d;
}

HogDescriptor computeHog(const cv::Mat& image, const HogParams& params) {
  const HogGradients g = computeHogGradients(image, params);
  return hogWindow(g, 0, 0, g.width, g.height, params);
}

float meanAbsDiff(const float* a, const float* b, size_t n) {
  if (n == 0) return 0.0f;
  size_t i = 0;
  float sum = 0.0f;
#if defined(__SSE2__)
  // x86-64 always has SSE2: 8 floats per step in two accumulators (|x| = x with the sign
  // bit cleared).
  const __m128 sign = _mm_set1_ps(-0.0f);
  __m128 acc0 = _mm_setzero_ps(), acc1 = _mm_setzero_ps();
  for (; i + 8 <= n; i += 8) {
    acc0 =
        _mm_add_ps(acc0, _mm_andnot_ps(sign, _mm_sub_ps(_mm_loadu_ps(a + i), _mm_loadu_ps(b + i))));
    acc1 = _mm_add_ps(
        acc1, _mm_andnot_ps(sign, _mm_sub_ps(_mm_loadu_ps(a + i + 4), _mm_loadu_ps(b + i + 4))));
  }
  float lanes[4];
  _mm_storeu_ps(lanes, _mm_add_ps(acc0, acc1));
  sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
#endif
  for (; i < n; ++i) sum += std::fabs(a[i] - b[i]);
  return sum / static_cast<float>(n);
}

std::vector<uint8_t> quantizeHog(const float* values, size_t n, float clip) {
  std::vector<uint8_t> out(n);
  const float k = 255.0f / clip;
  for (size_t i = 0; i < n; ++i) {
    out[i] = static_cast<uint8_t>(std::clamp(std::lround(values[i] * k), 0L, 255L));
  }
  return out;
}

uint32_t sumAbsDiffU8(const uint8_t* a, const uint8_t* b, size_t n) {
  size_t i = 0;
  uint32_t sum = 0;
#if defined(__SSE2__)
  __m128i acc = _mm_setzero_si128();
  for (; i + 16 <= n; i += 16) {
    const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i));
    const __m128i y = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + i));
    acc = _mm_add_epi64(acc, _mm_sad_epu8(x, y));  // two 64-bit lane sums
  }
  sum = static_cast<uint32_t>(_mm_cvtsi128_si32(acc)) +
        static_cast<uint32_t>(_mm_cvtsi128_si32(_mm_srli_si128(acc, 8)));
#endif
  for (; i < n; ++i) sum += static_cast<uint32_t>(std::abs(int(a[i]) - int(b[i])));
  return sum;
}

}  // namespace wayfinder::vision
