#pragma once
/// @file Hazards around the user and the warnings made of them for the guidance engine:
/// kind, clock direction, bearing, distance, urgency, time and a spoken text.
/// Bearings are degrees clockwise from the user's forward direction (positive = right);
/// positions are in the floor frame (x right, y forward, m; see ground_plane.h).

#include <Eigen/Core>
#include <deque>
#include <limits>
#include <string>
#include <vector>
#include <wayfinder/core/time.h>

namespace wayfinder::nav {

/// What a hazard is.
enum class HazardKind { kObstacle, kPerson, kStepDown, kStepUp };

/// "obstacle", "person", "step_down", "step_up" (the JSON `kind`).
const char* hazardKindName(HazardKind kind);

/// One hazard seen on one frame (from the polar map or the people tracker).
struct Hazard {
  HazardKind kind = HazardKind::kObstacle;
  double bearing_deg = 0.0;  ///< direction of its nearest part, deg, positive = right
  double distance_m = 0.0;   ///< horizontal distance of its nearest part, m
  double width_deg = 0.0;    ///< angular extent, deg
  double height_m = 0.0;     ///< obstacle height above the floor / step height (signed), m
  std::vector<Eigen::Vector2d> points;  ///< floor-frame points of its near edge (x right, y fwd)
  int track_id = -1;                    ///< people: tracker id
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< people: floor-frame velocity, m/s
};

/// A warning event for the guidance engine (and the `obstacles` command).
struct HazardWarning {
  HazardKind kind = HazardKind::kObstacle;
  int clock = 12;            ///< clock position, 12 = straight ahead, 3 = right, 9 = left
  double bearing_deg = 0.0;  ///< deg, positive = right
  double distance_m = 0.0;   ///< m
  double urgency = 0.0;      ///< 0 (informative) .. 1 (stop now)
  TimeNs t_ns = 0;           ///< time of the frame it was made from
  int track_id = -1;         ///< people: tracker id, else -1
  bool approaching = false;  ///< people: moving towards the user
  std::string text;          ///< e.g. "Person ahead, slightly right, 2 metres"
};

/// Clock position (1..12) of a bearing in degrees (0 = 12 o'clock, 90 = 3 o'clock).
int clockPosition(double bearing_deg);
/// "ahead", "ahead, slightly right", "on your right", ... for a bearing in degrees.
std::string directionPhrase(double bearing_deg);
/// "1.5 metres", "1 metre", "4 metres": half metres under 3 m, whole metres above.
std::string distancePhrase(double distance_m);

/// Which hazards are warned about, and how often.
struct HazardWarningParams {
  double corridor_half_width_m = 0.5;  ///< half-width of the walking path ahead (body 0.3 + 0.2), m
  double warn_distance_m = 3.0;        ///< obstacles/steps on the path warned within this, m
  double person_warn_distance_m = 4.0;  ///< people on or approaching the path, m
  double near_distance_m = 1.0;         ///< anything this close (any bearing in view) is warned, m
  double walking_speed_mps = 1.0;       ///< for time-to-contact, m/s
  double approach_speed_mps = 0.3;      ///< closing speed that counts as approaching, m/s
  int confirm_frames = 2;               ///< seen on this many of the last confirm_window frames
  int confirm_window = 3;               ///< frames
  double match_bearing_deg = 12.0;      ///< same hazard across frames if within this bearing
  double match_distance_m = 0.8;        ///< ... and within this distance
  double repeat_s = 4.0;                ///< same hazard not repeated sooner, unless closer:
  double repeat_closer_m = 1.0;         ///< ... it came this much closer since it was said
  double min_gap_s = 1.0;               ///< at most one warning per this interval (urgent excepted)
  double urgent = 0.8;                  ///< urgency at or above this ignores min_gap_s
  int max_per_frame = 1;                ///< warnings released per frame, most urgent first
  /// Walls alongside the path: a straight run of an obstacle's near edge at least this long,
  /// m (0 disables), ...
  double wall_min_length_m = 1.5;
  double wall_max_angle_deg = 30.0;  ///< ... within this of the forward direction, deg, ...
  double wall_max_residual_m = 0.1;  ///< ... its points within this of the line, m, ...
  double wall_clearance_m = 0.5;     ///< ... and at least this far from the user: not warned, m
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Turns per-frame hazards into rate-limited warnings: confirmed over frames, most urgent
/// first, silent when the path is clear. Not thread-safe.
class HazardWarner {
 public:
  /// Throws InputError if params are invalid.
  explicit HazardWarner(const HazardWarningParams& params = {});
  /// Feeds the hazards of one frame; returns the warnings to say now (possibly none).
  /// @param walk_bearing_deg  direction the user walks in, deg from the camera's forward
  ///                          (positive = right; 0 when unknown): the walking corridor and
  ///                          the walls alongside are taken along it
  std::vector<HazardWarning> update(TimeNs t_ns, const std::vector<Hazard>& hazards,
                                    double walk_bearing_deg = 0.0);
  /// The warning a hazard would give if released now (relevance not checked).
  HazardWarning describe(TimeNs t_ns, const Hazard& h, double walk_bearing_deg = 0.0) const;
  /// Urgency in [0, 1] of a hazard, or < 0 if it is not relevant (off the path, far, or a
  /// wall alongside the walking direction that the body clears).
  double urgency(const Hazard& h, double walk_bearing_deg = 0.0) const;
  /// The near-edge points of an obstacle that remain after removing straight runs alongside
  /// the walking direction (walls the user walks past; see wall_min_length_m). Points of
  /// other kinds, and of hazards without points, are returned unchanged.
  std::vector<Eigen::Vector2d> pointsOffWalls(const Hazard& h, double walk_bearing_deg = 0.0) const;

 private:
  struct Memory {
    HazardKind kind;
    int track_id;
    double bearing_deg, distance_m;
    std::deque<bool> seen;  // last confirm_window frames
    TimeNs last_said_ns = std::numeric_limits<TimeNs>::min();
    double last_said_distance_m = std::numeric_limits<double>::infinity();
    bool matched = false;
  };
  HazardWarningParams params_;
  std::vector<Memory> memory_;
  TimeNs last_warning_ns_ = std::numeric_limits<TimeNs>::min();
};

}  // namespace wayfinder::nav
