#include <wayfinder/slam/slam_system.h>

#include <algorithm>
#include <cmath>
#include <wayfinder/core/error.h>
#include <wayfinder/slam/bundle_adjuster.h>
#include <wayfinder/slam/pose_optimizer.h>

namespace wayfinder::slam {

SlamSystem::SlamSystem(const SlamParams& params, const PinholeCamera& camera, LogSink log,
                       std::shared_ptr<FeatureFilter> filter,
                       std::shared_ptr<LoopDetector> loop_detector)
    : params_(params), camera_(camera), log_(std::move(log)) {
  if (const auto err = params_.validate(); !err.empty()) throw InputError("slam params: " + err);
  if (const auto err = camera_.validate(); !err.empty()) throw InputError("camera: " + err);
  level_sigma2_.resize(params_.orb.num_levels);
  for (int l = 0; l < params_.orb.num_levels; ++l)
    level_sigma2_[l] = std::pow(params_.orb.scale_factor, 2.0 * l);
  const std::vector<double>& sigma2 = level_sigma2_;
  LogSink counting = [this](const std::string& line) {
    ++state_changes_;
    if (log_) log_(line);
  };
  const StereoIntrinsics K = stereoIntrinsics(camera_, params_.orb);
  mapper_ = std::make_unique<LocalMapper>(map_, params_, K, sigma2);
  if (loop_detector && params_.loop.enabled) {
    loop_closer_ = std::make_unique<LoopCloser>(map_, params_, K, sigma2, std::move(loop_detector));
    mapper_->setKeyFrameHook([this](KeyFrameId kf) { loop_closer_->process(kf); });
  }
  tracker_ =
      std::make_unique<Tracker>(map_, *mapper_, params_, camera_, counting, std::move(filter));
  if (params_.threaded) mapper_->start();
}

SlamSystem::~SlamSystem() { finish(); }

FrameResult SlamSystem::process(const FrameInput& input) {
  WF_ASSERT(!finished_, "process() after finish()");
  if (!results_.empty() && input.t_ns <= results_.back().t_ns)
    throw InputError("slam: frame " + std::to_string(results_.size()) + " has time " +
                     formatSeconds(input.t_ns) + " s, not after the previous frame's " +
                     formatSeconds(results_.back().t_ns) + " s (timestamps must increase)");
  if (input.rgb.empty()) throw InputError("slam: empty colour image");
  if (input.rgb.cols != camera_.width || input.rgb.rows != camera_.height)
    throw InputError("slam: image is " + std::to_string(input.rgb.cols) + "x" +
                     std::to_string(input.rgb.rows) + " but the camera is " +
                     std::to_string(camera_.width) + "x" + std::to_string(camera_.height));
  if (!input.depth_m.empty() &&
      (input.depth_m.size() != input.rgb.size() || input.depth_m.type() != CV_32FC1))
    throw InputError("slam: depth must be CV_32FC1 metres of the colour image's size");
  results_.push_back(tracker_->track(input));
  if (params_.refine_trajectory) {
    std::vector<FrameMatch> matches;
    const Frame& f = tracker_->lastFrame();
    if (results_.back().tracked && !results_.back().keyframe) {
      for (size_t i = 0; i < f.points.size(); ++i) {
        if (f.points[i] == kNoId) continue;
        matches.push_back({f.points[i], f.features.undist[i],
                           f.features.depth[i] > 0 ? f.features.u_right[i] : -1.0f,
                           static_cast<float>(level_sigma2_[f.features.keypoints[i].octave])});
      }
    }
    frame_matches_.push_back(std::move(matches));
  }
  return results_.back();
}

void SlamSystem::finish() {
  if (finished_) return;
  finished_ = true;
  if (mapper_) mapper_->shutdown();
  if (params_.mapper.final_ba_iterations > 0)
    final_ba_ = globalBundleAdjust(map_, stereoIntrinsics(camera_, params_.orb),
                                   params_.mapper.final_ba_iterations, level_sigma2_,
                                   params_.orb.scale_factor);
  if (params_.refine_trajectory) refineTrajectory();
}

void SlamSystem::refineTrajectory() {
  const StereoIntrinsics K = stereoIntrinsics(camera_, params_.orb);
  auto lk = map_.lock();
  for (size_t fi = 0; fi < results_.size() && fi < frame_matches_.size(); ++fi) {
    FrameResult& r = results_[fi];
    const auto ref = map_.keyFramePose(r.ref_kf);
    if (frame_matches_[fi].empty() || !ref) continue;
    std::vector<PoseObservation> obs;
    for (const FrameMatch& m : frame_matches_[fi]) {
      const MapPoint* mp = map_.point(m.point);
      if (!mp) continue;  // culled or fused away since
      PoseObservation o;
      o.p_world = mp->p_world;
      o.uv = m.uv;
      o.has_right = m.u_right >= 0;
      o.u_right = m.u_right;
      o.sigma2 = m.sigma2;
      obs.push_back(o);
    }
    if (static_cast<int>(obs.size()) < params_.tracker.min_local_map_inliers) continue;
    const auto res = optimizePose(r.T_cam_ref * *ref, obs, K, params_.tracker.pose);
    if (res.num_inliers < params_.tracker.min_local_map_inliers) continue;
    r.T_cam_ref = res.T_cam_world * ref->inverse();
    ++frames_refined_;
  }
  frame_matches_.clear();
}

io::Trajectory SlamSystem::trajectory() const {
  io::Trajectory out;
  auto lk = map_.lock();
  out.reserve(results_.size());
  for (const auto& r : results_) {
    SE3 T_cam_world = r.T_cam_world;
    if (const auto ref = map_.keyFramePose(r.ref_kf)) T_cam_world = r.T_cam_ref * *ref;
    out.push_back({r.t_ns, T_cam_world.inverse()});
  }
  return out;
}

io::Trajectory SlamSystem::keyFrameTrajectory() const {
  io::Trajectory out;
  auto lk = map_.lock();
  for (KeyFrameId id : map_.keyFrameIds()) {
    const KeyFrame* k = map_.keyFrame(id);
    out.push_back({k->t_ns, k->T_cam_world.inverse()});
  }
  std::sort(out.begin(), out.end(),
            [](const io::StampedPose& a, const io::StampedPose& b) { return a.t_ns < b.t_ns; });
  return out;
}

SlamStats SlamSystem::stats() const {
  SlamStats s;
  s.per_frame = results_;
  s.frames = static_cast<int>(results_.size());
  int lost_run = 0;
  for (const auto& r : results_) {
    lost_run = r.tracked ? 0 : lost_run + 1;
    s.longest_loss = std::max(s.longest_loss, lost_run);
    s.reinitializations += r.reinit;
    s.relocalizations += r.relocalized;
    s.frames_tracked += r.tracked;
    s.keyframes_made += r.keyframe;
    s.mean_features += r.features;
    s.mean_matches += r.matches;
    s.mean_inliers += r.inliers;
  }
  s.frames_lost = s.frames - s.frames_tracked;
  s.relocalizations_refused = tracker_->relocalizationsRefused();
  if (s.frames > 0) {
    s.mean_features /= s.frames;
    s.mean_matches /= s.frames;
    s.mean_inliers /= s.frames;
  }
  s.state_changes = state_changes_;
  s.mapper = mapper_->stats();
  s.final_ba = final_ba_;
  s.frames_refined = frames_refined_;
  if (loop_closer_) s.loops = loop_closer_->stats();
  auto lk = map_.lock();
  s.keyframes_in_map = static_cast<int>(map_.numKeyFrames());
  s.points_in_map = static_cast<int>(map_.numPoints());
  s.segments_in_map = map_.numSegments();
  return s;
}

}  // namespace wayfinder::slam
