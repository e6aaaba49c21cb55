#include <wayfinder/slam/slam_params.h>

#include <cmath>
#include <sstream>

namespace wayfinder::slam {

std::string PoseOptimizerParams::validate() const {
  std::ostringstream os;
  if (rounds < 1) os << "pose.rounds must be >= 1; ";
  if (iterations < 1) os << "pose.iterations must be >= 1; ";
  if (!(huber_mono > 0 && huber_stereo > 0)) os << "pose Huber widths must be > 0; ";
  return os.str();
}

std::string TrackerParams::validate() const {
  std::ostringstream os;
  if (min_init_points < 10) os << "tracker.min_init_points must be >= 10; ";
  if (!(motion_window_px > 0 && local_map_window_px > 0)) os << "tracker windows must be > 0; ";
  if (max_descriptor_distance < 0 || max_descriptor_distance > 256)
    os << "tracker.max_descriptor_distance must be in [0, 256]; ";
  if (min_pose_inliers < 4) os << "tracker.min_pose_inliers must be >= 4; ";
  if (min_local_map_inliers < min_pose_inliers)
    os << "tracker.min_local_map_inliers must be >= min_pose_inliers; ";
  if (max_local_keyframes < 1) os << "tracker.max_local_keyframes must be >= 1; ";
  if (reloc_probation_frames < 0) os << "tracker.reloc_probation_frames must be >= 0; ";
  if (!(close_depth_m > 0)) os << "tracker.close_depth_m must be > 0; ";
  if (keyframe_max_frames < 1) os << "tracker.keyframe_max_frames must be >= 1; ";
  if (sync_keyframes < 0) os << "tracker.sync_keyframes must be >= 0; ";
  if (!(keyframe_ref_ratio > 0 && keyframe_ref_ratio <= 1))
    os << "tracker.keyframe_ref_ratio must be in (0, 1]; ";
  if (reinit_after_frames < 1) os << "tracker.reinit_after_frames must be >= 1; ";
  if (!(reinit_after_s >= 0)) os << "tracker.reinit_after_s must be >= 0; ";
  if (min_reinit_points < 10) os << "tracker.min_reinit_points must be >= 10; ";
  if (!(max_predict_s >= 0)) os << "tracker.max_predict_s must be >= 0; ";
  if (!(resume_window_px > 0)) os << "tracker.resume_window_px must be > 0; ";
  if (!(reloc_gate_m >= 0) || !(reloc_gate_speed_mps >= 0) || !(reloc_gate_s >= 0))
    os << "tracker.reloc_gate_m, reloc_gate_speed_mps and reloc_gate_s must be >= 0; ";
  if (!std::isfinite(occlusion_margin_m)) os << "tracker.occlusion_margin_m must be finite; ";
  os << pose.validate();
  return os.str();
}

std::string LocalMapperParams::validate() const {
  std::ostringstream os;
  if (max_new_depth_points < 0 || min_depth_points < 0) os << "mapper point counts must be >= 0; ";
  if (triangulation_neighbours < 0) os << "mapper.triangulation_neighbours must be >= 0; ";
  if (ba_window < 1) os << "mapper.ba_window must be >= 1; ";
  if (ba_iterations_first < 0 || ba_iterations_second < 0 || final_ba_iterations < 0)
    os << "BA iterations must be >= 0; ";
  if (!(culling_found_ratio >= 0 && culling_found_ratio <= 1))
    os << "mapper.culling_found_ratio must be in [0, 1]; ";
  if (culling_min_observations < 1) os << "mapper.culling_min_observations must be >= 1; ";
  if (!(redundant_ratio > 0 && redundant_ratio <= 1))
    os << "mapper.redundant_ratio must be in (0, 1]; ";
  if (queue_capacity < 1) os << "mapper.queue_capacity must be >= 1; ";
  if (!(min_triangulation_depth_m >= 0)) os << "mapper.min_triangulation_depth_m must be >= 0; ";
  return os.str();
}

std::string RelocalizerParams::validate() const {
  std::ostringstream os;
  if (candidates < 1) os << "reloc.candidates must be >= 1; ";
  if (min_matches < 6) os << "reloc.min_matches must be >= 6; ";
  if (ransac_iterations < 1) os << "reloc.ransac_iterations must be >= 1; ";
  if (!(ransac_reprojection_px > 0)) os << "reloc.ransac_reprojection_px must be > 0; ";
  if (min_inliers < 6) os << "reloc.min_inliers must be >= 6; ";
  return os.str();
}

std::string SlamParams::validate() const {
  return orb.validate() + tracker.validate() + mapper.validate() + reloc.validate() +
         loop.validate();
}

}  // namespace wayfinder::slam
