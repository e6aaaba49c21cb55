// `wayfinder guide`: plans a route on a floor plan and runs the instruction engine along a
// walk, printing guidance events as JSON lines (and speaking them with --speak /
// --audio-dir). The walk comes from a TUM dataset's ground-truth poses (anchored at --from)
// or, with --source walk, from a walker that follows the route at a steady speed. With
// --localize slam (the default for datasets) the pose comes from the localization loop:
// SLAM on the frames, door signs read on every Nth colour frame, the floor-plan particle
// filter and a Kalman smoother (nav/guide_localization.h); ground truth, when the dataset
// has it, only measures the error.
#include <wayfinder/core/error.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/map/map_file.h>
#include <wayfinder/nav/guide_localization.h>
#include <wayfinder/nav/instructions.h>
#include <wayfinder/nav/route_planner.h>
#include <wayfinder/nav/speech.h>
#include <wayfinder/slam/slam_system.h>
#include <wayfinder/vision/door_sign.h>
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace nav = wayfinder::nav;
namespace wmap = wayfinder::map;

namespace {

struct GuideOptions {
  std::string plan, map, source = "walk", to, from, verbosity = "normal", audio_dir,
                         voice = "en-us";
  std::string localize = "slam";  // slam | gt (datasets)
  double speed = 1.0, rate_hz = 10.0, ride_s = 8.0, max_s = 1800.0;
  double sign_beside_door_m = 0.23;  // the simulator's plates: 8 cm gap + 15 cm half width
  int sign_every = 2, pose_every = 1;
  bool speak = false, clock = false, no_preview = false, init_at_start = false;
};

nav::PlanPose parseFrom(const std::string& text, const wmap::FloorPlan& plan) {
  nav::PlanPose pose;
  if (text.empty()) {  // the entrance or exit, else the first node
    for (auto kind : {wmap::DestinationKind::Entrance, wmap::DestinationKind::Exit}) {
      auto d = plan.destinationsOfKind(kind);
      if (!d.empty()) {
        pose.p = d[0]->position;
        pose.floor = d[0]->floor;
        return pose;
      }
    }
    if (plan.nodes().empty()) throw wayfinder::InputError("the floor plan has no graph nodes");
    pose.p = plan.nodes()[0].position;
    pose.floor = plan.nodes()[0].floor;
    return pose;
  }
  if (const auto* d = plan.findDestination(text)) {
    pose.p = d->position;
    pose.floor = d->floor;
    return pose;
  }
  std::vector<double> v;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    try {
      v.push_back(std::stod(item));
    } catch (const std::exception&) {
      throw wayfinder::InputError("--from: '" + text +
                                  "' is neither a destination nor x,y[,yaw_deg[,floor id]]");
    }
  }
  if (v.size() < 2) throw wayfinder::InputError("--from needs x,y[,yaw_deg[,floor id]]");
  pose.p = {v[0], v[1]};
  if (v.size() > 2) pose.yaw = v[2] * std::numbers::pi / 180.0;
  if (v.size() > 3) {
    std::ostringstream id;
    id << static_cast<long>(v[3]);
    pose.floor = plan.floorIndex(id.str());
    if (pose.floor < 0) throw wayfinder::InputError("--from: no floor '" + id.str() + "'");
  }
  return pose;
}

// Planar pose of a camera (z forward) in a z-up world: position x,y and the heading of the
// optical axis projected on the floor.
nav::PlanPose planar(const wayfinder::SE3& T_world_cam) {
  nav::PlanPose p;
  p.p = T_world_cam.translation().head<2>();
  const Eigen::Vector3d f = T_world_cam.so3() * Eigen::Vector3d(0, 0, 1);
  p.yaw = std::atan2(f.y(), f.x());
  return p;
}

double round3(double v) { return std::round(v * 1000.0) / 1000.0; }

// The localization loop on a dataset: SLAM -> plan localizer (+ door signs) -> Kalman ->
// instruction engine. Prints per-frame pose lines and sign readings; returns the end time.
double runSlamLoop(const GuideOptions& o, const wmap::FloorPlan& plan, const nav::PlanPose& start,
                   nav::InstructionEngine& engine,
                   const std::function<void(const nav::GuidanceEvent&)>& emit) {
  if (o.sign_every < 1 || o.pose_every < 1)
    throw wayfinder::InputError("--sign-every and --pose-every must be >= 1");
  const auto ds = wayfinder::io::TumDataset::open(o.source);
  if (ds.frames().empty()) throw wayfinder::InputError(o.source + ": no frames");
  wayfinder::slam::SlamParams sp;
  sp.threaded = false;  // deterministic
  wayfinder::slam::SlamSystem slam(sp, ds.camera());
  wayfinder::vision::DoorSignReader reader;
  nav::GuideLocalizationParams gp;
  gp.filter.sign_beside_door_m = o.sign_beside_door_m;
  gp.initialize_at_start = o.init_at_start;
  nav::GuideLocalization loc(plan, start, gp);

  // Signs of this floor, for scoring the OCR against ground truth.
  struct SignTruth {
    std::string text;
    Eigen::Vector2d p, facing;
    double min_dist = 1e9;
    bool read = false;
  };
  std::vector<SignTruth> signs;
  for (const auto& d : plan.floors()[start.floor].doors)
    if (!d.sign_text.empty() && d.sign_side != wmap::SignSide::None)
      signs.push_back({d.sign_text, nav::signPosition(d, o.sign_beside_door_m),
                       Eigen::Vector2d(std::cos(d.facing_rad), std::sin(d.facing_rad))});

  // Only the simulator's ground truth is in the plan frame (a TUM recording's is not).
  const bool gt_in_plan = std::filesystem::exists(std::filesystem::path(o.source) / "sim.json");
  const wayfinder::TimeNs t0 = ds.frames().front().t_ns;
  std::optional<nav::PlanPose> last_slam;
  double se = 0, se_loc = 0, max_err = 0, t_end = 0;
  int n_err = 0, n_loc = 0, reads = 0, wrong_reads = 0, used_reads = 0, lost = 0;
  for (size_t i = 0; i < ds.frames().size(); ++i) {
    const auto& fr = ds.frames()[i];
    wayfinder::slam::FrameInput in;
    in.t_ns = fr.t_ns;
    in.rgb = ds.loadRgb(i);
    in.depth_m = ds.loadDepth(i);
    const auto r = slam.process(in);
    const wayfinder::TimeNs t = fr.t_ns - t0;
    t_end = wayfinder::nsToSeconds(t);
    if (r.tracked || !last_slam) last_slam = nav::planarFromSlam(r.T_cam_world.inverse());
    lost += !r.tracked;
    loc.update(t, *last_slam, r.tracked);

    std::optional<nav::PlanPose> gt;
    if (fr.T_world_cam_gt && gt_in_plan) gt = planar(*fr.T_world_cam_gt);
    if (gt) {
      for (auto& sg : signs) {
        const Eigen::Vector2d d = gt->p - sg.p;
        if (d.dot(sg.facing) > 0) sg.min_dist = std::min(sg.min_dist, d.norm());
      }
    }
    if (static_cast<int>(i) % o.sign_every == 0) {
      for (const auto& rd : reader.read(in.rgb)) {
        if (rd.text.empty()) continue;
        const std::optional<Eigen::Vector2d> body =
            nav::signInBody(in.depth_m, rd.box, ds.camera());
        const bool used = loc.observeDoor(rd.text, body);
        ++reads;
        used_reads += used;
        nlohmann::json j{{"kind", "sign"},    {"t_s", round3(t_end)},        {"text", rd.text},
                         {"votes", rd.votes}, {"confidence", rd.confidence}, {"used", used}};
        if (body) j["range_m"] = round3(body->norm());
        if (gt) {  // correct when a sign with this text is within 4 m of the true pose
          bool correct = false;
          for (auto& sg : signs)
            if (sg.text == rd.text && (sg.p - gt->p).norm() < 4.0) correct = sg.read = true;
          wrong_reads += !correct;
          j["correct"] = correct;
        }
        std::printf("%s\n", j.dump().c_str());
      }
    }
    const nav::PlanPose& pose = loc.pose();
    for (const auto& e : engine.update(pose, t)) emit(e);
    if (gt) {
      const double err = (pose.p - gt->p).norm();
      se += err * err;
      ++n_err;
      max_err = std::max(max_err, err);
      if (loc.localized()) se_loc += err * err, ++n_loc;
      if (static_cast<int>(i) % o.pose_every == 0) {
        nlohmann::json j{{"kind", "pose"},
                         {"t_s", round3(t_end)},
                         {"x", round3(pose.p.x())},
                         {"y", round3(pose.p.y())},
                         {"yaw_deg", round3(pose.yaw * 180 / std::numbers::pi)},
                         {"sigma_m", round3(loc.sigma())},
                         {"localized", loc.localized()},
                         {"tracked", r.tracked},
                         {"err_m", round3(err)}};
        std::printf("%s\n", j.dump().c_str());
      }
    }
    if (engine.arrived()) break;
  }
  slam.finish();
  int passed = 0, passed_read = 0;
  std::string passed_list;
  for (const auto& sg : signs) {
    // The reader's whitelist is digits: only number signs can count.
    if (sg.min_dist > 2.0 || sg.text.find_first_not_of("0123456789") != std::string::npos) continue;
    ++passed, passed_read += sg.read;
    char item[64];
    std::snprintf(item, sizeof(item), "%s%s %s at %.1f m", passed_list.empty() ? "" : ", ",
                  sg.text.c_str(), sg.read ? "read" : "missed", sg.min_dist);
    passed_list += item;
  }
  const auto la = loc.localizedAfterS();
  if (n_err == 0) {
    std::fprintf(stderr,
                 "guide: localization: %s; %d SLAM frames not tracked; OCR: %d reads (%d used); "
                 "no plan-frame ground truth (no sim.json): error not scored\n",
                 la ? ("localized after " + std::to_string(*la).substr(0, 5) + " s").c_str()
                    : "never localized",
                 lost, reads, used_reads);
    return t_end;
  }
  std::fprintf(stderr,
               "guide: localization: %s; RMSE %.3f m over %d frames with ground truth (%.3f m "
               "once localized, max %.3f m); %d SLAM frames not tracked; OCR: %d reads (%d "
               "used, %d wrong), %d of %d number signs passed within 2 m read (%s)\n",
               la ? ("localized after " + std::to_string(*la).substr(0, 5) + " s").c_str()
                  : "never localized",
               n_err ? std::sqrt(se / n_err) : 0.0, n_err, n_loc ? std::sqrt(se_loc / n_loc) : 0.0,
               max_err, lost, reads, used_reads, wrong_reads, passed_read, passed,
               passed_list.c_str());
  return t_end;
}

void run(const GuideOptions& o) {
  if (o.plan.empty() == o.map.empty()) throw wayfinder::InputError("give one of --plan or --map");
  wmap::FloorPlan plan;
  if (!o.plan.empty()) {
    plan = wmap::loadFloorPlan(o.plan);
  } else {
    const auto data = wmap::loadMap(o.map);
    if (data.floorplan_json.empty()) throw wayfinder::InputError(o.map + ": holds no floor plan");
    plan = wmap::FloorPlan::fromJson(data.floorplan_json, o.map);
  }
  nav::RoutePlanner planner(plan);
  nav::PlanPose start = parseFrom(o.from, plan);
  const nav::Route route = planner.plan(start, o.to);
  if (o.from.find(',') == std::string::npos && route.waypoints.size() >= 2) {
    const Eigen::Vector2d d = route.waypoints[1].p - route.waypoints[0].p;
    start.yaw = std::atan2(d.y(), d.x());  // facing along the route when not given
  }

  nav::InstructionParams ip;
  ip.clock_positions = o.clock;
  ip.preview = !o.no_preview;
  if (o.verbosity == "minimal")
    ip.verbosity = nav::Verbosity::kMinimal;
  else if (o.verbosity == "detailed")
    ip.verbosity = nav::Verbosity::kDetailed;
  else if (o.verbosity != "normal")
    throw wayfinder::InputError("--verbosity must be minimal, normal or detailed");
  nav::InstructionEngine engine(route, ip);

  std::unique_ptr<nav::SpeechSynthesizer> tts;
  if (o.speak || !o.audio_dir.empty()) {
    nav::SpeechParams sp;
    sp.voice = o.voice;
    tts = std::make_unique<nav::SpeechSynthesizer>(sp);
    if (!o.audio_dir.empty()) std::filesystem::create_directories(o.audio_dir);
  }
  int spoken = 0, events = 0;
  bool said_arrived = false;
  std::function<void(const nav::GuidanceEvent&)> emit = [&](const nav::GuidanceEvent& e) {
    said_arrived |= e.kind == nav::EventKind::kArrived;
    nlohmann::json j = nav::toJson(e);
    j["t_s"] = std::round(wayfinder::nsToSeconds(e.t_ns) * 1000.0) / 1000.0;
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
    ++events;
    if (!tts || e.text.empty()) return;
    if (!o.audio_dir.empty()) {
      char name[64];
      std::snprintf(name, sizeof(name), "%03d_%s.wav", spoken, nav::eventKindName(e.kind));
      tts->writeWav((std::filesystem::path(o.audio_dir) / name).string(), e.text);
    }
    if (o.speak) tts->speak(e.text);
    ++spoken;
  };

  double t_end = 0;
  if (o.source == "walk") {
    if (!(o.speed > 0 && o.rate_hz > 0))
      throw wayfinder::InputError("--speed and --rate must be > 0");
    // A walker that follows the route exactly, pausing for rides between floors.
    const double dt = 1.0 / o.rate_hz;
    double s = 0, ride_left = 0;
    bool riding = false;
    int floor = start.floor;
    for (int k = 0; k * dt <= o.max_s; ++k) {
      const double t = k * dt;
      nav::PlanPose pose;
      int f = floor;
      pose.p = route.pointAt(s, &f);
      if (f != floor && !riding) {
        riding = true;
        ride_left = o.ride_s;
      }
      if (riding && (ride_left -= dt) <= 0) riding = false;
      if (!riding) floor = f;
      pose.floor = floor;
      const Eigen::Vector2d ahead = route.pointAt(std::min(s + 0.3, route.length())) - pose.p;
      pose.yaw = k == 0                ? start.yaw
                 : ahead.norm() > 1e-6 ? std::atan2(ahead.y(), ahead.x())
                                       : start.yaw;
      for (const auto& e : engine.update(pose, wayfinder::secondsToNs(t))) emit(e);
      t_end = t;
      if (said_arrived) break;
      if (!riding) s = std::min(route.length(), s + o.speed * dt);
    }
  } else if (o.source == "camera") {
    throw wayfinder::InputError(
        "--source camera: live tracking is not wired into guide yet; "
        "use a TUM dataset folder or --source walk");
  } else if (o.localize == "slam") {
    t_end = runSlamLoop(o, plan, start, engine, emit);
  } else {
    if (o.localize != "gt") throw wayfinder::InputError("--localize must be slam or gt");
    const auto ds = wayfinder::io::TumDataset::open(o.source);
    std::optional<nav::PlanPose> first;
    wayfinder::TimeNs t0 = 0;
    for (const auto& fr : ds.frames()) {
      if (!fr.T_world_cam_gt) continue;
      const nav::PlanPose p = planar(*fr.T_world_cam_gt);
      if (!first) {
        first = p;
        t0 = fr.t_ns;
      }
      // Anchor: the first pose is `start`, heading included.
      const double dth = start.yaw - first->yaw;
      const Eigen::Rotation2Dd R(dth);
      nav::PlanPose pose;
      pose.p = start.p + R * (p.p - first->p);
      pose.yaw = p.yaw + dth;
      pose.floor = start.floor;
      for (const auto& e : engine.update(pose, fr.t_ns - t0)) emit(e);
      t_end = wayfinder::nsToSeconds(fr.t_ns - t0);
    }
    if (!first) throw wayfinder::InputError(o.source + ": no frame has a ground-truth pose");
  }
  std::fprintf(stderr,
               "guide: route to %s, %.1f m, %zu waypoints; %d events over %.1f s; %s; "
               "%d messages dropped as stale or superseded\n",
               route.destination_name.c_str(), route.length(), route.waypoints.size(), events,
               t_end, engine.arrived() ? "arrived" : "not arrived", engine.droppedCount());
}

}  // namespace

void addCommand_guide(CLI::App& app) {
  auto opts = std::make_shared<GuideOptions>();
  auto* cmd = app.add_subcommand("guide", "Plan a route and print guidance events as JSON lines");
  cmd->add_option("--plan", opts->plan, "Floor plan JSON (data/buildings/*.json)");
  cmd->add_option("--map", opts->map, "Map file (.wfmap) holding the floor plan");
  cmd->add_option("--to", opts->to, "Destination: number, name, or kind ('nearest toilet')")
      ->required();
  cmd->add_option("--from", opts->from,
                  "Start: a destination, or x,y[,yaw_deg[,floor id]] (default: entrance/exit)");
  cmd->add_option("--source", opts->source,
                  "TUM dataset folder (ground-truth poses), 'walk' (steady walker), or 'camera'")
      ->capture_default_str();
  cmd->add_option("--localize", opts->localize,
                  "datasets: slam (SLAM + door signs + plan particle filter + Kalman; ground "
                  "truth only scores it) or gt (replay ground-truth poses)")
      ->capture_default_str();
  cmd->add_option("--sign-every", opts->sign_every, "read door signs on every Nth frame")
      ->capture_default_str();
  cmd->add_option("--sign-offset", opts->sign_beside_door_m,
                  "sign centre beyond the door's half width, m")
      ->capture_default_str();
  cmd->add_option("--pose-every", opts->pose_every, "print a pose line every Nth frame")
      ->capture_default_str();
  cmd->add_flag("--init-at-start", opts->init_at_start,
                "trust the start pose (skip the door-pair bootstrap)");
  cmd->add_option("--speed", opts->speed, "walker speed, m/s")->capture_default_str();
  cmd->add_option("--rate", opts->rate_hz, "walker pose rate, Hz")->capture_default_str();
  cmd->add_option("--ride", opts->ride_s, "walker time in the elevator, s")->capture_default_str();
  cmd->add_option("--verbosity", opts->verbosity, "minimal, normal or detailed")
      ->capture_default_str();
  cmd->add_flag("--clock", opts->clock, "landmarks as clock positions");
  cmd->add_flag("--no-preview", opts->no_preview, "skip the route summary");
  cmd->add_flag("--speak", opts->speak, "speak each message with espeak-ng (needs audio)");
  cmd->add_option("--audio-dir", opts->audio_dir, "write each spoken message as a WAV file here");
  cmd->add_option("--voice", opts->voice, "espeak-ng voice")->capture_default_str();
  cmd->callback([opts] { run(*opts); });
}
