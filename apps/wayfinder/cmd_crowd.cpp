// `wayfinder crowd adapt`: adapts the HOG person detector to a site (EER-ASSL, issue 5) from
// the motion evidence of a run, and scores detection precision / recall against the
// simulator's person masks before and after. See docs/crowds.md.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <wayfinder/core/error.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/site_samples.h>
#include <wayfinder/vision/person_adaptation.h>
#include <wayfinder/vision/person_detector.h>

namespace {

using namespace wayfinder;
namespace fs = std::filesystem;

struct AdaptOptions {
  std::string dataset, eval_dataset, save;
  double train_fraction = 0.5;
  int eval_every = 3;
  double detect_scale = 1.0;
  vision::EerAsslParams assl;
};

cv::Mat loadIds(const io::TumDataset& ds, size_t i) {
  const fs::path rgb(ds.frames()[i].rgb_path);
  const fs::path m = fs::path(ds.directory()) / "masks" / rgb.filename();
  cv::Mat ids = cv::imread(m.string(), cv::IMREAD_UNCHANGED);
  if (ids.empty() || ids.type() != CV_8UC1)
    throw IoError("crowd adapt: no person mask " + m.string() +
                  " (give a `wayfinder sim render` folder)");
  return ids;
}

vision::DetectionCounts evaluate(const io::TumDataset& ds, size_t from, size_t to, int every,
                                 const vision::LinearHogModel& model, double scale) {
  vision::HogPersonParams hp;
  hp.image_scale = scale;
  hp.svm = model.w;
  vision::HogPersonDetector det(hp);
  vision::DetectionCounts total;
  for (size_t i = from; i < to; i += static_cast<size_t>(every)) {
    std::vector<cv::Rect> boxes;
    for (const auto& d : det.detect(ds.loadRgb(i), cv::Mat(), ds.camera())) boxes.push_back(d.box);
    total += vision::scoreDetections(boxes, loadIds(ds, i));
  }
  return total;
}

void runAdapt(const AdaptOptions& o) {
  if (!(o.train_fraction > 0 && o.train_fraction <= 1))
    throw InputError("crowd adapt: --train-fraction must be in (0, 1]");
  if (o.eval_every < 1) throw InputError("crowd adapt: --eval-every must be >= 1");
  const auto ds = io::TumDataset::open(o.dataset);
  const size_t n = ds.frames().size();
  const size_t n_train = std::max<size_t>(2, static_cast<size_t>(n * o.train_fraction));
  if (n < 2) throw InputError("crowd adapt: the dataset has fewer than 2 frames");
  // Samples from the motion evidence of the training frames (no ground truth used).
  slam::SiteSampleParams sp;
  slam::SiteSampleCollector collector(sp, ds.camera());
  std::vector<vision::PersonSample> samples;
  int pseudo_right = 0, pos = 0;
  const bool have_masks = fs::is_directory(fs::path(ds.directory()) / "masks");
  for (size_t i = 0; i < std::min(n, n_train); ++i) {
    auto got = collector.add(ds.loadRgb(i), ds.loadDepth(i), static_cast<int>(i));
    if (have_masks && !got.empty()) {
      const cv::Mat ids = loadIds(ds, i);
      for (const auto& s : got) {
        const double person = cv::countNonZero(ids(s.box)) / static_cast<double>(s.box.area());
        pseudo_right += (person >= 0.15) == (s.label > 0);
        pos += s.label > 0;
      }
    }
    for (auto& s : got) samples.push_back(std::move(s));
  }
  std::printf("samples: %zu from frames 0-%zu (%d person, %zu background)", samples.size(),
              n_train - 1, pos, samples.size() - pos);
  if (have_masks && !samples.empty())
    std::printf("; pseudo-labels right vs the masks: %.3f", pseudo_right / double(samples.size()));
  std::printf("\n");
  const auto initial = vision::LinearHogModel::openCvDefault();
  const auto rep = vision::adaptPersonModel(initial, samples, o.assl);
  std::printf("%-4s %-11s %6s %6s %5s %5s %8s %8s %s\n", "bin", "frames", "cands", "held", "+", "-",
              "acc cur", "acc new", "decision");
  for (size_t b = 0; b < rep.bins.size(); ++b) {
    const auto& r = rep.bins[b];
    std::printf("%-4zu %4d-%-6d %6d %6d %5d %5d %8.3f %8.3f %s\n", b, r.first_frame, r.last_frame,
                r.candidates, r.held_back, r.picked_pos, r.picked_neg, r.score_before,
                r.score_after, r.kept ? "forward" : "rollback");
  }
  std::printf("kept %d of %zu bins, %d training samples\n", rep.kept_bins, rep.bins.size(),
              rep.training_samples);
  if (!o.save.empty()) {
    vision::saveLinearHogModel(rep.model, o.save);
    std::printf("model written to %s\n", o.save.c_str());
  }
  // Detection precision / recall against the ground-truth masks on frames not trained on
  // (or on another render).
  std::unique_ptr<io::TumDataset> other;
  if (!o.eval_dataset.empty())
    other = std::make_unique<io::TumDataset>(io::TumDataset::open(o.eval_dataset));
  const io::TumDataset& ev = other ? *other : ds;
  const size_t from = other ? 0 : n_train, to = ev.frames().size();
  if (from >= to) {
    std::printf("no frames left to evaluate on (use --train-fraction < 1 or --eval-dataset)\n");
    return;
  }
  const auto before = evaluate(ev, from, to, o.eval_every, initial, o.detect_scale);
  const auto after = evaluate(ev, from, to, o.eval_every, rep.model, o.detect_scale);
  std::printf("detection vs masks, %s frames %zu-%zu every %d, scale %.2f:\n",
              fs::path(ev.directory()).filename().c_str(), from, to - 1, o.eval_every,
              o.detect_scale);
  for (const auto& [name, c] : {std::pair{"before", before}, std::pair{"after", after}})
    std::printf("  %-7s precision %.3f recall %.3f (%d of %d boxes right, %d of %d people)\n", name,
                c.precision(), c.recall(), c.true_positives, c.detections, c.found, c.people);
}

}  // namespace

void addCommand_crowd(CLI::App& app) {
  auto* crowd = app.add_subcommand("crowd", "Crowd tools: adapt the person detector to a site");
  crowd->require_subcommand(1);
  auto o = std::make_shared<AdaptOptions>();
  auto* a = crowd->add_subcommand(
      "adapt",
      "EER-ASSL: adapt the HOG person detector from a run's motion evidence; score it "
      "against the sim's person masks before and after");
  a->add_option("--dataset", o->dataset, "TUM-format folder (a `wayfinder sim render`)")
      ->required();
  a->add_option("--eval-dataset", o->eval_dataset, "score on this render instead");
  a->add_option("--train-fraction", o->train_fraction,
                "first share of the frames that gives samples; the rest is scored")
      ->capture_default_str();
  a->add_option("--eval-every", o->eval_every, "score every Nth frame")->capture_default_str();
  a->add_option("--detect-scale", o->detect_scale, "image scale for detection, (0, 1]")
      ->capture_default_str();
  a->add_option("--bins", o->assl.bins, "bins of frames")->capture_default_str();
  a->add_option("--picks", o->assl.picks_per_bin, "samples chosen per bin")->capture_default_str();
  a->add_option("--holdout", o->assl.holdout_fraction, "share of each bin held back")
      ->capture_default_str();
  a->add_option("--svm-c", o->assl.svm_c, "C of the linear SVM")->capture_default_str();
  a->add_option("--save", o->save, "write the adapted model (YAML) here");
  a->callback([o] { runAdapt(*o); });
}
