// `wayfinder sim`: render RGB-D sequences of simulated buildings (TUM layout), list presets,
// check floor plans. Logic lives in the sim and map libraries.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <unistd.h>
#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/map/floorplan.h>
#include <opencv2/imgcodecs.hpp>
#include <wayfinder/sim/buildings.h>
#include <wayfinder/sim/preview.h>
#include <wayfinder/sim/sequence.h>

namespace fs = std::filesystem;
namespace ws = wayfinder::sim;
namespace wm = wayfinder::map;

namespace {

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string tok;
  while (std::getline(ss, tok, ','))
    if (!tok.empty()) out.push_back(tok);
  return out;
}

struct RenderArgs {
  std::string building, path, preset, out, motion, at, camera_yaml, intrinsics = "freiburg3";
  std::string camera_kind = "walk";
  int people = -1, sitting = -1, threads = 2, png_level = 1;
  uint64_t seed = 1, scene_seed = 0;
  double duration = 0, fps = 30, eye_height = 0, pitch_deg = 0;
  bool no_depth_noise = false, no_image_noise = false, no_blur = false, no_exposure = false;
  bool no_imu = false, no_noise = false;
  double zigzag = 0, zigzag_period = 8, head_turn_deg = -1, hfov = 0, exposure_gain = 0;
  std::string speed_range;  // "min,max" m/s
};

void runRender(const RenderArgs& a) {
  ws::Preset preset;
  if (!a.preset.empty()) {
    const ws::Preset* p = ws::findPreset(a.preset);
    if (!p) {
      std::string names;
      for (const auto& q : ws::presets()) names += (names.empty() ? "" : ", ") + q.name;
      throw wayfinder::InputError("unknown preset '" + a.preset + "' (one of: " + names + ")");
    }
    preset = *p;
  } else {
    if (a.building.empty()) throw wayfinder::InputError("give --preset or --building");
    if (a.path.empty() && a.motion.empty())
      throw wayfinder::InputError("give --path (places to walk through) or --motion with --at");
    preset.name = "custom";
    preset.duration_s = 0;
  }
  if (!a.building.empty()) preset.building = a.building;
  if (!a.path.empty()) {
    preset.route = splitList(a.path);
    preset.motion = a.camera_kind == "robot" ? "robot" : "walk";
    preset.closed = false;
    preset.description = "walk through " + a.path;
  }
  if (!a.motion.empty()) {
    preset.motion = a.motion;
    if (!a.at.empty()) {
      preset.centre.clear();
      for (const auto& t : splitList(a.at)) preset.centre.push_back(std::stod(t));
    }
    preset.description = a.motion + " motion";
  }
  if (a.eye_height > 0) preset.eye_height_m = a.eye_height;
  preset.zigzag_m = a.zigzag;
  preset.zigzag_period_m = a.zigzag_period;
  if (a.head_turn_deg >= 0) preset.head_turn_rad = a.head_turn_deg * M_PI / 180.0;
  if (!a.speed_range.empty()) {
    const auto v = splitList(a.speed_range);
    if (v.size() != 2) throw wayfinder::InputError("--speed-range wants min,max in m/s");
    preset.speed_min_mps = std::stod(v[0]);
    preset.speed_max_mps = std::stod(v[1]);
  }
  if (a.pitch_deg != 0) {
    if (!(a.pitch_deg > -80 && a.pitch_deg < 80))
      throw wayfinder::InputError("--pitch must be in (-80, 80) degrees");
    preset.pitch_rad = a.pitch_deg * M_PI / 180;
  }
  if (a.out.empty()) throw wayfinder::InputError("give --out DIR");
  const wm::FloorPlan plan = wm::loadFloorPlan(ws::findBuilding(preset.building));

  ws::SequenceParams sp;
  sp.seed = a.seed;
  sp.scene_seed = a.scene_seed;
  sp.fps = a.fps;
  sp.duration_s = a.duration > 0 ? a.duration : preset.duration_s;
  sp.people = a.people >= 0 ? a.people : preset.people;
  sp.crowd.sitting = a.sitting >= 0 ? a.sitting : preset.sitting;
  sp.crowd.sitting_distance_m = preset.sitting_distance_m;
  sp.writer_threads = a.threads;
  sp.png_compression = a.png_level;
  sp.imu = !a.no_imu;
  if (!a.camera_yaml.empty()) {
    sp.camera = wayfinder::io::readCameraYaml(a.camera_yaml);
  } else {
    auto cam = wayfinder::PinholeCamera::preset(a.intrinsics);
    if (!cam) throw wayfinder::InputError("unknown intrinsics preset '" + a.intrinsics + "'");
    sp.camera = *cam;
    sp.camera.distortion = {};  // rendered images are ideal pinhole images
  }
  if (a.hfov > 0) {  // wide query camera: same image size, focal length from the field of view
    if (!(a.hfov > 10 && a.hfov < 150)) throw wayfinder::InputError("--hfov must be in (10, 150)");
    sp.camera.fx = sp.camera.fy = 0.5 * sp.camera.width / std::tan(0.5 * a.hfov * M_PI / 180.0);
    sp.camera.cx = 0.5 * sp.camera.width;
    sp.camera.cy = 0.5 * sp.camera.height;
  }
  sp.image_noise.exposure_gain = a.exposure_gain;
  sp.depth_noise.enabled = !(a.no_depth_noise || a.no_noise);
  sp.image_noise.enabled = !(a.no_image_noise || a.no_noise);
  sp.image_noise.motion_blur = !a.no_blur;
  sp.image_noise.exposure = !a.no_exposure;
  if (std::string e = sp.validate(); !e.empty()) throw wayfinder::InputError("sim: " + e);

  const ws::PlannedPath path = ws::planPath(plan, preset, a.seed);
  const double dur = sp.duration_s > 0 ? sp.duration_s : path.path->duration();
  const int total = std::max(1, static_cast<int>(dur * sp.fps));
  wayfinder::ProgressReporter progress("sim", total);
  const std::string desc = (a.preset.empty() ? "custom" : a.preset) + ": " + preset.description;
  const ws::SequenceStats st =
      ws::writeSequence(plan, path, sp, a.out, desc, [&](int done, int) { progress.update(done); });
  progress.finish();
  std::printf(
      "wrote %d frames (%.1f s of %s) to %s in %.1f s: %.1f frames/s; render %.1f ms, "
      "sensor %.1f ms per frame (medians)\n",
      st.frames, st.frames / sp.fps, plan.name().c_str(), a.out.c_str(), st.wall_s, st.fps,
      st.render_ms_median, st.sensor_ms_median);
}

void runPlan(const std::string& name) {
  const wm::FloorPlan plan = wm::loadFloorPlan(ws::findBuilding(name));
  std::printf(
      "%s: %zu floor(s), %zu destinations, %zu graph nodes, %zu edges (%s), %d component(s)\n",
      plan.name().c_str(), plan.floors().size(), plan.destinations().size(), plan.nodes().size(),
      plan.edges().size(), plan.graphDerived() ? "derived" : "given", plan.componentCount());
  for (const auto& f : plan.floors())
    std::printf(
        "  floor %s '%s' at %.2f m: %zu walls, %zu areas, %zu doors, %zu obstacles, %zu corners\n",
        f.id.c_str(), f.name.c_str(), f.elevation_m, f.walls.size(), f.areas.size(), f.doors.size(),
        f.obstacles.size(), f.corners.size());
}

void runPreview(const std::string& dir, int frame, const std::string& prefix) {
  const auto ds = wayfinder::io::TumDataset::open(dir);
  if (ds.frames().empty()) throw wayfinder::InputError("'" + dir + "': no frames");
  const size_t i =
      std::min<size_t>(static_cast<size_t>(std::max(0, frame)), ds.frames().size() - 1);
  const cv::Mat color = ds.loadRgb(i);
  const cv::Mat depth = cv::imread(ds.frames()[i].depth_path, cv::IMREAD_UNCHANGED);
  const std::string stem = fs::path(ds.frames()[i].rgb_path).stem().string();
  const cv::Mat mask =
      cv::imread((fs::path(dir) / "masks" / (stem + ".png")).string(), cv::IMREAD_UNCHANGED);
  if (depth.empty() || mask.empty())
    throw wayfinder::IoError("frame " + stem + ": depth or mask missing");
  const std::vector<int> small = {cv::IMWRITE_PNG_COMPRESSION, 9};
  if (!cv::imwrite(prefix + "_rgb.png", color, small) ||
      !cv::imwrite(prefix + "_depth.png", ws::colorizeDepth(depth, ds.depthScale()), small) ||
      !cv::imwrite(prefix + "_mask.png", ws::colorizeMask(mask, color), small))
    throw wayfinder::IoError("cannot write previews '" + prefix + "_*.png'");
  std::printf("frame %zu (%s): wrote %s_rgb.png, %s_depth.png, %s_mask.png\n", i, stem.c_str(),
              prefix.c_str(), prefix.c_str(), prefix.c_str());
}

}  // namespace

void addCommand_sim(CLI::App& app) {
  auto* sim = app.add_subcommand("sim", "Simulated buildings, people and RGB-D sequences");
  sim->require_subcommand(1);

  auto a = std::make_shared<RenderArgs>();
  auto* render = sim->add_subcommand("render", "Render a sequence in the TUM layout");
  render->add_option("--preset", a->preset, "named scenario (see `wayfinder sim presets`)");
  render->add_option("--building", a->building,
                     "office | library | station | corridor_repetitive | plan.json");
  render->add_option(
      "--path", a->path,
      "places to walk through: node ids, destination ids, numbers or names, comma-separated");
  render->add_option("--camera", a->camera_kind,
                     "walk (eye height, head bob) | robot (0.8 m, level)");
  render->add_option("--motion", a->motion, "in-place motion: static | xyz | rpy | halfsphere");
  render->add_option("--at", a->at, "centre of the in-place motion: x,y,z,yaw (m, m, m, rad)");
  render->add_option("--people", a->people, "number of people (default: the preset's, else 5)");
  render->add_option("--sitting", a->sitting, "people sitting in front of the camera");
  render->add_option("--seed", a->seed, "seed for textures, people, noise and IMU");
  render->add_option("--scene-seed", a->scene_seed,
                     "seed of the building's textures only (0: --seed): same building, "
                     "other people, walk and noise");
  render->add_option("--out", a->out, "output folder")->required();
  render->add_option("--duration", a->duration, "seconds (default: the path's length)");
  render->add_option("--fps", a->fps, "frames per second");
  render->add_option("--eye-height", a->eye_height, "camera height for walks, m (chest: 1.3)");
  render->add_option("--zigzag", a->zigzag, "walk: zig-zag across the route, amplitude m");
  render->add_option("--zigzag-period", a->zigzag_period, "walk: metres per zig-zag cycle");
  render->add_option("--speed-range", a->speed_range,
                     "walk: speed varies smoothly in min,max m/s (e.g. 0.6,1.6)");
  render->add_option("--head-turn", a->head_turn_deg, "walk: head turn amplitude, degrees");
  render->add_option("--hfov", a->hfov,
                     "horizontal field of view, degrees (sets fx = fy, centred principal point)");
  render->add_option("--exposure-gain", a->exposure_gain,
                     "fixed per-run exposure gain (e.g. 0.6 darker; 0: random +-20 %)");
  render->add_option("--pitch", a->pitch_deg,
                     "camera pitch for walks, deg, negative = down (chest camera: -25)");
  render->add_option("--intrinsics", a->intrinsics,
                     "freiburg1 | freiburg2 | freiburg3 (pinhole part)");
  render->add_option("--camera-yaml", a->camera_yaml, "intrinsics YAML (distortion must be zero)");
  render->add_option("--threads", a->threads, "PNG writer threads");
  render->add_option("--png-level", a->png_level, "PNG compression 0..9");
  render->add_flag("--no-noise", a->no_noise, "exact colour and depth");
  render->add_flag("--no-depth-noise", a->no_depth_noise, "exact depth");
  render->add_flag("--no-image-noise", a->no_image_noise,
                   "no colour noise, blur or exposure change");
  render->add_flag("--no-blur", a->no_blur, "no motion blur");
  render->add_flag("--no-exposure", a->no_exposure, "no exposure change");
  render->add_flag("--no-imu", a->no_imu, "do not write imu.txt / accelerometer.txt");
  render->callback([a] { runRender(*a); });

  auto* list = sim->add_subcommand("presets", "List the named scenarios");
  list->callback([] {
    for (const auto& p : ws::presets())
      std::printf("%-20s %-20s %-10s people %3d  %s\n", p.name.c_str(), p.building.c_str(),
                  p.motion.c_str(), p.people + p.sitting, p.description.c_str());
  });

  auto plan_name = std::make_shared<std::string>();
  auto* plan = sim->add_subcommand("plan", "Load, validate and summarize a floor plan");
  plan->add_option("building", *plan_name, "bundled name or plan file")->required();
  plan->callback([plan_name] { runPlan(*plan_name); });

  struct PreviewArgs {
    std::string dir, prefix;
    int frame = 0;
  };
  auto pa = std::make_shared<PreviewArgs>();
  auto* prev =
      sim->add_subcommand("preview", "Write colour, false-colour depth and mask PNGs of one frame");
  prev->add_option("dir", pa->dir, "a rendered sequence folder")->required();
  prev->add_option("--frame", pa->frame, "frame index");
  prev->add_option("--prefix", pa->prefix,
                   "output path prefix (writes <prefix>_rgb/_depth/_mask.png)")
      ->required();
  prev->callback([pa] { runPreview(pa->dir, pa->frame, pa->prefix); });
}
