#include <wayfinder/sim/trial.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <numbers>
#include <random>
#include <set>
#include <wayfinder/core/time.h>
#include <wayfinder/core/error.h>
#include <wayfinder/nav/plan_localizer.h>
#include <wayfinder/nav/route_planner.h>
#include <wayfinder/sim/camera_path.h>
#include <wayfinder/sim/sensor.h>
#include <wayfinder/sim/sequence.h>
#include <wayfinder/sim/sign_truth.h>
#include <wayfinder/slam/dynamic_filter.h>
#include <wayfinder/slam/slam_system.h>
#include <wayfinder/vision/door_sign.h>

namespace wayfinder::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A sign's depth (the median in its box) against its size: a plate of plate_h_m whose quad
// is h px high lies about fy plate_h_m / h away. A box over a person in front of the sign
// (their head beside the plate) has the person's depth, metres short: no landmark then.
bool depthFitsSize(const cv::Mat& depth_m, const vision::DoorSignReading& rd,
                   const PinholeCamera& cam, double plate_h_m, double* ratio) {
  if (rd.corners.size() != 4) return true;
  const double h =
      0.5 * (cv::norm(rd.corners[3] - rd.corners[0]) + cv::norm(rd.corners[2] - rd.corners[1]));
  const cv::Rect r = rd.box & cv::Rect(0, 0, depth_m.cols, depth_m.rows);
  std::vector<float> v;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x)
      if (const float d = depth_m.at<float>(y, x); d > 0 && std::isfinite(d)) v.push_back(d);
  if (v.empty() || h < 1) return true;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  *ratio = cam.fy * plate_h_m / h / v[v.size() / 2];
  return *ratio < 1.4;
}

const map::Destination& findPlace(const map::FloorPlan& plan, const std::string& query) {
  if (const map::Destination* d = plan.findDestination(query)) return *d;
  throw InputError("trial: no place '" + query + "' in '" + plan.name() + "'");
}

bool numeric(const std::string& s) {
  return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
}

}  // namespace

std::string TrialParams::validate() const {
  if (from.empty() || to.empty()) return "give a start and a destination";
  if (people < 0 || people > 250) return "people must be in [0, 250]";
  if (!(fps >= 2 && fps <= 60)) return "fps must be in [2, 60]";
  if (sign_every < 1) return "sign_every must be >= 1";
  if (max_time_s < 0) return "max_time_s must be >= 0";
  if (localize != "slam" && localize != "gt") return "localize must be slam or gt";
  if (slam_dynamic != "off" && slam_dynamic != "detect" && slam_dynamic != "geometry" &&
      slam_dynamic != "both")
    return "slam_dynamic must be off, detect, geometry or both";
  if (ocr != "plate" && ocr != "oblique") return "ocr must be plate or oblique";
  if (slam_restart_after < 0) return "slam_restart_after must be >= 0";
  if (start_yaw_sd_deg < 0) return "start_yaw_sd_deg must be >= 0";
  if (!(near_collision_m > 0) || !(sign_pass_m > 0) || !(sign_view_m > 0))
    return "distances must be > 0";
  if (!(eye_height_m > 0.3 && eye_height_m < 2.5)) return "eye_height_m must be in (0.3, 2.5)";
  if (!(gyro_bias_sigma >= 0 && gyro_noise_density >= 0)) return "gyro noise must be >= 0";
  if (!(step_scale_sigma >= 0 && step_scale_sigma < 0.5 && step_noise >= 0))
    return "need step_scale_sigma in [0, 0.5) and step_noise >= 0";
  if (auto e = walker.validate(); !e.empty()) return "walker: " + e;
  if (auto e = route.validate(); !e.empty()) return "route: " + e;
  if (auto e = instructions.validate(); !e.empty()) return "instructions: " + e;
  if (auto e = localization.validate(); !e.empty()) return "localization: " + e;
  if (auto e = obstacles.validate(); !e.empty()) return "obstacles: " + e;
  return {};
}

double TrialResult::locRmse() const { return loc_n ? std::sqrt(loc_sq_sum / loc_n) : 0.0; }

TrialResult runTrial(const map::FloorPlan& plan, const TrialParams& params,
                     const std::function<void(const TrialEvent&)>& on_event) {
  if (auto e = params.validate(); !e.empty()) throw InputError("trial: " + e);
  const double cpu0 = processCpuSeconds();
  const auto wall0 = std::chrono::steady_clock::now();
  const map::Destination& from = findPlace(plan, params.from);
  nav::RoutePlanner planner(plan, params.route);
  nav::PlanPose start;
  start.p = from.position;
  start.floor = from.floor;
  // A place id (as randomTrialEnds gives) is planned to directly; else the planner resolves
  // the query ("305", "nearest toilet").
  const map::Destination* to_place = plan.findDestination(params.to);
  nav::Route route = to_place && to_place->floor == start.floor ? planner.planTo(start, *to_place)
                                                                : planner.plan(start, params.to);
  if (route.waypoints.size() < 2) throw InputError("trial: the route has no length");
  for (const auto& w : route.waypoints)
    if (w.floor != start.floor)
      throw InputError("trial: '" + params.from + "' to '" + params.to +
                       "' changes floor; trials run on one floor");
  {
    const Eigen::Vector2d d = route.waypoints[1].p - route.waypoints[0].p;
    start.yaw = std::atan2(d.y(), d.x());  // the system assumes the user faces the route
  }
  const bool debug = std::getenv("WF_TRIAL_DEBUG") != nullptr;
  const char* dump_signs = std::getenv("WF_SIGN_DUMP");
  if (debug)
    for (const auto& w : route.waypoints)
      std::fprintf(stderr, "waypoint %s (%.2f, %.2f)%s\n", w.node_id.c_str(), w.p.x(), w.p.y(),
                   w.door ? " door" : "");
  const Eigen::Vector2d goal = route.waypoints.back().p;
  const int floor = start.floor;

  TrialResult res;
  res.building = plan.name();
  res.from = params.from;
  res.to = params.to;
  res.destination = route.destination_name;
  res.seed = params.seed;
  res.people = params.people;
  res.optimal_m = route.length();
  const double max_t = params.max_time_s > 0
                           ? params.max_time_s
                           : 2.5 * route.length() / params.walker.speed_mps + 30.0;

  // The world: the crowd is laid out around the optimal route (crossing walkers cross it).
  std::vector<map::Vec2> pts;
  for (const auto& w : route.waypoints)
    if (pts.empty() || (w.p - pts.back()).norm() > 1e-3) pts.push_back(w.p);
  if (pts.size() < 2) pts.push_back(pts.back() + map::Vec2(0.5, 0));
  PlannedPath pp;
  pp.path = makeWalkPath(pts, 0.0, WalkParams{}, params.seed);
  pp.floor = floor;
  pp.description = "trial " + params.from + " -> " + params.to;
  SequenceParams sp;
  sp.fps = params.fps;
  sp.duration_s = max_t;
  sp.people = params.people;
  sp.seed = params.seed;
  sp.depth_noise.enabled = params.sensor_noise;
  sp.image_noise.enabled = params.sensor_noise;
  sp.imu = false;
  auto world = SimWorld::make(plan, pp, sp);
  const SensorModel sensor(sp.camera, sp.depth_noise, sp.image_noise, params.seed);
  const PinholeCamera& cam = sp.camera;

  // The walker, facing along the route give or take.
  std::mt19937_64 rng(params.seed * 0xD1B54A32D192ED03ULL + 3);
  std::normal_distribution<double> N(0, 1);
  nav::PlanPose true_start = start;
  true_start.yaw += params.start_yaw_sd_deg * kDeg * N(rng);
  InstructionFollower walker(plan, floor, true_start, params.walker, params.seed + 17);

  const bool use_slam = params.localize == "slam";
  std::unique_ptr<slam::SlamSystem> slam;
  slam::SlamParams slp;
  slp.threaded = false;  // deterministic
  int lost_in_row = 0;
  std::unique_ptr<vision::DoorSignReader> reader;
  nav::GuideLocalizationParams gp = params.localization;
  // The signs are where the simulator renders them (else every reading of a sign beside its
  // door pulls the filter 0.73 m along the wall: the door's half width plus the offset).
  gp.filter.sign_beside_door_m =
      params.sign_beside_door_m < 0 ? sp.scene.signBesideDoorM() : params.sign_beside_door_m;
  gp.initialize_at_start = params.init_at_start;
  gp.scan = params.wall_scan;
  gp.camera_height_m = params.eye_height_m;
  gp.camera_pitch_rad = params.pitch_rad;
  // The filter's trust in a gyro increment: the gyro model's error over one frame (white
  // noise and bias), unless given.
  if (params.gyro_sigma_deg > 0)
    gp.filter.imu_yaw_sigma_deg = params.gyro_sigma_deg;
  else
    gp.filter.imu_yaw_sigma_deg =
        std::hypot(params.gyro_noise_density * std::sqrt(1.0 / params.fps),
                   params.gyro_bias_sigma / params.fps) /
        kDeg;
  gp.filter.imu_bias_sigma_deg_s = params.gyro_bias_state ? params.gyro_bias_sigma / kDeg : 0.0;
  nav::GuideLocalization loc(plan, start, gp);
  const bool render = use_slam || params.read_signs_gt;
  // WF_TRIAL_DEBUG: SLAM's state changes too.
  const slam::LogSink slam_log = [&](const std::string& line) {
    if (debug) std::fprintf(stderr, "%s\n", line.c_str());
  };
  // Each SLAM system gets its own crowd filter (it keeps the previous frame's flow).
  auto makeSlam = [&] {
    slam::DynamicFilterParams dyn;
    dyn.mode = slam::parseDynamicMode(params.slam_dynamic);
    return std::make_unique<slam::SlamSystem>(slp, cam, slam_log,
                                              slam::makeDynamicFilter(dyn, cam));
  };
  if (use_slam) slam = makeSlam();
  // The plan's numbers: a reading of any other number is no landmark, and a number
  // becomes one when read confidently or in two of five reading frames (DoorSignVoter).
  std::set<std::string> known_numbers;
  for (const auto& fl : plan.floors())
    for (const auto& d : fl.doors)
      if (numeric(d.sign_text)) known_numbers.insert(d.sign_text);
  std::optional<vision::DoorSignVoter> voter;
  const bool oblique = params.ocr == "oblique";  // else every plate reading is a landmark
  if (render) {
    reader = std::make_unique<vision::DoorSignReader>(
        oblique ? vision::DoorSignParams::oblique(known_numbers) : vision::DoorSignParams{});
    voter.emplace(known_numbers);
  }
  nav::InstructionEngine engine(route, params.instructions);
  std::optional<ObstacleCues> cues;
  if (params.obstacles.enabled) cues.emplace(params.obstacles);
  CollisionMonitor collisions(plan, floor, params.obstacles.body_radius_m,
                              params.obstacles.step_min_m);
  auto bob = [&](double t_s) {
    return 0.02 * std::sin(2 * std::numbers::pi * 1.8 * t_s) * walker.walking();
  };

  struct SignTruth {
    std::string text;
    Eigen::Vector2d p, facing;
    double min_dist = 1e9;
    double min_view_m = 1e9;  // closest range it was in view at on a reading frame
    bool read = false;
  };
  std::vector<SignTruth> signs;
  for (const auto& d : plan.floors()[floor].doors)
    if (numeric(d.sign_text) && d.sign_side != map::SignSide::None)
      signs.push_back({d.sign_text, nav::signPosition(d, gp.filter.sign_beside_door_m),
                       Eigen::Vector2d(std::cos(d.facing_rad), std::sin(d.facing_rad))});

  const auto& people = world->crowd().people();
  std::vector<char> near(people.size(), 0);
  std::optional<nav::PlanPose> last_slam;
  // The gyroscope: its own random stream (the walker's draws stay as they were).
  std::mt19937_64 gyro_rng(params.seed * 0xA24BAED4963EE407ULL + 5);
  std::normal_distribution<double> G(0, 1);
  const double gyro_bias = params.gyro_bias_sigma * G(gyro_rng);
  double last_true_yaw = true_start.yaw;
  // The step counter: its own random stream too.
  std::mt19937_64 step_rng(params.seed * 0x9E3779B97F4A7C15ULL + 7);
  std::normal_distribution<double> S(0, 1);
  const double step_scale = 1.0 + params.step_scale_sigma * S(step_rng);
  Eigen::Vector2d last_true_p = true_start.p;
  std::optional<nav::PlanPose> prev_slam_debug;  // WF_TRIAL_DEBUG's per-frame steps
  Eigen::Vector2d prev_truth_debug = true_start.p;
  const double dt = 1.0 / params.fps;
  double t = 0;
  for (int k = 0;; ++k) {
    t = k * dt;
    if (k > 0) walker.step(t, dt);
    const nav::PlanPose truth = walker.pose();
    const TimeNs t_ns = secondsToNs(t);
    collisions.update(t, truth.p, walker.hazards().careful(walker.pathLength()));
    slam::FrameInput in;
    SE3 T_world_cam;
    const FrameBuffers* fb = nullptr;
    if (render) {
      const double z = params.eye_height_m + plan.floorOffsetAt(floor, truth.p) + bob(t);
      T_world_cam = SE3(lookRotation(truth.yaw, params.pitch_rad, 0.0),
                        Eigen::Vector3d(truth.p.x(), truth.p.y(), z));
      fb = &world->renderAt(t, T_world_cam);
      in.t_ns = t_ns;
      in.rgb = sensor.colorImage(*fb, k, t, Eigen::Vector2d(cam.fx * walker.yawRate(), 0.0));
      sensor.depthImage(*fb, k).convertTo(in.depth_m, CV_32F, 1.0 / sp.depth_noise.depth_scale);
    }
    // The gyroscope: the true turn since the last frame plus bias and noise, in the camera
    // frame for SLAM (rigidly on the camera) and as a yaw increment for the plan filter.
    std::optional<double> gyro_dyaw;
    if (use_slam && params.gyro) {
      gyro_dyaw =
          std::atan2(std::sin(truth.yaw - last_true_yaw), std::cos(truth.yaw - last_true_yaw)) +
          gyro_bias * dt + params.gyro_noise_density * std::sqrt(dt) * G(gyro_rng);
      if (params.slam_gyro && k > 0)
        in.gyro_R_prev_cur = lookRotation(0.0, params.pitch_rad, 0.0).inverse() *
                             lookRotation(*gyro_dyaw, params.pitch_rad, 0.0);
    }
    last_true_yaw = truth.yaw;
    nav::MotionCues motion;
    motion.gyro_dyaw_rad = gyro_dyaw;
    if (use_slam && params.steps) {
      const double d = (truth.p - last_true_p).norm();
      motion.step_m =
          std::max(0.0, step_scale * d + params.step_noise * std::sqrt(d) * S(step_rng));
    }
    last_true_p = truth.p;
    if (use_slam) {
      slam::FrameResult r = slam->process(in);
      lost_in_row = r.tracked ? 0 : lost_in_row + 1;
      if (params.slam_restart_after > 0 && lost_in_row >= params.slam_restart_after) {
        // Lost in unmapped space: start a new map from this frame and carry the plan pose
        // over (the SLAM frame changes, so the odometry restarts).
        slam->finish();
        slam = makeSlam();
        r = slam->process(in);
        loc.resetOdometry();
        last_slam.reset();
        ++res.slam_restarts;
        lost_in_row = 0;
      }
      res.slam_reinits += r.reinit;
      res.slam_relocalizations += r.relocalized;
      res.slam_resumptions += r.resumed;
      if (r.relocalized) {
        // Found the map again: the SLAM pose may jump by the drift since (a new segment's
        // frame is only a prediction), or to a look-alike place (the repetitive corridor
        // relocalized 20 m back), which is no motion of the walker.
        loc.resetOdometry();
        last_slam.reset();
      }
      if (r.tracked || r.reinit || !last_slam || params.predict_lost)
        last_slam = nav::planarFromSlam(r.T_cam_world.inverse());
      res.lost_frames += !r.tracked;
      if (debug && !r.tracked)
        std::fprintf(stderr, "lost frame %d t %.2f: %d features %d matches %d inliers, yaw %.3f\n",
                     k, t, r.features, r.matches, r.inliers, truth.yaw);
      if (debug && r.tracked && prev_slam_debug)
        std::fprintf(stderr,
                     "slam frame %d t %.2f: step %.3f m (true %.3f), %d inliers (%d with depth of "
                     "%d features with depth)\n",
                     k, t, (last_slam->p - prev_slam_debug->p).norm(),
                     (truth.p - prev_truth_debug).norm(), r.inliers, r.depth_inliers,
                     r.depth_features);
      prev_slam_debug = last_slam;
      prev_truth_debug = truth.p;
      motion.slam_depth_inliers = r.depth_inliers;
      loc.update(t_ns, *last_slam, r.tracked || r.reinit, motion);
      res.scan_points += loc.observeDepth(in.depth_m, cam);
    }
    if (render && k % params.sign_every == 0) {
      const double cpu_read0 = threadCpuSeconds();
      const auto readings = reader->read(in.rgb, oblique ? &cam : nullptr);
      const auto accepted = oblique ? voter->update(readings) : readings;
      res.ocr_cpu_s += threadCpuSeconds() - cpu_read0;
      ++res.ocr_frames;
      const auto in_view = signsInView(world->scene(), T_world_cam, cam, fb->depth, 8.0);
      if (debug)
        for (const auto& rd : readings)
          std::fprintf(stderr, "sign t %.2f: read %s (%d passes, conf %d)\n", t, rd.text.c_str(),
                       rd.votes, rd.confidence);
      for (const auto& rd : accepted) {
        const auto body = nav::signInBody(in.depth_m, rd.box, cam);
        if (debug)
          std::fprintf(stderr, "sign t %.2f: accepted %s at body %.2f %.2f\n", t, rd.text.c_str(),
                       body ? body->x() : -1.0, body ? body->y() : -1.0);
        // A box over a near occluder beside the sign: no landmark (its depth is the occluder's).
        double ratio = 0;
        const bool mixed = !depthFitsSize(in.depth_m, rd, cam, sp.scene.sign_height_size_m, &ratio);
        if (debug && mixed)
          std::fprintf(stderr, "sign t %.2f: %s not used (nearer than its size says: %.2fx)\n", t,
                       rd.text.c_str(), ratio);
        if (use_slam && !mixed) loc.observeDoor(rd.text, body);
        ++res.ocr_reads;
        // Right: a sign with this number within 4 m, or in view (a far sign read right).
        bool correct = false;
        for (auto& sg : signs)
          if (sg.text == rd.text && (sg.p - truth.p).norm() < 4.0) correct = sg.read = true;
        for (const auto& v : in_view) correct |= v.text == rd.text;
        res.ocr_wrong += !correct;
      }
      // Ground truth per frame: the number signs in view and what was read on their plates.
      bool frame_dumped = false;
      for (const auto& v : in_view)
        for (auto& sg : signs)
          if (sg.text == v.text) sg.min_view_m = std::min(sg.min_view_m, v.range_m);
      for (const auto& v : in_view) {
        if (!numeric(v.text) || v.range_m > 4.0) continue;
        TrialSignView tv{k, v.text, "", v.range_m, v.angle_deg, v.width_px, v.height_px};
        for (const auto& rd : readings)
          if ((rd.box & v.box).area() > 0.3 * std::min(rd.box.area(), v.box.area())) {
            tv.read = rd.text;
            break;
          }
        if (dump_signs) {  // WF_SIGN_DUMP=dir: the view's crop, for looking at misses
          const cv::Rect r =
              (v.box + cv::Size(8, 8) - cv::Point(4, 4)) & cv::Rect(0, 0, in.rgb.cols, in.rgb.rows);
          char name[256];
          std::snprintf(name, sizeof(name), "%s/s%llu_f%04d_%s_%s_r%.1f_a%.0f_b%d,%d,%d,%d.png",
                        dump_signs, static_cast<unsigned long long>(params.seed), k, v.text.c_str(),
                        tv.read.empty() ? "none" : tv.read.c_str(), v.range_m, v.angle_deg, v.box.x,
                        v.box.y, v.box.width, v.box.height);
          cv::imwrite(name, in.rgb(r));
          if (!frame_dumped) {  // and the whole frame once (to re-run the reader on it)
            std::snprintf(name, sizeof(name), "%s/s%llu_f%04d_frame.png", dump_signs,
                          static_cast<unsigned long long>(params.seed), k);
            cv::imwrite(name, in.rgb);
            frame_dumped = true;
          }
        }
        res.sign_views.push_back(std::move(tv));
      }
    }
    for (auto& sg : signs) {
      const Eigen::Vector2d d = truth.p - sg.p;
      if (d.dot(sg.facing) > 0) sg.min_dist = std::min(sg.min_dist, d.norm());
    }
    nav::PlanPose est = truth;
    double sigma = 0;
    if (use_slam) {
      est = loc.pose();
      sigma = loc.sigma();
      const double err = (est.p - truth.p).norm();
      res.loc_sq_sum += err * err;
      ++res.loc_n;
      res.loc_max_m = std::max(res.loc_max_m, err);
    }
    est.floor = floor;
    res.trace.push_back(
        {t, truth.p.x(), truth.p.y(), truth.yaw, est.p.x(), est.p.y(), est.yaw, sigma});
    if (cues) {  // the chest depth camera -> obstacle pipeline -> hazard cues
      const auto& op = params.obstacles;
      const double z = op.eye_height_m + plan.floorOffsetAt(floor, truth.p) + bob(t);
      const FrameBuffers& fb = world->renderAt(
          t, SE3(lookRotation(truth.yaw, op.pitch_rad, 0.0), {truth.p.x(), truth.p.y(), z}));
      cv::Mat depth;
      sensor.depthImage(fb, k).convertTo(depth, CV_32F, 1.0 / sp.depth_noise.depth_scale);
      const SE3 T_est(lookRotation(est.yaw, op.pitch_rad, 0.0), {est.p.x(), est.p.y(), z});
      cues->frame(t_ns, depth, cam, T_est,
                  routeGoalBearingDeg(engine.route(), engine.progress(), est, op.goal_ahead_m),
                  engine, (engine.route().waypoints.back().p - est.p).norm());
    }
    for (const auto& e : engine.update(est, t_ns, sigma)) {
      TrialEvent te{t, e};
      if (cues) cues->released(e);
      res.instructions += !e.text.empty();
      walker.hear(e, t);
      if (on_event) on_event(te);
      res.events.push_back(std::move(te));
    }
    if (engine.replanRequested()) {
      try {
        engine.setRoute(to_place && to_place->floor == floor ? planner.planTo(est, *to_place)
                                                             : planner.plan(est, params.to));
        ++res.replans;
      } catch (const InputError&) {
        // No route from the estimate (e.g. inside a wall): try again next step.
      }
    }
    for (size_t i = 0; i < people.size(); ++i) {
      const double d = (world->crowd().state(i, t).position - truth.p).norm();
      if (d < params.near_collision_m && !near[i]) {
        near[i] = 1;
        ++res.near_collisions;
      } else if (d > 2 * params.near_collision_m) {
        near[i] = 0;
      }
    }
    res.frames = k + 1;
    if (walker.stopped() || t >= max_t) break;
  }
  if (slam) slam->finish();
  const nav::PlanPose truth = walker.pose();
  res.stopped = walker.stopped();
  res.time_s = t;
  res.path_m = walker.pathLength();
  res.final_distance_m = (truth.p - goal).norm();
  res.success = res.stopped && res.final_distance_m <= 1.0;
  res.obstacle_collisions = walker.obstacleContacts();
  res.body_collisions = collisions.bodyCollisions();
  res.step_falls = collisions.stepFalls();
  res.collisions = res.body_collisions + res.step_falls;
  res.collision_log = collisions.log();
  res.walker_stops = walker.hazards().stops();
  res.walker_veers = walker.hazards().veers();
  if (cues) {
    res.hazard_warnings = cues->warningsSaid();
    res.hazard_cues = cues->cuesSaid();
    res.obstacle_cpu_s = cues->cpuSeconds();
  }
  res.localized_after_s = loc.localizedAfterS();
  res.step_disagreements = loc.stepDisagreements();
  for (const auto& sg : signs) {
    if (sg.min_dist > params.sign_pass_m) continue;
    ++res.signs_passed;
    res.signs_read += sg.read;
    const bool near = sg.min_view_m <= params.sign_view_m, seen = sg.min_view_m <= 4.0;
    res.signs_in_view_near += near;
    res.signs_read_in_view_near += near && sg.read;
    res.signs_in_view += seen;
    res.signs_read_in_view += seen && sg.read;
    char item[96];
    if (seen)
      std::snprintf(item, sizeof(item), "%s %s at %.1f m (in view from %.1f m)", sg.text.c_str(),
                    sg.read ? "read" : "missed", sg.min_dist, sg.min_view_m);
    else
      std::snprintf(item, sizeof(item), "%s %s at %.1f m (never in view within 4 m)",
                    sg.text.c_str(), sg.read ? "read" : "missed", sg.min_dist);
    res.sign_log.push_back(item);
  }
  res.cpu_s = processCpuSeconds() - cpu0;
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

nlohmann::json toJson(const TrialResult& r) {
  auto r3 = [](double v) { return std::round(v * 1000.0) / 1000.0; };
  nlohmann::json j{{"building", r.building},
                   {"from", r.from},
                   {"to", r.to},
                   {"seed", r.seed},
                   {"people", r.people},
                   {"success", r.success},
                   {"stopped", r.stopped},
                   {"time_s", r3(r.time_s)},
                   {"path_m", r3(r.path_m)},
                   {"optimal_m", r3(r.optimal_m)},
                   {"final_distance_m", r3(r.final_distance_m)},
                   {"instructions", r.instructions},
                   {"replans", r.replans},
                   {"near_collisions", r.near_collisions},
                   {"obstacle_collisions", r.obstacle_collisions},
                   {"collisions", r.collisions},
                   {"body_collisions", r.body_collisions},
                   {"step_falls", r.step_falls},
                   {"collision_log", r.collision_log},
                   {"hazard_warnings", r.hazard_warnings},
                   {"hazard_cues", r.hazard_cues},
                   {"walker_stops", r.walker_stops},
                   {"walker_veers", r.walker_veers},
                   {"obstacle_cpu_s", r3(r.obstacle_cpu_s)},
                   {"frames", r.frames},
                   {"lost_frames", r.lost_frames},
                   {"slam_restarts", r.slam_restarts},
                   {"slam_reinits", r.slam_reinits},
                   {"slam_relocalizations", r.slam_relocalizations},
                   {"slam_resumptions", r.slam_resumptions},
                   {"step_disagreements", r.step_disagreements},
                   {"scan_points", r.scan_points},
                   {"loc_rmse_m", r3(r.locRmse())},
                   {"loc_max_m", r3(r.loc_max_m)},
                   {"localized_after_s", nullptr},
                   {"ocr_reads", r.ocr_reads},
                   {"ocr_wrong", r.ocr_wrong},
                   {"signs_passed", r.signs_passed},
                   {"signs_read", r.signs_read},
                   {"signs_in_view", r.signs_in_view},
                   {"signs_read_in_view", r.signs_read_in_view},
                   {"signs_in_view_near", r.signs_in_view_near},
                   {"signs_read_in_view_near", r.signs_read_in_view_near},
                   {"signs", r.sign_log},
                   {"cpu_s", r3(r.cpu_s)},
                   {"wall_s", r3(r.wall_s)}};
  if (r.localized_after_s) j["localized_after_s"] = r3(*r.localized_after_s);
  return j;
}

std::vector<TrialEnds> randomTrialEnds(const map::FloorPlan& plan, int n, uint64_t seed,
                                       double min_m, double max_m) {
  if (n < 1) throw InputError("trials: n must be >= 1");
  if (plan.floors().empty()) throw InputError("trials: the plan has no floors");
  std::vector<int> per_floor(plan.floors().size(), 0);
  for (const auto& d : plan.destinations())
    if (d.floor >= 0) ++per_floor[d.floor];
  const int floor =
      static_cast<int>(std::max_element(per_floor.begin(), per_floor.end()) - per_floor.begin());
  nav::RoutePlanner planner(plan);
  std::vector<TrialEnds> pairs;
  for (const auto& a : plan.destinations()) {
    if (a.floor != floor) continue;
    nav::PlanPose p;
    p.p = a.position;
    p.floor = floor;
    for (const auto& b : plan.destinations()) {
      if (b.floor != floor || &a == &b || (a.position - b.position).norm() < 1.0) continue;
      const double c = planner.cost(p, b);
      if (c >= min_m && c <= max_m) pairs.push_back({a.id, b.id});
    }
  }
  if (pairs.empty())
    throw InputError("trials: no two places on one floor of '" + plan.name() +
                     "' are within the route length range");
  std::mt19937_64 rng(seed * 0x94D049BB133111EBULL + 11);
  std::vector<TrialEnds> out;
  for (int i = 0; i < n; ++i)
    out.push_back(pairs[std::uniform_int_distribution<size_t>(0, pairs.size() - 1)(rng)]);
  return out;
}

}  // namespace wayfinder::sim
