#include <wayfinder/slam/loop_closer.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <queue>
#include <set>
#include <sstream>
#include <unordered_map>
#include <unordered_set>
#include <wayfinder/core/error.h>
#include <wayfinder/slam/bundle_adjuster.h>
#include <wayfinder/slam/pose_graph.h>
#include <wayfinder/slam/pose_optimizer.h>
#include <wayfinder/vision/feature_matcher.h>

namespace wayfinder::slam {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
constexpr double kPi = 3.14159265358979323846;

double rotationDeg(const SE3& a, const SE3& b) {
  const Eigen::Quaterniond d = a.quaternion().conjugate() * b.quaternion();
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w())) * 180.0 / kPi;
}

PoseObservation observationOf(const vision::Features& f, int i, const Eigen::Vector3d& p_world,
                              const std::vector<double>& level_sigma2) {
  PoseObservation o;
  o.p_world = p_world;
  o.uv = f.undist[i];
  o.has_right = f.depth[i] > 0;
  o.u_right = o.has_right ? f.u_right[i] : -1.0;
  o.sigma2 = level_sigma2.at(f.keypoints[i].octave);
  return o;
}
// A loop candidate and its best covisible neighbours: the loop side.
std::vector<KeyFrameId> loopSide(const Map& map, KeyFrameId cand_id, int neighbours) {
  std::vector<KeyFrameId> side = map.keyFrame(cand_id)->bestCovisible(neighbours);
  side.insert(side.begin(), cand_id);
  return side;
}

// The distinct live points seen by these keyframes.
std::vector<PointId> pointsOf(const Map& map, const std::vector<KeyFrameId>& keyframes) {
  std::vector<PointId> points;
  std::unordered_set<PointId> seen;
  for (KeyFrameId id : keyframes)
    if (const KeyFrame* kf = map.keyFrame(id))
      for (PointId p : kf->points)
        if (p != kNoId && map.point(p) && seen.insert(p).second) points.push_back(p);
  return points;
}

}  // namespace

std::string LoopCloserParams::validate() const {
  std::ostringstream os;
  if (min_matches < 6) os << "loop.min_matches must be >= 6; ";
  if (max_descriptor_distance < 0 || max_descriptor_distance > 256)
    os << "loop.max_descriptor_distance must be in [0, 256]; ";
  if (ransac_iterations < 1) os << "loop.ransac_iterations must be >= 1; ";
  if (!(ransac_reprojection_px > 0)) os << "loop.ransac_reprojection_px must be > 0; ";
  if (min_pnp_inliers < 6) os << "loop.min_pnp_inliers must be >= 6; ";
  if (min_inliers < min_pnp_inliers) os << "loop.min_inliers must be >= min_pnp_inliers; ";
  if (loop_neighbours < 0) os << "loop.loop_neighbours must be >= 0; ";
  if (!(search_radius_px > 0)) os << "loop.search_radius_px must be > 0; ";
  if (!(max_correction_m >= 0) || !(max_correction_ratio >= 0))
    os << "loop.max_correction_m and max_correction_ratio must be >= 0; ";
  if (!(max_correction_deg > 0 && max_correction_deg <= 180))
    os << "loop.max_correction_deg must be in (0, 180]; ";
  if (!(min_path_to_separation >= 0)) os << "loop.min_path_to_separation must be >= 0; ";
  if (!(min_turn_deg >= 0)) os << "loop.min_turn_deg must be >= 0; ";
  if (essential_min_weight < 1) os << "loop.essential_min_weight must be >= 1; ";
  if (!(loop_edge_weight > 0)) os << "loop.loop_edge_weight must be > 0; ";
  if (!(segment_extra_m >= 0) || !(segment_extra_deg >= 0))
    os << "loop.segment_extra_m and segment_extra_deg must be >= 0; ";
  if (!(segment_link_weight > 0)) os << "loop.segment_link_weight must be > 0; ";
  if (pose_graph_iterations < 1) os << "loop.pose_graph_iterations must be >= 1; ";
  if (cooldown_keyframes < 0) os << "loop.cooldown_keyframes must be >= 0; ";
  if (drift_min_weight < 1) os << "loop.drift_min_weight must be >= 1; ";
  if (!(merge_confirm_m >= 0) || !(merge_agree_m > 0) || !(merge_agree_deg > 0))
    os << "loop.merge_confirm_m must be >= 0, merge_agree_m and merge_agree_deg > 0; ";
  if (confirm_keyframes < 0 || merge_confirm_keyframes < 0 || !(confirm_agree_m > 0) ||
      !(confirm_agree_deg > 0))
    os << "loop.confirm_keyframes and merge_confirm_keyframes must be >= 0, confirm_agree_m and "
          "confirm_agree_deg > 0; ";
  if (!(ambiguity_m >= 0) || !(ambiguity_deg > 0))
    os << "loop.ambiguity_m must be >= 0 and loop.ambiguity_deg > 0; ";
  if (global_ba_iterations < 0) os << "loop.global_ba_iterations must be >= 0; ";
  if (bridge_keyframes < 0) os << "loop.bridge_keyframes must be >= 0; ";
  return os.str();
}

LoopCloser::LoopCloser(Map& map, const SlamParams& params, const StereoIntrinsics& K,
                       std::vector<double> level_sigma2, std::shared_ptr<LoopDetector> detector)
    : map_(map),
      params_(params),
      K_(K),
      level_sigma2_(std::move(level_sigma2)),
      detector_(std::move(detector)) {
  WF_ASSERT(detector_, "LoopCloser needs a LoopDetector");
}

LoopStats LoopCloser::stats() const {
  std::lock_guard<std::mutex> lk(stats_mutex_);
  return stats_;
}

double LoopCloser::pathLength(KeyFrameId from, KeyFrameId to, double* turn_deg,
                              double* turn_sum_deg) const {
  // Keyframe ids grow along the trajectory; culled ones are skipped.
  std::vector<KeyFrameId> ids = map_.keyFrameIds();
  std::sort(ids.begin(), ids.end());
  double len = 0, turn_sum = 0, turn_away = 0;
  const KeyFrame* prev = nullptr;
  const KeyFrame* first = nullptr;
  for (KeyFrameId id : ids) {
    if (id < std::min(from, to) || id > std::max(from, to)) continue;
    const KeyFrame* k = map_.keyFrame(id);
    if (!first) first = k;
    if (prev) {
      len += (k->centre() - prev->centre()).norm();
      turn_sum += rotationDeg(prev->T_cam_world, k->T_cam_world);
      turn_away = std::max(turn_away, rotationDeg(first->T_cam_world, k->T_cam_world));
    }
    prev = k;
  }
  if (turn_deg) *turn_deg = turn_away;
  if (turn_sum_deg) *turn_sum_deg = turn_sum;
  return len;
}

int LoopCloser::confirmedBy(KeyFrameId kf, KeyFrameId cand, const SE3& correction, int n) const {
  const KeyFrame* k = map_.keyFrame(kf);
  const KeyFrame* c = map_.keyFrame(cand);
  if (!k || !c || n <= 0) return 0;
  std::vector<KeyFrameId> ids = map_.keyFrameIds();
  std::sort(ids.begin(), ids.end());
  // The candidate's place: itself, its covisible neighbours, its neighbours along the way.
  std::vector<KeyFrameId> place = loopSide(map_, cand, params_.loop.loop_neighbours);
  const auto at = std::lower_bound(ids.begin(), ids.end(), cand);
  for (int d = 1; d <= 2; ++d) {
    if (at - ids.begin() >= d) place.push_back(*(at - d));
    if (ids.end() - at > d) place.push_back(*(at + d));
  }
  std::vector<KeyFrameId> tried;
  for (KeyFrameId id : place)
    if (id != kf && std::find(tried.begin(), tried.end(), id) == tried.end() &&
        map_.keyFrame(id)->segment == c->segment)
      tried.push_back(id);
  int confirmed = 0;
  for (auto it = std::lower_bound(ids.begin(), ids.end(), kf);
       it != ids.begin() && confirmed < n;) {
    const KeyFrame* p = map_.keyFrame(*--it);
    if (p->segment != k->segment) break;
    if (std::find(tried.begin(), tried.end(), *it) != tried.end()) continue;
    bool agrees = false;
    for (KeyFrameId q : tried) {
      const Verification v = verify(*it, q);
      if (!v.ok) continue;
      const SE3 corr_p = v.T_cam_world.inverse() * p->T_cam_world;  // old -> new world
      const Eigen::Vector3d C = p->centre();
      if ((corr_p * C - correction * C).norm() <= params_.loop.confirm_agree_m &&
          rotationDeg(corr_p, correction) <= params_.loop.confirm_agree_deg) {
        agrees = true;
        break;
      }
    }
    if (!agrees) break;
    ++confirmed;
  }
  return confirmed;
}

double LoopCloser::driftPath(KeyFrameId from, KeyFrameId to) const {
  // Dijkstra over the keyframes: consecutive ids (the trajectory), covisibility of at least
  // drift_min_weight shared points and closed loops join keyframes, each as long as the
  // distance between the two centres (a loop edge: its measured translation).
  std::vector<KeyFrameId> ids = map_.keyFrameIds();
  std::sort(ids.begin(), ids.end());
  std::unordered_map<KeyFrameId, std::vector<std::pair<KeyFrameId, double>>> adj;
  auto link = [&](KeyFrameId a, KeyFrameId b, double len) {
    adj[a].emplace_back(b, len);
    adj[b].emplace_back(a, len);
  };
  auto dist = [&](KeyFrameId a, KeyFrameId b) {
    return (map_.keyFrame(a)->centre() - map_.keyFrame(b)->centre()).norm();
  };
  for (size_t i = 1; i < ids.size(); ++i) link(ids[i - 1], ids[i], dist(ids[i - 1], ids[i]));
  for (KeyFrameId id : ids)
    for (const auto& [nb, w] : map_.keyFrame(id)->covisibility)
      if (nb > id && w >= params_.loop.drift_min_weight && map_.keyFrame(nb))
        link(id, nb, dist(id, nb));
  for (const LoopEdge& e : loop_edges_)
    if (map_.keyFrame(e.from) && map_.keyFrame(e.to))
      link(e.from, e.to, e.T_from_to.translation().norm());
  std::unordered_map<KeyFrameId, double> best;
  using Item = std::pair<double, KeyFrameId>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  best[from] = 0;
  queue.push({0.0, from});
  while (!queue.empty()) {
    const auto [d, id] = queue.top();
    queue.pop();
    if (id == to) return d;
    if (d > best[id]) continue;
    for (const auto& [nb, len] : adj[id]) {
      auto it = best.find(nb);
      if (it != best.end() && it->second <= d + len) continue;
      best[nb] = d + len;
      queue.push({d + len, nb});
    }
  }
  return pathLength(from, to);
}

std::vector<KeyFrameId> LoopCloser::bridgeCandidates(KeyFrameId kf) const {
  const int n = params_.loop.bridge_keyframes;
  const KeyFrame* k = map_.keyFrame(kf);
  if (n <= 0 || !k) return {};
  std::vector<KeyFrameId> ids = map_.keyFrameIds();
  std::sort(ids.begin(), ids.end());
  // Back along the trajectory to the segment's first keyframe.
  auto it = std::lower_bound(ids.begin(), ids.end(), kf);
  int age = 0;
  const KeyFrame* start = nullptr;
  for (; it != ids.begin(); ++age) {
    const KeyFrame* p = map_.keyFrame(*--it);
    if (p->segment != k->segment) break;
    start = p;
  }
  if (!start || !start->segment_start || age > n || start->parent == kNoId) return {};
  const KeyFrame* parent = map_.keyFrame(start->parent);
  if (!parent || parent->segment == k->segment) return {};
  std::vector<KeyFrameId> out = loopSide(map_, start->parent, 5);
  const auto at = std::lower_bound(ids.begin(), ids.end(), start->parent);
  for (int d = 1; d <= 2 && at - ids.begin() >= d; ++d) out.push_back(*(at - d));
  std::erase_if(out, [&](KeyFrameId id) {
    const KeyFrame* c = map_.keyFrame(id);
    return !c || c->segment == k->segment;
  });
  return out;
}

LoopCloser::Verification LoopCloser::verify(KeyFrameId kf_id, KeyFrameId cand_id) const {
  Verification v;
  const KeyFrame* k = map_.keyFrame(kf_id);
  const KeyFrame* c = map_.keyFrame(cand_id);
  if (!k || !c) return v;
  const LoopCloserParams& lp = params_.loop;
  // 1. Descriptor matches between the keyframe's features and the candidate's points.
  std::vector<int> rows;
  for (size_t i = 0; i < k->features.size(); ++i)
    if (!k->features.dynamic[i]) rows.push_back(static_cast<int>(i));
  std::vector<PointId> cand_points;
  cv::Mat cand_desc;
  for (size_t i = 0; i < c->points.size(); ++i) {
    const MapPoint* mp = c->points[i] == kNoId ? nullptr : map_.point(c->points[i]);
    if (!mp || mp->descriptor.empty()) continue;
    cand_points.push_back(c->points[i]);
    cand_desc.push_back(mp->descriptor);
  }
  if (static_cast<int>(cand_points.size()) < lp.min_matches) return v;
  vision::MatcherParams mp;
  mp.max_distance = lp.max_descriptor_distance;
  mp.ratio = 0.75;
  const auto matches = vision::matchBruteForce(k->features.descriptors, rows, cand_desc, mp);
  if (static_cast<int>(matches.size()) < lp.min_matches) return v;
  // 2. EPnP RANSAC, then pose optimization with the depth residual on the inliers.
  std::vector<Eigen::Vector3d> pw;
  std::vector<Eigen::Vector2d> uv;
  for (const auto& m : matches) {
    pw.push_back(map_.point(cand_points[m.b])->p_world);
    uv.push_back(k->features.undist[m.a]);
  }
  const PnpResult pnp = solvePnpRansac(pw, uv, K_, lp.ransac_iterations, lp.ransac_reprojection_px,
                                       lp.min_pnp_inliers);
  if (!pnp.ok) return v;
  std::vector<PoseObservation> obs;
  std::vector<std::pair<int, PointId>> assoc;
  for (int idx : pnp.inliers) {
    const auto& m = matches[idx];
    obs.push_back(observationOf(k->features, m.a, pw[idx], level_sigma2_));
    assoc.emplace_back(m.a, cand_points[m.b]);
  }
  PoseOptimizationResult opt = optimizePose(pnp.T_cam_world, obs, K_, params_.tracker.pose);
  if (opt.num_inliers < lp.min_pnp_inliers) return v;
  // 3. Guided search: project the points of the candidate and its covisible neighbours.
  const std::vector<PointId> loop_points =
      pointsOf(map_, loopSide(map_, cand_id, lp.loop_neighbours));
  const SE3 T = opt.T_cam_world;
  const Eigen::Vector3d C = T.inverse().translation();
  std::vector<PointId> taken(k->features.size(), kNoId);
  std::vector<int> best_dist(k->features.size(), 257);
  const double sf = params_.orb.scale_factor;
  const int levels = params_.orb.num_levels;
  for (PointId p : loop_points) {
    const MapPoint* q = map_.point(p);
    if (q->descriptor.empty()) continue;
    const Eigen::Vector3d pc = T * q->p_world;
    if (pc.z() <= 0.1) continue;
    const Eigen::Vector3d proj = projectStereo(K_, pc);
    if (proj.x() < 0 || proj.y() < 0 || proj.x() >= K_.width || proj.y() >= K_.height) continue;
    const double dist = (q->p_world - C).norm();
    if (dist < 0.8 * q->min_distance || dist > 1.2 * q->max_distance) continue;
    const int level = q->predictLevel(dist, std::log(sf), levels);
    const double radius = lp.search_radius_px * std::pow(sf, level);
    int best = 257, second = 257, best_j = -1;
    for (int j : k->grid.inArea(k->features, proj.x(), proj.y(), radius, level - 1, level + 1)) {
      if (k->features.dynamic[j]) continue;
      const int d = vision::descriptorDistance(q->descriptor.ptr<uint8_t>(),
                                               k->features.descriptors.ptr<uint8_t>(j));
      if (d < best) {
        second = best;
        best = d;
        best_j = j;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_j < 0 || best > lp.max_descriptor_distance || best > 0.9 * second) continue;
    if (best >= best_dist[best_j]) continue;
    best_dist[best_j] = best;
    taken[best_j] = p;
  }
  // RANSAC inliers stay unless the search found a better point for their keypoint.
  for (const auto& [i, p] : assoc)
    if (taken[i] == kNoId) taken[i] = p;
  obs.clear();
  assoc.clear();
  for (size_t i = 0; i < taken.size(); ++i) {
    if (taken[i] == kNoId) continue;
    obs.push_back(observationOf(k->features, static_cast<int>(i), map_.point(taken[i])->p_world,
                                level_sigma2_));
    assoc.emplace_back(static_cast<int>(i), taken[i]);
  }
  opt = optimizePose(T, obs, K_, params_.tracker.pose);
  if (opt.num_inliers < lp.min_inliers) return v;
  v.ok = true;
  v.T_cam_world = opt.T_cam_world;
  for (size_t i = 0; i < assoc.size(); ++i)
    if (opt.inlier[i]) v.matches.push_back(assoc[i]);
  return v;
}

bool LoopCloser::process(KeyFrameId kf) {
  const auto t0 = Clock::now();
  std::vector<KeyFrameId> candidates;
  Verification v;
  KeyFrameId accepted = kNoId;
  LoopEvent ev;
  int rejected_geometry = 0, rejected_correction = 0, rejected_no_loop = 0;
  int rejected_ambiguous = 0, rejected_unconfirmed = 0, rejected_inconsistent = 0;
  std::vector<LoopEvent> refused, no_loops, ambiguous, unconfirmed, inconsistent;
  {
    auto lk = map_.lock();
    if (!map_.keyFrame(kf)) return false;
    candidates = detector_->detect(map_, kf);
    // A young segment is also tried against the place where tracking was lost.
    const std::vector<KeyFrameId> bridges = bridgeCandidates(kf);
    for (KeyFrameId b : bridges)
      if (std::find(candidates.begin(), candidates.end(), b) == candidates.end())
        candidates.push_back(b);
    if (kf - last_loop_kf_ <= params_.loop.cooldown_keyframes) candidates.clear();
    // Every candidate that passes all checks, in the detector's order.
    std::vector<std::pair<Verification, LoopEvent>> passing;
    for (KeyFrameId cand : candidates) {
      if (!map_.keyFrame(cand)) continue;
      Verification vc = verify(kf, cand);
      if (!vc.ok) {
        ++rejected_geometry;
        continue;
      }
      // A true loop corrects the drift accumulated since the candidate; a place that merely
      // looks the same (a repeated corridor) asks for a jump far beyond it. Drift accumulates
      // along the shortest way through the map, across earlier loops too.
      const KeyFrame* k = map_.keyFrame(kf);
      const KeyFrame* c = map_.keyFrame(cand);
      const SE3 T_world_new = vc.T_cam_world.inverse();
      LoopEvent ec;
      ec.keyframe = kf;
      ec.candidate = cand;
      ec.inliers = static_cast<int>(vc.matches.size());
      ec.correction_m = (T_world_new.translation() - k->centre()).norm();
      ec.correction_deg = rotationDeg(k->T_cam_world.inverse(), T_world_new);
      ec.path_m = pathLength(cand, kf, &ec.turn_deg, &ec.turn_sum_deg);
      ec.drift_path_m = driftPath(cand, kf);
      ec.merged_segments = k->segment != c->segment;
      ec.t_keyframe_ns = k->t_ns;
      ec.t_candidate_ns = c->t_ns;
      ec.T_cand_kf = c->T_cam_world * T_world_new;
      ec.T_cand_kf_before = c->T_cam_world * k->T_cam_world.inverse();
      ec.separation_m = ec.T_cand_kf.translation().norm();
      ec.bridge =
          ec.merged_segments && std::find(bridges.begin(), bridges.end(), cand) != bridges.end();
      if (!ec.bridge && ((!ec.merged_segments &&
                          ec.path_m < params_.loop.min_path_to_separation * ec.separation_m) ||
                         ec.turn_deg < params_.loop.min_turn_deg)) {
        ++rejected_no_loop;
        no_loops.push_back(ec);
        continue;
      }
      const double extra_m = ec.merged_segments ? params_.loop.segment_extra_m : 0.0;
      const double extra_deg = ec.merged_segments ? params_.loop.segment_extra_deg : 0.0;
      if (ec.correction_m >
              extra_m + std::max(params_.loop.max_correction_m,
                                 params_.loop.max_correction_ratio * ec.drift_path_m) ||
          ec.correction_deg > extra_deg + params_.loop.max_correction_deg) {
        ++rejected_correction;
        refused.push_back(ec);
        continue;
      }
      passing.emplace_back(std::move(vc), ec);
    }
    // Two passing candidates of one map segment that put the keyframe in different places are
    // two places looking alike (a door like the next one), and nothing says which is the true
    // one: none is closed. Candidates agreeing on the pose (neighbours of one place) are fine.
    const LoopCloserParams& lp = params_.loop;
    bool is_ambiguous = false;
    for (size_t i = 0; i < passing.size() && lp.ambiguity_m > 0; ++i)
      for (size_t j = i + 1; j < passing.size(); ++j) {
        const KeyFrame* ci = map_.keyFrame(passing[i].second.candidate);
        const KeyFrame* cj = map_.keyFrame(passing[j].second.candidate);
        if (ci->segment != cj->segment) continue;
        const SE3 Ti = passing[i].first.T_cam_world.inverse();
        const SE3 Tj = passing[j].first.T_cam_world.inverse();
        if ((Ti.translation() - Tj.translation()).norm() > lp.ambiguity_m ||
            rotationDeg(Ti, Tj) > lp.ambiguity_deg)
          is_ambiguous = true;
      }
    if (is_ambiguous) {
      rejected_ambiguous = static_cast<int>(passing.size());
      for (const auto& pc : passing) ambiguous.push_back(pc.second);
    } else {
      // The first passing candidate that the keyframes before this one confirm: one keyframe
      // matching a look-alike well is not enough; a true revisit is seen from several.
      for (auto& [vc, ec] : passing) {
        const int need = ec.merged_segments ? lp.merge_confirm_keyframes : lp.confirm_keyframes;
        if (need > 0) {
          const SE3 correction = vc.T_cam_world.inverse() * map_.keyFrame(kf)->T_cam_world;
          ec.confirmed_by = confirmedBy(kf, ec.candidate, correction, need);
          if (ec.confirmed_by < need) {
            ++rejected_inconsistent;
            inconsistent.push_back(ec);
            continue;
          }
        }
        v = std::move(vc);
        ev = ec;
        accepted = ev.candidate;
        break;
      }
    }
    // A loop between two map segments moves a whole segment whose pose was a prediction, so
    // no correction bound protects it; with merge_confirm_m > 0 it is closed only when an
    // earlier candidate between the same two segments, from a keyframe at least that far back
    // along the trajectory, asked for the same correction of the keyframe's segment.
    if (accepted != kNoId && ev.merged_segments && lp.merge_confirm_m > 0) {
      const KeyFrame* k = map_.keyFrame(kf);
      const int sa = k->segment, sb = map_.keyFrame(accepted)->segment;
      const SE3 correction = v.T_cam_world.inverse() * k->T_cam_world;  // old -> new world
      bool confirmed = false;
      for (const PendingMerge& pm : pending_merges_) {
        if (std::minmax(pm.segment_a, pm.segment_b) != std::minmax(sa, sb) ||
            !map_.keyFrame(pm.keyframe) || pathLength(pm.keyframe, kf) < lp.merge_confirm_m)
          continue;
        const Eigen::Vector3d c = k->centre();
        if ((pm.correction * c - correction * c).norm() <= lp.merge_agree_m &&
            rotationDeg(pm.correction, correction) <= lp.merge_agree_deg)
          confirmed = true;
      }
      if (!confirmed) {
        pending_merges_.push_back({sa, sb, kf, correction});
        if (pending_merges_.size() > 50) pending_merges_.erase(pending_merges_.begin());
        ++rejected_unconfirmed;
        unconfirmed.push_back(ev);
        accepted = kNoId;
      } else {
        std::erase_if(pending_merges_, [&](const PendingMerge& pm) {
          return std::minmax(pm.segment_a, pm.segment_b) == std::minmax(sa, sb);
        });
      }
    }
    if (accepted != kNoId) {
      ev.points_fused = closeLoop(kf, accepted, v);
      detector_->loopClosed(kf);
      last_loop_kf_ = kf;
    }
  }
  if (accepted != kNoId && params_.loop.global_ba_iterations > 0)
    globalBundleAdjust(map_, K_, params_.loop.global_ba_iterations, level_sigma2_,
                       params_.orb.scale_factor);
  else if (accepted != kNoId && params_.loop.local_ba)
    localBundleAdjust(map_, kf, K_, params_.mapper, level_sigma2_, params_.orb.scale_factor);
  const double ms = msSince(t0);
  std::lock_guard<std::mutex> slk(stats_mutex_);
  ++stats_.keyframes_checked;
  stats_.candidates += static_cast<int>(candidates.size());
  stats_.rejected_geometry += rejected_geometry;
  stats_.rejected_correction += rejected_correction;
  stats_.rejected_no_loop += rejected_no_loop;
  stats_.rejected_ambiguous += rejected_ambiguous;
  stats_.ambiguous.insert(stats_.ambiguous.end(), ambiguous.begin(), ambiguous.end());
  stats_.rejected_inconsistent += rejected_inconsistent;
  stats_.inconsistent.insert(stats_.inconsistent.end(), inconsistent.begin(), inconsistent.end());
  stats_.rejected_unconfirmed += rejected_unconfirmed;
  stats_.unconfirmed.insert(stats_.unconfirmed.end(), unconfirmed.begin(), unconfirmed.end());
  stats_.refused.insert(stats_.refused.end(), refused.begin(), refused.end());
  stats_.no_loops.insert(stats_.no_loops.end(), no_loops.begin(), no_loops.end());
  stats_.detect_ms.push_back(ms);
  if (accepted != kNoId) {
    ev.ms = ms;
    ++stats_.accepted;
    stats_.segments_merged += ev.merged_segments;
    stats_.loops.push_back(ev);
  }
  return accepted != kNoId;
}

int LoopCloser::closeLoop(KeyFrameId kf_id, KeyFrameId cand_id, const Verification& v) {
  const LoopCloserParams& lp = params_.loop;
  std::vector<KeyFrameId> ids = map_.keyFrameIds();
  std::sort(ids.begin(), ids.end());
  std::unordered_map<KeyFrameId, SE3> old_T_cam_world;
  for (KeyFrameId id : ids) old_T_cam_world[id] = map_.keyFrame(id)->T_cam_world;
  const KeyFrame* k = map_.keyFrame(kf_id);
  const SE3 T_world_kf_new = v.T_cam_world.inverse();
  // The keyframe's neighbourhood moves rigidly with it as the starting guess.
  std::vector<KeyFrameId> current_side = k->bestCovisible(lp.loop_neighbours);
  current_side.insert(current_side.begin(), kf_id);
  const SE3 correction = T_world_kf_new * k->T_cam_world;  // old world -> new world near kf
  PoseGraph graph;
  // Keyframes already tied to the loop side (and the fixed origin) keep their poses. A loop
  // between two map segments moves the newer segment rigidly as the starting guess.
  std::unordered_set<KeyFrameId> moved;
  SE3 move = correction;
  const int kf_segment = k->segment;
  const int cand_segment = map_.keyFrame(cand_id)->segment;
  if (kf_segment != cand_segment && cand_segment > kf_segment) {
    move = correction.inverse();  // the candidate's segment joins the keyframe's
    for (KeyFrameId id : ids)
      if (map_.keyFrame(id)->segment == cand_segment) moved.insert(id);
  } else {
    moved.insert(current_side.begin(), current_side.end());
    if (kf_segment != cand_segment)
      for (KeyFrameId id : ids)
        if (map_.keyFrame(id)->segment == kf_segment) moved.insert(id);
    moved.erase(cand_id);
    for (KeyFrameId id : map_.keyFrame(cand_id)->bestCovisible(lp.loop_neighbours)) moved.erase(id);
  }
  moved.erase(map_.originKeyFrame());
  for (KeyFrameId id : ids) {
    const SE3 T_world_cam = old_T_cam_world[id].inverse();
    graph.addNode(id, moved.count(id) ? move * T_world_cam : T_world_cam,
                  id == map_.originKeyFrame());
  }
  auto relative = [&](KeyFrameId a, KeyFrameId b) {
    return old_T_cam_world[a] * old_T_cam_world[b].inverse();  // T_a_b from the old estimates
  };
  std::set<std::pair<KeyFrameId, KeyFrameId>> added;
  auto addEdge = [&](KeyFrameId a, KeyFrameId b, const SE3& T_a_b, double w) {
    if (a == b || !old_T_cam_world.count(a) || !old_T_cam_world.count(b)) return;
    graph.addEdge({a, b, T_a_b, w});
  };
  for (KeyFrameId id : ids)
    if (map_.keyFrame(id)->segment_start) predicted_links_.insert(id);
  for (KeyFrameId id : ids) {
    const KeyFrame* kk = map_.keyFrame(id);
    if (kk->parent != kNoId && old_T_cam_world.count(kk->parent) &&
        added.insert({std::min(id, kk->parent), std::max(id, kk->parent)}).second)
      addEdge(kk->parent, id, relative(kk->parent, id),
              predicted_links_.count(id) ? lp.segment_link_weight : 1.0);
    for (const auto& [nb, w] : kk->covisibility)
      if (w >= lp.essential_min_weight && added.insert({std::min(id, nb), std::max(id, nb)}).second)
        addEdge(std::min(id, nb), std::max(id, nb), relative(std::min(id, nb), std::max(id, nb)),
                1.0);
  }
  if (!graph.numEdges() && ids.size() > 1) {
    // No spanning tree (should not happen): chain consecutive keyframes.
    for (size_t i = 1; i < ids.size(); ++i)
      addEdge(ids[i - 1], ids[i], relative(ids[i - 1], ids[i]), 1.0);
  }
  for (const LoopEdge& e : loop_edges_) addEdge(e.from, e.to, e.T_from_to, lp.loop_edge_weight);
  const SE3 T_cand_kf = map_.keyFrame(cand_id)->T_cam_world * T_world_kf_new;
  addEdge(cand_id, kf_id, T_cand_kf, lp.loop_edge_weight);
  loop_edges_.push_back({cand_id, kf_id, T_cand_kf});
  PoseGraphParams pgp;
  pgp.max_iterations = lp.pose_graph_iterations;
  graph.optimize(pgp);
  for (KeyFrameId id : ids) map_.keyFrame(id)->T_cam_world = graph.pose(id).inverse();
  if (kf_segment != cand_segment) {
    // One segment from now on: the older id stays.
    const int from = std::max(kf_segment, cand_segment), to = std::min(kf_segment, cand_segment);
    // Its first keyframe is no longer a gauge (BA may move it); its link to its parent
    // stays a weak, predicted one in later pose graphs (predicted_links_).
    for (KeyFrameId id : ids)
      if (KeyFrame* kk = map_.keyFrame(id); kk->segment == from) {
        kk->segment = to;
        if (lp.release_merged_anchors) kk->segment_start = false;
      }
  }
  // Points move with the keyframe that made them (or any that sees them).
  for (const auto& [pid, p] : map_.points()) {
    (void)p;
    MapPoint* mp = map_.point(pid);
    KeyFrameId ref = mp->first_kf;
    if (!old_T_cam_world.count(ref)) {
      ref = kNoId;
      for (const auto& [okf, idx] : mp->observations)
        if (old_T_cam_world.count(okf)) {
          ref = okf;
          break;
        }
    }
    if (ref == kNoId) continue;
    mp->p_world = map_.keyFrame(ref)->T_cam_world.inverse() * (old_T_cam_world[ref] * mp->p_world);
  }
  // Fusion: the verified matches first, then the loop side projected into the current side.
  int fused = 0;
  for (const auto& [i, q] : v.matches) {
    KeyFrame* kk = map_.keyFrame(kf_id);
    MapPoint* mq = map_.point(q);
    if (!mq) continue;
    const PointId p = kk->points[i];
    if (p == q) continue;
    if (p != kNoId && map_.point(p)) {
      map_.replacePoint(p, q);
      ++fused;
    } else if (!mq->observations.count(kf_id)) {
      map_.addObservation(q, kf_id, i);
      ++fused;
    }
  }
  const std::vector<KeyFrameId> loop_side = loopSide(map_, cand_id, lp.loop_neighbours);
  const std::vector<PointId> loop_points = pointsOf(map_, loop_side);
  for (KeyFrameId t : current_side) fused += fuseInto(t, loop_points);
  std::unordered_set<PointId> touched;
  for (KeyFrameId t : current_side)
    if (const KeyFrame* tk = map_.keyFrame(t))
      for (PointId p : tk->points)
        if (p != kNoId) touched.insert(p);
  for (PointId p : touched)
    if (map_.point(p))
      map_.updatePointAppearance(p, params_.orb.scale_factor, params_.orb.num_levels);
  for (KeyFrameId t : current_side) map_.updateConnections(t);
  for (KeyFrameId t : loop_side) map_.updateConnections(t);
  return fused;
}

int LoopCloser::fuseInto(KeyFrameId tid, const std::vector<PointId>& loop_points) {
  KeyFrame* t = map_.keyFrame(tid);
  if (!t) return 0;
  const double sf = params_.orb.scale_factor;
  const int levels = params_.orb.num_levels;
  const Eigen::Vector3d C = t->centre();
  int fused = 0;
  for (PointId p : loop_points) {
    MapPoint* mp = map_.point(p);
    if (!mp || mp->descriptor.empty() || mp->observations.count(tid)) continue;
    const Eigen::Vector3d pc = t->T_cam_world * mp->p_world;
    if (pc.z() <= 0.1) continue;
    const Eigen::Vector3d proj = projectStereo(K_, pc);
    if (proj.x() < 0 || proj.y() < 0 || proj.x() >= K_.width || proj.y() >= K_.height) continue;
    const double dist = (mp->p_world - C).norm();
    if (dist < 0.8 * mp->min_distance || dist > 1.2 * mp->max_distance) continue;
    const int level = mp->predictLevel(dist, std::log(sf), levels);
    const double radius = 4.0 * std::pow(sf, level);
    int best = 257, best_j = -1;
    for (int j : t->grid.inArea(t->features, proj.x(), proj.y(), radius, level - 1, level + 1)) {
      if (t->features.dynamic[j]) continue;
      const int d = vision::descriptorDistance(mp->descriptor.ptr<uint8_t>(),
                                               t->features.descriptors.ptr<uint8_t>(j));
      if (d < best) {
        best = d;
        best_j = j;
      }
    }
    if (best_j < 0 || best > 50) continue;
    const PointId q = t->points[best_j];
    if (q == p) continue;
    if (q != kNoId && map_.point(q)) {
      map_.replacePoint(q, p);  // the loop side's point stays
    } else {
      map_.addObservation(p, tid, best_j);
    }
    ++fused;
  }
  return fused;
}

}  // namespace wayfinder::slam
