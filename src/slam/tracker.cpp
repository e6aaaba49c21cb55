#include <wayfinder/slam/tracker.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <unordered_map>
#include <unordered_set>
#include <wayfinder/core/time.h>
#include <wayfinder/core/error.h>
#include <wayfinder/slam/pose_optimizer.h>

namespace wayfinder::slam {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// T_cur_world with the orientation turned by R_from_cur from T_from_world's, and the camera
// centre at `centre` (world).
SE3 turnedPose(const SE3& T_from_world, const SO3& R_from_cur, const Eigen::Vector3d& centre) {
  const SO3 R_cur_world = R_from_cur.inverse() * T_from_world.so3();
  return SE3(R_cur_world, -(R_cur_world * centre));
}

std::vector<double> levelSigma2(const vision::OrbExtractorParams& orb) {
  std::vector<double> s(orb.num_levels);
  for (int l = 0; l < orb.num_levels; ++l) s[l] = std::pow(orb.scale_factor, 2.0 * l);
  return s;
}
}  // namespace

const char* toString(TrackingState s) {
  switch (s) {
    case TrackingState::kNotInitialized:
      return "not_initialized";
    case TrackingState::kOk:
      return "ok";
    case TrackingState::kLost:
      return "lost";
    case TrackingState::kRelocalizing:
      return "relocalizing";
  }
  return "?";
}

Tracker::Tracker(Map& map, LocalMapper& mapper, const SlamParams& params,
                 const PinholeCamera& camera, LogSink log, std::shared_ptr<FeatureFilter> filter)
    : map_(map),
      mapper_(mapper),
      params_(params),
      camera_(camera),
      K_(stereoIntrinsics(camera, params.orb)),
      extractor_(params.orb),
      relocalizer_(params.reloc, params.tracker.pose, K_, levelSigma2(params.orb)),
      log_(std::move(log)),
      filter_(std::move(filter)),
      level_sigma2_(levelSigma2(params.orb)) {}

void Tracker::setState(TrackingState s, const Frame& f, const std::string& why) {
  if (s == state_) return;
  if (log_) {
    std::ostringstream os;
    os << "slam: frame " << f.index << " (t " << formatSeconds(f.t_ns) << "): tracking "
       << toString(state_) << " -> " << toString(s) << ": " << why;
    log_(os.str());
  }
  state_ = s;
}

FrameResult Tracker::track(const FrameInput& in) {
  const auto t_start = Clock::now();
  const double cpu_start = 1e3 * threadCpuSeconds();
  FrameResult r;
  Frame f;
  f.index = next_index_++;
  mapper_.noteFrame(f.index);
  f.t_ns = in.t_ns;
  r.index = f.index;
  r.t_ns = f.t_ns;
  cv::Mat gray;
  if (in.rgb.channels() == 3)
    cv::cvtColor(in.rgb, gray, cv::COLOR_BGR2GRAY);
  else
    gray = in.rgb;
  // A filter may keep extraction off moving objects, so the features go to the static scene.
  const cv::Mat dynamic = filter_ ? filter_->dynamicMask(in) : cv::Mat();
  f.features = extractor_.extract(gray, in.depth_m, camera_,
                                  dynamic.empty() ? cv::Mat() : cv::Mat(dynamic == 0));
  if (filter_) filter_->flagDynamic(in, &f.features);
  // Kept for local-map tracking: map points behind it are occluded, not missed.
  if (dynamic.rows == camera_.height && dynamic.cols == camera_.width &&
      dynamic.type() == CV_8UC1) {
    f.dynamic_mask = dynamic;
    f.depth_m = in.depth_m;
  }
  f.grid = vision::FeatureGrid(f.features, camera_.width, camera_.height);
  f.resetMatches();
  f.global_descriptor = Relocalizer::globalDescriptor(gray);
  r.features = static_cast<int>(f.features.size());
  r.depth_features = depthFeatures(f);
  r.extract_ms = msSince(t_start);
  // The gyro's turn since the last frame, and since the last tracked one (a frame without
  // a prior breaks the chain).
  const std::optional<SO3> R_last_cur =
      params_.tracker.use_gyro ? in.gyro_R_prev_cur : std::optional<SO3>();
  if (R_last_cur && gyro_since_good_)
    gyro_since_good_ = *gyro_since_good_ * *R_last_cur;
  else
    gyro_since_good_.reset();

  if (state_ == TrackingState::kNotInitialized) {
    f.T_cam_world = SE3();
    if (r.depth_features >= params_.tracker.min_init_points) {
      const auto t0 = Clock::now();
      const KeyFrameId kf = mapper_.insertKeyFrame(&f);
      f.ref_kf = ref_kf_ = kf;
      last_kf_index_ = f.index;
      segment_keyframes_ = 1;
      enqueueKeyFrame(kf);
      r.keyframe_ms = msSince(t0);
      r.tracked = r.keyframe = true;
      r.inliers = f.numInliers();
      setState(TrackingState::kOk, f,
               "map initialized with " + std::to_string(r.inliers) + " points from depth");
    }
  } else {
    // The last frame's pose follows its reference keyframe through bundle adjustment.
    if (has_last_) {
      auto lk = map_.lock();
      if (const auto pose = map_.keyFramePose(last_.ref_kf)) {
        // old world -> new world near the reference keyframe (BA, or a loop that moved it).
        const SE3 moved = last_kf_pose_.inverse() * *pose;
        last_.T_cam_world = last_.T_cam_world * moved;
        last_kf_pose_ = *pose;
        // The recent poses (and a prediction across a loss) move with it: a loop that moved
        // the map by metres just before a loss must not leave the restart at the old place.
        if (params_.tracker.history_follows_map) {
          for (TrackedPose& h : history_) h.T_cam_world = h.T_cam_world * moved;
          if (has_prediction_) predict_base_ = predict_base_ * moved;
          if (has_good_) good_.T_cam_world = good_.T_cam_world * moved;
        }
      }
    }
    auto t0 = Clock::now();
    bool ok = false;
    std::string why;
    const bool was_lost = state_ == TrackingState::kLost;
    int reloc_inliers = 0;
    bool resumed = false;
    if (!was_lost) {
      // With a gyro the turn is known even without a velocity (after a re-initialization).
      if (has_velocity_ || (R_last_cur && last_tracked_)) ok = trackMotionModel(&f, R_last_cur);
      if (!ok) ok = trackReferenceKeyFrame(&f);
      if (!ok)
        why = "too few matches (" + std::to_string(f.numInliers()) + ") from " +
              std::to_string(r.features) + " features";
    } else {
      if (params_.tracker.resume_from_prediction) ok = resumed = resumeFromPrediction(&f);
      if (!ok) {
        reloc_inliers = relocalizer_.relocalize(map_, &f);
        ok = reloc_inliers > 0;
        if (ok && !plausibleRelocalization(f)) ok = false;
        if (ok) last_reloc_index_ = f.index;
      }
    }
    r.motion_ms = msSince(t0);
    t0 = Clock::now();
    int matches = 0;
    if (ok) {
      ok = trackLocalMap(&f, &matches, resumed || f.index - last_reloc_index_ < 2);
      if (!ok) why = "local map gave " + std::to_string(f.numInliers()) + " inliers";
    }
    r.local_map_ms = msSince(t0);
    r.matches = matches;
    if (ok && resumed) {
      r.resumed = true;
      setState(TrackingState::kOk, f,
               "resumed from the predicted pose after " + std::to_string(lost_frames_) +
                   " lost frames with " + std::to_string(f.numInliers()) + " inliers");
    }
    if (ok) {
      r.relocalized = was_lost && !resumed;
      if (r.relocalized) {
        probation_left_ = params_.tracker.reloc_probation_frames;
        setState(TrackingState::kRelocalizing, f,
                 "relocalized against keyframe " + std::to_string(f.ref_kf) + " with " +
                     std::to_string(f.numInliers()) + " inliers");
      }
      if (state_ == TrackingState::kRelocalizing && probation_left_-- <= 0)
        setState(TrackingState::kOk, f, "tracking stable after relocalization");
      has_velocity_ = has_last_ && last_tracked_;
      if (has_velocity_) velocity_ = f.T_cam_world * last_.T_cam_world.inverse();
      r.tracked = true;
      r.inliers = f.numInliers();
      for (size_t i = 0; i < f.points.size(); ++i)
        r.depth_inliers += f.points[i] != kNoId && !f.outlier[i] && f.features.depth[i] > 0;
      if (needKeyFrame(f)) {
        const auto tk = Clock::now();
        const KeyFrameId kf = mapper_.insertKeyFrame(&f);
        f.ref_kf = ref_kf_ = kf;
        last_kf_index_ = f.index;
        ++segment_keyframes_;
        enqueueKeyFrame(kf);
        r.keyframe = true;
        r.keyframe_ms = msSince(tk);
      }
    } else {
      handleLoss(&f, &r, was_lost, why);
    }
  }
  if (f.ref_kf == kNoId) f.ref_kf = ref_kf_;
  {
    auto lk = map_.lock();
    const auto ref_pose = map_.keyFramePose(f.ref_kf);
    last_kf_pose_ = ref_pose ? *ref_pose : SE3();
    if (const KeyFrame* rk = map_.keyFrame(f.ref_kf)) r.segment = rk->segment;
  }
  r.state = state_;
  r.T_cam_world = f.T_cam_world;
  r.ref_kf = f.ref_kf;
  r.T_cam_ref = f.T_cam_world * last_kf_pose_.inverse();
  if (r.relocalized) history_.clear();  // the pose may have jumped into another segment
  if (r.tracked || r.reinit) {
    history_.push_back({f.t_ns, f.T_cam_world});
    if (history_.size() > 10) history_.pop_front();
    gyro_since_good_ = SO3();
    has_good_ = false;
  } else if (has_last_ && last_tracked_) {
    good_ = std::move(last_);  // the frame to resume from while lost
    has_good_ = true;
  }
  last_tracked_ = r.tracked || r.reinit;  // the pose is tied to the map
  last_ = std::move(f);
  has_last_ = true;
  r.total_ms = msSince(t_start);
  r.total_cpu_ms = (1e3 * threadCpuSeconds()) - cpu_start;
  return r;
}

bool Tracker::plausibleRelocalization(const Frame& f) {
  const TrackerParams& tp = params_.tracker;
  if (!(tp.reloc_gate_m > 0) || !has_good_) return true;
  const double lost_s = nsToSeconds(f.t_ns - good_.t_ns);
  if (lost_s > tp.reloc_gate_s) return true;
  const double jump_m =
      (f.T_cam_world.inverse().translation() - good_.T_cam_world.inverse().translation()).norm();
  const double bound_m = tp.reloc_gate_m + tp.reloc_gate_speed_mps * lost_s;
  if (jump_m <= bound_m) return true;
  ++relocs_refused_;
  if (log_) {
    std::ostringstream os;
    os << "slam: frame " << f.index << " (t " << formatSeconds(f.t_ns)
       << "): relocalization against keyframe " << f.ref_kf << " refused: " << jump_m
       << " m from the last tracked pose after " << lost_s << " s lost (bound " << bound_m << " m)";
    log_(os.str());
  }
  return false;
}

void Tracker::enqueueKeyFrame(KeyFrameId kf) {
  mapper_.enqueue(kf);
  if (segment_keyframes_ <= params_.tracker.sync_keyframes) mapper_.waitIdle();
}

int Tracker::depthFeatures(const Frame& f) const {
  int n = 0;
  for (size_t i = 0; i < f.features.size(); ++i)
    if (f.features.depth[i] > 0 && !f.features.dynamic[i]) ++n;
  return n;
}

void Tracker::handleLoss(Frame* f, FrameResult* r, bool was_lost, const std::string& why) {
  const TrackerParams& tp = params_.tracker;
  if (!was_lost) {
    setState(TrackingState::kLost, *f, why);
    lost_frames_ = 0;
    mappable_lost_ = 0;
    startPrediction();
  }
  ++lost_frames_;
  has_velocity_ = false;
  f->resetMatches();
  f->T_cam_world = predictLostPose(f->t_ns);
  f->ref_kf = has_last_ ? last_.ref_kf : ref_kf_;
  if (!tp.reinit) return;
  // Relocalization has its chance on frames that could start a map (a covered lens does not
  // count); then a new segment starts here. 1 ms slack: frame times are rounded to ns.
  const int with_depth = r->depth_features;  // counted when the frame was extracted
  if (with_depth < tp.min_reinit_points) return;
  if (mappable_lost_++ == 0) mappable_t_ns_ = f->t_ns;
  const bool waited = mappable_lost_ >= tp.reinit_after_frames ||
                      f->t_ns - mappable_t_ns_ >= secondsToNs(tp.reinit_after_s) - 1000000;
  if (!waited) return;
  const auto t0 = Clock::now();
  f->new_segment = true;  // parent: the keyframe tracking was last relative to
  const KeyFrameId kf = mapper_.insertKeyFrame(f);
  f->new_segment = false;
  f->ref_kf = ref_kf_ = kf;
  last_kf_index_ = f->index;
  segment_keyframes_ = 1;
  enqueueKeyFrame(kf);
  r->keyframe_ms = msSince(t0);
  r->keyframe = r->reinit = true;
  r->inliers = f->numInliers();
  ++reinits_;
  // The motion before the loss goes on (e.g. through a turn).
  has_velocity_ = has_prediction_ && has_last_;
  if (has_velocity_) velocity_ = f->T_cam_world * last_.T_cam_world.inverse();
  int segment = 0;
  {
    auto lk = map_.lock();
    if (const KeyFrame* k = map_.keyFrame(kf)) segment = k->segment;
  }
  std::ostringstream os;
  os << "re-initialized after " << lost_frames_ << " lost frames (" << mappable_lost_
     << " with depth to map): new map segment " << segment << " with " << r->inliers
     << " points from depth (" << with_depth << " keypoints with depth) at the predicted pose";
  setState(TrackingState::kOk, *f, os.str());
}

SE3 Tracker::predictLostPose(TimeNs t_ns) const {
  // The constant-velocity prediction from the recent motion, for a while; then it holds.
  SE3 T = has_last_ ? last_.T_cam_world : SE3();
  if (has_prediction_) {
    const double dt =
        std::min(nsToSeconds(t_ns - predict_base_t_ns_), params_.tracker.max_predict_s);
    T = SE3::exp(predict_twist_ * dt) * predict_base_;
  }
  // The gyro knows the turn better than any extrapolation (turns start and stop).
  if (gyro_since_good_ && !history_.empty())
    T = turnedPose(history_.back().T_cam_world, *gyro_since_good_, T.inverse().translation());
  return T;
}

bool Tracker::resumeFromPrediction(Frame* f) {
  if (!has_good_ || !gyro_since_good_ || history_.empty()) return false;
  if (nsToSeconds(f->t_ns - history_.back().t_ns) > params_.tracker.max_predict_s) return false;
  f->T_cam_world = predictLostPose(f->t_ns);
  f->resetMatches();
  if (searchLastFrame(good_, f, params_.tracker.resume_window_px) <
      params_.tracker.min_motion_matches)
    return false;
  return optimizeAndDiscard(f) >= params_.tracker.min_pose_inliers;
}

void Tracker::startPrediction() {
  // The frames just before a loss are often tracked badly (a jump of several times the
  // usual step): they are left out, and the velocity is the mean over the rest.
  has_prediction_ = false;
  size_t end = history_.size();
  if (end < 3) return;
  auto step = [&](size_t k, double* mps, double* dps) {
    const double dt = std::max(1e-3, nsToSeconds(history_[k].t_ns - history_[k - 1].t_ns));
    const SE3 d = history_[k].T_cam_world * history_[k - 1].T_cam_world.inverse();
    *mps = d.translation().norm() / dt;
    *dps = d.so3().log().norm() * 180.0 / 3.14159265358979323846 / dt;
  };
  std::vector<double> mps(end - 1), dps(end - 1);
  for (size_t k = 1; k < end; ++k) step(k, &mps[k - 1], &dps[k - 1]);
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double med_m = median(mps), med_d = median(dps);
  for (int dropped = 0; end >= 3 && dropped < 3; ++dropped) {
    if (mps[end - 2] <= 2.0 * med_m + 0.5 && dps[end - 2] <= 2.0 * med_d + 20.0) break;
    --end;
  }
  const TrackedPose& first = history_.front();
  const TrackedPose& base = history_[end - 1];
  const double span = nsToSeconds(base.t_ns - first.t_ns);
  if (!(span > 0)) return;
  predict_base_ = base.T_cam_world;
  predict_base_t_ns_ = base.t_ns;
  predict_twist_ = (base.T_cam_world * first.T_cam_world.inverse()).log() / span;
  has_prediction_ = true;
}

int Tracker::searchLastFrame(const Frame& from, Frame* f, double window) {
  auto lk = map_.lock();
  std::vector<int> best_dist(f->features.size(), 257);
  int n = 0;
  for (size_t i = 0; i < from.points.size(); ++i) {
    const PointId p = from.points[i];
    if (p == kNoId || from.outlier[i]) continue;
    const MapPoint* mp = map_.point(p);
    if (!mp) continue;
    const Eigen::Vector3d pc = f->T_cam_world * mp->p_world;
    if (pc.z() <= 0) continue;
    const Eigen::Vector3d proj = projectStereo(K_, pc);
    if (proj.x() < 0 || proj.y() < 0 || proj.x() >= K_.width || proj.y() >= K_.height) continue;
    const int oct = from.features.keypoints[i].octave;
    const double radius = window * std::sqrt(level_sigma2_[oct]);
    int best = params_.tracker.max_descriptor_distance + 1, best_j = -1;
    for (int j : f->grid.inArea(f->features, proj.x(), proj.y(), radius, oct - 1, oct + 1)) {
      if (f->features.depth[j] > 0 && std::abs(proj.z() - f->features.u_right[j]) > radius)
        continue;
      const int d = vision::descriptorDistance(mp->descriptor.ptr<uint8_t>(),
                                               f->features.descriptors.ptr<uint8_t>(j));
      if (d < best) {
        best = d;
        best_j = j;
      }
    }
    if (best_j < 0 || best >= best_dist[best_j]) continue;
    if (f->points[best_j] == kNoId) ++n;
    best_dist[best_j] = best;
    f->points[best_j] = p;
  }
  return n;
}

bool Tracker::trackMotionModel(Frame* f, const std::optional<SO3>& R_last_cur) {
  f->T_cam_world = has_velocity_ ? velocity_ * last_.T_cam_world : last_.T_cam_world;
  // The gyro's turn, the constant velocity's position.
  if (R_last_cur)
    f->T_cam_world =
        turnedPose(last_.T_cam_world, *R_last_cur, f->T_cam_world.inverse().translation());
  f->resetMatches();
  int n = searchLastFrame(last_, f, params_.tracker.motion_window_px);
  if (n < params_.tracker.min_motion_matches) {
    f->resetMatches();
    n = searchLastFrame(last_, f, 2.0 * params_.tracker.motion_window_px);
  }
  if (n < params_.tracker.min_motion_matches) return false;
  return optimizeAndDiscard(f) >= params_.tracker.min_pose_inliers;
}

bool Tracker::trackReferenceKeyFrame(Frame* f) {
  f->resetMatches();
  f->T_cam_world = last_.T_cam_world;
  std::vector<vision::Match> matches;
  std::vector<PointId> kf_points;
  {
    auto lk = map_.lock();
    const KeyFrame* kf = map_.keyFrame(ref_kf_);
    if (!kf) {
      const auto ids = map_.keyFrameIds();
      if (ids.empty()) return false;
      kf = map_.keyFrame(ids.back());
      ref_kf_ = kf->id;
    }
    cv::Mat desc;
    for (size_t i = 0; i < kf->points.size(); ++i) {
      if (kf->points[i] == kNoId || !map_.point(kf->points[i])) continue;
      desc.push_back(kf->features.descriptors.row(static_cast<int>(i)));
      kf_points.push_back(kf->points[i]);
    }
    std::vector<int> rows;
    for (size_t i = 0; i < f->features.size(); ++i)
      if (!f->features.dynamic[i]) rows.push_back(static_cast<int>(i));
    vision::MatcherParams mp;
    mp.max_distance = 64;
    mp.ratio = 0.75;
    matches = vision::matchBruteForce(f->features.descriptors, rows, desc, mp);
  }
  if (static_cast<int>(matches.size()) < 15) return false;
  for (const auto& m : matches) f->points[m.a] = kf_points[m.b];
  return optimizeAndDiscard(f) >= params_.tracker.min_pose_inliers;
}

int Tracker::optimizeAndDiscard(Frame* f) {
  std::vector<PoseObservation> obs;
  std::vector<int> idx;
  {
    auto lk = map_.lock();
    for (size_t i = 0; i < f->points.size(); ++i) {
      if (f->points[i] == kNoId) continue;
      const MapPoint* mp = map_.point(f->points[i]);
      if (!mp) {
        f->points[i] = kNoId;
        continue;
      }
      PoseObservation o;
      o.p_world = mp->p_world;
      o.uv = f->features.undist[i];
      o.has_right = f->features.depth[i] > 0;
      o.u_right = f->features.u_right[i];
      o.sigma2 = level_sigma2_[f->features.keypoints[i].octave];
      obs.push_back(o);
      idx.push_back(static_cast<int>(i));
    }
  }
  if (obs.size() < 3) return 0;
  const auto res = optimizePose(f->T_cam_world, obs, K_, params_.tracker.pose);
  f->T_cam_world = res.T_cam_world;
  for (size_t k = 0; k < idx.size(); ++k) {
    if (!res.inlier[k]) {
      f->points[idx[k]] = kNoId;
      f->outlier[idx[k]] = 0;
    }
  }
  return res.num_inliers;
}

bool Tracker::trackLocalMap(Frame* f, int* matches, bool after_reloc) {
  {
    auto lk = map_.lock();
    // Local keyframes: those sharing points with the frame, then their best neighbours.
    std::unordered_map<KeyFrameId, int> counts;
    for (size_t i = 0; i < f->points.size(); ++i) {
      if (f->points[i] == kNoId) continue;
      const MapPoint* mp = map_.point(f->points[i]);
      if (!mp) {
        f->points[i] = kNoId;
        continue;
      }
      for (const auto& [kf, idx] : mp->observations) ++counts[kf];
    }
    std::vector<std::pair<int, KeyFrameId>> ranked;
    for (const auto& [kf, c] : counts) ranked.emplace_back(c, kf);
    std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second > b.second;
    });
    if (ranked.empty()) return false;
    f->ref_kf = ref_kf_ = ranked.front().second;
    const size_t cap = static_cast<size_t>(params_.tracker.max_local_keyframes);
    std::vector<KeyFrameId> local;
    std::unordered_set<KeyFrameId> in_local;
    for (const auto& [c, kf] : ranked) {
      if (local.size() >= cap) break;
      if (in_local.insert(kf).second) local.push_back(kf);
    }
    for (size_t k = 0; k < local.size() && local.size() < cap; ++k) {
      const KeyFrame* kf = map_.keyFrame(local[k]);
      if (!kf) continue;
      for (KeyFrameId n : kf->bestCovisible(10)) {
        if (local.size() >= cap) break;
        if (in_local.insert(n).second) local.push_back(n);
      }
      if (k > 20) break;  // neighbours of the strongest ones only
    }
    // Local points not yet matched, projected and searched.
    std::unordered_set<PointId> done(f->points.begin(), f->points.end());
    std::vector<int> best_dist(f->features.size(), 257);
    const Eigen::Vector3d C = f->T_cam_world.inverse().translation();
    const int levels = params_.orb.num_levels;
    const double log_sf = std::log(params_.orb.scale_factor);
    for (KeyFrameId kid : local) {
      const KeyFrame* kf = map_.keyFrame(kid);
      if (!kf) continue;
      for (PointId p : kf->points) {
        if (p == kNoId || !done.insert(p).second) continue;
        MapPoint* mp = map_.point(p);
        if (!mp) continue;
        const Eigen::Vector3d pc = f->T_cam_world * mp->p_world;
        if (pc.z() <= 0) continue;
        const Eigen::Vector3d proj = projectStereo(K_, pc);
        if (proj.x() < 0 || proj.y() < 0 || proj.x() >= K_.width || proj.y() >= K_.height) continue;
        const Eigen::Vector3d po = mp->p_world - C;
        const double dist = po.norm();
        if (dist < 0.8 * mp->min_distance || dist > 1.2 * mp->max_distance) continue;
        const double view_cos = po.dot(mp->normal) / dist;
        if (view_cos < 0.5) continue;
        // Behind a moving person: occluded, so only counted as visible if it is found anyway
        // (the static points behind people would otherwise lose their found ratio in a crowd
        // and be culled). The search itself is unchanged.
        const bool occluded =
            params_.tracker.occlusion_aware &&
            f->occludedByDynamic(proj.x(), proj.y(), pc.z(), params_.tracker.occlusion_margin_m);
        const int level = mp->predictLevel(dist, log_sf, levels);
        if (!occluded) ++mp->visible;
        double radius = (view_cos > 0.998 ? 2.5 : 4.0) * params_.tracker.local_map_window_px / 4.0 *
                        std::sqrt(level_sigma2_[level]);
        if (after_reloc) radius *= 2.5;
        int best = 257, second = 257, best_j = -1, best_level = -1, second_level = -1;
        for (int j : f->grid.inArea(f->features, proj.x(), proj.y(), radius, level - 1, level)) {
          if (f->points[j] != kNoId) continue;
          if (f->features.depth[j] > 0 && std::abs(proj.z() - f->features.u_right[j]) > radius)
            continue;
          const int d = vision::descriptorDistance(mp->descriptor.ptr<uint8_t>(),
                                                   f->features.descriptors.ptr<uint8_t>(j));
          if (d < best) {
            second = best;
            second_level = best_level;
            best = d;
            best_j = j;
            best_level = f->features.keypoints[j].octave;
          } else if (d < second) {
            second = d;
            second_level = f->features.keypoints[j].octave;
          }
        }
        if (best_j < 0 || best > params_.tracker.max_descriptor_distance) continue;
        if (best_level == second_level && best > 0.8 * second) continue;
        if (best >= best_dist[best_j]) continue;
        best_dist[best_j] = best;
        f->points[best_j] = p;
        if (occluded) ++mp->visible;
      }
    }
  }
  int n = 0;
  for (PointId p : f->points) n += p != kNoId;
  *matches = n;
  const int inliers = optimizeAndDiscard(f);
  {
    auto lk = map_.lock();
    for (PointId p : f->points)
      if (p != kNoId)
        if (MapPoint* mp = map_.point(p)) ++mp->found;
  }
  const int need = after_reloc ? std::max(50, params_.tracker.min_local_map_inliers)
                               : params_.tracker.min_local_map_inliers;
  return inliers >= need;
}

bool Tracker::needKeyFrame(const Frame& f) const {
  auto lk = map_.lock();
  const int nkf = static_cast<int>(map_.numKeyFrames());
  const int max_frames = params_.tracker.keyframe_max_frames;
  if (f.index - last_reloc_index_ < max_frames && nkf > max_frames) return false;
  int ref_tracked = 0;
  // A young map (or segment) has few points seen twice yet.
  const bool young = nkf <= 2 || segment_keyframes_ <= 2;
  if (const KeyFrame* rk = map_.keyFrame(ref_kf_)) {
    const int min_obs = young ? 2 : 3;
    for (PointId p : rk->points)
      if (p != kNoId && map_.observationWeight(p) >= min_obs) ++ref_tracked;
  }
  int tracked_close = 0, untracked_close = 0;
  for (size_t i = 0; i < f.features.size(); ++i) {
    const float d = f.features.depth[i];
    if (d <= 0 || d > params_.tracker.close_depth_m || f.features.dynamic[i]) continue;
    if (f.points[i] != kNoId)
      ++tracked_close;
    else
      ++untracked_close;
  }
  const bool need_close = tracked_close < params_.tracker.keyframe_close_tracked &&
                          untracked_close > params_.tracker.keyframe_close_untracked;
  const double ratio = nkf < 2 || segment_keyframes_ < 2 ? 0.4 : params_.tracker.keyframe_ref_ratio;
  const int inliers = f.numInliers();
  const bool c1a = f.index - last_kf_index_ >= max_frames;
  const bool c1b = mapper_.idle();
  const bool c1c = inliers < 0.25 * ref_tracked || need_close;
  const bool c2 = (inliers < ratio * ref_tracked || need_close) && inliers > 15;
  return (c1a || c1b || c1c) && c2;
}

}  // namespace wayfinder::slam
