// `wayfinder slam`: RGB-D SLAM over a TUM-format folder; --bench compares with OpenCV's
// RgbdOdometry and prints per-stage medians.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/error.h>
#include <wayfinder/eval/metrics.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/dynamic_filter.h>
#include <wayfinder/vision/person_adaptation.h>
#include <wayfinder/slam/slam_runner.h>

namespace {

using wayfinder::slam::median;

struct SlamOptions {
  std::vector<std::string> datasets;
  std::string camera_yaml;
  std::string out, keyframes, stats;
  bool sequential = false;
  bool bench = false;
  bool quiet = false;
  int64_t max_frames = -1;
  size_t prefetch = 4;           // frames decoded ahead on a loader thread; 0: inline
  std::string preload = "auto";  // decode all frames first: on, off, auto (= on with --bench)
  int features = 1000;
  double bf = 40.0;
  wayfinder::slam::SlamParams tuning;       // BA window, close depth: for parameter studies
  std::string dynamic = "both", debug_dir;  // crowd: dynamic-feature rejection
  std::string detector_model;               // crowd: adapted HOG SVM (`wayfinder crowd adapt`)
  std::vector<std::string> dynamic_set;     // crowd: filter parameters, name=value
  std::string reinit = "on";                // new map segment after a loss in unmapped space
};

nlohmann::json medians(const std::vector<double>& v) {
  return {{"median", median(v)},
          {"mean", v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size()},
          {"max", v.empty() ? 0.0 : *std::max_element(v.begin(), v.end())}};
}

// The camera centre in the world as tracked online (before any refinement), m.
nlohmann::json centreOf(const wayfinder::SE3& T_cam_world) {
  const Eigen::Vector3d c = T_cam_world.inverse().translation();
  return {c.x(), c.y(), c.z()};
}

nlohmann::json perKeyFrame(const wayfinder::slam::MapperStats& m) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& k : m.per_keyframe)
    a.push_back({{"kf", k.kf},
                 {"frame", k.frame},
                 {"frame_start", k.frame_start},
                 {"frame_end", k.frame_end},
                 {"culled", k.culled},
                 {"triangulated", k.triangulated},
                 {"fused", k.fused},
                 {"ba_outliers", k.ba_outliers},
                 {"ba_max_shift_m", k.ba_max_shift_m},
                 {"keyframes_culled", k.keyframes_culled}});
  return a;
}

nlohmann::json statsJson(const wayfinder::slam::SlamRun& run) {
  const auto& s = run.stats;
  std::vector<double> extract, motion, local, kf, total, total_cpu;
  nlohmann::json frames = nlohmann::json::array();
  for (const auto& r : s.per_frame) {
    extract.push_back(r.extract_ms);
    motion.push_back(r.motion_ms);
    local.push_back(r.local_map_ms);
    kf.push_back(r.keyframe_ms);
    total.push_back(r.total_ms);
    total_cpu.push_back(r.total_cpu_ms);
    frames.push_back({{"t", wayfinder::nsToSeconds(r.t_ns)},
                      {"state", wayfinder::slam::toString(r.state)},
                      {"features", r.features},
                      {"matches", r.matches},
                      {"inliers", r.inliers},
                      {"depth_features", r.depth_features},
                      {"depth_inliers", r.depth_inliers},
                      {"keyframe", r.keyframe},
                      {"reinit", r.reinit},
                      {"segment", r.segment},
                      {"total_ms", r.total_ms},
                      {"centre", centreOf(r.T_cam_world)}});
  }
  const auto& m = s.mapper;
  return {{"frames", s.frames},
          {"frames_tracked", s.frames_tracked},
          {"frames_lost", s.frames_lost},
          {"state_changes", s.state_changes},
          {"reinitializations", s.reinitializations},
          {"relocalizations", s.relocalizations},
          {"segments_in_map", s.segments_in_map},
          {"longest_loss_frames", s.longest_loss},
          {"keyframes_made", s.keyframes_made},
          {"keyframes_in_map", s.keyframes_in_map},
          {"points_in_map", s.points_in_map},
          {"mean_features", s.mean_features},
          {"mean_matches", s.mean_matches},
          {"mean_inliers", s.mean_inliers},
          {"mapping",
           {{"keyframes_processed", m.keyframes_processed},
            {"points_from_depth", m.points_from_depth},
            {"points_triangulated", m.points_triangulated},
            {"points_fused", m.points_fused},
            {"points_culled", m.points_culled},
            {"keyframes_culled", m.keyframes_culled},
            {"ba_outliers", m.ba_outliers},
            {"per_keyframe", perKeyFrame(m)}}},
          {"final_ba",
           {{"keyframes", s.final_ba.keyframes},
            {"points", s.final_ba.points},
            {"observations", s.final_ba.observations},
            {"outliers", s.final_ba.outliers},
            {"ms", s.final_ba.ms}}},
          {"frames_refined", s.frames_refined},
          {"timings_ms",
           {{"extract", medians(extract)},
            {"motion_or_reloc", medians(motion)},
            {"local_map", medians(local)},
            {"keyframe_insert", medians(kf)},
            {"tracking_total", medians(total)},
            {"tracking_total_cpu", medians(total_cpu)},
            {"map_insert", medians(m.insert_ms)},
            {"map_triangulate", medians(m.triangulate_ms)},
            {"map_fuse", medians(m.fuse_ms)},
            {"map_local_ba", medians(m.ba_ms)},
            {"map_cull", medians(m.cull_ms)}}},
          {"wall_s", run.wall_s},
          {"load_ms_total", run.load_ms_total},
          {"load_wait_ms_total", run.load_wait_ms_total},
          {"peak_rss_mib", wayfinder::slam::peakRssMiB()},
          {"per_frame", frames}};
}

wayfinder::slam::SlamParams makeParams(const SlamOptions& o) {
  if (o.reinit != "on" && o.reinit != "off")
    throw wayfinder::InputError("slam: --reinit must be on or off, not '" + o.reinit + "'");
  wayfinder::slam::SlamParams p = o.tuning;
  p.tracker.reinit = o.reinit == "on";
  p.threaded = !o.sequential;
  p.orb.num_features = o.features;
  p.orb.baseline_fx = o.bf;
  return p;
}

wayfinder::io::TumDataset openDataset(const std::string& dir, const SlamOptions& o) {
  wayfinder::io::TumDatasetParams dp;
  dp.camera_yaml = o.camera_yaml;
  auto ds = wayfinder::io::TumDataset::open(dir, dp);
  if (ds.frames().empty()) throw wayfinder::InputError("slam: no colour-depth pairs in " + dir);
  return ds;
}

void runOnce(const SlamOptions& o) {
  if (o.datasets.size() != 1) throw wayfinder::InputError("slam: give exactly one --dataset");
  const auto ds = openDataset(o.datasets[0], o);
  const std::string summary = ds.report().summary();
  if (!summary.empty() && !o.quiet) std::fprintf(stderr, "wayfinder: %s\n", summary.c_str());
  wayfinder::slam::RunOptions ro;
  ro.max_frames = o.max_frames;
  ro.prefetch = o.prefetch;
  ro.preload = o.preload == "on";
  ro.progress = !o.quiet;
  ro.log = [&](const std::string& line) {
    if (!o.quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };
  std::shared_ptr<wayfinder::slam::DynamicFeatureFilter> filter;
  if (o.dynamic == "truth") {  // the simulator's person masks: the ceiling of any filter
    ro.filter = std::make_shared<wayfinder::slam::TruthMaskFilter>(ds);
  } else {
    wayfinder::slam::DynamicFilterParams dyn;
    dyn.mode = wayfinder::slam::parseDynamicMode(o.dynamic);
    dyn.debug_dir = o.debug_dir;
    if (!o.detector_model.empty())
      dyn.hog.svm = wayfinder::vision::loadLinearHogModel(o.detector_model).w;
    for (const auto& kv : o.dynamic_set) wayfinder::slam::setDynamicParam(&dyn, kv);
    filter = wayfinder::slam::makeDynamicFilter(dyn, ds.camera());
    ro.filter = filter;
  }
  const auto run = wayfinder::slam::runSlam(ds, makeParams(o), ro);
  if (filter) {
    std::vector<double> ms, cpu, flagged;
    for (const auto& st : filter->stats())
      ms.push_back(st.total_ms), cpu.push_back(st.total_cpu_ms), flagged.push_back(st.flagged);
    std::fprintf(stderr,
                 "wayfinder: slam: dynamic %s: median %.1f ms/frame (%.1f ms CPU), %.0f features "
                 "flagged\n",
                 o.dynamic.c_str(), median(ms), median(cpu), median(flagged));
  }
  wayfinder::io::writeTumTrajectory(o.out, run.trajectory);
  if (!o.keyframes.empty()) wayfinder::io::writeTumTrajectory(o.keyframes, run.keyframes);
  if (!o.stats.empty()) {
    std::ofstream f(o.stats);
    if (!f) throw wayfinder::IoError("cannot write " + o.stats);
    f << statsJson(run).dump(1) << "\n";
  }
  const auto& s = run.stats;
  std::vector<double> total;
  for (const auto& r : s.per_frame) total.push_back(r.total_ms);
  std::fprintf(stderr,
               "wayfinder: slam: %d frames, %d tracked, %d lost (longest %d), %d relocalizations, "
               "%d re-initializations (%d segments in map), %d keyframes (%d in map), %d points; "
               "tracking median %.1f ms/frame; wall %.2f s (%.1f ms/frame)\n",
               s.frames, s.frames_tracked, s.frames_lost, s.longest_loss, s.relocalizations,
               s.reinitializations, s.segments_in_map, s.keyframes_made, s.keyframes_in_map,
               s.points_in_map, median(total), run.wall_s, 1000.0 * run.wall_s / s.frames);
}

/// Ground truth of a dataset: groundtruth.txt if present, else the associated poses.
wayfinder::io::Trajectory groundTruth(const wayfinder::io::TumDataset& ds) {
  const auto path = std::filesystem::path(ds.directory()) / "groundtruth.txt";
  if (std::filesystem::exists(path)) return wayfinder::io::readTumTrajectory(path.string());
  wayfinder::io::Trajectory gt;
  for (const auto& f : ds.frames())
    if (f.T_world_cam_gt) gt.push_back({f.t_ns, *f.T_world_cam_gt});
  return gt;
}

struct BenchRow {
  double ate = -1, rpe_t = -1, rpe_r = -1, track_ms = 0, wall_ms = 0, rss = 0;
  int lost = 0, frames = 0;
};

void fillErrors(const wayfinder::io::Trajectory& gt, const wayfinder::io::Trajectory& est,
                BenchRow* row) {
  try {
    row->ate = wayfinder::eval::computeAte(gt, est).stats.rmse;
    const auto rpe = wayfinder::eval::computeRpe(gt, est);
    row->rpe_t = rpe.trans.rmse;
    row->rpe_r = rpe.rot_deg.rmse;
  } catch (const wayfinder::Error& e) {
    std::fprintf(stderr, "wayfinder: slam bench: no metrics: %s\n", e.what());
  }
}

/// Runs `fn` in a child process so that its peak memory is its own; returns the child's
/// result (written through a pipe as JSON) with "rss_mib" added.
template <class Fn>
nlohmann::json inChild(Fn fn) {
  int fds[2];
  if (pipe(fds) != 0) throw wayfinder::IoError("slam bench: pipe failed");
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw wayfinder::IoError("slam bench: fork failed");
  if (pid == 0) {
    close(fds[0]);
    std::string out;
    try {
      out = fn().dump();
    } catch (const std::exception& e) {
      out = nlohmann::json{{"error", e.what()}}.dump();
    }
    size_t done = 0;
    while (done < out.size()) {
      const ssize_t w = write(fds[1], out.data() + done, out.size() - done);
      if (w <= 0) break;
      done += static_cast<size_t>(w);
    }
    close(fds[1]);
    _exit(0);
  }
  close(fds[1]);
  std::string text;
  char buf[65536];
  ssize_t r;
  while ((r = read(fds[0], buf, sizeof buf)) > 0) text.append(buf, static_cast<size_t>(r));
  close(fds[0]);
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  auto j = text.empty() ? nlohmann::json{{"error", "child produced no result"}}
                        : nlohmann::json::parse(text);
  j["rss_mib"] = static_cast<double>(ru.ru_maxrss) / 1024.0;
  return j;
}

void runBench(const SlamOptions& o) {
  if (o.datasets.empty()) throw wayfinder::InputError("slam --bench: give --dataset (repeatable)");
  std::printf("%-30s %-13s %6s %5s %8s %8s %9s %8s %8s %9s %7s\n", "dataset", "system", "frames",
              "lost", "ATE m", "RPE m/s", "RPE deg/s", "track ms", "cpu ms", "wall ms/f",
              "RSS MiB");
  for (const auto& dir : o.datasets) {
    const auto ds = openDataset(dir, o);
    const auto gt = groundTruth(ds);
    const std::string name = std::filesystem::path(dir).filename().string();
    wayfinder::slam::RunOptions ro;
    ro.max_frames = o.max_frames;
    ro.prefetch = o.prefetch;
    ro.preload = o.preload != "off";
    ro.progress = false;
    auto slam_j = inChild([&] {
      const auto run = wayfinder::slam::runSlam(ds, makeParams(o), ro);
      BenchRow row;
      fillErrors(gt, run.trajectory, &row);
      nlohmann::json j = statsJson(run);
      j.erase("per_frame");
      j["ate"] = row.ate;
      j["rpe_t"] = row.rpe_t;
      j["rpe_r"] = row.rpe_r;
      return j;
    });
    auto base_j = inChild([&] {
      const auto run = wayfinder::slam::runRgbdOdometry(ds, ro);
      BenchRow row;
      fillErrors(gt, run.trajectory, &row);
      return nlohmann::json{{"ate", row.ate},
                            {"rpe_t", row.rpe_t},
                            {"rpe_r", row.rpe_r},
                            {"frames", run.trajectory.size()},
                            {"failures", run.failures},
                            {"median_ms", median(run.frame_ms)},
                            {"median_cpu_ms", median(run.frame_cpu_ms)},
                            {"wall_s", run.wall_s}};
    });
    if (slam_j.contains("error"))
      throw wayfinder::InputError("slam bench: " + slam_j["error"].get<std::string>());
    if (base_j.contains("error"))
      throw wayfinder::InputError("slam bench: " + base_j["error"].get<std::string>());
    const int frames = slam_j["frames"];
    std::printf("%-30s %-13s %6d %5d %8.4f %8.4f %9.3f %8.2f %8.2f %9.2f %7.0f\n", name.c_str(),
                "wayfinder", frames, slam_j["frames_lost"].get<int>(), slam_j["ate"].get<double>(),
                slam_j["rpe_t"].get<double>(), slam_j["rpe_r"].get<double>(),
                slam_j["timings_ms"]["tracking_total"]["median"].get<double>(),
                slam_j["timings_ms"]["tracking_total_cpu"]["median"].get<double>(),
                1000.0 * slam_j["wall_s"].get<double>() / frames, slam_j["rss_mib"].get<double>());
    const int bframes = base_j["frames"];
    std::printf("%-30s %-13s %6d %5d %8.4f %8.4f %9.3f %8.2f %8.2f %9.2f %7.0f\n", name.c_str(),
                "RgbdOdometry", bframes, base_j["failures"].get<int>(), base_j["ate"].get<double>(),
                base_j["rpe_t"].get<double>(), base_j["rpe_r"].get<double>(),
                base_j["median_ms"].get<double>(), base_j["median_cpu_ms"].get<double>(),
                1000.0 * base_j["wall_s"].get<double>() / bframes, base_j["rss_mib"].get<double>());
    const auto& t = slam_j["timings_ms"];
    char load_note[96];
    if (ro.preload)
      std::snprintf(load_note, sizeof load_note, "decoded before the run, not in the times");
    else
      std::snprintf(load_note, sizeof load_note, "loader thread; tracking waited %.1f",
                    slam_j["load_wait_ms_total"].get<double>() / frames);
    std::printf(
        "  wayfinder per-stage medians, ms: extract %.2f, motion/reloc %.2f, local map %.2f,"
        " keyframe insert %.2f | image load %.1f ms/frame (%s) |"
        " mapping per keyframe: triangulate %.1f, fuse %.1f, "
        "local BA %.1f, cull %.1f | %d keyframes made, %d in map, %d points\n",
        t["extract"]["median"].get<double>(), t["motion_or_reloc"]["median"].get<double>(),
        t["local_map"]["median"].get<double>(), t["keyframe_insert"]["median"].get<double>(),
        slam_j["load_ms_total"].get<double>() / frames, load_note,
        t["map_triangulate"]["median"].get<double>(), t["map_fuse"]["median"].get<double>(),
        t["map_local_ba"]["median"].get<double>(), t["map_cull"]["median"].get<double>(),
        slam_j["keyframes_made"].get<int>(), slam_j["keyframes_in_map"].get<int>(),
        slam_j["points_in_map"].get<int>());
    std::fflush(stdout);
  }
}

}  // namespace

void addCommand_slam(CLI::App& app) {
  auto o = std::make_shared<SlamOptions>();
  auto* cmd = app.add_subcommand("slam", "RGB-D visual SLAM over a TUM-format folder");
  cmd->add_option("--dataset", o->datasets,
                  "TUM-format folder (rgb.txt, depth.txt, ...); "
                  "repeatable with --bench")
      ->required();
  cmd->add_option("--camera", o->camera_yaml,
                  "camera intrinsics YAML (default: the folder's "
                  "camera.yaml, else freiburg3)");
  cmd->add_option("--out", o->out, "trajectory to write, TUM format, one pose per frame");
  cmd->add_option("--keyframes", o->keyframes, "keyframe trajectory to write, TUM format");
  cmd->add_option("--stats", o->stats, "statistics JSON to write");
  cmd->add_flag("--sequential", o->sequential,
                "map on the tracking thread (deterministic); default: mapping thread");
  cmd->add_option("--max-frames", o->max_frames, "stop after this many frames");
  cmd->add_option("--prefetch", o->prefetch,
                  "frames decoded ahead on a loader thread (0: decode on the tracking thread)")
      ->capture_default_str();
  cmd->add_option("--preload", o->preload,
                  "decode every frame before the run, as a camera hands over decoded frames "
                  "(on, off; auto: on with --bench, where tracking is timed)")
      ->check(CLI::IsMember({"on", "off", "auto"}))
      ->capture_default_str();
  cmd->add_option("--features", o->features, "ORB features per frame")->capture_default_str();
  cmd->add_option("--bf", o->bf, "virtual stereo baseline x fx weighting depth residuals, m*px")
      ->capture_default_str();
  cmd->add_option("--depth-sigma", o->tuning.orb.depth_sigma_1m,
                  "depth noise std at 1 m (grows with z^2) weighting depth residuals, m; 0: "
                  "weight depth like a pixel (u_right residual)")
      ->capture_default_str();
  cmd->add_option("--depth-share", o->tuning.orb.min_depth_share,
                  "share of the features reserved for keypoints with depth when a frame is "
                  "short of them (0: strongest corners only)")
      ->capture_default_str();
  cmd->add_option("--refine", o->tuning.refine_trajectory,
                  "re-optimize every frame's pose against the final map for --out (0: poses "
                  "as tracked, relative to their keyframes)")
      ->capture_default_str();
  cmd->add_option("--final-ba", o->tuning.mapper.final_ba_iterations,
                  "iterations of the global BA when the run ends (0: none)")
      ->capture_default_str();
  cmd->add_option("--ba-window", o->tuning.mapper.ba_window,
                  "covisible keyframes optimized in local BA")
      ->capture_default_str();
  cmd->add_option("--min-tri-depth", o->tuning.mapper.min_triangulation_depth_m,
                  "points triangulated nearer than this to a keyframe are dropped (a depth "
                  "camera would have read them), m; 0: kept")
      ->capture_default_str();
  cmd->add_option("--sync-keyframes", o->tuning.tracker.sync_keyframes,
                  "threaded mode: tracking waits for mapping while a map segment has at most "
                  "this many keyframes (0: never)")
      ->capture_default_str();
  cmd->add_option("--close-depth", o->tuning.tracker.close_depth_m,
                  "points nearer than this are trusted for keyframe decisions, m")
      ->capture_default_str();
  cmd->add_option("--min-init-points", o->tuning.tracker.min_init_points,
                  "keypoints with depth (not dynamic) a frame needs to start the map")
      ->capture_default_str();
  cmd->add_option("--occlusion-aware", o->tuning.tracker.occlusion_aware,
                  "map points behind a moving object on the dynamic mask are occluded: "
                  "counted as visible only when found (0: always counted, as before)")
      ->capture_default_str();
  cmd->add_option("--occlusion-margin", o->tuning.tracker.occlusion_margin_m,
                  "occluded when the moving surface is nearer than the point by this (or 5 %), "
                  "m; < 0: any point projecting onto the mask")
      ->capture_default_str();
  cmd->add_option("--reinit", o->reinit,
                  "on: a loss in unmapped space starts a new map segment after a few frames; "
                  "off: stay lost until relocalization")
      ->capture_default_str();
  cmd->add_option("--dynamic", o->dynamic,
                  "reject moving people: off | detect | geometry | both | truth (the simulator's "
                  "person masks, for diagnosis)")
      ->capture_default_str();
  cmd->add_option("--debug-dir", o->debug_dir, "write dynamic masks and per-frame statistics here");
  cmd->add_option("--dynamic-set", o->dynamic_set,
                  "set a crowd filter parameter, name=value (repeatable; names in "
                  "docs/crowds.md, e.g. carry_frames=20)");
  cmd->add_option("--detector-model", o->detector_model,
                  "person detector SVM adapted by `wayfinder crowd adapt --save`");
  cmd->add_flag("--bench", o->bench, "benchmark against OpenCV RgbdOdometry on each --dataset");
  cmd->add_flag("--quiet", o->quiet, "no progress or state-change lines");
  cmd->callback([o] {
    if (o->bench) {
      runBench(*o);
      return;
    }
    if (o->out.empty()) throw wayfinder::InputError("slam: --out is required (or --bench)");
    runOnce(*o);
  });
}
