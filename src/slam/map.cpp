#include <wayfinder/slam/map.h>

#include <algorithm>
#include <cmath>
#include <unordered_set>
#include <wayfinder/core/error.h>

namespace wayfinder::slam {

std::vector<KeyFrameId> KeyFrame::bestCovisible(int n, int min_weight) const {
  std::vector<std::pair<int, KeyFrameId>> w;
  w.reserve(covisibility.size());
  for (const auto& [id, weight] : covisibility)
    if (weight >= min_weight) w.emplace_back(weight, id);
  // Ties broken by id so the order is deterministic.
  std::sort(w.begin(), w.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  std::vector<KeyFrameId> out;
  for (const auto& [weight, id] : w) {
    if (n >= 0 && static_cast<int>(out.size()) >= n) break;
    out.push_back(id);
  }
  return out;
}

KeyFrameId Map::addKeyFrame(KeyFrame kf) {
  kf.id = next_kf_++;
  if (origin_kf_ == kNoId) origin_kf_ = kf.id;
  const KeyFrameId id = kf.id;
  keyframes_.emplace(id, std::move(kf));
  return id;
}

bool Map::isAnchor(KeyFrameId id) const {
  if (id == origin_kf_) return true;
  const KeyFrame* k = keyFrame(id);
  return k && k->segment_start;
}

int Map::numSegments() const {
  std::unordered_set<int> s;
  for (const auto& [id, k] : keyframes_) s.insert(k.segment);
  return static_cast<int>(s.size());
}

PointId Map::addPoint(MapPoint p) {
  p.id = next_point_++;
  const PointId id = p.id;
  points_.emplace(id, std::move(p));
  return id;
}

KeyFrame* Map::keyFrame(KeyFrameId id) {
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : &it->second;
}
const KeyFrame* Map::keyFrame(KeyFrameId id) const {
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : &it->second;
}
MapPoint* Map::point(PointId id) {
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : &it->second;
}
const MapPoint* Map::point(PointId id) const {
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : &it->second;
}

void Map::addObservation(PointId p, KeyFrameId kf, int idx) {
  MapPoint* mp = point(p);
  KeyFrame* k = keyFrame(kf);
  WF_ASSERT(mp && k, "addObservation of unknown point " << p << " or keyframe " << kf);
  WF_ASSERT(idx >= 0 && idx < static_cast<int>(k->points.size()), "keypoint index " << idx);
  mp->observations[kf] = idx;
  k->points[idx] = p;
}

void Map::eraseObservation(PointId p, KeyFrameId kf) {
  MapPoint* mp = point(p);
  if (!mp) return;
  auto it = mp->observations.find(kf);
  if (it == mp->observations.end()) return;
  if (KeyFrame* k = keyFrame(kf)) k->points[it->second] = kNoId;
  mp->observations.erase(it);
  if (mp->observations.empty()) erasePoint(p);
}

void Map::erasePoint(PointId p) {
  MapPoint* mp = point(p);
  if (!mp) return;
  for (const auto& [kf, idx] : mp->observations)
    if (KeyFrame* k = keyFrame(kf)) k->points[idx] = kNoId;
  points_.erase(p);
}

void Map::replacePoint(PointId old_p, PointId new_p) {
  if (old_p == new_p) return;
  MapPoint* a = point(old_p);
  MapPoint* b = point(new_p);
  if (!a || !b) return;
  for (const auto& [kf, idx] : a->observations) {
    KeyFrame* k = keyFrame(kf);
    if (!k) continue;
    if (b->observations.count(kf)) {
      k->points[idx] = kNoId;  // that keyframe already sees new_p at another keypoint
    } else {
      b->observations[kf] = idx;
      k->points[idx] = new_p;
    }
  }
  b->visible += a->visible;
  b->found += a->found;
  points_.erase(old_p);
}

void Map::eraseKeyFrame(KeyFrameId id) {
  KeyFrame* k = keyFrame(id);
  if (!k || isAnchor(id)) return;
  // Remember the pose relative to the parent (or any neighbour, or the origin).
  KeyFrameId parent = k->parent;
  if (!keyFrame(parent) || parent == id) {
    parent = origin_kf_;
    for (KeyFrameId n : k->bestCovisible(1)) parent = n;
  }
  const KeyFrame* pk = keyFrame(parent);
  erased_[id] = {parent, k->T_cam_world * pk->T_cam_world.inverse()};
  for (size_t i = 0; i < k->points.size(); ++i) {
    if (k->points[i] == kNoId) continue;
    MapPoint* mp = point(k->points[i]);
    if (!mp) continue;
    mp->observations.erase(id);
    if (mp->observations.empty()) points_.erase(k->points[i]);
  }
  std::vector<KeyFrameId> neighbours;
  for (const auto& [n, w] : k->covisibility) neighbours.push_back(n);
  for (auto& [oid, other] : keyframes_) {
    if (other.parent == id) other.parent = parent;
  }
  keyframes_.erase(id);
  for (KeyFrameId n : neighbours) {
    if (KeyFrame* nk = keyFrame(n)) nk->covisibility.erase(id);
  }
}

void Map::updateConnections(KeyFrameId id) {
  KeyFrame* k = keyFrame(id);
  if (!k) return;
  std::map<KeyFrameId, int> counts;
  for (PointId p : k->points) {
    if (p == kNoId) continue;
    const MapPoint* mp = point(p);
    if (!mp) continue;
    for (const auto& [kf, idx] : mp->observations)
      if (kf != id) ++counts[kf];
  }
  // Keep neighbours sharing at least 15 points; always keep the strongest one.
  constexpr int kMinWeight = 15;
  KeyFrameId best = kNoId;
  int best_w = 0;
  std::map<KeyFrameId, int> covis;
  for (const auto& [kf, c] : counts) {
    if (c > best_w) {
      best_w = c;
      best = kf;
    }
    if (c >= kMinWeight) covis[kf] = c;
  }
  if (covis.empty() && best != kNoId) covis[best] = best_w;
  for (const auto& [n, w] : k->covisibility)
    if (!covis.count(n))
      if (KeyFrame* nk = keyFrame(n)) nk->covisibility.erase(id);
  for (const auto& [n, w] : covis)
    if (KeyFrame* nk = keyFrame(n)) nk->covisibility[id] = w;
  k->covisibility = std::move(covis);
  if ((k->parent == kNoId || !keyFrame(k->parent)) && id != origin_kf_) {
    // Strongest older neighbour, so the spanning tree never has cycles.
    KeyFrameId parent = kNoId;
    int pw = -1;
    for (const auto& [n, w] : k->covisibility)
      if (n < id && w > pw) {
        pw = w;
        parent = n;
      }
    k->parent = parent != kNoId ? parent : origin_kf_;
  }
}

void Map::updatePointAppearance(PointId id, double scale_factor, int num_levels) {
  MapPoint* mp = point(id);
  if (!mp || mp->observations.empty()) return;
  std::vector<const uint8_t*> descs;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& [kf, idx] : mp->observations) {
    const KeyFrame* k = keyFrame(kf);
    if (!k) continue;
    descs.push_back(k->features.descriptors.ptr<uint8_t>(idx));
    normal += (mp->p_world - k->centre()).normalized();
    ++n;
  }
  if (n == 0) return;
  mp->normal = normal.normalized();
  // Representative descriptor: the one with the least median distance to the others.
  size_t best = 0;
  int best_median = 1 << 30;
  for (size_t i = 0; i < descs.size(); ++i) {
    std::vector<int> d;
    for (size_t j = 0; j < descs.size(); ++j)
      if (j != i) d.push_back(vision::descriptorDistance(descs[i], descs[j]));
    int median = 0;
    if (!d.empty()) {
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      median = d[d.size() / 2];
    }
    if (median < best_median) {
      best_median = median;
      best = i;
    }
  }
  mp->descriptor = cv::Mat(1, 32, CV_8U, const_cast<uint8_t*>(descs[best])).clone();
  // Distance range from the reference (creating or first) observation.
  KeyFrameId ref =
      mp->observations.count(mp->first_kf) ? mp->first_kf : mp->observations.begin()->first;
  const KeyFrame* rk = keyFrame(ref);
  if (!rk) return;
  const int octave = rk->features.keypoints[mp->observations.at(ref)].octave;
  const double dist = (mp->p_world - rk->centre()).norm();
  mp->max_distance = dist * std::pow(scale_factor, octave);
  mp->min_distance = mp->max_distance / std::pow(scale_factor, num_levels - 1);
}

int Map::observationWeight(PointId id) const {
  const MapPoint* mp = point(id);
  if (!mp) return 0;
  int w = 0;
  for (const auto& [kf, idx] : mp->observations)
    if (const KeyFrame* k = keyFrame(kf)) w += k->features.depth[idx] > 0 ? 2 : 1;
  return w;
}

std::optional<SE3> Map::keyFramePose(KeyFrameId id) const {
  SE3 T_acc;  // erased camera chain from the found keyframe
  KeyFrameId cur = id;
  for (int guard = 0; guard < 100000; ++guard) {
    if (const KeyFrame* k = keyFrame(cur)) return T_acc * k->T_cam_world;
    auto it = erased_.find(cur);
    if (it == erased_.end()) return std::nullopt;
    T_acc = T_acc * it->second.T_cam_parent;
    cur = it->second.parent;
  }
  return std::nullopt;
}

std::vector<KeyFrameId> Map::keyFrameIds() const {
  std::vector<KeyFrameId> ids;
  ids.reserve(keyframes_.size());
  for (const auto& [id, kf] : keyframes_) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  return ids;
}

}  // namespace wayfinder::slam
