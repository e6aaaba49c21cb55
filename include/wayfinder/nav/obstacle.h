#pragma once
/// @file The obstacle pipeline of one camera: floor -> polar height map (obstacles, steps)
/// -> people tracks -> rate-limited warnings -> local plan. Frames as in ground_plane.h.

#include <deque>
#include <optional>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/core/se3.h>
#include <wayfinder/core/time.h>
#include <wayfinder/nav/ground_plane.h>
#include <wayfinder/nav/hazard_warning.h>
#include <wayfinder/nav/local_planner.h>
#include <wayfinder/nav/people_tracker.h>
#include <wayfinder/nav/polar_map.h>
#include <wayfinder/vision/person_detector.h>

namespace wayfinder::nav {

/// All settings of the pipeline.
struct ObstacleParams {
  GroundPlaneParams ground;      ///< floor fit and tracking
  PolarMapParams map;            ///< polar height map
  PeopleTrackerParams people;    ///< person tracks
  HazardWarningParams warnings;  ///< what is said and how often
  LocalPlannerParams planner;    ///< frontiers and RRT
  bool plan = true;              ///< run the local planner on every frame
  /// Walking direction from camera poses (when given): the camera's displacement over this
  /// window, s, ...
  double walk_window_s = 0.8;
  double walk_min_travel_m = 0.2;  ///< ... once it is at least this long, m (else: forward)
  /// Local obstacle memory (needs camera poses): obstacle and person edge points seen in the
  /// last memory_s seconds, carried along by the camera's ego motion, block the planner where
  /// the current view has nothing to say (beside and behind the user, under the view);
  /// points the current frame sees as free are forgotten. 0 = off.
  double memory_s = 0.0;
  double memory_range_m = 2.5;  ///< ... only points within this of the user, m
  /// Empty when valid; otherwise what is wrong (names the sub-struct).
  std::string validate() const;
};

/// What the pipeline made of one frame.
struct ObstacleFrame {
  TimeNs t_ns = 0;
  GroundPlane floor;                        ///< valid = false: no floor, nothing else is made
  std::vector<Hazard> hazards;              ///< obstacles, steps and confirmed people this frame
  std::vector<HazardWarning> warnings;      ///< what to say now, most urgent first (often none)
  std::vector<PersonTrack> people;          ///< live person tracks
  LocalPlan plan;                           ///< local plan (empty when params.plan is false)
  std::vector<Eigen::Vector2d> remembered;  ///< memory points given to the planner, floor frame
  double walk_bearing_deg = 0.0;  ///< walking direction used, deg from forward (+ = right)
  bool walk_known = false;        ///< walk_bearing_deg came from the camera poses
  double floor_ms = 0, map_ms = 0, warn_ms = 0, plan_ms = 0;  ///< stage times, ms
};

/// Runs the stages in order on each depth frame. Not thread-safe; one per camera.
class ObstaclePipeline {
 public:
  /// Throws InputError if params are invalid.
  explicit ObstaclePipeline(const ObstacleParams& params = {});
  /// Processes one frame.
  /// @param depth_m           CV_32FC1 metres, 0 = no reading
  /// @param people            detections of this frame (masks used when has_depth)
  /// @param goal_bearing_deg  direction of the route's next waypoint, deg (0 = ahead)
  /// @param up_prior          gravity up in the camera frame (accelerometer), if known
  /// @param T_world_cam       camera pose (SLAM / odometry), if known: the walking direction
  ///                          is then the recent displacement, not the camera's heading
  ObstacleFrame process(TimeNs t_ns, const cv::Mat& depth_m, const PinholeCamera& camera,
                        const std::vector<vision::PersonDetection>& people = {},
                        double goal_bearing_deg = 0.0,
                        const std::optional<Eigen::Vector3d>& up_prior = std::nullopt,
                        const std::optional<SE3>& T_world_cam = std::nullopt);
  /// The polar map of the last frame.
  const PolarHeightMap& map() const { return map_; }
  const ObstacleParams& params() const { return params_; }

 private:
  ObstacleParams params_;
  GroundPlaneTracker ground_;
  PolarHeightMap map_;
  PeopleTracker people_;
  HazardWarner warner_;
  LocalPlanner planner_;
  std::deque<std::pair<TimeNs, Eigen::Vector3d>> positions_;  // recent camera positions, world
  /// Obstacle memory: per frame, its obstacle / person edge points in the world frame.
  std::deque<std::pair<TimeNs, std::vector<Eigen::Vector3d>>> memory_;
  std::vector<Eigen::Vector2d> recall(TimeNs t_ns, const GroundPlane& floor, const SE3& T_world_cam,
                                      const std::vector<Hazard>& hazards);
};

/// Debug image of a frame: top-down polar map (grey unknown, white free, red obstacle,
/// orange person, blue lower, cyan raised), frontiers, path, hazards and warnings; BGR.
/// @param metres_per_px  scale of the top-down view
cv::Mat drawObstacleFrame(const PolarHeightMap& map, const ObstacleFrame& frame,
                          double metres_per_px = 0.015);

}  // namespace wayfinder::nav
