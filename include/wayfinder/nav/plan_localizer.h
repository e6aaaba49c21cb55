#pragma once
/// @file Floor-plan localization (the SLAM semantic navigation seed, its Algorithm 1): a
/// particle filter on one floor of the plan. Prediction from SLAM / odometry increments (plus
/// IMU yaw when present); correction from door numbers read on signs, wall directions and
/// corners seen in depth. A preliminary stage fixes the SLAM-to-plan transform from the
/// first two unique door numbers that agree with the plan; a misread number (one that the
/// plan has elsewhere) is absorbed by an outlier term and does not break the filter.
///
/// Frames: plan (x east, y north, m), SLAM world (2D: its floor plane), body (x forward,
/// y left). Angles rad CCW.

#include <wayfinder/core/time.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/route.h>
#include <Eigen/Core>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace wayfinder::nav {

/// Noise and behaviour of the filter.
struct PlanLocalizerParams {
  int particles = 400;               ///< number of particles
  double trans_noise_frac = 0.08;    ///< odometry translation sigma per metre moved
  double trans_noise_min_m = 0.01;   ///< ... plus this per step, m
  double rot_noise_frac = 0.05;      ///< odometry rotation sigma per radian turned
  double rot_noise_per_m_deg = 1.0;  ///< ... plus this per metre moved, deg
  double imu_yaw_sigma_deg = 1.0;    ///< sigma of an IMU yaw increment, deg
  /// A gyro's bias is the same from frame to frame, so it turns the heading steadily (a
  /// 0.3 deg/s bias is 9 deg in 30 s) where independent per-frame noise would average out.
  /// When > 0, each particle carries its own bias (drawn with this sigma at initialization,
  /// deg/s, plus a random walk of imu_bias_walk_deg_s per sqrt(s)) and takes it off the IMU
  /// increments, so the wall scan and doors pick the bias along with the heading. 0: none.
  double imu_bias_sigma_deg_s = 0.0;
  double imu_bias_walk_deg_s = 0.02;
  double door_sigma_m = 0.4;           ///< sigma of a door position seen in depth, m
  double sign_beside_door_m = 0.0;     ///< sign centre beyond the door's half width (left/right
                                       ///< signs), m; 0: signs are matched at the door centre
  double door_read_range_m = 3.0;      ///< without depth: a read sign is within this, m
  double outlier_prob = 0.1;           ///< probability that a landmark reading is wrong
  double wall_sigma_deg = 4.0;         ///< sigma of a wall direction seen in depth, deg
  double corner_sigma_m = 0.4;         ///< sigma of a corner position seen in depth, m
  double wall_hit_weight = 0.05;       ///< weight factor of a particle that walked through a wall
  double resample_ess = 0.5;           ///< resample when ESS / N drops below this
  double init_sigma_m = 0.5;           ///< spread at initialization, m
  double init_yaw_sigma_deg = 5.0;     ///< spread at initialization, deg
  double bootstrap_tolerance_m = 1.0;  ///< door pair distances must agree this well, m
  int lost_after = 2;                  ///< inconsistent door readings in a row before re-seeding
  /// Walls seen in depth (observeScan): points on vertical surfaces projected to the floor
  /// are scored against the plan's walls and obstacle outlines (a likelihood field: the
  /// distance from each point to the nearest one).
  double scan_sigma_m = 0.15;          ///< sigma of a point's distance to the plan's walls, m
  double scan_outlier_prob = 0.3;      ///< share of points on people, clutter, glass
  double scan_max_dist_m = 1.0;        ///< distances are clamped here (beyond: outlier), m
  double scan_effective_points = 4.0;  ///< a scan counts as this many independent points
  double scan_cell_m = 0.05;           ///< cell of the distance field, m
  /// Prediction noise is multiplied by this on frames the odometry only predicted (SLAM lost).
  double lost_noise_scale = 3.0;
  /// A step counter's distance (update's step_m), used when SLAM's translation is not trusted:
  /// sigma per metre walked (its step length is calibrated to a few per cent), plus
  /// trans_noise_min_m per update.
  double step_noise_frac = 0.1;
  uint32_t seed = 1;  ///< random seed (deterministic runs)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Centre of a door's sign on the plan (m): beside_door_m beyond the door's half width on
/// its sign side (left/right as seen facing the door), else the door centre.
Eigen::Vector2d signPosition(const map::Door& door, double beside_door_m);

/// A 2D rigid transform p' = R(theta) p + t.
struct Rigid2 {
  double theta = 0.0;                           ///< rad
  Eigen::Vector2d t = Eigen::Vector2d::Zero();  ///< m
  Eigen::Vector2d apply(const Eigen::Vector2d& p) const;
  PlanPose apply(const PlanPose& pose) const;
};

/// Particle filter on one floor. Not thread-safe; call in time order.
class PlanLocalizer {
 public:
  /// The plan must outlive the localizer. Throws InputError on bad params or floor.
  PlanLocalizer(const map::FloorPlan& plan, int floor, const PlanLocalizerParams& params = {});

  /// Starts from a known plan pose (skips the preliminary stage).
  void initialize(const PlanPose& pose);
  /// Feeds the SLAM (or odometry) pose of the body in the SLAM frame; the filter predicts
  /// with the increment since the last call. imu_dyaw_rad: IMU yaw change since the last
  /// call, fused with the odometry's.
  /// predicted_only: the pose is SLAM's motion-model guess (it lost tracking), so the increment
  /// gets lost_noise_scale times the noise, and the IMU yaw increment (when given) replaces
  /// its turn.
  /// step_m: a step counter's distance walked since the last call, if any; it replaces SLAM's
  /// translation (straight ahead in the body frame, step_noise_frac) on frames SLAM only
  /// predicted and on frames whose translation SLAM could not fix (slam_translation false:
  /// tracked on too few points with depth, its scale slips; then the IMU yaw, when given,
  /// also replaces its turn).
  void update(TimeNs t_ns, const PlanPose& T_slam_body, std::optional<double> imu_dyaw_rad = {},
              bool predicted_only = false, std::optional<double> step_m = {},
              bool slam_translation = true);
  /// The odometry restarts in a new frame (SLAM re-initialized after a loss): the next
  /// update() gives no increment. Door sightings of the preliminary stage are dropped.
  void resetOdometry();
  /// A door number read on a sign; p_body: the sign's position in the body frame from depth
  /// (m), when known. Returns false if the plan has no such number on this floor.
  bool observeDoor(const std::string& number, std::optional<Eigen::Vector2d> p_body = {});
  /// Direction of a wall line seen in depth, body frame (rad, modulo pi).
  void observeWallDirection(double angle_body_rad);
  /// A wall corner seen in depth, body frame (m).
  void observeCorner(const Eigen::Vector2d& p_body);
  /// Points on vertical surfaces seen in depth, projected to the floor, body frame (m): each
  /// particle is weighted by how near they fall to the plan's walls and obstacle outlines
  /// (corrects heading and the position across corridors). Used once localized.
  void observeScan(const std::vector<Eigen::Vector2d>& points_body);
  /// Distance from p to the nearest wall or obstacle outline of the floor as the scan sees
  /// it (the distance field, clamped at scan_max_dist_m), m.
  double scanFieldDistance(const Eigen::Vector2d& p) const;

  /// True once the filter runs on the plan (initialized or bootstrapped from doors).
  bool localized() const { return localized_; }
  /// Weighted mean pose on the plan (valid when localized()).
  PlanPose estimate() const;
  /// 1-sigma position spread of the particles, m.
  double positionSigma() const;
  /// Weighted mean of the particles' gyro bias, rad/s (0 without imu_bias_sigma_deg_s).
  double gyroBias() const;
  /// SLAM-to-plan transform found by the preliminary stage (or implied by initialize()).
  const Rigid2& slamToPlan() const { return T_plan_slam_; }
  /// Times the filter re-seeded around a door after losing consistency.
  int reseedCount() const { return reseeds_; }
  /// Door readings that matched no particle (misreads or a lost filter).
  int inconsistentDoorCount() const { return inconsistent_total_; }

 private:
  struct Particle {
    Eigen::Vector2d p;
    double yaw;
    double w;
    double gyro_bias = 0.0;  ///< rad/s (imu_bias_sigma_deg_s)
  };
  struct DoorSighting {
    std::string number;
    Eigen::Vector2d p_slam;  ///< sign position in the SLAM frame
  };
  std::vector<const map::Door*> doorsWithNumber(const std::string& number) const;
  bool tryBootstrap();
  void seed(const PlanPose& pose, double sigma_m, double sigma_yaw);
  void normalizeAndResample();
  double gauss(double sigma);
  void buildScanField() const;

  const map::FloorPlan& plan_;
  int floor_;
  PlanLocalizerParams p_;
  std::mt19937 rng_;
  std::vector<Particle> particles_;
  std::vector<double> wall_dirs_;  ///< plan wall directions modulo pi, rad
  bool localized_ = false;
  std::optional<PlanPose> last_slam_;
  std::optional<TimeNs> last_t_;
  Rigid2 T_plan_slam_;
  std::vector<DoorSighting> sightings_;  ///< preliminary stage
  int inconsistent_in_row_ = 0, inconsistent_total_ = 0, reseeds_ = 0;
  // Distance field of walls and obstacle outlines (built on the first scan).
  mutable std::vector<float> field_;
  mutable Eigen::Vector2d field_origin_ = Eigen::Vector2d::Zero();
  mutable int field_w_ = 0, field_h_ = 0;
};

}  // namespace wayfinder::nav
