#include <gtest/gtest.h>

#include <algorithm>
#include <wayfinder/core/error.h>
#include <wayfinder/vision/feature_matcher.h>
#include <wayfinder/vision/orb_extractor.h>

#include <opencv2/imgproc.hpp>

using namespace wayfinder;

namespace {
cv::Mat texturedImage(int seed = 3) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(120));
  cv::RNG rng(seed);
  for (int i = 0; i < 1500; ++i) {
    const cv::Point c(rng.uniform(0, 640), rng.uniform(0, 480));
    cv::circle(img, c, rng.uniform(2, 12), cv::Scalar(rng.uniform(0, 256)), -1);
  }
  return img;
}
}  // namespace

TEST(OrbExtractor, KeepsAboutTheTargetSpreadOverTheImage) {
  vision::OrbExtractor ex;
  const auto f = ex.extract(texturedImage(), cv::Mat(), PinholeCamera{});
  EXPECT_GE(f.size(), 900u);
  EXPECT_LE(f.size(), 1000u);
  EXPECT_EQ(f.descriptors.rows, static_cast<int>(f.size()));
  int quadrant[4] = {0, 0, 0, 0};
  int levels_above0 = 0;
  for (const auto& kp : f.keypoints) {
    ++quadrant[(kp.pt.x >= 320) + 2 * (kp.pt.y >= 240)];
    levels_above0 += kp.octave > 0;
  }
  for (int q : quadrant) EXPECT_GT(q, static_cast<int>(f.size()) / 8) << "features not spread";
  EXPECT_GT(levels_above0, 50) << "pyramid levels unused";
}

TEST(OrbExtractor, AttachesOnlyValidDepth) {
  vision::OrbExtractor ex;
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(2.0f));
  depth(cv::Rect(0, 0, 320, 480)).setTo(0.0f);             // no reading
  depth(cv::Rect(320, 0, 320, 100)).setTo(std::nanf(""));  // invalid
  const auto f = ex.extract(texturedImage(), depth, PinholeCamera{});
  int with = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const auto& p = f.keypoints[i].pt;
    if (p.x < 319.5f || p.y < 99.5f) {
      EXPECT_EQ(f.depth[i], 0.0f) << "keypoint " << i << " at " << p;
    } else if (p.x > 320.5f && p.y > 100.5f) {
      EXPECT_FLOAT_EQ(f.depth[i], 2.0f);
      EXPECT_NEAR(f.u_right[i], f.undist[i].x() - 40.0 / 2.0, 1e-3);
      ++with;
    }
  }
  EXPECT_GT(with, 200);
}

TEST(OrbExtractor, UndistortsCoordinates) {
  PinholeCamera cam;
  cam.distortion.k1 = 0.2;
  vision::OrbExtractor ex;
  const auto f = ex.extract(texturedImage(), cv::Mat(), cam);
  ASSERT_GT(f.size(), 100u);
  double moved = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    // Level-l coordinates are re-centred by 0.5 (1.2^l - 1) px before undistortion.
    const double shift = 0.5 * (std::pow(1.2, f.keypoints[i].octave) - 1.0);
    const Eigen::Vector2d px(f.keypoints[i].pt.x + shift, f.keypoints[i].pt.y + shift);
    const auto back = cam.undistortPixel(px);
    EXPECT_NEAR((back - f.undist[i]).norm(), 0.0, 1e-9);
    moved = std::max(moved, (px - f.undist[i]).norm());
  }
  EXPECT_GT(moved, 5.0);
}

TEST(OrbExtractor, WeakTextureIsFoundAtTheLowThreshold) {
  // Contrast 10 grey levels: below the main FAST threshold (20), above the low one (7).
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(120));
  cv::RNG rng(4);
  for (int i = 0; i < 1500; ++i) {
    const cv::Point c(rng.uniform(0, 640), rng.uniform(0, 480));
    cv::circle(img, c, rng.uniform(2, 12), cv::Scalar(rng.uniform(0, 2) ? 130 : 110), -1);
  }
  vision::OrbExtractorParams only_main;
  only_main.fast_min_threshold = only_main.fast_threshold;
  EXPECT_LT(vision::OrbExtractor(only_main).extract(img, cv::Mat(), PinholeCamera{}).size(), 50u);
  const auto f = vision::OrbExtractor().extract(img, cv::Mat(), PinholeCamera{});
  EXPECT_GT(f.size(), 500u);
}

TEST(OrbExtractor, ReservesAShareForKeypointsWithDepth) {
  // Strong texture far away (no depth) in the top two thirds, weak texture (contrast 10)
  // within range in the bottom third: the strongest corners are all without depth.
  cv::Mat img = texturedImage(5);
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0.0f));
  depth.rowRange(320, 480).setTo(2.0f);
  cv::Mat bottom = img.rowRange(320, 480);
  bottom.setTo(120);
  cv::RNG rng(6);
  for (int i = 0; i < 500; ++i) {
    const cv::Point c(rng.uniform(0, 640), rng.uniform(0, 160));
    cv::circle(bottom, c, rng.uniform(2, 12), cv::Scalar(rng.uniform(0, 2) ? 130 : 110), -1);
  }
  const auto withDepth = [](const vision::Features& f) {
    return std::count_if(f.depth.begin(), f.depth.end(), [](float d) { return d > 0; });
  };
  vision::OrbExtractorParams none;
  none.min_depth_share = 0;
  const auto f0 = vision::OrbExtractor(none).extract(img, depth, PinholeCamera{});
  const auto f1 = vision::OrbExtractor().extract(img, depth, PinholeCamera{});
  EXPECT_LT(withDepth(f0), 120) << "the test scene should starve depth without the reserve";
  EXPECT_GE(withDepth(f1), 300) << "30% of 1000 reserved for keypoints with depth";
  EXPECT_GE(f1.size(), 900u);
  // Depth that covers everything changes nothing about the count.
  const cv::Mat all(480, 640, CV_32FC1, cv::Scalar(2.0f));
  EXPECT_GE(vision::OrbExtractor().extract(texturedImage(), all, PinholeCamera{}).size(), 900u);
}

TEST(OrbExtractor, OrientationMakesDescriptorsRotationInvariant) {
  // The same scene rotated by 90 degrees: matches must map through the rotation.
  const cv::Mat a = texturedImage(7)(cv::Rect(80, 0, 480, 480)).clone();
  cv::Mat b;
  cv::rotate(a, b, cv::ROTATE_90_CLOCKWISE);
  vision::OrbExtractor ex;
  const auto fa = ex.extract(a, cv::Mat(), PinholeCamera{});
  const auto fb = ex.extract(b, cv::Mat(), PinholeCamera{});
  const auto matches = vision::matchBruteForce(fa.descriptors, {}, fb.descriptors, {});
  ASSERT_GT(matches.size(), 200u);
  int good = 0;
  for (const auto& m : matches) {
    // Clockwise rotation: (x, y) -> (479 - y, x).
    const Eigen::Vector2d expect(479.0 - fa.undist[m.a].y(), fa.undist[m.a].x());
    good += (fb.undist[m.b] - expect).norm() < 3.0;
  }
  EXPECT_GT(good, 0.85 * matches.size());
}

TEST(OrbExtractor, BlackImageGivesNoFeatures) {
  vision::OrbExtractor ex;
  const auto f = ex.extract(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), cv::Mat(), PinholeCamera{});
  EXPECT_EQ(f.size(), 0u);
}

TEST(OrbExtractor, RejectsBadParams) {
  vision::OrbExtractorParams p;
  p.scale_factor = 0.9;
  EXPECT_FALSE(p.validate().empty());
  EXPECT_THROW(vision::OrbExtractor{p}, InputError);
}

TEST(FeatureMatcher, MatchesShiftedImageAndQueriesGrid) {
  vision::OrbExtractor ex;
  const cv::Mat a = texturedImage(5);
  cv::Mat b;
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 7, 0, 1, -4);
  cv::warpAffine(a, b, shift, a.size());
  const auto fa = ex.extract(a, cv::Mat(), PinholeCamera{});
  const auto fb = ex.extract(b, cv::Mat(), PinholeCamera{});
  const auto matches = vision::matchBruteForce(fa.descriptors, {}, fb.descriptors, {});
  ASSERT_GT(matches.size(), 300u);
  int good = 0;
  for (const auto& m : matches) {
    const auto d = fb.undist[m.b] - fa.undist[m.a];
    good += std::abs(d.x() - 7) < 2.0 && std::abs(d.y() + 4) < 2.0;
  }
  EXPECT_GT(good, 0.9 * matches.size());
  const vision::FeatureGrid grid(fb, 640, 480);
  const auto near = grid.inArea(fb, 320, 240, 30);
  for (int i : near) {
    EXPECT_LE(std::abs(fb.undist[i].x() - 320), 30);
    EXPECT_LE(std::abs(fb.undist[i].y() - 240), 30);
  }
  int brute = 0;
  for (size_t i = 0; i < fb.size(); ++i)
    brute += std::abs(fb.undist[i].x() - 320) <= 30 && std::abs(fb.undist[i].y() - 240) <= 30;
  EXPECT_EQ(static_cast<int>(near.size()), brute);
  uint8_t x[32] = {0}, y[32] = {0};
  y[0] = 0xff;
  y[31] = 0x01;
  EXPECT_EQ(vision::descriptorDistance(x, y), 9);
}
