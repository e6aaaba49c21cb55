// The person detector adapts to a rendered site (EER-ASSL, issue 5): samples labelled by the
// motion evidence of one run, scored against the renderer's person masks on another run.
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/sequence.h>
#include <wayfinder/slam/site_samples.h>
#include <wayfinder/vision/person_adaptation.h>
#include <wayfinder/vision/person_detector.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;
namespace wm = wayfinder::map;
namespace wv = wayfinder::vision;

namespace {

struct Site {
  wm::FloorPlan plan;
  ws::PlannedPath path;
  std::unique_ptr<ws::SimWorld> world;
};

// walking_halfsphere (library reading table), every walker crossing the view in 4 s.
std::unique_ptr<Site> makeSite(uint64_t seed) {
  auto s = std::make_unique<Site>();
  const ws::Preset* p = ws::findPreset("walking_halfsphere");
  s->plan = wm::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/" + p->building +
                              ".json");
  s->path = ws::planPath(s->plan, *p, seed);
  ws::SequenceParams sp;
  sp.duration_s = 4.0;
  sp.people = 8;
  sp.seed = seed;
  sp.crowd.crossing_fraction = 1.0;
  s->world = ws::SimWorld::make(s->plan, s->path, sp);
  return s;
}

wv::DetectionCounts score(ws::SimWorld& world, const wv::LinearHogModel& model) {
  wv::HogPersonParams hp;
  hp.image_scale = 0.5;
  hp.svm = model.w;
  wv::HogPersonDetector det(hp);
  wv::DetectionEvalParams ep;
  ep.min_person_height_px = 200;  // detectable at half scale (window 128 px there)
  wv::DetectionCounts c;
  for (double t = 0.1; t < 4.0; t += 0.4) {
    const auto& fb = world.render(t);
    std::vector<cv::Rect> boxes;
    for (const auto& d : det.detect(fb.color, cv::Mat(), world.camera())) boxes.push_back(d.box);
    c += wv::scoreDetections(boxes, fb.mask, ep);
  }
  return c;
}

TEST(CrowdAdaptation, MotionLabelledSamplesRaiseDetectorRecallOnTheSite) {
  auto train = makeSite(1);
  wayfinder::slam::SiteSampleCollector collector({}, train->world->camera());
  std::vector<wv::PersonSample> samples;
  int right = 0;
  for (int i = 0; i < 60; ++i) {  // 15 frames/s
    const auto& fb = train->world->render(i / 15.0);
    for (auto& s : collector.add(fb.color, fb.depth, i)) {
      const double person = cv::countNonZero(fb.mask(s.box)) / static_cast<double>(s.box.area());
      right += (person >= 0.15) == (s.label > 0);
      samples.push_back(std::move(s));
    }
  }
  int pos = 0;
  for (const auto& s : samples) pos += s.label > 0;
  ASSERT_GE(pos, 10) << "the motion evidence found too few walkers";
  ASSERT_GE(static_cast<int>(samples.size()) - pos, 50);
  EXPECT_GT(right, 0.8 * samples.size());  // pseudo-labels mostly agree with the masks

  const auto initial = wv::LinearHogModel::openCvDefault();
  wv::EerAsslParams ap;
  ap.bins = 3;
  const auto rep = wv::adaptPersonModel(initial, samples, ap);
  EXPECT_GE(rep.kept_bins, 1);

  auto test = makeSite(2);  // the same site, other people
  const auto before = score(*test->world, initial);
  const auto after = score(*test->world, rep.model);
  ASSERT_GE(before.people, 5);
  EXPECT_GT(after.recall(), before.recall() + 0.15)
      << "recall before " << before.recall() << " after " << after.recall();
  EXPECT_GT(after.precision(), 0.1);
  std::printf(
      "samples %zu (%d person), labels right %d; kept %d bins; recall %.3f -> %.3f, "
      "precision %.3f -> %.3f (%d people)\n",
      samples.size(), pos, right, rep.kept_bins, before.recall(), after.recall(),
      before.precision(), after.precision(), before.people);
}

}  // namespace
