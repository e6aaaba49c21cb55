// `wayfinder map --dataset D --out M.wfmap` builds a map file with SLAM and the place index;
// `wayfinder map info M` summarizes one (docs/map_file.md).
#include <wayfinder/core/error.h>
#include <wayfinder/core/time.h>
#include <wayfinder/eval/metrics.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/map/map_file.h>
#include <wayfinder/map/map_file_slam.h>
#include <wayfinder/slam/dynamic_filter.h>
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <utility>
#include <ctime>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct MapOptions {
  std::string dataset, out, vocab, floorplan, camera_yaml, info_path;
  // A survey maps the building, not its people: the crowd filter is on (office_loop: people
  // walking ahead dragged the map 0.25-2.4 m; ATE 0.442 m with off, 0.051 m with both and the
  // relocalization gate, whose false relocalizations across a loss it stops).
  std::string loop = "on", dynamic = "both", traj_out, reinit = "on", loops_json;
  int64_t max_frames = -1;
  int loop_global_ba = wayfinder::slam::LoopCloserParams{}.global_ba_iterations;
  int final_ba = wayfinder::slam::LocalMapperParams{}.final_ba_iterations;
  bool release_anchors = wayfinder::slam::LoopCloserParams{}.release_merged_anchors;
  double ambiguity_m = wayfinder::slam::LoopCloserParams{}.ambiguity_m;
  double merge_confirm_m = wayfinder::slam::LoopCloserParams{}.merge_confirm_m;
  int confirm_kf = wayfinder::slam::LoopCloserParams{}.confirm_keyframes;
  int merge_confirm_kf = wayfinder::slam::LoopCloserParams{}.merge_confirm_keyframes;
  double min_turn_deg = wayfinder::slam::LoopCloserParams{}.min_turn_deg;
  int bridge_kf = wayfinder::slam::LoopCloserParams{}.bridge_keyframes;
  double reloc_gate_m = 1.0;
  std::vector<std::string> dynamic_set;
  bool threaded = false;
  bool quiet = false;
  bool dump = false;
};

std::string utcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// ATE of a run against the dataset's ground truth, or nullopt without one.
std::optional<wayfinder::eval::AteResult> ateOf(const wayfinder::io::TumDataset& ds,
                                                const wayfinder::io::Trajectory& est) {
  wayfinder::io::Trajectory gt;
  for (const auto& f : ds.frames())
    if (f.T_world_cam_gt) gt.push_back({f.t_ns, *f.T_world_cam_gt});
  if (gt.size() < 3 || est.size() < 3) return std::nullopt;
  return wayfinder::eval::computeAte(gt, est);
}

double rotationDeg(const wayfinder::SE3& T) {
  const Eigen::Quaterniond& q = T.quaternion();
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w())) * 180.0 / 3.14159265358979323846;
}

// Prints each closed loop; with ground truth also how far its verified relative pose (and the
// estimate before closing) is from the true relative pose of the two keyframes.
void printLoops(const char* label, const wayfinder::slam::LoopStats& l,
                const wayfinder::io::TumDataset& ds) {
  std::printf(
      "%sloops: %d keyframes checked, %d consistent candidates, %d closed (%d between map "
      "segments), %d rejected by geometry, %d by the correction check, %d as no loop (way "
      "too short for the distance, or no turn), %d as ambiguous (another candidate put the "
      "keyframe elsewhere), %d as inconsistent (the keyframes before it did not verify the same "
      "correction), %d merges waiting for a confirmation\n",
      label, l.keyframes_checked, l.candidates, l.accepted, l.segments_merged, l.rejected_geometry,
      l.rejected_correction, l.rejected_no_loop, l.rejected_ambiguous, l.rejected_inconsistent,
      l.rejected_unconfirmed);
  std::map<int64_t, wayfinder::SE3> gt;
  for (const auto& f : ds.frames())
    if (f.T_world_cam_gt) gt[f.t_ns] = *f.T_world_cam_gt;
  // How far a loop's verified relative pose is from the truth; nullopt without truth.
  auto offTruth = [&](const wayfinder::slam::LoopEvent& e,
                      const wayfinder::SE3& T_cand_kf) -> std::optional<std::pair<double, double>> {
    const auto a = gt.find(e.t_candidate_ns), b = gt.find(e.t_keyframe_ns);
    if (a == gt.end() || b == gt.end()) return std::nullopt;
    const wayfinder::SE3 err = (a->second.inverse() * b->second).inverse() * T_cand_kf;
    return std::make_pair(err.translation().norm(), rotationDeg(err));
  };
  // A loop is true when its edge is within 0.3 m and 3 deg of the truth.
  auto isTrue = [](const std::pair<double, double>& off) {
    return off.first < 0.3 && off.second < 3.0;
  };
  int true_closed = 0, false_closed = 0;
  for (const auto& e : l.loops) {
    std::printf(
        "  loop: keyframe %lld -> %lld, %d inliers, correction %.3f m %.2f deg after %.1f m "
        "(%.1f m through the map%s), %d points fused, %.0f ms",
        static_cast<long long>(e.keyframe), static_cast<long long>(e.candidate), e.inliers,
        e.correction_m, e.correction_deg, e.path_m, e.drift_path_m,
        e.bridge            ? ", across segments, bridging a loss"
        : e.merged_segments ? ", across segments"
                            : "",
        e.points_fused, e.ms);
    if (const auto off = offTruth(e, e.T_cand_kf)) {
      const auto before = offTruth(e, e.T_cand_kf_before);
      std::printf("; vs truth: loop edge off %.3f m %.2f deg (%s), estimate before %.3f m %.2f deg",
                  off->first, off->second, isTrue(*off) ? "true" : "FALSE", before->first,
                  before->second);
      (isTrue(*off) ? true_closed : false_closed)++;
    }
    std::printf("\n");
  }
  // {true, false} among refused candidates.
  auto countTrue = [&](const std::vector<wayfinder::slam::LoopEvent>& events) {
    std::pair<int, int> n{0, 0};
    for (const auto& e : events)
      if (const auto off = offTruth(e, e.T_cand_kf)) (isTrue(*off) ? n.first : n.second)++;
    return n;
  };
  const auto refused = countTrue(l.refused), no_loops = countTrue(l.no_loops),
             ambiguous = countTrue(l.ambiguous), unconfirmed = countTrue(l.unconfirmed),
             inconsistent = countTrue(l.inconsistent);
  for (size_t i = 0; i < l.no_loops.size() && i < 10; ++i)
    if (const auto& e = l.no_loops[i]; const auto off = offTruth(e, e.T_cand_kf))
      std::printf(
          "  no loop: keyframe %lld -> %lld, %d inliers, %.1f m apart after %.1f m turning away "
          "%.0f deg (%.0f summed); vs truth: edge off %.3f m (%s)\n",
          static_cast<long long>(e.keyframe), static_cast<long long>(e.candidate), e.inliers,
          e.separation_m, e.path_m, e.turn_deg, e.turn_sum_deg, off->first,
          isTrue(*off) ? "true" : "FALSE");
  double max_no_loop_turn = 0;
  for (const auto& e : l.no_loops) max_no_loop_turn = std::max(max_no_loop_turn, e.turn_deg);
  if (!l.no_loops.empty())
    std::printf("  no loop: the most any refused candidate turned away: %.1f deg\n",
                max_no_loop_turn);
  if (!gt.empty())
    std::printf(
        "%sloops vs truth (edge within 0.3 m, 3 deg): closed %d true, %d false; refused by the "
        "correction check %d true, %d false; refused as no loop %d true, %d false; refused as "
        "ambiguous %d true, %d false; refused as inconsistent %d true, %d false; unconfirmed "
        "merges %d true, %d false\n",
        label, true_closed, false_closed, refused.first, refused.second, no_loops.first,
        no_loops.second, ambiguous.first, ambiguous.second, inconsistent.first, inconsistent.second,
        unconfirmed.first, unconfirmed.second);
}

// Every verified loop candidate (closed, refused by the correction check, refused as no loop)
// as JSON lines, with the truth comparison when the recording has ground truth: the material
// to judge the loop checks' thresholds offline.
void writeLoopsJson(const std::string& path, const wayfinder::slam::LoopStats& l,
                    const wayfinder::io::TumDataset& ds) {
  std::ofstream out(path);
  if (!out) throw wayfinder::IoError("cannot write " + path);
  std::map<int64_t, wayfinder::SE3> gt;
  for (const auto& f : ds.frames())
    if (f.T_world_cam_gt) gt[f.t_ns] = *f.T_world_cam_gt;
  auto write = [&](const char* kind, const wayfinder::slam::LoopEvent& e) {
    nlohmann::json j = {{"kind", kind},
                        {"keyframe", e.keyframe},
                        {"candidate", e.candidate},
                        {"inliers", e.inliers},
                        {"correction_m", e.correction_m},
                        {"correction_deg", e.correction_deg},
                        {"path_m", e.path_m},
                        {"drift_path_m", e.drift_path_m},
                        {"separation_m", e.separation_m},
                        {"turn_deg", e.turn_deg},
                        {"turn_sum_deg", e.turn_sum_deg},
                        {"confirmed_by", e.confirmed_by},
                        {"bridge", e.bridge},
                        {"merged_segments", e.merged_segments},
                        {"t_keyframe", wayfinder::nsToSeconds(e.t_keyframe_ns)},
                        {"t_candidate", wayfinder::nsToSeconds(e.t_candidate_ns)}};
    const auto a = gt.find(e.t_candidate_ns), b = gt.find(e.t_keyframe_ns);
    if (a != gt.end() && b != gt.end()) {
      const wayfinder::SE3 T_true = a->second.inverse() * b->second;
      const wayfinder::SE3 err = T_true.inverse() * e.T_cand_kf;
      const wayfinder::SE3 before = T_true.inverse() * e.T_cand_kf_before;
      j["edge_off_m"] = err.translation().norm();
      j["edge_off_deg"] = rotationDeg(err);
      j["before_off_m"] = before.translation().norm();
      j["before_off_deg"] = rotationDeg(before);
      j["true_separation_m"] = T_true.translation().norm();
    }
    out << j.dump() << "\n";
  };
  for (const auto& e : l.loops) write("closed", e);
  for (const auto& e : l.refused) write("refused_correction", e);
  for (const auto& e : l.no_loops) write("no_loop", e);
  for (const auto& e : l.ambiguous) write("ambiguous", e);
  for (const auto& e : l.unconfirmed) write("unconfirmed_merge", e);
  for (const auto& e : l.inconsistent) write("inconsistent", e);
}

}  // namespace

void addCommand_map(CLI::App& app) {
  auto o = std::make_shared<MapOptions>();
  auto* cmd = app.add_subcommand("map", "Build a map file from a recording, or inspect one");
  cmd->require_subcommand(0, 1);
  cmd->add_option("--dataset", o->dataset, "TUM-format RGB-D folder to map");
  cmd->add_option("--out", o->out, "Map file to write (.wfmap)");
  cmd->add_option("--vocab", o->vocab, "Vocabulary for the place index")
      ->default_str("data/vocab/orb_k10_l4.bin");
  o->vocab = "data/vocab/orb_k10_l4.bin";
  cmd->add_option("--floorplan", o->floorplan, "Floor plan JSON stored with the map");
  cmd->add_option("--camera-yaml", o->camera_yaml, "Intrinsics YAML overriding the folder's");
  cmd->add_option("--max-frames", o->max_frames, "Stop after this many frames");
  cmd->add_flag("--threaded", o->threaded, "Local mapping on its own thread");
  cmd->add_option("--loop", o->loop,
                  "Loop closing: on | off | compare (runs off, then on, and prints both ATEs)")
      ->capture_default_str();
  cmd->add_option("--loop-global-ba", o->loop_global_ba,
                  "Global BA iterations after each closed loop (0: local BA around the loop)")
      ->capture_default_str();
  cmd->add_option("--final-ba", o->final_ba,
                  "Global BA iterations over every keyframe and point when the run ends (0: none)")
      ->capture_default_str();
  cmd->add_flag("--loop-release-anchors", o->release_anchors,
                "A loop merging two map segments lets BA move the newer segment's first keyframe");
  cmd->add_option("--loop-ambiguity", o->ambiguity_m,
                  "Refuse a loop when another passing candidate puts the keyframe more than "
                  "this far away, m (0: off)")
      ->capture_default_str();
  cmd->add_option("--loop-merge-confirm", o->merge_confirm_m,
                  "Close a loop between two map segments only when a candidate from a keyframe "
                  "this far back along the way asked for the same correction, m (0: off)")
      ->capture_default_str();
  cmd->add_option("--loop-confirm", o->confirm_kf,
                  "Close a loop only when this many keyframes before it verify the same "
                  "correction (0: off)")
      ->capture_default_str();
  cmd->add_option("--loop-merge-confirm-kf", o->merge_confirm_kf,
                  "The same for a loop between two map segments (0: off)")
      ->capture_default_str();
  cmd->add_option("--loop-min-turn", o->min_turn_deg,
                  "A loop's way must turn the camera at least this far away from the "
                  "candidate, deg (0: off)")
      ->capture_default_str();
  cmd->add_option("--loop-bridge", o->bridge_kf,
                  "Try the first N keyframes of a re-initialized segment against the keyframes "
                  "before its loss, and merge the two segments when they verify (0: off)")
      ->capture_default_str();
  cmd->add_option("--reloc-gate", o->reloc_gate_m,
                  "Refuse a relocalization more than this + 2 m/s x the time lost from the last "
                  "tracked pose (a look-alike place), m (0: off)")
      ->capture_default_str();
  cmd->add_option("--dynamic", o->dynamic,
                  "Reject moving people: off | detect | geometry | both | truth (the simulator's "
                  "person masks, for diagnosis)")
      ->capture_default_str();
  cmd->add_option("--dynamic-set", o->dynamic_set,
                  "Set a parameter of the --dynamic filter, name=value (repeatable; as `slam "
                  "--dynamic-set`, docs/crowds.md)");
  cmd->add_option("--trajectory", o->traj_out, "Write every frame's pose (TUM format)");
  cmd->add_option("--loops-json", o->loops_json,
                  "Write every verified loop candidate (closed and refused, with the truth "
                  "comparison) as JSON lines");
  cmd->add_option("--reinit", o->reinit,
                  "on: a loss in unmapped space starts a new map segment; off: stay lost until "
                  "relocalization")
      ->capture_default_str();
  cmd->add_flag("--quiet", o->quiet, "No progress");

  auto* info = cmd->add_subcommand("info", "Summarize a map file");
  info->add_option("map", o->info_path, "Map file (.wfmap)")->required();
  info->add_flag("--dump", o->dump, "Print the canonical table dump instead");
  info->callback([o] {
    if (o->dump) {
      std::printf("%s", wayfinder::map::dumpMapTables(o->info_path).c_str());
      return;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const auto s = wayfinder::map::readMapSummary(o->info_path);
    std::printf("%s", s.toText().c_str());
    std::printf(
        "summary read in %.1f ms\n",
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  });

  cmd->callback([o, info] {
    if (info->parsed()) return;
    if (o->dataset.empty() || o->out.empty())
      throw wayfinder::InputError("map: give --dataset D --out M.wfmap, or `map info M`");
    wayfinder::io::TumDatasetParams dp;
    dp.camera_yaml = o->camera_yaml;
    const auto ds = wayfinder::io::TumDataset::open(o->dataset, dp);
    std::optional<wayfinder::place::Vocabulary> voc;
    if (!o->vocab.empty()) voc = wayfinder::place::Vocabulary::load(o->vocab);
    if (o->loop != "on" && o->loop != "off" && o->loop != "compare")
      throw wayfinder::InputError("map: --loop must be on, off or compare, not '" + o->loop + "'");
    if (o->reinit != "on" && o->reinit != "off")
      throw wayfinder::InputError("map: --reinit must be on or off, not '" + o->reinit + "'");
    wayfinder::map::MapBuildParams p;
    p.slam.threaded = o->threaded;
    p.slam.loop.global_ba_iterations = o->loop_global_ba;
    p.slam.loop.release_merged_anchors = o->release_anchors;
    p.slam.mapper.final_ba_iterations = o->final_ba;
    p.slam.loop.ambiguity_m = o->ambiguity_m;
    p.slam.loop.merge_confirm_m = o->merge_confirm_m;
    p.slam.loop.confirm_keyframes = o->confirm_kf;
    p.slam.loop.merge_confirm_keyframes = o->merge_confirm_kf;
    p.slam.loop.min_turn_deg = o->min_turn_deg;
    p.slam.loop.bridge_keyframes = o->bridge_kf;
    p.slam.tracker.reinit = o->reinit == "on";
    p.slam.tracker.reloc_gate_m = o->reloc_gate_m;
    p.max_frames = o->max_frames;
    p.progress = !o->quiet;
    auto makeFilter = [&]() -> std::shared_ptr<wayfinder::slam::FeatureFilter> {
      // The simulator's person masks: what a perfect crowd filter would give (diagnosis).
      if (o->dynamic == "truth") return std::make_shared<wayfinder::slam::TruthMaskFilter>(ds);
      wayfinder::slam::DynamicFilterParams dyn;
      dyn.mode = wayfinder::slam::parseDynamicMode(o->dynamic);
      for (const auto& kv : o->dynamic_set) wayfinder::slam::setDynamicParam(&dyn, kv);
      return wayfinder::slam::makeDynamicFilter(dyn, ds.camera());
    };
    std::optional<wayfinder::eval::AteResult> ate_off;
    if (o->loop == "compare") {
      p.loop_closing = false;
      p.filter = makeFilter();
      wayfinder::map::MapBuildReport off;
      wayfinder::map::buildMapFromDataset(ds, voc ? &*voc : nullptr, p, &off);
      ate_off = ateOf(ds, off.trajectory);
      std::printf("loop off: %d frames (%d tracked) in %.1f s\n", off.frames, off.frames_tracked,
                  off.wall_s);
      if (ate_off)
        std::printf("loop off: ATE RMSE %.3f m (median %.3f, max %.3f) over %d frames\n",
                    ate_off->stats.rmse, ate_off->stats.median, ate_off->stats.max,
                    ate_off->stats.count);
    }
    p.loop_closing = o->loop != "off";
    if (p.loop_closing && !voc) throw wayfinder::InputError("map: loop closing needs --vocab");
    p.filter = makeFilter();
    wayfinder::map::MapBuildReport rep;
    wayfinder::map::MapData m =
        wayfinder::map::buildMapFromDataset(ds, voc ? &*voc : nullptr, p, &rep);
    const char* label = p.loop_closing ? "loop on: " : "loop off: ";
    if (p.loop_closing) printLoops(label, rep.loops, ds);
    if (p.loop_closing && !o->loops_json.empty()) writeLoopsJson(o->loops_json, rep.loops, ds);
    if (const auto ate = ateOf(ds, rep.trajectory)) {
      std::printf("%sATE RMSE %.3f m (median %.3f, max %.3f) over %d frames\n", label,
                  ate->stats.rmse, ate->stats.median, ate->stats.max, ate->stats.count);
      if (ate_off)
        std::printf("ATE with loop closing / without: %.3f\n",
                    ate->stats.rmse / ate_off->stats.rmse);
    }
    if (!o->traj_out.empty()) wayfinder::io::writeTumTrajectory(o->traj_out, rep.trajectory);
    if (!o->floorplan.empty()) {
      std::ifstream in(o->floorplan);
      if (!in) throw wayfinder::IoError("cannot read floor plan '" + o->floorplan + "'");
      std::stringstream ss;
      ss << in.rdbuf();
      m.floorplan_json = ss.str();
      m.meta["floorplan"] = o->floorplan;
    }
    m.meta["created_utc"] = utcNow();
    m.meta["created_by"] = "wayfinder 0.1.0";
    wayfinder::map::saveMap(o->out, m);
    std::printf("mapped %d frames (%d tracked) in %.1f s: %zu keyframes, %zu points, %zu places\n",
                rep.frames, rep.frames_tracked, rep.wall_s, m.keyframes.size(), m.points.size(),
                m.places.size());
    std::printf("wrote %s\n", o->out.c_str());
  });
}
