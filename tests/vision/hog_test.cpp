#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/vision/hog.h>
#include <cstdlib>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace wv = wayfinder::vision;

namespace {
// Vertical stripes: gradients point along x, so the energy sits in the 0-degree bin.
cv::Mat stripes(int w, int h, bool vertical) {
  cv::Mat im(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) im.at<uint8_t>(y, x) = (((vertical ? x : y) / 2) % 2) ? 220 : 30;
  return im;
}
}  // namespace

TEST(Hog, SizeFollowsCells) {
  const wv::HogDescriptor d = wv::computeHog(stripes(64, 32, true));
  EXPECT_EQ(d.cols, 8);
  EXPECT_EQ(d.rows, 4);
  EXPECT_EQ(d.bins, 9);
  EXPECT_EQ(d.size(), 8u * 4u * 9u);
}

TEST(Hog, OrientationLandsInTheRightBin) {
  const wv::HogDescriptor v = wv::computeHog(stripes(32, 32, true));
  const wv::HogDescriptor h = wv::computeHog(stripes(32, 32, false));
  // Interior cell (1,1): vertical stripes -> 0/180 deg bins (0 and 8); horizontal -> 90 deg (4).
  const size_t base = (1 * v.cols + 1) * v.bins;
  const float v_edge = v.values[base + 0] + v.values[base + 8];
  EXPECT_GT(v_edge, 0.1f);
  EXPECT_LT(v.values[base + 4], 0.01f);
  EXPECT_GT(h.values[base + 4], 0.1f);
  EXPECT_LT(h.values[base + 0] + h.values[base + 8], 0.01f);
  for (float x : v.values) {
    EXPECT_GE(x, 0.0f);
    EXPECT_LE(x, 0.2f + 1e-6f);
  }
}

TEST(Hog, InvariantToBrightnessAndContrast) {
  cv::Mat im = stripes(64, 32, true);
  cv::Mat noisy(im.size(), CV_8UC1);
  cv::randu(noisy, 0, 40);
  im = im / 2 + noisy;
  cv::Mat dark;
  im.convertTo(dark, CV_8U, 0.5, 10);
  const auto a = wv::computeHog(im), b = wv::computeHog(dark);
  const auto other = wv::computeHog(stripes(64, 32, false));
  const float same = wv::meanAbsDiff(a.values.data(), b.values.data(), a.size());
  const float diff = wv::meanAbsDiff(a.values.data(), other.values.data(), a.size());
  EXPECT_LT(same, 0.01f);
  EXPECT_GT(diff, 5 * same);
}

TEST(Hog, FlatImageIsZeroAndTinyImageThrows) {
  const auto d = wv::computeHog(cv::Mat(32, 32, CV_8UC1, cv::Scalar(128)));
  for (float x : d.values) EXPECT_EQ(x, 0.0f);
  EXPECT_THROW(wv::computeHog(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0))), wayfinder::InputError);
  wv::HogParams bad;
  bad.bins = 1;
  EXPECT_THROW(wv::computeHog(stripes(16, 16, true), bad), wayfinder::InputError);
}

TEST(Hog, MeanAbsDiff) {
  const float a[5] = {1, 2, 3, 4, 5}, b[5] = {1, 0, 3, 8, 0};
  EXPECT_FLOAT_EQ(wv::meanAbsDiff(a, b, 5), (2.0f + 4.0f + 5.0f) / 5.0f);
  EXPECT_FLOAT_EQ(wv::meanAbsDiff(a, b, 0), 0.0f);
}

TEST(Hog, ByteSadMatchesFloatDifference) {
  // 37 values: two 16-byte SSE2 steps and a tail of 5.
  std::vector<float> a(37), b(37);
  for (int i = 0; i < 37; ++i) {
    a[i] = 0.2f * static_cast<float>((i * 7) % 37) / 36.0f;
    b[i] = 0.2f * static_cast<float>((i * 11 + 3) % 37) / 36.0f;
  }
  const std::vector<uint8_t> qa = wv::quantizeHog(a.data(), a.size(), 0.2f);
  const std::vector<uint8_t> qb = wv::quantizeHog(b.data(), b.size(), 0.2f);
  EXPECT_EQ(qa[0], 0);
  EXPECT_EQ(wv::quantizeHog(std::vector<float>{0.2f, 0.3f, -0.1f}.data(), 3, 0.2f),
            (std::vector<uint8_t>{255, 255, 0}));  // clamped
  uint32_t expect = 0;
  for (int i = 0; i < 37; ++i) expect += static_cast<uint32_t>(std::abs(qa[i] - qb[i]));
  EXPECT_EQ(wv::sumAbsDiffU8(qa.data(), qb.data(), qa.size()), expect);
  // As a mean difference it is within half a quantization step of the float one.
  const float bytes = wv::sumAbsDiffU8(qa.data(), qb.data(), 37) * (0.2f / 255.0f) / 37.0f;
  EXPECT_NEAR(bytes, wv::meanAbsDiff(a.data(), b.data(), 37), 0.5f * 0.2f / 255.0f);
  EXPECT_EQ(wv::sumAbsDiffU8(qa.data(), qb.data(), 0), 0u);
}
