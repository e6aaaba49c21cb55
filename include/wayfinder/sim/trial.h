#pragma once
/// @file Closed-loop navigation trials: a simulated walker (sim/walker.h) asks for a
/// destination; every step the building is rendered from the walker's camera (with people
/// and sensor noise), the frame goes through the real localization loop (RGB-D SLAM ->
/// floor-plan particle filter with door signs read by OCR -> Kalman, nav/guide_localization.h),
/// the instruction engine speaks, and the walker follows only what it hears. The walker's
/// true pose scores it: success (stopped within 1 m of the destination), time, path length
/// against the optimal route, near-collisions with people, cane contacts with obstacles,
/// localization error and the door signs read.

#include <array>
#include <cstdint>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/guide_localization.h>
#include <wayfinder/nav/instructions.h>
#include <wayfinder/nav/route_planner.h>
#include <wayfinder/nav/route_planner.h>
#include <wayfinder/sim/trial_obstacles.h>
#include <wayfinder/sim/walker.h>

namespace wayfinder::sim {

/// One trial's set-up.
struct TrialParams {
  std::string from;         ///< start: a destination query ("exit", "Room 301", "301")
  std::string to;           ///< destination query ("305", "nearest toilet")
  int people = 5;           ///< people walking (and standing) on the floor
  uint64_t seed = 1;        ///< building textures, people, noise and walker
  double fps = 10.0;        ///< camera frames (and control steps) per second
  int sign_every = 2;       ///< read door signs on every Nth frame
  double max_time_s = 0.0;  ///< give up after this, s; 0 = 2.5 x optimal / speed + 30 s
  /// Where the engine's pose comes from: "slam" (rendered frames through the localization
  /// loop) or "gt" (the walker's true pose: isolates guidance from localization).
  std::string localize = "slam";
  /// SLAM lost this many frames in a row: start a new SLAM system (the old workaround).
  /// 0: never; SLAM re-initializes a new map segment itself (slam::TrackerParams::reinit)
  /// and the odometry is re-anchored when it relocalizes.
  int slam_restart_after = 3;
  double start_yaw_sd_deg = 5.0;  ///< walker's initial facing error vs the route, deg
  double near_collision_m = 0.5;  ///< a person this close (centre to centre) counts, m
  double sign_pass_m = 2.0;       ///< number signs passed within this are scored for OCR, m
  /// Passed signs that were in view of a reading frame within this range are also counted
  /// apart (TrialResult::signs_in_view_near): what a forward camera could read, m.
  double sign_view_m = 2.5;
  /// Where the plan filter (and the "signs passed" score) puts a door's sign: its centre this
  /// far beyond the door's half width (nav::signPosition), m. Negative: where the simulator
  /// renders its plates (SceneParams::signBesideDoorM, 0.28 m); 0: at the door (before).
  double sign_beside_door_m = -1;
  double eye_height_m = 1.6;  ///< camera height, m
  double pitch_rad = -0.08;   ///< camera pitch, rad (negative: down)
  bool sensor_noise = true;   ///< depth and colour noise models on
  /// With localize "gt": still render the walker's frames and read the door signs on them
  /// (no SLAM): the OCR bench (`wayfinder sim ocr`) and the "signs read" figure at low cost.
  bool read_signs_gt = false;
  /// Door-sign reading: "oblique" (vision::DoorSignParams::oblique with the plan's numbers,
  /// the camera's intrinsics, and DoorSignVoter deciding which readings become landmarks) or
  /// "plate" (the reader of earlier rounds, every reading a landmark).
  std::string ocr = "oblique";
  WalkerParams walker;
  nav::RoutePlannerParams route;  ///< how the route is planned (clearance from obstacles)
  nav::InstructionParams instructions;
  nav::GuideLocalizationParams localization;  ///< initialize_at_start set by the trial
  bool init_at_start = true;  ///< the start is known (the user starts at a named place)
  /// The walls seen in each depth frame correct the plan filter (GuideLocalizationParams::scan,
  /// the camera height and pitch from eye_height_m and pitch_rad).
  bool wall_scan = true;
  /// On frames SLAM lost, the filter moves with SLAM's constant-velocity prediction (false:
  /// the last tracked pose is repeated, the walker stands still for the filter).
  bool predict_lost = false;
  /// A gyroscope's yaw increments go to the plan filter with each frame (replacing SLAM's turn
  /// on frames it lost): the true turn plus a constant bias (gyro_bias_sigma, rad/s, drawn per
  /// trial) and white noise (gyro_noise_density, rad/s/sqrt(Hz)), the sim/imu.h defaults.
  bool gyro = true;
  /// With gyro: the same gyroscope also goes to SLAM as the rotation prior of its motion
  /// model (slam::FrameInput::gyro_R_prev_cur; the bias left in, as a phone would give it).
  bool slam_gyro = true;
  double gyro_bias_sigma = 5e-3;
  double gyro_noise_density = 1.7e-3;
  /// Sigma the plan filter gives each gyro yaw increment, deg; <= 0: from the gyro model above
  /// (white noise over one frame and the bias over one frame, in quadrature), the honest one.
  /// The filter's own default (PlanLocalizerParams::imu_yaw_sigma_deg) when > 0.
  double gyro_sigma_deg = 0.0;
  /// The plan filter's particles carry the gyro's bias (PlanLocalizerParams::imu_bias_sigma_deg_s
  /// = gyro_bias_sigma): the scan picks the bias with the heading. Off by default (Round 9 of
  /// docs/guidance.md: the fixed SLAM set 8/9 with it, 9/9 without).
  bool gyro_bias_state = false;
  /// The trial's SLAM rejects features on moving people (slam::DynamicFilterParams mode: "off",
  /// "detect", "geometry", "both"; docs/crowds.md).
  std::string slam_dynamic = "both";
  /// A step counter (the phone's accelerometer): the distance walked since the last frame,
  /// its step length off by a factor drawn per trial (1 + step_scale_sigma N(0,1)), plus
  /// white noise (step_noise, m per sqrt(m)). It moves the plan filter where SLAM has no
  /// trusted translation (nav::MotionCues; lost frames, frames with few points with depth).
  bool steps = true;
  double step_scale_sigma = 0.05;
  double step_noise = 0.03;
  /// Obstacle perception and cues (a chest depth camera; sim/trial_obstacles.h); off by
  /// default. Collisions are scored either way.
  TrialObstacleParams obstacles;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// A number sign in view of a frame the signs were read on (sim/sign_truth.h), and what
/// the reader made of its plate.
struct TrialSignView {
  int frame = 0;
  std::string text;  ///< printed
  std::string read;  ///< the reading whose plate box overlaps this sign's; empty: none
  double range_m = 0, angle_deg = 0, width_px = 0, height_px = 0;
};

/// A guidance event with the time it was released, s.
struct TrialEvent {
  double t_s = 0;
  nav::GuidanceEvent event;
};

/// What happened.
struct TrialResult {
  std::string building, from, to, destination;
  uint64_t seed = 0;
  int people = 0;
  bool success = false;         ///< stopped within 1 m of the destination
  bool stopped = false;         ///< the walker stopped (acted on "You have arrived")
  double time_s = 0;            ///< until stopped (or given up), s
  double path_m = 0;            ///< walked, m
  double optimal_m = 0;         ///< shortest route from the true start, m
  double final_distance_m = 0;  ///< true distance to the destination at the end, m
  int instructions = 0;         ///< spoken messages
  int replans = 0;
  int near_collisions = 0;      ///< people within near_collision_m (once per encounter)
  int obstacle_collisions = 0;  ///< cane contacts with obstacles (once per encounter; allowed)
  int collisions = 0;           ///< body_collisions + step_falls
  int body_collisions = 0;      ///< the body disc touched an obstacle (once per encounter)
  int step_falls = 0;           ///< steps crossed without a warning acted on
  std::vector<std::string> collision_log;  ///< what was hit, when
  int hazard_warnings = 0;                 ///< obstacle / step / person warnings spoken
  int hazard_cues = 0;                     ///< "Stop" / "Veer left|right" / "Go ahead" spoken
  int walker_stops = 0, walker_veers = 0;  ///< stop and veer cues the walker acted on
  double obstacle_cpu_s = 0;  ///< obstacle perception's thread CPU (rendering excluded), s
  int frames = 0, lost_frames = 0;
  int slam_restarts = 0;         ///< new SLAM systems started after losses (slam_restart_after)
  int slam_reinits = 0;          ///< new map segments SLAM started itself after losses
  int slam_relocalizations = 0;  ///< losses SLAM ended by finding its map again
  int slam_resumptions = 0;      ///< losses SLAM ended from its (gyro) prediction, no jump
  int step_disagreements = 0;    ///< tracked SLAM steps the step counter contradicted
  long scan_points = 0;          ///< wall points from depth given to the plan filter
  double loc_sq_sum = 0;         ///< sum of squared position errors of the engine's pose, m^2
  int loc_n = 0;                 ///< frames in loc_sq_sum
  double loc_max_m = 0;
  double locRmse() const;
  std::optional<double> localized_after_s;
  /// Readings accepted as landmarks (DoorSignVoter); wrong: no sign with that number within
  /// 4 m of the walker nor in view.
  int ocr_reads = 0, ocr_wrong = 0;
  int signs_passed = 0, signs_read = 0;  ///< number signs passed within sign_pass_m; read
  /// Of those: in view (sim::signsInView, text inside the image, not hidden) on a reading
  /// frame within 4 m, and read; within sign_view_m, and read.
  int signs_in_view = 0, signs_read_in_view = 0;
  int signs_in_view_near = 0, signs_read_in_view_near = 0;
  std::vector<std::string> sign_log;      ///< "305 read at 1.2 m" per passed number sign
  std::vector<TrialSignView> sign_views;  ///< number signs in view within 4 m, frames read
  int ocr_frames = 0;                     ///< frames the signs were read on
  double ocr_cpu_s = 0;                   ///< thread CPU of the sign reader, s
  double cpu_s = 0, wall_s = 0;           ///< cost of the trial
  std::vector<TrialEvent> events;
  /// Per frame: t (s), true x, y, yaw (m, rad), the engine's x, y, yaw and position sigma
  /// (m, rad, m), plan frame.
  std::vector<std::array<double, 8>> trace;
};

/// Runs one trial on `plan` (start and destination on the same floor). `on_event` sees each
/// event as released (may be empty). Throws InputError on bad params or places.
TrialResult runTrial(const map::FloorPlan& plan, const TrialParams& params,
                     const std::function<void(const TrialEvent&)>& on_event = {});

/// {"building","from","to","seed","people","success","stopped","time_s","path_m",
/// "optimal_m","final_distance_m","instructions","replans","near_collisions",
/// "obstacle_collisions","collisions","body_collisions","step_falls","collision_log",
/// "hazard_warnings","hazard_cues","walker_stops","walker_veers","obstacle_cpu_s","frames","lost_frames","loc_rmse_m","loc_max_m","localized_after_s",
/// "ocr_reads","ocr_wrong","signs_passed","signs_read","signs_in_view","signs_read_in_view",
/// "signs_in_view_near","signs_read_in_view_near","cpu_s","wall_s"}.
nlohmann::json toJson(const TrialResult& result);

/// A start and a destination (queries for TrialParams).
struct TrialEnds {
  std::string from, to;
};
/// n random start/destination pairs among the destinations of one floor (the floor with
/// the most), with the shortest route between min_m and max_m; deterministic in seed.
/// Throws InputError when no pair fits.
std::vector<TrialEnds> randomTrialEnds(const map::FloorPlan& plan, int n, uint64_t seed,
                                       double min_m = 8.0, double max_m = 30.0);

}  // namespace wayfinder::sim
