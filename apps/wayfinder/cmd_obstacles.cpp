// `wayfinder obstacles --dataset D [--json] [--debug-dir DIR] [--people] [--bench] [--eval]`:
// the obstacle pipeline on a TUM-layout RGB-D folder; prints the warnings per frame, or with
// --eval scores them against the rendered sequence's hazards.txt and groundtruth.txt.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/nav/hazard_eval.h>
#include <wayfinder/nav/obstacle.h>
#include <wayfinder/vision/person_detector.h>

namespace {

using namespace wayfinder;

struct ObstacleOptions {
  std::string dataset;
  bool json = false;
  std::string debug_dir;
  int debug_every = 10;
  bool people = false;
  bool bench = false;
  double goal_bearing_deg = 0.0;
  int max_frames = 0;
  bool eval = false;
  std::string hazards;  // default <dataset>/hazards.txt
  int every = 1;
  std::string poses;  // TUM trajectory of the camera (walking direction), optional
};

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void printEvaluation(const nav::HazardEvaluation& ev, double median_ms) {
  std::printf("%-10s %-8s %6s %6s %9s %9s %7s %4s %s\n", "hazard", "kind", "size_m", "path_m",
              "warned_at", "said_m", "lead_s", "n", "target");
  int req = 0, ok = 0;
  for (const auto& s : ev.hazards) {
    const bool step = s.hazard.kind == "step";
    char at[32] = "-", said[32] = "-", lead[32] = "-";
    if (s.warned) {
      std::snprintf(at, sizeof at, "%.2f m", s.first_true_distance_m);
      std::snprintf(said, sizeof said, "%.1f", s.first_said_distance_m);
      std::snprintf(lead, sizeof lead, "%.2f", s.lead_s);
    }
    const char* target = !s.required ? "not required"
                         : s.pass    ? (step ? "ok (>= 2 m)" : "ok (>= 1 s)")
                                     : (step ? "MISSED (< 2 m)" : "MISSED (< 1 s)");
    std::printf("%-10s %-8s %6.2f %6.2f %9s %9s %7s %4d %s\n", s.hazard.id.c_str(),
                s.hazard.kind.c_str(), s.hazard.height_m, s.path_distance_m, at, said, lead,
                s.warnings, target);
    req += s.required;
    ok += s.required && s.pass;
  }
  std::printf(
      "targets met %d of %d; warnings %d (person %d, wall on the way ahead %d, matching no "
      "hazard %d = %.2f per minute over %.1f s); median %.2f ms per frame\n",
      ok, req, ev.warnings, ev.person_warnings, ev.wall_ahead_warnings, ev.false_warnings,
      ev.falsePerMinute(), ev.duration_s, median_ms);
}

void run(const ObstacleOptions& o) {
  const io::TumDataset ds = io::TumDataset::open(o.dataset);
  std::vector<nav::HazardTruth> truth;
  std::vector<nav::WalkerSample> walker;
  std::vector<nav::SaidWarning> said;
  if (o.eval) {
    truth = nav::readHazardTruth(o.hazards.empty() ? o.dataset + "/hazards.txt" : o.hazards);
    for (const auto& p : io::readTumTrajectory(o.dataset + "/groundtruth.txt")) {
      const Eigen::Vector3d z = p.T_world_body.rotationMatrix().col(2);
      walker.push_back(
          {nsToSeconds(p.t_ns), p.T_world_body.translation().head<2>(), std::atan2(z.y(), z.x())});
    }
    if (walker.empty()) throw InputError(o.dataset + "/groundtruth.txt: no poses");
  }
  if (ds.frames().empty()) throw InputError(o.dataset + ": no colour-depth pairs");
  if (!o.debug_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.debug_dir, ec);
    if (ec) throw IoError(o.debug_dir + ": cannot create (" + ec.message() + ")");
  }
  io::Trajectory poses;
  if (!o.poses.empty()) {
    poses = io::readTumTrajectory(o.poses);
    if (poses.empty()) throw InputError(o.poses + ": no poses");
    std::sort(poses.begin(), poses.end(),
              [](const auto& a, const auto& b) { return a.t_ns < b.t_ns; });
  }
  // The pose nearest in time (within 50 ms), if any.
  auto poseAt = [&](TimeNs t) -> std::optional<SE3> {
    if (poses.empty()) return std::nullopt;
    auto it = std::lower_bound(poses.begin(), poses.end(), t,
                               [](const auto& p, TimeNs v) { return p.t_ns < v; });
    if (it == poses.end() || (it != poses.begin() && t - std::prev(it)->t_ns < it->t_ns - t)) --it;
    if (std::abs(it->t_ns - t) > 50'000'000) return std::nullopt;
    return it->T_world_body;
  };
  nav::ObstaclePipeline pipe;
  std::unique_ptr<vision::PersonDetector> detector;
  if (o.people) detector = vision::makePersonDetector("hog");
  const size_t n =
      o.max_frames > 0 ? std::min<size_t>(ds.frames().size(), o.max_frames) : ds.frames().size();
  ProgressReporter progress("obstacles", static_cast<int64_t>(n));
  std::vector<double> total_ms, floor_ms, map_ms, plan_ms, detect_ms;
  int with_floor = 0, warnings = 0, with_hazards = 0;
  for (size_t i = 0; i < n; ++i) {
    if (i % std::max(1, o.every) != 0) continue;
    const auto& fr = ds.frames()[i];
    const cv::Mat depth = ds.loadDepth(i);
    std::vector<vision::PersonDetection> people;
    if (detector) {
      const auto t0 = std::chrono::steady_clock::now();
      people = detector->detect(ds.loadRgb(i), depth, ds.camera());
      detect_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    const auto t0 = std::chrono::steady_clock::now();
    const nav::ObstacleFrame f = pipe.process(fr.t_ns, depth, ds.camera(), people,
                                              o.goal_bearing_deg, std::nullopt, poseAt(fr.t_ns));
    total_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    floor_ms.push_back(f.floor_ms);
    map_ms.push_back(f.map_ms);
    plan_ms.push_back(f.plan_ms);
    with_floor += f.floor.valid;
    with_hazards += !f.hazards.empty();
    for (const auto& w : f.warnings) {
      ++warnings;
      said.push_back({nsToSeconds(w.t_ns), w.kind, w.distance_m, w.bearing_deg});
      if (o.bench || o.eval) continue;
      if (o.json) {
        nlohmann::json j{{"t", nsToSeconds(w.t_ns)},
                         {"kind", nav::hazardKindName(w.kind)},
                         {"distance_m", std::round(w.distance_m * 100) / 100},
                         {"bearing_deg", std::round(w.bearing_deg * 10) / 10},
                         {"clock", w.clock},
                         {"urgency", std::round(w.urgency * 100) / 100},
                         {"text", w.text}};
        if (w.track_id >= 0) j["track_id"] = w.track_id;
        std::printf("%s\n", j.dump().c_str());
      } else {
        std::printf("%s  %s\n", formatSeconds(w.t_ns, 3).c_str(), w.text.c_str());
      }
    }
    if (!o.debug_dir.empty() && (i % std::max(1, o.debug_every) == 0 || !f.warnings.empty())) {
      char name[64];
      std::snprintf(name, sizeof name, "/obstacles_%05zu.png", i);
      if (!cv::imwrite(o.debug_dir + name, nav::drawObstacleFrame(pipe.map(), f)))
        throw IoError(o.debug_dir + name + ": cannot write");
    }
    progress.update(static_cast<int64_t>(i + 1));
  }
  progress.finish();
  std::fprintf(stderr,
               "obstacles: %zu frames, floor found in %d, hazards in %d, %d warnings; median "
               "%.2f ms per frame (floor %.2f, map %.2f, plan %.2f)%s\n",
               n, with_floor, with_hazards, warnings, median(total_ms), median(floor_ms),
               median(map_ms), median(plan_ms),
               detect_ms.empty()
                   ? ""
                   : (", person detector " + std::to_string(median(detect_ms)) + " ms").c_str());
  if (o.eval) printEvaluation(nav::evaluateHazardWarnings(truth, walker, said), median(total_ms));
  if (o.bench)
    std::printf(
        "obstacle pipeline: %zu frames, median %.2f ms per frame (floor %.2f, map %.2f, "
        "plan %.2f)\n",
        n, median(total_ms), median(floor_ms), median(map_ms), median(plan_ms));
}

}  // namespace

void addCommand_obstacles(CLI::App& app) {
  auto opts = std::make_shared<ObstacleOptions>();
  auto* cmd = app.add_subcommand(
      "obstacles", "Obstacle, step and people warnings from an RGB-D folder (TUM layout)");
  cmd->add_option("--dataset", opts->dataset, "TUM-layout RGB-D folder")->required();
  cmd->add_flag("--json", opts->json, "one JSON object per warning (t, kind, distance_m, ...)");
  cmd->add_option("--debug-dir", opts->debug_dir, "write top-down local map images here");
  cmd->add_option("--debug-every", opts->debug_every,
                  "a debug image every N frames (and on "
                  "every warning)");
  cmd->add_flag("--people", opts->people, "run the HOG person detector (slow, ~0.5 s/frame)");
  cmd->add_flag("--bench", opts->bench, "print only the median per-frame cost");
  cmd->add_option("--goal-bearing", opts->goal_bearing_deg,
                  "direction of the route's next waypoint, deg (0 = ahead)");
  cmd->add_option("--max-frames", opts->max_frames, "stop after N frames (0 = all)");
  cmd->add_flag("--eval", opts->eval,
                "score the warnings against <dataset>/hazards.txt and groundtruth.txt "
                "(a `wayfinder sim render` folder): per hazard, first warning and lead time");
  cmd->add_option("--hazards", opts->hazards,
                  "hazard ground truth (default <dataset>/hazards.txt)");
  cmd->add_option("--poses", opts->poses,
                  "camera trajectory (TUM format: SLAM output, or groundtruth.txt of a render): "
                  "warn along the walking direction instead of the camera's heading");
  cmd->add_option("--every", opts->every, "process every Nth frame (3 = 10 Hz on a 30 Hz render)")
      ->check(CLI::Range(1, 100));
  cmd->callback([opts] { run(*opts); });
}
