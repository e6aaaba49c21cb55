// `wayfinder sim trial` / `wayfinder sim trials`: closed-loop navigation trials (sim/trial.h).
// Registered under the `sim` subcommand made by cmd_sim.cpp (the generated command list is in
// file-name order, so cmd_sim runs first).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/map/map_file.h>
#include <wayfinder/sim/buildings.h>
#include <wayfinder/sim/trial.h>

namespace fs = std::filesystem;
namespace ws = wayfinder::sim;

namespace {

struct TrialArgs {
  std::string building = "office", from, to, localize = "slam", trace, map, obstacles = "off";
  std::string ocr = "oblique", slam_dynamic = "both";
  std::string wall_scan = "on", lost_pose = "hold", gyro = "on", slam_gyro = "on", steps = "on",
              lanes = "off", return_veers = "on", gyro_bias = "off";
  int people = 5, n = 20, sign_every = 2, slam_restart_after = 3;
  double sign_beside_door = -1;
  uint64_t seed = 1;
  double fps = 10, max_time = 0, min_m = 8, max_m = 30, veer = 6, speed = 1.0, lane_lead = 0.8,
         lane_length = 2.5, obstacle_memory = 0, route_clearance = 0, cane_sweep = 0,
         beyond_goal = 0.5, gyro_sigma = 0, step_check = -1;
  // Obstacle cue settings whose defaults are TrialObstacleParams' own.
  double step_memory = ws::TrialObstacleParams{}.step_memory_s,
         veer_slight = ws::TrialObstacleParams{}.veer_slight_below_deg;
  std::string keep_clearance = ws::TrialObstacleParams{}.plan_keep_clearance ? "on" : "off",
              stop_away = ws::TrialObstacleParams{}.stop_away_from_nearest ? "on" : "off";
  bool json = false, ignore = false, no_events = false;
};

ws::TrialParams params(const TrialArgs& a) {
  ws::TrialParams p;
  p.people = a.people;
  p.seed = a.seed;
  p.fps = a.fps;
  p.sign_every = a.sign_every;
  p.sign_beside_door_m = a.sign_beside_door;
  p.max_time_s = a.max_time;
  p.localize = a.localize;
  p.ocr = a.ocr;
  p.slam_restart_after = a.slam_restart_after;
  p.slam_dynamic = a.slam_dynamic;
  p.gyro_sigma_deg = a.gyro_sigma;
  if (a.gyro_bias != "on" && a.gyro_bias != "off")
    throw wayfinder::InputError("--gyro-bias must be on or off");
  p.gyro_bias_state = a.gyro_bias == "on";
  p.localization.slam_step_tolerance_m = a.step_check;
  p.walker.veer_deg = a.veer;
  p.walker.speed_mps = a.speed;
  p.walker.follow = !a.ignore;
  p.walker.sweep_half_width_m = a.cane_sweep;
  p.obstacles.beyond_goal_m = a.beyond_goal;
  p.route.clearance_m = a.route_clearance;
  p.route.clearance_min_m = std::min(p.route.clearance_min_m, a.route_clearance);
  if (a.obstacles != "on" && a.obstacles != "off")
    throw wayfinder::InputError("--obstacles must be on or off");
  p.obstacles.enabled = a.obstacles == "on";
  if (a.wall_scan != "on" && a.wall_scan != "off")
    throw wayfinder::InputError("--wall-scan must be on or off");
  p.wall_scan = a.wall_scan == "on";
  if (a.lost_pose != "predict" && a.lost_pose != "hold")
    throw wayfinder::InputError("--lost-pose must be predict or hold");
  p.predict_lost = a.lost_pose == "predict";
  if (a.gyro != "on" && a.gyro != "off") throw wayfinder::InputError("--gyro must be on or off");
  p.gyro = a.gyro == "on";
  if (a.slam_gyro != "on" && a.slam_gyro != "off")
    throw wayfinder::InputError("--slam-gyro must be on or off");
  p.slam_gyro = a.slam_gyro == "on";
  if (a.steps != "on" && a.steps != "off") throw wayfinder::InputError("--steps must be on or off");
  p.steps = a.steps == "on";
  if (a.lanes != "on" && a.lanes != "off") throw wayfinder::InputError("--lanes must be on or off");
  p.obstacles.plan_lanes = a.lanes == "on";
  p.obstacles.lane_lead_m = a.lane_lead;
  p.obstacles.pipeline.planner.lane_length_m = a.lane_length;
  p.obstacles.plan_memory_s = a.obstacle_memory;
  if (a.return_veers != "on" && a.return_veers != "off")
    throw wayfinder::InputError("--return-veers must be on or off");
  p.obstacles.veer_back_to_route = a.return_veers == "on";
  if (a.keep_clearance != "on" && a.keep_clearance != "off")
    throw wayfinder::InputError("--keep-clearance must be on or off");
  p.obstacles.plan_keep_clearance = a.keep_clearance == "on";
  if (a.stop_away != "on" && a.stop_away != "off")
    throw wayfinder::InputError("--stop-away must be on or off");
  p.obstacles.stop_away_from_nearest = a.stop_away == "on";
  p.obstacles.step_memory_s = a.step_memory;
  p.obstacles.veer_slight_below_deg = a.veer_slight;
  return p;
}

// The floor plan: from the map file when given (the one guidance would use), else the
// bundled building's. The building is rendered from the same plan.
wayfinder::map::FloorPlan loadPlan(const TrialArgs& a) {
  if (a.map.empty()) return wayfinder::map::loadFloorPlan(ws::findBuilding(a.building));
  const auto data = wayfinder::map::loadMap(a.map);
  if (data.floorplan_json.empty())
    throw wayfinder::InputError(a.map + ": holds no floor plan (build it with --floorplan)");
  return wayfinder::map::FloorPlan::fromJson(data.floorplan_json, a.map);
}

void summaryLine(const ws::TrialResult& r) {
  std::fprintf(stderr,
               "trial: %s %s -> %s (%s), seed %llu, %d people: %s, %.1f s, walked %.1f m "
               "(optimal %.1f m), %.2f m from the goal, %d instructions, %d replans, %d "
               "near-collisions, %d cane contacts, %d collisions (%d body, %d steps; %d "
               "hazard warnings, %d stop/veer cues); localization RMSE %.3f m (max %.3f m), "
               "%d of %d frames lost (%d SLAM re-initializations, %d relocalizations, %d "
               "resumptions, %d restarts); OCR %d reads (%d wrong), %d of %d number signs passed "
               "within 2 m read; %.1f s CPU, %.1f s wall\n",
               r.building.c_str(), r.from.c_str(), r.to.c_str(), r.destination.c_str(),
               static_cast<unsigned long long>(r.seed), r.people,
               r.success ? "SUCCESS" : (r.stopped ? "FAILED (stopped too far)" : "FAILED"),
               r.time_s, r.path_m, r.optimal_m, r.final_distance_m, r.instructions, r.replans,
               r.near_collisions, r.obstacle_collisions, r.collisions, r.body_collisions,
               r.step_falls, r.hazard_warnings, r.hazard_cues, r.locRmse(), r.loc_max_m,
               r.lost_frames, r.frames, r.slam_reinits, r.slam_relocalizations, r.slam_resumptions,
               r.slam_restarts, r.ocr_reads, r.ocr_wrong, r.signs_read, r.signs_passed, r.cpu_s,
               r.wall_s);
}

void runOne(const TrialArgs& a) {
  if (a.from.empty() || a.to.empty()) throw wayfinder::InputError("give --from and --to");
  const auto plan = loadPlan(a);
  ws::TrialParams p = params(a);
  p.from = a.from;
  p.to = a.to;
  const ws::TrialResult r = ws::runTrial(plan, p, [&](const ws::TrialEvent& e) {
    if (a.no_events) return;
    nlohmann::json j = wayfinder::nav::toJson(e.event);
    j["t_s"] = std::round(e.t_s * 1000.0) / 1000.0;
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
  });
  if (!a.trace.empty()) {
    std::FILE* f = std::fopen(a.trace.c_str(), "w");
    if (!f) throw wayfinder::IoError("cannot write '" + a.trace + "'");
    std::fprintf(f,
                 "# t_s true_x true_y true_yaw est_x est_y est_yaw sigma (plan frame, m, rad)\n");
    for (const auto& s : r.trace)
      std::fprintf(f, "%.3f %.3f %.3f %.4f %.3f %.3f %.4f %.3f\n", s[0], s[1], s[2], s[3], s[4],
                   s[5], s[6], s[7]);
    std::fclose(f);
  }
  nlohmann::json j = ws::toJson(r);
  j["kind"] = "trial";
  std::printf("%s\n", j.dump().c_str());
  summaryLine(r);
}

void runBatch(const TrialArgs& a) {
  const auto plan = loadPlan(a);
  const auto ends = ws::randomTrialEnds(plan, a.n, a.seed, a.min_m, a.max_m);
  wayfinder::ProgressReporter progress("trials", a.n);
  if (!a.json)
    std::printf("%3s %-14s %-14s %4s %7s %7s %7s %5s %5s %5s %5s %5s %8s %6s %4s\n", "#", "from",
                "to", "ok", "time_s", "path_m", "opt_m", "instr", "near", "cane", "coll", "cues",
                "loc_rmse", "signs", "lost");
  int ok = 0, passed = 0, read = 0, near = 0, obst = 0, coll = 0, body = 0, falls = 0, cues = 0;
  int warns = 0;
  double t_ratio = 0, ocpu = 0;
  long frames = 0;
  double sq = 0, cpu = 0, wall = 0, time = 0, ratio = 0;
  long n_loc = 0;
  for (int i = 0; i < a.n; ++i) {
    ws::TrialParams p = params(a);
    p.from = ends[i].from;
    p.to = ends[i].to;
    p.seed = a.seed + static_cast<uint64_t>(i);
    const ws::TrialResult r = ws::runTrial(plan, p);
    ok += r.success;
    passed += r.signs_passed;
    read += r.signs_read;
    near += r.near_collisions;
    obst += r.obstacle_collisions;
    coll += r.collisions;
    body += r.body_collisions;
    falls += r.step_falls;
    cues += r.hazard_cues;
    warns += r.hazard_warnings;
    ocpu += r.obstacle_cpu_s;
    frames += r.frames;
    t_ratio += r.optimal_m > 0 ? r.time_s * p.walker.speed_mps / r.optimal_m : 1.0;
    sq += r.loc_sq_sum;
    n_loc += r.loc_n;
    cpu += r.cpu_s;
    wall += r.wall_s;
    time += r.time_s;
    ratio += r.optimal_m > 0 ? r.path_m / r.optimal_m : 1.0;
    if (a.json) {
      nlohmann::json j = ws::toJson(r);
      j["trial"] = i;
      std::printf("%s\n", j.dump().c_str());
    } else {
      char signs[16];
      std::snprintf(signs, sizeof(signs), "%d/%d", r.signs_read, r.signs_passed);
      std::printf("%3d %-14s %-14s %4s %7.1f %7.1f %7.1f %5d %5d %5d %5d %5d %8.3f %6s %4d\n", i,
                  r.from.c_str(), r.to.c_str(), r.success ? "yes" : "NO", r.time_s, r.path_m,
                  r.optimal_m, r.instructions, r.near_collisions, r.obstacle_collisions,
                  r.collisions, r.hazard_cues, r.locRmse(), signs, r.lost_frames);
      for (const auto& c : r.collision_log) std::printf("      collision: %s\n", c.c_str());
    }
    std::fflush(stdout);
    progress.update(i + 1);
  }
  progress.finish();
  const double rmse = n_loc ? std::sqrt(sq / n_loc) : 0.0;
  char ocr[32] = "n/a";
  if (passed) std::snprintf(ocr, sizeof(ocr), "%.0f %%", 100.0 * read / passed);
  std::fprintf(a.json ? stderr : stdout,
               "%s, %d people, seed %llu: %d of %d trials succeeded (%.0f %%); mean time %.1f s, "
               "path / optimal %.2f; near-collisions %d, obstacle contacts %d; localization RMSE "
               "%.3f m over %ld frames; number signs passed within 2 m read: %d of %d (%s); "
               "%.0f s CPU, %.0f s wall\n",
               plan.name().c_str(), a.people, static_cast<unsigned long long>(a.seed), ok, a.n,
               100.0 * ok / a.n, time / a.n, ratio / a.n, near, obst, rmse, n_loc, read, passed,
               ocr, cpu, wall);
  std::fprintf(a.json ? stderr : stdout,
               "collisions %d (body %d, steps crossed unwarned %d), cane contacts %d, "
               "near-collisions with people %d; obstacle cues %s: %d warnings, %d stop/veer cues "
               "spoken, perception %.1f ms CPU per frame; time / (optimal / speed) %.2f\n",
               coll, body, falls, obst, near, a.obstacles.c_str(), warns, cues,
               frames ? 1000.0 * ocpu / frames : 0.0, t_ratio / a.n);
}

void common(CLI::App* c, TrialArgs* a) {
  c->add_option("--building", a->building,
                "office | library | station | corridor_repetitive | plan.json")
      ->capture_default_str();
  c->add_option("--map", a->map,
                "map file (.wfmap) whose floor plan is used (instead of --building)");
  c->add_option("--people", a->people, "people walking on the floor")->capture_default_str();
  c->add_option("--seed", a->seed, "seed (world, people, noise, walker)")->capture_default_str();
  c->add_option("--fps", a->fps, "camera frames and control steps per second")
      ->capture_default_str();
  c->add_option("--sign-beside-door", a->sign_beside_door,
                "the plan filter's door signs: centre this far beyond the door's half width, m "
                "(negative: where the simulator renders its plates, 0.28; 0: at the door)")
      ->capture_default_str();
  c->add_option("--sign-every", a->sign_every, "read door signs on every Nth frame")
      ->capture_default_str();
  c->add_option("--localize", a->localize,
                "slam (rendered frames -> SLAM -> plan filter) or gt (true pose)")
      ->capture_default_str();
  c->add_option("--slam-restart-after", a->slam_restart_after,
                "start SLAM over after this many lost frames in a row (0: never; SLAM "
                "re-initializes a new map segment itself, odometry re-anchored on "
                "relocalization)")
      ->capture_default_str();
  c->add_option("--wall-scan", a->wall_scan,
                "on: the walls seen in each depth frame correct the plan filter (with "
                "--localize slam); off: door signs only")
      ->capture_default_str();
  c->add_option("--lost-pose", a->lost_pose,
                "frames SLAM lost move the plan filter by SLAM's constant-velocity prediction "
                "(predict) or not at all (hold)")
      ->capture_default_str();
  c->add_option("--gyro", a->gyro,
                "on: a gyroscope's yaw increments (bias and noise) go to the plan filter "
                "(SLAM's turn replaced on lost frames); off: SLAM alone")
      ->capture_default_str();
  c->add_option("--slam-gyro", a->slam_gyro,
                "on: with --gyro on, the gyroscope is also SLAM's rotation prior (motion model "
                "in turns, lost frames turned by it, resumption from the prediction); off: "
                "SLAM without it")
      ->capture_default_str();
  c->add_option("--steps", a->steps,
                "on: a step counter's distance (step length off by a per-trial factor, noise) "
                "moves the plan filter where SLAM has no trusted translation (lost frames, "
                "few points with depth); off: SLAM's translation always")
      ->capture_default_str();
  c->add_option("--slam-dynamic", a->slam_dynamic,
                "the trial's SLAM rejects features on moving people: off | detect | geometry | "
                "both (docs/crowds.md)")
      ->capture_default_str();
  c->add_option("--gyro-sigma", a->gyro_sigma,
                "sigma the plan filter gives a gyro yaw increment, deg (0: from the gyro model, "
                "its white noise and bias over one frame)")
      ->capture_default_str();
  c->add_option("--gyro-bias", a->gyro_bias,
                "on: the plan filter's particles carry the gyro's bias (drawn with the gyro "
                "model's bias sigma), picked with the heading by the wall scan; off: none")
      ->capture_default_str();
  c->add_option("--step-check", a->step_check,
                "a tracked SLAM step differing from the step counter's by more than this, m, "
                "plus half the counter's distance, is not trusted (the counter moves the plan "
                "filter; negative: no check)")
      ->capture_default_str();
  c->add_option("--ocr", a->ocr,
                "door signs: oblique (corridor views, the plan's numbers, confirmed across "
                "frames; `sim ocr`) or plate (the earlier reader: every plate reading a landmark)")
      ->capture_default_str();
  c->add_option("--max-time", a->max_time, "give up after this, s (0: 2.5 x optimal + 30 s)");
  c->add_option("--veer", a->veer, "walker veer, deg (1 sigma)")->capture_default_str();
  c->add_option("--speed", a->speed, "walker mean speed, m/s")->capture_default_str();
  c->add_flag("--ignore", a->ignore, "the walker ignores every instruction (walks straight on)");
  c->add_option(
       "--cane-sweep", a->cane_sweep,
       "the walker's cane touches obstacles this close to its walking line ahead of the "
       "body, m (0: a probe along the line alone; 0.3: a two-point-touch sweep 5 cm wider than the "
       "body)")
      ->capture_default_str();
  c->add_option("--route-clearance", a->route_clearance,
                "the route keeps this far from walls and the plan's obstacles where there is room, "
                "m (0: the graph's straight edges; 0.6: what a user expects)")
      ->capture_default_str();
  c->add_option("--obstacles", a->obstacles,
                "on: a chest depth camera -> obstacle pipeline -> hazard warnings and "
                "stop/veer cues (issue 9); off: none")
      ->capture_default_str();
  c->add_option("--lanes", a->lanes,
                "with --obstacles on: on = keep to a free lane parallel to the heading (\"Keep "
                "left/right\"), planned --lane-lead m ahead; off = the heading scan alone (veers)")
      ->capture_default_str();
  c->add_option("--lane-lead", a->lane_lead, "lanes planned from this far ahead, m")
      ->capture_default_str();
  c->add_option("--lane-length", a->lane_length, "a lane must be free this far, m")
      ->capture_default_str();
  c->add_option("--return-veers", a->return_veers,
                "with --obstacles on: on = veer cues also to turn back toward the route when "
                "straight on is free; off = only to get round something")
      ->capture_default_str();
  c->add_option("--beyond-goal", a->beyond_goal,
                "with --obstacles on: hazards farther than the destination by more than this are "
                "not warned of or stopped for, m (negative: all are)")
      ->capture_default_str();
  c->add_option("--keep-clearance", a->keep_clearance,
                "with --obstacles on: on = already nearer than the planner's margin to something "
                "(a wall the walker trails), headings that get no closer are a way on; off = no "
                "way (\"Stop\")")
      ->capture_default_str();
  c->add_option("--stop-away", a->stop_away,
                "with --obstacles on: no way found after \"Stop\": on = veer away from the "
                "nearest thing seen; off = toward the route, then the other side in turns")
      ->capture_default_str();
  c->add_option("--veer-slight", a->veer_slight,
                "with --obstacles on: a planned turn below this is \"Veer slightly left/right\", "
                "deg (0: never)")
      ->capture_default_str();
  c->add_option("--step-memory", a->step_memory,
                "with --obstacles on: steps are remembered where seen this long and warned again "
                "when ahead and not told of in the last metres, s (0: off)")
      ->capture_default_str();
  c->add_option("--obstacle-memory", a->obstacle_memory,
                "obstacles seen in the last this many seconds still block the plan once out of "
                "view (0: off)")
      ->capture_default_str();
}

}  // namespace

void addCommand_trial(CLI::App& app) {
  CLI::App* sim = nullptr;
  try {
    sim = app.get_subcommand("sim");
  } catch (const CLI::OptionNotFound&) {
  }
  if (!sim) return;
  auto a = std::make_shared<TrialArgs>();
  auto* one = sim->add_subcommand(
      "trial", "Closed-loop trial: a simulated walker follows the guidance (JSON lines)");
  common(one, a.get());
  one->add_option("--from", a->from, "start place (destination id, number or name)")->required();
  one->add_option("--to", a->to, "destination (number, name or kind)")->required();
  one->add_flag("--no-events", a->no_events, "print only the result line");
  one->add_option("--trace", a->trace, "write the true and estimated path here (text)");
  one->callback([a] { runOne(*a); });

  auto b = std::make_shared<TrialArgs>();
  auto* many = sim->add_subcommand("trials", "A batch of random closed-loop trials: a table");
  common(many, b.get());
  many->add_option("--n", b->n, "number of trials")->capture_default_str();
  many->add_option("--min-m", b->min_m, "shortest route length, m")->capture_default_str();
  many->add_option("--max-m", b->max_m, "longest route length, m")->capture_default_str();
  many->add_flag("--json", b->json, "one JSON object per trial instead of the table");
  many->callback([b] { runBatch(*b); });
}
