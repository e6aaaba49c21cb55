// Sensor models. Per-pixel randomness comes from SplitMix64 seeded by (run seed, frame) and a
// table of normal deviates, so frames are reproducible whatever thread renders them.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <wayfinder/sim/sensor.h>

namespace wayfinder::sim {

std::string DepthNoiseParams::validate() const {
  if (sigma_at_1m < 0) return "sigma_at_1m must be >= 0";
  if (!(baseline_m > 0) || !(disparity_step_px > 0))
    return "baseline_m and disparity_step_px must be > 0";
  if (!(edge_jump > 0)) return "edge_jump must be > 0";
  if (dark_drop_prob < 0 || dark_drop_prob > 1 || glossy_drop_prob < 0 || glossy_drop_prob > 1)
    return "drop probabilities must be in [0, 1]";
  if (!(min_range_m >= 0) || !(max_range_m > min_range_m))
    return "need 0 <= min_range_m < max_range_m";
  if (range_fade_m < 0) return "range_fade_m must be >= 0";
  if (!(depth_scale > 0)) return "depth_scale must be > 0";
  return {};
}

std::string ImageNoiseParams::validate() const {
  if (sigma < 0) return "sigma must be >= 0";
  if (exposure_range < 0 || exposure_range > 0.9) return "exposure_range must be in [0, 0.9]";
  if (exposure_gain < 0 || exposure_gain > 3) return "exposure_gain must be in [0, 3]";
  if (exposure_time_s < 0 || exposure_time_s > 0.1) return "exposure_time_s must be in [0, 0.1]";
  return {};
}

SensorModel::SensorModel(const PinholeCamera& camera, const DepthNoiseParams& depth,
                         const ImageNoiseParams& image, uint64_t seed)
    : cam_(camera), dp_(depth), ip_(image), seed_(seed) {
  std::mt19937_64 rng(seed ^ 0xabcdef12345ULL);
  std::normal_distribution<float> N(0.f, 1.f);
  gauss_.resize(1 << 16);
  for (float& g : gauss_) g = N(rng);
  std::uniform_real_distribution<double> U(-1, 1);
  gain_ = ip_.exposure ? 1.0 + ip_.exposure_range * U(rng) : 1.0;
  if (ip_.exposure && ip_.exposure_gain > 0) gain_ = ip_.exposure_gain;
  noise_.create(camera.height + kNoiseMargin, (camera.width + kNoiseMargin) * 3, CV_8S);
  for (int y = 0; y < noise_.rows; ++y)
    for (int x = 0; x < noise_.cols; ++x)
      noise_.at<int8_t>(y, x) = cv::saturate_cast<int8_t>(std::lround(ip_.sigma * N(rng)));
}

cv::Mat SensorModel::depthImage(const FrameBuffers& fb, int64_t frame) const {
  const int W = fb.depth.cols, H = fb.depth.rows;
  cv::Mat out(H, W, CV_16U);
  uint64_t s = seed_ * 0x100000001b3ULL + static_cast<uint64_t>(frame) * 0x9e3779b97f4a7c15ULL + 1;
  const double fb_px = cam_.fx * dp_.baseline_m;
  const bool on = dp_.enabled;
  // Smooth random field for glossy patches: 24-px lattice, bilinear (blob-shaped holes).
  constexpr int kCell = 24;
  const int BW = W / kCell + 2, BH = H / kCell + 2;
  std::vector<float> blocks(BW * BH);
  for (float& b : blocks) b = static_cast<float>(splitmix64(s) >> 40) / static_cast<float>(1 << 24);
  auto field = [&](int x, int y) {
    const float fx = static_cast<float>(x) / kCell, fy = static_cast<float>(y) / kCell;
    const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
    const float tx = fx - x0, ty = fy - y0;
    const float* r0 = &blocks[y0 * BW + x0];
    const float* r1 = r0 + BW;
    return (r0[0] * (1 - tx) + r0[1] * tx) * (1 - ty) + (r1[0] * (1 - tx) + r1[1] * tx) * ty;
  };
  // A field value below this threshold loses depth; the field's distribution is centred
  // (bilinear mixing), so map the probability through a steeper ramp.
  const float glossy_cut =
      0.5f - 0.5f * static_cast<float>(1.0 - 2.0 * dp_.glossy_drop_prob) * 0.6f;
  for (int y = 0; y < H; ++y) {
    const float* d = fb.depth.ptr<float>(y);
    const float* du = fb.depth.ptr<float>(std::max(0, y - 1));
    const float* dd = fb.depth.ptr<float>(std::min(H - 1, y + 1));
    const uint8_t* col = fb.color.ptr<uint8_t>(y);
    const uint8_t* gl = fb.glossy.ptr<uint8_t>(y);
    uint16_t* o = out.ptr<uint16_t>(y);
    for (int x = 0; x < W; ++x) {
      double z = d[x];
      if (z <= 0) {
        o[x] = 0;
        continue;
      }
      if (on) {
        const uint64_t r = splitmix64(s);
        const float u1 = static_cast<float>(r & 0xffffff) / static_cast<float>(1 << 24);
        if (z < dp_.min_range_m) {
          o[x] = 0;
          continue;
        }
        if (dp_.range_fade_m > 0) {
          const double keep = std::clamp(
              (dp_.max_range_m + 0.5 * dp_.range_fade_m - z) / dp_.range_fade_m, 0.0, 1.0);
          if (u1 >= keep) {
            o[x] = 0;
            continue;
          }
        } else if (z > dp_.max_range_m) {
          o[x] = 0;
          continue;
        }
        if (dp_.edge_dropout) {
          const double j = dp_.edge_jump * z;
          const float l = d[std::max(0, x - 1)], rr = d[std::min(W - 1, x + 1)];
          if (std::abs(l - z) > j || std::abs(rr - z) > j || std::abs(du[x] - z) > j ||
              std::abs(dd[x] - z) > j) {
            o[x] = 0;
            continue;
          }
        }
        if (dp_.dark_dropout) {
          const int grey = (col[3 * x] + 2 * col[3 * x + 1] + col[3 * x + 2]) >> 2;
          const float u2 = static_cast<float>((r >> 24) & 0xffff) / 65536.f;
          if (grey < dp_.dark_threshold && u2 < dp_.dark_drop_prob) {
            o[x] = 0;
            continue;
          }
        }
        if (dp_.glossy_dropout && gl[x] && field(x, y) < glossy_cut) {
          o[x] = 0;
          continue;
        }
        z += dp_.sigma_at_1m * z * z * gauss_[(r >> 40) & 0xffff];
        if (dp_.quantize && z > 0) {
          const double disp = std::round(fb_px / z / dp_.disparity_step_px) * dp_.disparity_step_px;
          z = disp > 0 ? fb_px / disp : 0.0;
        }
      }
      const double v = std::round(z * dp_.depth_scale);
      o[x] = static_cast<uint16_t>(std::clamp(v, 0.0, 65535.0));
    }
  }
  return out;
}

cv::Mat SensorModel::colorImage(const FrameBuffers& fb, int64_t frame, double t_s,
                                const Eigen::Vector2d& pixel_motion) const {
  if (!ip_.enabled) return fb.color.clone();
  cv::Mat img = fb.color;
  const double blur_px = pixel_motion.norm() * ip_.exposure_time_s;
  cv::Mat blurred;
  if (ip_.motion_blur && blur_px >= 1.5) {
    const int k = std::min(31, static_cast<int>(std::ceil(blur_px)) | 1);
    cv::Mat kernel = cv::Mat::zeros(k, k, CV_32F);
    const Eigen::Vector2d dir = pixel_motion.normalized();
    const double half = 0.5 * blur_px;
    const int samples = 4 * k;
    for (int i = 0; i < samples; ++i) {
      const double a = -half + blur_px * i / (samples - 1);
      const int kx = static_cast<int>(std::lround(k / 2 + a * dir.x()));
      const int ky = static_cast<int>(std::lround(k / 2 + a * dir.y()));
      if (kx >= 0 && ky >= 0 && kx < k && ky < k) kernel.at<float>(ky, kx) += 1.f;
    }
    kernel /= cv::sum(kernel)[0];
    cv::filter2D(img, blurred, -1, kernel, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
    img = blurred;
  }
  const double g =
      gain_ *
      (ip_.exposure ? 1.0 + 0.03 * std::sin(0.21 * t_s + static_cast<double>(seed_ % 7)) : 1.0);
  // Gain through a lookup table; noise from the precomputed field at a random offset.
  int16_t lut[256];
  for (int v = 0; v < 256; ++v) lut[v] = static_cast<int16_t>(std::lround(std::min(255.0, v * g)));
  uint64_t s =
      seed_ * 0x51ed270b27a4f3ULL + static_cast<uint64_t>(frame) * 0xd1b54a32d192ed03ULL + 7;
  const int ox = static_cast<int>(splitmix64(s) % kNoiseMargin);
  const int oy = static_cast<int>(splitmix64(s) % kNoiseMargin);
  cv::Mat out(img.size(), CV_8UC3);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t* in = img.ptr<uint8_t>(y);
    const int8_t* nz = noise_.ptr<int8_t>(y + oy) + 3 * ox;
    uint8_t* o = out.ptr<uint8_t>(y);
    const int n = img.cols * 3;
    for (int i = 0; i < n; ++i) {
      const int v = lut[in[i]] + nz[i];
      o[i] = static_cast<uint8_t>(v < 0 ? 0 : v > 255 ? 255 : v);
    }
  }
  return out;
}

}  // namespace wayfinder::sim
