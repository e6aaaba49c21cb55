#pragma once
/// @file Local polar height map around the user (1 degree by 0.5 m cells, as in the outdoor
/// navigation seed), built from one depth image and the floor plane: obstacles where the
/// height above the floor exceeds 15 cm, steps and drop-offs from height differences along
/// each bearing. Floor frame and bearings as in ground_plane.h.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/nav/ground_plane.h>
#include <wayfinder/nav/hazard_warning.h>

namespace wayfinder::nav {

/// What a cell holds.
enum class CellState : uint8_t {
  kUnknown,   ///< too few depth readings
  kFree,      ///< floor at the plane's level
  kObstacle,  ///< enough points higher than obstacle_min_height_m
  kPerson,    ///< like kObstacle, but the points belong to a detected person
  kLower,     ///< floor-like surface below the plane (past a step down)
  kRaised,    ///< floor-like surface above the plane but below an obstacle (a step up)
};

/// One polar cell's statistics from the last build.
struct PolarCell {
  int ground_points = 0;             ///< points with height <= obstacle_min_height_m
  int floor_points = 0;              ///< ... of which within step_min_height_m of the floor
  int raised_points = 0;             ///< ... of which above step_min_height_m (a step up)
  int lower_points = 0;              ///< ... of which below -step_min_height_m (a step down)
  int obstacle_points = 0;           ///< points in (obstacle_min_height_m, obstacle_max_height_m)
  int person_points = 0;             ///< obstacle-height points inside a person mask
  float level_m = 0.f;               ///< mean height of the ground points, m
  float raised_level_m = 0.f;        ///< mean height of the raised points, m
  float lower_level_m = 0.f;         ///< mean height of the lower points, m
  float max_height_m = 0.f;          ///< highest obstacle point, m
  float min_obstacle_range_m = 0.f;  ///< nearest obstacle/person point, m
  float max_floor_range_m = 0.f;     ///< farthest floor-level point, m
  float min_raised_range_m = 0.f;    ///< nearest raised point, m
  bool floor_visible = false;        ///< the floor at the cell centre projects into the image
  CellState state = CellState::kUnknown;  ///< obstacle/person first, else the majority level
};

/// Grid and thresholds of the polar map.
struct PolarMapParams {
  double bearing_min_deg = -90.0;       ///< first bearing of the map, deg
  double bearing_max_deg = 90.0;        ///< end bearing, deg
  double bearing_step_deg = 1.0;        ///< cell width, deg
  double range_step_m = 0.5;            ///< cell depth, m
  double max_range_m = 8.0;             ///< map radius, m
  int stride_px = 3;                    ///< depth pixels sampled every stride-th row/column
  double max_depth_m = 7.0;             ///< readings beyond this are ignored, m
  double obstacle_min_height_m = 0.15;  ///< above the floor by more than this: obstacle, m
  double obstacle_max_height_m = 2.0;   ///< higher than this (ceiling, lamps): ignored, m
  int min_points = 3;                   ///< ground points for a known cell
  int min_obstacle_points = 3;          ///< obstacle points for an obstacle cell
  double step_min_height_m = 0.07;      ///< level difference that is a step, m
  double max_step_range_m = 4.0;        ///< steps are looked for within this range, m
  int step_max_gap_cells = 2;           ///< unknown cells allowed between the two levels
  int drop_off_min_cells = 3;           ///< visible-but-empty floor cells that make a drop-off
  int min_step_bearings = 3;            ///< adjacent bearings for a step or drop-off hazard
  double step_merge_m = 0.6;            ///< step edges on adjacent bearings merge within this, m
  /// A step up as high as the obstacle threshold (15 cm) puts half its upper floor's points
  /// above it. Along a bearing, a run of at least step_up_min_cells cells whose points above
  /// step_min_height_m are on average no higher than step_up_max_height_m, not followed by
  /// floor at the user's level (then it is a box on the floor), is a raised floor (kRaised):
  /// a step up, not an obstacle. Obstacle cells of the same kind next to such a run (the edge
  /// of the view cuts the run short there) join it.
  double step_up_max_height_m = 0.25;
  int step_up_min_cells = 3;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Polar height map of one frame. Not thread-safe for build(); const access is.
class PolarHeightMap {
 public:
  /// Throws InputError if params are invalid.
  explicit PolarHeightMap(const PolarMapParams& params = {});

  /// Rebuilds from a depth image (CV_32FC1 metres, 0 = none) and the floor.
  /// @param person_mask  CV_8U image-sized, non-zero on people (may be empty)
  void build(const cv::Mat& depth_m, const PinholeCamera& camera, const GroundPlane& floor,
             const cv::Mat& person_mask = cv::Mat());
  /// Obstacles and steps of the last build (people come from the PeopleTracker).
  std::vector<Hazard> hazards() const;

  int bearingBins() const { return nb_; }
  int rangeBins() const { return nr_; }
  const PolarMapParams& params() const { return params_; }
  const PolarCell& cell(int b, int r) const { return cells_[static_cast<size_t>(b) * nr_ + r]; }
  /// Centre bearing of bin b, deg.
  double bearingOf(int b) const;
  /// Centre range of bin r, m.
  double rangeOf(int r) const { return (r + 0.5) * params_.range_step_m; }
  /// Bin (b, r) holding a floor-frame point (x right, y forward), if inside the map.
  std::optional<std::pair<int, int>> binOf(const Eigen::Vector2d& p_floor) const;
  /// True if the last build had a valid floor.
  bool valid() const { return valid_; }

 private:
  PolarMapParams params_;
  int nb_ = 0, nr_ = 0;
  bool valid_ = false;
  std::vector<PolarCell> cells_;
  std::vector<Eigen::Vector3d> level_sum_;  // sums of ground, raised, lower heights
  std::vector<double> obstacle_sum_;        // sums of the obstacle points' heights
  /// Low obstacle cells that are a raised floor (see step_up_max_height_m) -> kRaised.
  void raiseStepUps();
  PolarCell& at(int b, int r) { return cells_[static_cast<size_t>(b) * nr_ + r]; }
};

}  // namespace wayfinder::nav
