#include <wayfinder/slam/local_mapper.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <unordered_set>
#include <wayfinder/core/so3.h>
#include <wayfinder/slam/bundle_adjuster.h>

namespace wayfinder::slam {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
constexpr int kTriangulationMaxDistance = 50;  // Hamming bits
constexpr int kFuseMaxDistance = 50;
}  // namespace

LocalMapper::LocalMapper(Map& map, const SlamParams& params, const StereoIntrinsics& K,
                         std::vector<double> level_sigma2)
    : map_(map),
      params_(params),
      K_(K),
      level_sigma2_(std::move(level_sigma2)),
      queue_(static_cast<size_t>(params.mapper.queue_capacity)) {}

LocalMapper::~LocalMapper() { shutdown(); }

void LocalMapper::start() {
  if (!params_.threaded || thread_.joinable()) return;
  thread_ = std::thread([this] { run(); });
}

void LocalMapper::shutdown() {
  queue_.close();
  if (thread_.joinable()) thread_.join();
}

bool LocalMapper::idle() const { return busy_.load() == 0 && queue_.size() == 0; }

MapperStats LocalMapper::stats() const {
  std::lock_guard<std::mutex> lk(stats_mutex_);
  return stats_;
}

void LocalMapper::run() {
  KeyFrameId kf;
  while (queue_.pop(&kf)) {
    process(kf);
    {
      std::lock_guard<std::mutex> lk(idle_mutex_);
      busy_.fetch_sub(1);
    }
    idle_cv_.notify_all();
  }
}

void LocalMapper::waitIdle() {
  std::unique_lock<std::mutex> lk(idle_mutex_);
  idle_cv_.wait(lk, [this] { return busy_.load() == 0 || !thread_.joinable(); });
}

void LocalMapper::enqueue(KeyFrameId kf) {
  if (params_.threaded && thread_.joinable()) {
    busy_.fetch_add(1);
    if (!queue_.push(kf)) {
      std::lock_guard<std::mutex> lk(idle_mutex_);
      busy_.fetch_sub(1);
    }
  } else {
    process(kf);
  }
}

KeyFrameId LocalMapper::insertKeyFrame(Frame* frame) {
  const auto t0 = Clock::now();
  auto lk = map_.lock();
  KeyFrame kf;
  kf.frame_index = frame->index;
  kf.t_ns = frame->t_ns;
  kf.T_cam_world = frame->T_cam_world;
  kf.features = frame->features;
  kf.grid = frame->grid;
  kf.points.assign(frame->features.size(), kNoId);
  kf.global_descriptor = frame->global_descriptor;
  kf.parent = frame->ref_kf;
  kf.segment_start = frame->new_segment;
  if (frame->new_segment)
    kf.segment = map_.newSegment();
  else if (const KeyFrame* parent = map_.keyFrame(frame->ref_kf))
    kf.segment = parent->segment;
  const KeyFrameId id = map_.addKeyFrame(std::move(kf));
  const auto& f = frame->features;
  for (size_t i = 0; i < f.size(); ++i) {
    const PointId p = frame->points[i];
    if (p == kNoId || frame->outlier[i] || !map_.point(p)) continue;
    if (map_.point(p)->observations.count(id)) continue;
    map_.addObservation(p, id, static_cast<int>(i));
  }
  // Points from depth for unmatched keypoints: all close ones, and at least the closest
  // min_depth_points even when farther; the map's first keyframe and a new segment's first
  // have nothing else to track against, so they take every depth point (up to
  // max_new_depth_points). (The map's first took only the closest 100 before: in a view whose
  // depth lies beyond close_depth_m, e.g. a station's floor 3.6-5 m ahead, the map started
  // with 100 points on the nearest floor, which the walk leaves first.)
  const bool starts_map = frame->new_segment || frame->ref_kf == kNoId;
  std::vector<int> cand;
  for (size_t i = 0; i < f.size(); ++i)
    if (f.depth[i] > 0 && !f.dynamic[i] && map_.keyFrame(id)->points[i] == kNoId)
      cand.push_back(static_cast<int>(i));
  std::stable_sort(cand.begin(), cand.end(), [&](int a, int b) { return f.depth[a] < f.depth[b]; });
  const SE3 T_world_cam = frame->T_cam_world.inverse();
  int made = 0;
  for (int i : cand) {
    if (made >= params_.mapper.max_new_depth_points) break;
    if (f.depth[i] > params_.tracker.close_depth_m && made >= params_.mapper.min_depth_points &&
        !starts_map)
      break;
    const Eigen::Vector2d& uv = f.undist[i];
    const double z = f.depth[i];
    const Eigen::Vector3d pc((uv.x() - K_.cx) * z / K_.fx, (uv.y() - K_.cy) * z / K_.fy, z);
    MapPoint mp;
    mp.p_world = T_world_cam * pc;
    mp.first_kf = id;
    const PointId pid = map_.addPoint(std::move(mp));
    map_.addObservation(pid, id, i);
    map_.updatePointAppearance(pid, params_.orb.scale_factor, params_.orb.num_levels);
    frame->points[i] = pid;
    frame->outlier[i] = 0;
    ++made;
  }
  map_.updateConnections(id);
  lk.unlock();
  std::lock_guard<std::mutex> slk(stats_mutex_);
  stats_.points_from_depth += made;
  stats_.insert_ms.push_back(msSince(t0));
  return id;
}

void LocalMapper::process(KeyFrameId kf) {
  KeyFrameMapping rec;
  rec.kf = kf;
  rec.frame_start = frame_.load();
  {
    auto lk = map_.lock();
    const KeyFrame* k = map_.keyFrame(kf);
    if (!k) return;
    rec.frame = static_cast<int>(k->frame_index);
    for (PointId p : k->points)
      if (p != kNoId)
        if (const MapPoint* mp = map_.point(p); mp && mp->first_kf == kf)
          recent_points_.emplace_back(p, kf);
  }
  auto t0 = Clock::now();
  const int culled = cullRecentPoints(kf);
  const double cull_ms = msSince(t0);
  t0 = Clock::now();
  const int tri = triangulate(kf);
  const double tri_ms = msSince(t0);
  t0 = Clock::now();
  const int fused = params_.mapper.fuse ? fuse(kf) : 0;
  const double fuse_ms = msSince(t0);
  t0 = Clock::now();
  const LocalBaReport ba =
      localBundleAdjust(map_, kf, K_, params_.mapper, level_sigma2_, params_.orb.scale_factor);
  const double ba_ms = msSince(t0);
  t0 = Clock::now();
  const int kf_culled = cullKeyFrames(kf);
  const double cull2_ms = msSince(t0);
  if (hook_) hook_(kf);
  std::lock_guard<std::mutex> slk(stats_mutex_);
  ++stats_.keyframes_processed;
  stats_.points_culled += culled;
  stats_.points_triangulated += tri;
  stats_.points_fused += fused;
  stats_.keyframes_culled += kf_culled;
  stats_.ba_outliers += ba.outliers;
  stats_.cull_ms.push_back(cull_ms + cull2_ms);
  stats_.triangulate_ms.push_back(tri_ms);
  stats_.fuse_ms.push_back(fuse_ms);
  stats_.ba_ms.push_back(ba_ms);
  rec.frame_end = frame_.load();
  rec.culled = culled;
  rec.triangulated = tri;
  rec.fused = fused;
  rec.ba_outliers = ba.outliers;
  rec.keyframes_culled = kf_culled;
  rec.ba_max_shift_m = ba.max_shift_m;
  stats_.per_keyframe.push_back(rec);
}

int LocalMapper::cullRecentPoints(KeyFrameId kf) {
  auto lk = map_.lock();
  int culled = 0;
  std::vector<std::pair<PointId, KeyFrameId>> keep;
  // Keyframe ids grow by one per keyframe, so the id difference counts keyframes since.
  for (const auto& [p, first] : recent_points_) {
    MapPoint* mp = map_.point(p);
    if (!mp) continue;
    const int64_t age = kf - first;
    if (mp->foundRatio() < params_.mapper.culling_found_ratio) {
      map_.erasePoint(p);
      ++culled;
    } else if (age >= 2 && map_.observationWeight(p) < params_.mapper.culling_min_observations) {
      map_.erasePoint(p);
      ++culled;
    } else if (age < 3) {
      keep.emplace_back(p, first);
    }
  }
  recent_points_ = std::move(keep);
  return culled;
}

int LocalMapper::triangulate(KeyFrameId kf_id) {
  auto lk = map_.lock();
  const KeyFrame* k = map_.keyFrame(kf_id);
  if (!k) return 0;
  const SE3 T1 = k->T_cam_world;
  const Eigen::Vector3d C1 = k->centre();
  const Eigen::Matrix3d Kinv = [&] {
    Eigen::Matrix3d Km;
    Km << K_.fx, 0, K_.cx, 0, K_.fy, K_.cy, 0, 0, 1;
    return Km.inverse().eval();
  }();
  std::vector<int> free1;
  for (size_t i = 0; i < k->points.size(); ++i)
    if (k->points[i] == kNoId && !k->features.dynamic[i]) free1.push_back(static_cast<int>(i));
  int made = 0;
  const double sf = params_.orb.scale_factor;
  for (KeyFrameId nid : k->bestCovisible(params_.mapper.triangulation_neighbours)) {
    const KeyFrame* n = map_.keyFrame(nid);
    if (!n) continue;
    const SE3 T2 = n->T_cam_world;
    const Eigen::Vector3d C2 = n->centre();
    // Median scene depth of the neighbour, for the baseline check.
    std::vector<double> depths;
    for (PointId p : n->points)
      if (p != kNoId)
        if (const MapPoint* mp = map_.point(p)) depths.push_back((T2 * mp->p_world).z());
    if (depths.empty()) continue;
    std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    if ((C2 - C1).norm() / depths[depths.size() / 2] < 0.01) continue;
    // Fundamental matrix mapping pixels of k to epipolar lines in n.
    const SE3 T21 = T2 * T1.inverse();
    const Eigen::Matrix3d E = SO3::hat(T21.translation()) * T21.rotationMatrix();
    const Eigen::Matrix3d F = Kinv.transpose() * E * Kinv;
    const Eigen::Vector3d ep = projectStereo(K_, T2 * C1.eval());  // epipole in n (if z>0)
    const bool ep_valid = (T2 * C1).z() > 0;
    std::vector<int> free2;
    for (size_t j = 0; j < n->points.size(); ++j)
      if (n->points[j] == kNoId && !n->features.dynamic[j]) free2.push_back(static_cast<int>(j));
    std::vector<int> best_for2(n->points.size(), 257);
    std::vector<std::pair<int, int>> pairs;
    for (int i : free1) {
      if (k->points[i] != kNoId) continue;
      const Eigen::Vector3d x1(k->features.undist[i].x(), k->features.undist[i].y(), 1.0);
      const Eigen::Vector3d l = F * x1;
      const double ln = l.x() * l.x() + l.y() * l.y();
      if (ln < 1e-12) continue;
      const uint8_t* d1 = k->features.descriptors.ptr<uint8_t>(i);
      int best = kTriangulationMaxDistance + 1, best_j = -1;
      for (int j : free2) {
        const auto& x2 = n->features.undist[j];
        const int oct = n->features.keypoints[j].octave;
        const double e = l.x() * x2.x() + l.y() * x2.y() + l.z();
        if (e * e / ln > 3.84 * level_sigma2_[oct]) continue;
        if (ep_valid && (x2 - ep.head<2>()).squaredNorm() < 100.0 * std::pow(sf, 2 * oct)) continue;
        const int d = vision::descriptorDistance(d1, n->features.descriptors.ptr<uint8_t>(j));
        if (d < best) {
          best = d;
          best_j = j;
        }
      }
      if (best_j < 0 || best >= best_for2[best_j]) continue;
      best_for2[best_j] = best;
      pairs.emplace_back(i, best_j);
    }
    const Eigen::Matrix<double, 3, 4> P1 = T1.matrix3x4(), P2 = T2.matrix3x4();
    for (const auto& [i, j] : pairs) {
      if (k->points[i] != kNoId || n->points[j] != kNoId) continue;
      const int d = vision::descriptorDistance(k->features.descriptors.ptr<uint8_t>(i),
                                               n->features.descriptors.ptr<uint8_t>(j));
      if (d != best_for2[j]) continue;  // a better partner took this keypoint
      const Eigen::Vector3d r1 =
          Kinv * Eigen::Vector3d(k->features.undist[i].x(), k->features.undist[i].y(), 1.0);
      const Eigen::Vector3d r2 =
          Kinv * Eigen::Vector3d(n->features.undist[j].x(), n->features.undist[j].y(), 1.0);
      const double cos_parallax =
          (T1.so3().inverse() * r1).normalized().dot((T2.so3().inverse() * r2).normalized());
      if (cos_parallax > 0.9998) continue;
      Eigen::Matrix4d A;
      A.row(0) = r1.x() * P1.row(2) - P1.row(0);
      A.row(1) = r1.y() * P1.row(2) - P1.row(1);
      A.row(2) = r2.x() * P2.row(2) - P2.row(0);
      A.row(3) = r2.y() * P2.row(2) - P2.row(1);
      Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
      const Eigen::Vector4d X = svd.matrixV().col(3);
      if (std::abs(X(3)) < 1e-12) continue;
      const Eigen::Vector3d pw = X.head<3>() / X(3);
      const Eigen::Vector3d pc1 = T1 * pw, pc2 = T2 * pw;
      // Nearer than a depth camera's range yet without a reading: a mismatch.
      const double min_z = params_.mapper.min_triangulation_depth_m;
      if (pc1.z() <= min_z || pc2.z() <= min_z) continue;
      const int o1 = k->features.keypoints[i].octave, o2 = n->features.keypoints[j].octave;
      if ((projectStereo(K_, pc1).head<2>() - k->features.undist[i]).squaredNorm() >
              kChi2Mono * level_sigma2_[o1] ||
          (projectStereo(K_, pc2).head<2>() - n->features.undist[j]).squaredNorm() >
              kChi2Mono * level_sigma2_[o2])
        continue;
      const double dist1 = (pw - C1).norm(), dist2 = (pw - C2).norm();
      if (dist1 < 1e-6 || dist2 < 1e-6) continue;
      const double ratio_dist = dist2 / dist1;
      const double ratio_octave = std::pow(sf, o1 - o2);
      if (ratio_dist * 1.5 * sf < ratio_octave || ratio_dist > ratio_octave * 1.5 * sf) continue;
      MapPoint mp;
      mp.p_world = pw;
      mp.first_kf = kf_id;
      const PointId pid = map_.addPoint(std::move(mp));
      map_.addObservation(pid, kf_id, i);
      map_.addObservation(pid, nid, j);
      map_.updatePointAppearance(pid, sf, params_.orb.num_levels);
      recent_points_.emplace_back(pid, kf_id);
      ++made;
    }
  }
  if (made > 0) map_.updateConnections(kf_id);
  return made;
}

int LocalMapper::fuse(KeyFrameId kf_id) {
  auto lk = map_.lock();
  const KeyFrame* k = map_.keyFrame(kf_id);
  if (!k) return 0;
  const double sf = params_.orb.scale_factor;
  const int levels = params_.orb.num_levels;
  // Projects `pids` into keyframe `tid`; merges with the point there or adds an observation.
  auto fuseInto = [&](KeyFrameId tid, const std::vector<PointId>& pids) {
    int fused = 0;
    KeyFrame* t = map_.keyFrame(tid);
    if (!t) return 0;
    const Eigen::Vector3d C = t->centre();
    for (PointId p : pids) {
      MapPoint* mp = map_.point(p);
      if (!mp || mp->observations.count(tid)) continue;
      const Eigen::Vector3d pc = t->T_cam_world * mp->p_world;
      if (pc.z() <= 0) continue;
      const Eigen::Vector3d proj = projectStereo(K_, pc);
      if (proj.x() < 0 || proj.y() < 0 || proj.x() >= K_.width || proj.y() >= K_.height) continue;
      const double dist = (mp->p_world - C).norm();
      if (dist < 0.8 * mp->min_distance || dist > 1.2 * mp->max_distance) continue;
      if ((mp->p_world - C).dot(mp->normal) < 0.5 * dist) continue;
      const int level = mp->predictLevel(dist, std::log(sf), levels);
      const double radius = 3.0 * std::pow(sf, level);
      int best = kFuseMaxDistance + 1, best_j = -1;
      for (int j : t->grid.inArea(t->features, proj.x(), proj.y(), radius, level - 1, level)) {
        const double s2 = level_sigma2_[t->features.keypoints[j].octave];
        const Eigen::Vector2d& uv = t->features.undist[j];
        const bool stereo = t->features.depth[j] > 0;
        const double chi =
            stereo ? whitenedStereoResidual(K_, proj,
                                            Eigen::Vector3d(uv.x(), uv.y(), t->features.u_right[j]),
                                            1.0 / std::sqrt(s2))
                         .squaredNorm()
                   : (proj.head<2>() - uv).squaredNorm() / s2;
        if (chi > (stereo ? kChi2Stereo : kChi2Mono)) continue;
        const int d = vision::descriptorDistance(mp->descriptor.ptr<uint8_t>(),
                                                 t->features.descriptors.ptr<uint8_t>(j));
        if (d < best) {
          best = d;
          best_j = j;
        }
      }
      if (best_j < 0) continue;
      const PointId q = t->points[best_j];
      if (q != kNoId && map_.point(q)) {
        const MapPoint* mq = map_.point(q);
        if (mq->observations.size() > mp->observations.size())
          map_.replacePoint(p, q);
        else
          map_.replacePoint(q, p);
      } else {
        map_.addObservation(p, tid, best_j);
      }
      ++fused;
    }
    return fused;
  };
  std::vector<KeyFrameId> targets = k->bestCovisible(params_.mapper.triangulation_neighbours);
  std::vector<PointId> own;
  for (PointId p : k->points)
    if (p != kNoId) own.push_back(p);
  int fused = 0;
  for (KeyFrameId t : targets) fused += fuseInto(t, own);
  // And the neighbours' points into this keyframe.
  std::vector<PointId> theirs;
  std::unordered_set<PointId> seen;
  for (KeyFrameId t : targets)
    if (const KeyFrame* tk = map_.keyFrame(t))
      for (PointId p : tk->points)
        if (p != kNoId && seen.insert(p).second) theirs.push_back(p);
  fused += fuseInto(kf_id, theirs);
  std::unordered_set<PointId> touched;
  if (const KeyFrame* k2 = map_.keyFrame(kf_id))
    for (PointId p : k2->points)
      if (p != kNoId) touched.insert(p);
  for (PointId p : touched) map_.updatePointAppearance(p, sf, levels);
  map_.updateConnections(kf_id);
  for (KeyFrameId t : targets) map_.updateConnections(t);
  return fused;
}

int LocalMapper::cullKeyFrames(KeyFrameId kf_id) {
  auto lk = map_.lock();
  const KeyFrame* k = map_.keyFrame(kf_id);
  if (!k) return 0;
  int culled = 0;
  for (KeyFrameId nid : k->bestCovisible(-1)) {
    const KeyFrame* n = map_.keyFrame(nid);
    if (!n || map_.isAnchor(nid)) continue;
    int total = 0, redundant = 0;
    for (size_t i = 0; i < n->points.size(); ++i) {
      const PointId p = n->points[i];
      if (p == kNoId) continue;
      const float d = n->features.depth[i];
      if (d <= 0 || d > params_.tracker.close_depth_m) continue;
      const MapPoint* mp = map_.point(p);
      if (!mp) continue;
      ++total;
      if (map_.observationWeight(p) <= 3) continue;
      const int oct = n->features.keypoints[i].octave;
      int others = 0;
      for (const auto& [okf, idx] : mp->observations) {
        if (okf == nid) continue;
        const KeyFrame* o = map_.keyFrame(okf);
        if (o && o->features.keypoints[idx].octave <= oct + 1) ++others;
        if (others >= 3) break;
      }
      if (others >= 3) ++redundant;
    }
    if (total > 0 && redundant > params_.mapper.redundant_ratio * total) {
      map_.eraseKeyFrame(nid);
      ++culled;
    }
  }
  return culled;
}

}  // namespace wayfinder::slam
