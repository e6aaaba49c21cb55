// `wayfinder localize --map M --dataset D --out traj.txt`: localization against a fixed map
// from a cold start, per-frame status (localized / searching); with ground truth in both the
// map's recording and D, the share of frames within --tolerance of the truth.
#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/eval/alignment.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/map/map_file_localizer.h>
#include <wayfinder/slam/dynamic_filter.h>
#include <wayfinder/vision/orb_extractor.h>
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace {

struct LocalizeOptions {
  std::string map, dataset, out, status, dynamic = "off";
  double tolerance_m = 0.2;
  int64_t max_frames = -1;
  bool quiet = false;
  bool depth = true;
  bool gate = true;
};

// T_gt_map: the rigid transform that best aligns the map's keyframe positions with their
// ground truth in the map's own recording (all keyframes with ground truth, least squares),
// so the figures measure the map's accuracy over the whole route, not at one keyframe.
// `kf_gt` receives each keyframe's true pose (by keyframe id).
std::optional<wayfinder::SE3> mapToGroundTruth(const wayfinder::map::MapData& m,
                                               std::map<int64_t, wayfinder::SE3>* kf_gt) {
  auto it = m.meta.find("dataset");
  if (it == m.meta.end() || !std::filesystem::is_directory(it->second)) return std::nullopt;
  const auto ds = wayfinder::io::TumDataset::open(it->second);
  std::map<int64_t, wayfinder::SE3> gt;
  for (const auto& f : ds.frames())
    if (f.T_world_cam_gt) gt[f.t_ns] = *f.T_world_cam_gt;
  std::vector<Eigen::Vector3d> est, truth;
  std::optional<wayfinder::SE3> first;
  for (const auto& kf : m.keyframes) {
    auto g = gt.find(kf.t_ns);
    if (g == gt.end()) continue;
    (*kf_gt)[kf.id] = g->second;
    if (!first) first = g->second * kf.T_world_cam.inverse();
    est.push_back(kf.T_world_cam.translation());
    truth.push_back(g->second.translation());
  }
  if (est.size() < 3) return first;
  try {
    const wayfinder::Sim3 T =
        wayfinder::eval::alignPositions(est, truth, wayfinder::eval::AlignMode::kSE3);
    return wayfinder::SE3(T.so3(), T.translation());
  } catch (const wayfinder::InputError&) {
    return first;  // keyframes on a line: fall back to the first keyframe's pose
  }
}

}  // namespace

void addCommand_localize(CLI::App& app) {
  auto o = std::make_shared<LocalizeOptions>();
  auto* cmd = app.add_subcommand("localize", "Localize a recording against a fixed map file");
  cmd->add_option("--map", o->map, "Map file (.wfmap)")->required();
  cmd->add_option("--dataset", o->dataset, "TUM-format RGB-D folder")->required();
  cmd->add_option("--out", o->out, "TUM trajectory of the localized frames (map frame)")
      ->required();
  cmd->add_option("--status", o->status, "Per-frame status as JSON lines");
  cmd->add_option("--tolerance", o->tolerance_m, "Counted as correct within this, m")
      ->capture_default_str();
  cmd->add_option("--max-frames", o->max_frames, "Stop after this many frames");
  cmd->add_flag("--depth,!--no-depth", o->depth,
                "Refine each pose with the recording's depth (the default; --no-depth: PnP only)");
  cmd->add_flag("--gate,!--no-gate", o->gate,
                "Refuse a fix far from the last one (a look-alike place; the default); "
                "--no-gate: every frame from a cold start");
  cmd->add_option("--dynamic", o->dynamic,
                  "Leave out features on moving people (the crowd filter, docs/crowds.md): off | "
                  "detect | geometry | both | truth (the simulator's person masks, for diagnosis)")
      ->capture_default_str();
  cmd->add_flag("--quiet", o->quiet, "No progress");
  cmd->callback([o] {
    wayfinder::map::MapData m = wayfinder::map::loadMap(o->map);
    std::map<int64_t, wayfinder::SE3> kf_gt, kf_est;
    const auto T_gt_map = mapToGroundTruth(m, &kf_gt);
    for (const auto& kf : m.keyframes) kf_est[kf.id] = kf.T_world_cam;
    wayfinder::map::MapLocalizer loc(std::move(m));
    const auto ds = wayfinder::io::TumDataset::open(o->dataset);
    const wayfinder::vision::OrbExtractor orb;
    std::shared_ptr<wayfinder::slam::FeatureFilter> filter;
    if (o->dynamic == "truth") {
      filter = std::make_shared<wayfinder::slam::TruthMaskFilter>(ds);
    } else {
      wayfinder::slam::DynamicFilterParams dyn;
      dyn.mode = wayfinder::slam::parseDynamicMode(o->dynamic);
      filter = wayfinder::slam::makeDynamicFilter(dyn, ds.camera());
    }
    std::ofstream status;
    if (!o->status.empty()) {
      status.open(o->status);
      if (!status) throw wayfinder::IoError("cannot write " + o->status);
    }
    size_t n = ds.frames().size();
    if (o->max_frames >= 0) n = std::min(n, static_cast<size_t>(o->max_frames));
    wayfinder::io::Trajectory traj;
    int localized = 0, with_gt = 0, within = 0, within_local = 0, gated = 0;
    double first_fix_s = -1;
    wayfinder::ProgressReporter bar("localize", static_cast<int64_t>(n),
                                    o->quiet ? nullptr : stderr);
    for (size_t i = 0; i < n; ++i) {
      const auto& fr = ds.frames()[i];
      wayfinder::slam::FrameInput in;
      in.t_ns = fr.t_ns;
      in.rgb = ds.loadRgb(i);
      if (o->depth || filter) in.depth_m = ds.loadDepth(i);
      // As SLAM tracking does: extraction off the filter's mask, then the flags.
      const cv::Mat dynamic = filter ? filter->dynamicMask(in) : cv::Mat();
      auto f = orb.extract(in.rgb, o->depth ? in.depth_m : cv::Mat(), ds.camera(),
                           dynamic.empty() ? cv::Mat() : cv::Mat(dynamic == 0));
      if (filter) filter->flagDynamic(in, &f);
      const auto r = o->gate ? loc.localize(f, ds.camera(), fr.t_ns) : loc.localize(f, ds.camera());
      double err = -1, err_local = -1;
      gated += !r.localized && r.gated > 0;
      if (r.localized) {
        ++localized;
        traj.push_back({fr.t_ns, r.T_world_cam});
        if (first_fix_s < 0) first_fix_s = wayfinder::nsToSeconds(fr.t_ns - ds.frames()[0].t_ns);
        if (T_gt_map && fr.T_world_cam_gt)
          err =
              ((*T_gt_map * r.T_world_cam).translation() - fr.T_world_cam_gt->translation()).norm();
        // The same error seen from the keyframe it localized through (its estimate against its
        // truth): what localization adds to the map's own error there.
        const auto g = kf_gt.find(r.keyframe);
        if (fr.T_world_cam_gt && g != kf_gt.end())
          err_local = ((kf_est.at(r.keyframe).inverse() * r.T_world_cam).translation() -
                       (g->second.inverse() * *fr.T_world_cam_gt).translation())
                          .norm();
      }
      if (T_gt_map && fr.T_world_cam_gt) {
        ++with_gt;
        within += err >= 0 && err <= o->tolerance_m;
        within_local += err_local >= 0 && err_local <= o->tolerance_m;
      }
      if (status.is_open()) {
        nlohmann::json j = {{"t", wayfinder::nsToSeconds(fr.t_ns)},
                            {"status", r.localized ? "localized" : "searching"},
                            {"keyframe", r.keyframe},
                            {"matches", r.matches},
                            {"inliers", r.inliers},
                            {"gated", r.gated}};
        if (err >= 0) j["error_m"] = err;
        if (err_local >= 0) j["error_from_keyframe_m"] = err_local;
        status << j.dump() << "\n";
      }
      bar.update(static_cast<int64_t>(i + 1));
    }
    bar.finish();
    wayfinder::io::writeTumTrajectory(o->out, traj);
    std::printf("localized %d of %zu frames (%.1f%%); first fix %.2f s after the start\n",
                localized, n, n ? 100.0 * localized / n : 0.0, first_fix_s);
    if (o->gate)
      std::printf("searching because every fix was too far from the last one: %d frames\n", gated);
    if (with_gt > 0) {
      std::printf("within %.2f m of ground truth: %d of %d frames with ground truth (%.1f%%)\n",
                  o->tolerance_m, within, with_gt, 100.0 * within / with_gt);
      std::printf(
          "within %.2f m of ground truth relative to the keyframe localized through (the map's "
          "error there removed): %d of %d (%.1f%%)\n",
          o->tolerance_m, within_local, with_gt, 100.0 * within_local / with_gt);
    } else {
      std::printf("no ground truth comparison (the map's recording or this one lacks it)\n");
    }
    std::printf("wrote %s\n", o->out.c_str());
  });
}
