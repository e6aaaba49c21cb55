// BowLoopDetector on a SLAM map whose keyframes walk past 40 distinct places, then
// return to places 0..5: no candidate during the first pass, and the revisit is reported once
// three consecutive keyframes agree.
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <wayfinder/core/error.h>
#include <wayfinder/place/bow_loop_detector.h>

namespace wayfinder::place {
namespace {

cv::Mat placeDescriptors(int place, std::mt19937& noise) {
  std::mt19937 rng(1000 + place);
  cv::Mat d(300, 32, CV_8U);
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < 32; ++c) d.at<uint8_t>(r, c) = static_cast<uint8_t>(rng() & 0xff);
  for (int r = 0; r < d.rows; ++r) d.at<uint8_t>(r, noise() % 32) ^= 1u << (noise() % 8);
  return d;
}

slam::KeyFrame keyFrameOf(int place, std::mt19937& noise) {
  slam::KeyFrame kf;
  // A view spans two places, so consecutive keyframes share half their features.
  cv::vconcat(placeDescriptors(place, noise).rowRange(0, 150),
              placeDescriptors(place + 1, noise).rowRange(0, 150), kf.features.descriptors);
  const size_t n = static_cast<size_t>(kf.features.descriptors.rows);
  kf.features.keypoints.resize(n);
  kf.features.undist.resize(n);
  kf.features.depth.assign(n, 1.f);
  kf.features.u_right.assign(n, 0.f);
  kf.features.dynamic.assign(n, 0);
  kf.points.assign(n, slam::kNoId);
  return kf;
}

TEST(BowLoopDetector, FindsTheRevisitAfterConsecutiveAgreement) {
  std::mt19937 noise(3);
  std::vector<cv::Mat> training;
  for (int p = 0; p <= 40; ++p) training.push_back(placeDescriptors(p, noise));
  VocabularyParams vp;
  vp.branching = 8;
  vp.depth = 3;
  auto voc = std::make_shared<const Vocabulary>(Vocabulary::train(training, vp));
  BowLoopDetector det(voc);
  slam::Map map;
  std::vector<int> place_of;
  auto add = [&](int place) {
    slam::KeyFrame kf = keyFrameOf(place, noise);
    const slam::KeyFrameId prev = static_cast<slam::KeyFrameId>(place_of.size()) - 1;
    if (prev >= 0) kf.covisibility[prev] = 100;  // consecutive keyframes share points
    const slam::KeyFrameId id = map.addKeyFrame(std::move(kf));
    if (prev >= 0) map.keyFrame(prev)->covisibility[id] = 100;
    place_of.push_back(place);
    return id;
  };
  for (int p = 0; p < 40; ++p) {
    const slam::KeyFrameId id = add(p);
    EXPECT_TRUE(det.detect(map, id).empty()) << "keyframe " << id;
  }
  std::vector<std::vector<slam::KeyFrameId>> found;
  for (int p = 0; p < 6; ++p) found.push_back(det.detect(map, add(p)));
  // Consistency needs three keyframes in a row: the first two report nothing.
  EXPECT_TRUE(found[0].empty());
  EXPECT_TRUE(found[1].empty());
  ASSERT_FALSE(found[2].empty());
  EXPECT_NEAR(static_cast<double>(found[2].front()), 2.0, 1.0);
  for (size_t i = 2; i < found.size(); ++i)
    for (slam::KeyFrameId c : found[i]) EXPECT_LE(std::abs(place_of[c] - static_cast<int>(i)), 1);
  EXPECT_EQ(det.index().size(), 46u);
  // After a closed loop the history is forgotten.
  det.loopClosed(45);
  EXPECT_TRUE(det.detect(map, add(6)).empty());
}

TEST(BowLoopDetector, RejectsAnEmptyVocabularyAndBadParams) {
  EXPECT_THROW(BowLoopDetector(std::make_shared<const Vocabulary>()), InputError);
  BowLoopDetectorParams p;
  p.min_keyframe_gap = 0;
  EXPECT_NE(p.validate().find("min_keyframe_gap"), std::string::npos);
}

}  // namespace
}  // namespace wayfinder::place
