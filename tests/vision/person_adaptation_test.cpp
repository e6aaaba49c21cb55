// EER-ASSL adaptation of the linear HOG person model: forward learning on consistent bins,
// rollback on a bin whose labels contradict the evidence, model files, detection scoring.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <random>
#include <wayfinder/core/error.h>
#include <wayfinder/vision/person_adaptation.h>
#include <wayfinder/vision/person_detector.h>
#include "wf_paths.h"

namespace wayfinder::vision {
namespace {

// A blocky figure (head, torso, legs) on a textured background, or background alone.
cv::Mat window(bool person, std::mt19937& rng) {
  std::uniform_int_distribution<int> g(60, 200), j(-6, 6);
  cv::Mat img(kPersonWinH * 2, kPersonWinW * 2, CV_8U, cv::Scalar(g(rng)));
  for (int k = 0; k < 6; ++k) {  // background clutter: shelves and boxes
    const int y = std::uniform_int_distribution<int>(0, img.rows - 10)(rng);
    if (k % 2)
      cv::rectangle(img, cv::Rect(0, y, img.cols, 6), cv::Scalar(g(rng)), -1);
    else
      cv::rectangle(img, cv::Rect(j(rng) + 40, y, 50, 30), cv::Scalar(g(rng)), -1);
  }
  if (person) {
    const int cx = img.cols / 2 + j(rng), c = g(rng) / 4;
    cv::circle(img, {cx, 52 + j(rng)}, 14, cv::Scalar(c), -1);
    cv::rectangle(img, cv::Rect(cx - 22, 70, 44, 80), cv::Scalar(c), -1);
    cv::rectangle(img, cv::Rect(cx - 20, 150, 16, 80 + j(rng)), cv::Scalar(c), -1);
    cv::rectangle(img, cv::Rect(cx + 4 + j(rng) / 2, 150, 16, 80), cv::Scalar(c), -1);
  }
  cv::Mat noise(img.size(), CV_8U);
  cv::randn(noise, 0, 8);
  return img + noise;
}

std::vector<PersonSample> makeSamples(int frames, int per_frame, int first_frame, bool flip,
                                      unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<PersonSample> out;
  for (int f = 0; f < frames; ++f)
    for (int k = 0; k < per_frame; ++k) {
      const bool person = k % 3 == 0;
      const cv::Mat img = window(person, rng);
      PersonSample s;
      s.hog = personWindowHog(img, cv::Rect(0, 0, img.cols, img.rows));
      s.label = (person != flip) ? 1 : -1;
      s.frame = first_frame + f;
      out.push_back(std::move(s));
    }
  return out;
}

TEST(PersonAdaptation, ForwardLearningImprovesOnFreshSamples) {
  const auto train = makeSamples(40, 6, 0, false, 1);
  const auto test = makeSamples(20, 6, 0, false, 2);
  const auto initial = LinearHogModel::openCvDefault();
  EerAsslParams p;
  p.bins = 4;
  p.picks_per_bin = 20;
  const AsslReport rep = adaptPersonModel(initial, train, p);
  ASSERT_EQ(rep.bins.size(), 4u);
  EXPECT_GE(rep.kept_bins, 1);
  EXPECT_TRUE(rep.bins[0].kept);  // the default SVM does not know these figures
  for (const auto& b : rep.bins) {
    EXPECT_GT(b.held_back, 0);
    EXPECT_EQ(b.picked_pos + b.picked_neg, 20);
    if (b.kept) {
      EXPECT_GT(b.score_after, b.score_before);
    }
  }
  const double acc_before = balancedAccuracy(initial, test);
  const double acc_after = balancedAccuracy(rep.model, test);
  EXPECT_LT(acc_before, 0.8) << "the default SVM already knows these figures";
  EXPECT_GT(acc_after, 0.9);
  EXPECT_GT(acc_after, acc_before + 0.15);
}

TEST(PersonAdaptation, ABinWithContradictingLabelsIsRolledBack) {
  // Bin 0: many consistent samples; bin 1: few, with every label flipped (bad evidence).
  auto samples = makeSamples(20, 9, 0, false, 3);
  const auto bad = makeSamples(20, 3, 20, true, 4);
  samples.insert(samples.end(), bad.begin(), bad.end());
  EerAsslParams p;
  p.bins = 2;
  p.picks_per_bin = 20;
  const auto initial = LinearHogModel::openCvDefault();
  const AsslReport rep = adaptPersonModel(initial, samples, p);
  ASSERT_EQ(rep.bins.size(), 2u);
  EXPECT_TRUE(rep.bins[0].kept);
  EXPECT_FALSE(rep.bins[1].kept);
  EXPECT_LE(rep.bins[1].score_after, rep.bins[1].score_before);
  EXPECT_EQ(rep.kept_bins, 1);
  // The model is the one of bin 0 alone: the rollback restored it exactly.
  const std::vector<PersonSample> first(samples.begin(), samples.begin() + 20 * 9);
  EerAsslParams p1 = p;
  p1.bins = 1;
  const AsslReport only0 = adaptPersonModel(initial, first, p1);
  EXPECT_EQ(rep.model.w, only0.model.w);
  EXPECT_EQ(rep.training_samples, 20);
}

TEST(PersonAdaptation, OneLabelOnlyIsRolledBackAndBadInputThrows) {
  auto samples = makeSamples(10, 3, 0, false, 5);
  for (auto& s : samples) s.label = -1;
  const auto initial = LinearHogModel::openCvDefault();
  const AsslReport rep = adaptPersonModel(initial, samples, {});
  EXPECT_EQ(rep.kept_bins, 0);
  EXPECT_EQ(rep.model.w, initial.w);
  EerAsslParams bad;
  bad.holdout_fraction = 1.0;
  EXPECT_THROW(adaptPersonModel(initial, samples, bad), InputError);
  samples[0].hog.pop_back();
  EXPECT_THROW(adaptPersonModel(initial, samples, {}), InputError);
  samples[0].hog.push_back(0);
  samples[1].label = 0;
  EXPECT_THROW(adaptPersonModel(initial, samples, {}), InputError);
}

TEST(PersonAdaptation, ModelFilesRoundTripAndBadOnesAreRefused) {
  const std::string dir = std::string(WAYFINDER_BINARY_DIR) + "/test_vision_out";
  std::filesystem::create_directories(dir);
  auto m = LinearHogModel::openCvDefault();
  m.w[5] = 0.25f;
  saveLinearHogModel(m, dir + "/model.yml");
  EXPECT_EQ(loadLinearHogModel(dir + "/model.yml").w, m.w);
  EXPECT_THROW(loadLinearHogModel(dir + "/missing.yml"), IoError);
  std::ofstream(dir + "/short.yml") << "%YAML:1.0\nhog_svm: [1, 2, 3]\n";
  EXPECT_THROW(loadLinearHogModel(dir + "/short.yml"), InputError);
  HogPersonParams hp;
  hp.svm = {1.f, 2.f};
  EXPECT_THROW(HogPersonDetector{hp}, InputError);
  hp.svm = m.w;
  EXPECT_EQ(HogPersonDetector{hp}.name(), "hog-adapted");
}

TEST(DetectionScore, MatchesBoxesToPeopleOneToOne) {
  cv::Mat ids = cv::Mat::zeros(480, 640, CV_8U);
  ids(cv::Rect(100, 100, 60, 200)).setTo(1);  // a person
  ids(cv::Rect(400, 150, 50, 160)).setTo(2);  // another
  ids(cv::Rect(600, 10, 10, 20)).setTo(3);    // too small to count
  const std::vector<cv::Rect> boxes = {
      {90, 80, 100, 240},   // person 1
      {95, 90, 90, 220},    // person 1 again: a duplicate, false positive
      {250, 100, 80, 160},  // background
      {595, 5, 20, 30}};    // the small person: not scored
  const auto c = scoreDetections(boxes, ids);
  EXPECT_EQ(c.people, 2);
  EXPECT_EQ(c.detections, 3);
  EXPECT_EQ(c.true_positives, 1);
  EXPECT_EQ(c.found, 1);
  EXPECT_NEAR(c.precision(), 1.0 / 3, 1e-9);
  EXPECT_NEAR(c.recall(), 0.5, 1e-9);
  EXPECT_TRUE(std::isnan(scoreDetections({}, ids).precision()));
}

}  // namespace
}  // namespace wayfinder::vision
