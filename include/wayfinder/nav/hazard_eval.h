#pragma once
/// @file Scoring hazard warnings against ground truth (issue 9 targets on rendered
/// sequences): per hazard, when it was first warned, how far away and with how much lead
/// time before the walker reached it; warnings that match no hazard are false warnings.
/// Format of the ground truth (hazards.txt, written by `wayfinder sim render`): docs/sim.md.

#include <Eigen/Core>
#include <string>
#include <vector>
#include <wayfinder/nav/hazard_warning.h>

namespace wayfinder::nav {

/// One hazard of the ground truth, plan frame (m).
struct HazardTruth {
  std::string id;
  std::string kind;       ///< "obstacle" (footprint), "step" (edge, 2 points), "wall" (segment)
  double height_m = 0.0;  ///< obstacle height / step rise, m
  std::vector<Eigen::Vector2d> points;  ///< footprint polygon or step edge, m
};

/// Reads hazards.txt ("id kind height_m n x1 y1 .. xn yn" per line, # comments).
/// Throws IoError if unreadable, InputError("<path>:<line>: ...") if malformed.
std::vector<HazardTruth> readHazardTruth(const std::string& path);

/// Horizontal distance from p to a hazard (0 inside an obstacle's footprint), m.
double hazardDistance(const HazardTruth& h, const Eigen::Vector2d& p);

/// The walker at one instant: camera position and viewing direction in the plan frame.
struct WalkerSample {
  double t_s = 0.0;
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< m
  double yaw_rad = 0.0;  ///< heading of the camera's optical axis, CCW from +x
};

/// A warning as said, with its time (s, same clock as the walker samples).
struct SaidWarning {
  double t_s = 0.0;
  HazardKind kind = HazardKind::kObstacle;
  double distance_m = 0.0;
  double bearing_deg = 0.0;  ///< clockwise from the camera's forward direction
};

/// The targets and matching tolerances.
struct HazardEvalParams {
  double min_obstacle_height_m = 0.15;  ///< obstacles above this must be warned, m
  double min_step_m = 0.10;             ///< steps of this rise or more must be found, m
  double path_band_m = 3.0;             ///< hazards within this of the walked path count, m
  double match_radius_m = 1.0;          ///< warned point to hazard distance for a match, m
  double body_ahead_m = 0.3;            ///< reached = within this of its closest approach, m
  double min_lead_s = 1.0;              ///< obstacles: warned at least this long before, s
  double min_step_distance_m = 2.0;     ///< steps: first warned at least this far away, m
  /// An unmatched obstacle warning within wall_match_m of a wall that lies on the walker's
  /// true walking direction (within wall_path_half_width_m of it, ahead; the end wall of a
  /// corridor) is counted as a wall-ahead warning, not a false one, m.
  double wall_match_m = 0.5;
  double wall_path_half_width_m = 0.6;  ///< m
  double walk_direction_s = 0.5;        ///< the true walking direction over this interval, s
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Outcome for one hazard.
struct HazardScore {
  HazardTruth hazard;
  bool required = false;       ///< inside the band and above the size limits
  double path_distance_m = 0;  ///< closest approach of the walker, m
  bool warned = false;
  double first_warning_t_s = 0;
  double first_true_distance_m = 0;  ///< walker to hazard at the first warning, m
  double first_said_distance_m = 0;  ///< the distance in that warning, m
  double reach_t_s = 0;              ///< when the walker reached it (see body_ahead_m), s
  double lead_s = 0;                 ///< reach - first warning, s
  int warnings = 0;                  ///< warnings matched to it
  bool pass = false;                 ///< target met (or not required)
};

/// Whole result: per hazard, plus warnings that matched nothing.
struct HazardEvaluation {
  std::vector<HazardScore> hazards;
  int warnings = 0;             ///< all warnings
  int person_warnings = 0;      ///< person warnings (not scored: people are not in hazards.txt)
  int false_warnings = 0;       ///< obstacle/step warnings that matched no hazard (nor wall ahead)
  int wall_ahead_warnings = 0;  ///< obstacle warnings at a wall on the true walking path
  double duration_s = 0;        ///< walker samples span, s
  double falsePerMinute() const { return duration_s > 0 ? 60.0 * false_warnings / duration_s : 0; }
};

/// Scores warnings against the ground truth. `walker` must be in time order (non-empty).
HazardEvaluation evaluateHazardWarnings(const std::vector<HazardTruth>& truth,
                                        const std::vector<WalkerSample>& walker,
                                        const std::vector<SaidWarning>& warnings,
                                        const HazardEvalParams& params = {});

}  // namespace wayfinder::nav
