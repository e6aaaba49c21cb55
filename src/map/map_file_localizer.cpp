#include <wayfinder/map/map_file_localizer.h>

#include <wayfinder/core/error.h>
#include <wayfinder/slam/pose_optimizer.h>
#include <wayfinder/slam/reprojection.h>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <set>
#include <sstream>

namespace wayfinder::map {

std::string MapLocalizerParams::validate() const {
  std::ostringstream os;
  os << recognizer.validate();
  if (max_candidates < 1) os << "max_candidates must be >= 1; ";
  if (covisible_neighbors < 0) os << "covisible_neighbors must be >= 0; ";
  if (max_hamming < 1 || max_hamming > 256) os << "max_hamming must be in [1, 256]; ";
  if (!(ratio > 0 && ratio <= 1)) os << "ratio must be in (0, 1]; ";
  if (min_inliers < 6) os << "min_inliers must be >= 6; ";
  if (!(reprojection_px > 0)) os << "reprojection_px must be > 0; ";
  if (ransac_iterations < 10) os << "ransac_iterations must be >= 10; ";
  if (!(orb.scale_factor > 1)) os << "orb.scale_factor must be > 1; ";
  if (!(prior_s >= 0)) os << "prior_s must be >= 0; ";
  if (!(gate_m >= 0) || !(max_speed_mps >= 0) || !(gate_deg >= 0) || !(max_turn_dps >= 0))
    os << "gate_m, max_speed_mps, gate_deg and max_turn_dps must be >= 0; ";
  if (override_inliers < 1 || !(override_ratio >= 1))
    os << "override_inliers must be >= 1 and override_ratio >= 1; ";
  if (nearby_candidates < 0 || !(nearby_m >= 0) || !(nearby_deg >= 0))
    os << "nearby_candidates, nearby_m and nearby_deg must be >= 0; ";
  return os.str();
}

MapLocalizer::MapLocalizer(MapData map, const MapLocalizerParams& params)
    : map_(std::move(map)), params_(params) {
  if (auto err = params_.validate(); !err.empty()) throw InputError("MapLocalizer: " + err);
  if (map_.vocabulary.empty() || map_.places.empty())
    throw InputError("the map has no place index (build it with a vocabulary)");
  vocabulary_ = place::Vocabulary::deserialize(map_.vocabulary.data(), map_.vocabulary.size());
  for (size_t i = 0; i < map_.keyframes.size(); ++i) kf_index_[map_.keyframes[i].id] = i;
  for (size_t i = 0; i < map_.points.size(); ++i) point_index_[map_.points[i].id] = i;
  for (const auto& p : map_.places) {
    place::FeatureVector fv;
    const auto& kf = map_.keyframes[kf_index_.at(p.keyframe_id)];
    index_.add(static_cast<place::KeyframeId>(p.keyframe_id),
               vocabulary_.transform(kf.descriptors, &fv), std::move(fv));
  }
  for (const auto& e : map_.covisibility) {
    neighbours_[e.kf_a].push_back({e.weight, e.kf_b});
    neighbours_[e.kf_b].push_back({e.weight, e.kf_a});
  }
  for (auto& [id, list] : neighbours_)
    std::sort(list.begin(), list.end(), [](auto& a, auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
}

std::vector<int64_t> MapLocalizer::covisible(int64_t id, int n) const {
  std::vector<int64_t> out;
  auto it = neighbours_.find(id);
  if (it == neighbours_.end()) return out;
  for (const auto& [w, nb] : it->second) {
    if (static_cast<int>(out.size()) >= n) break;
    out.push_back(nb);
  }
  return out;
}

LocalizationResult MapLocalizer::tryKeyframe(int64_t kf_id,
                                             const std::vector<cv::KeyPoint>& keypoints,
                                             const cv::Mat& descriptors,
                                             const PinholeCamera& camera,
                                             const vision::Features* features) const {
  LocalizationResult res;
  res.keyframe = kf_id;
  // Map points seen by the keyframe and its best neighbours, with the observing descriptor.
  std::vector<int64_t> kfs{kf_id};
  for (int64_t nb : covisible(kf_id, params_.covisible_neighbors)) kfs.push_back(nb);
  std::set<int64_t> seen;
  std::vector<cv::Point3f> pts3;
  cv::Mat map_desc;
  for (int64_t k : kfs) {
    const MapKeyframe& kf = map_.keyframes[kf_index_.at(k)];
    for (size_t i = 0; i < kf.point_ids.size(); ++i) {
      const int64_t pid = kf.point_ids[i];
      if (pid < 0 || !seen.insert(pid).second) continue;
      const Eigen::Vector3d& p = map_.points[point_index_.at(pid)].p_world;
      pts3.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(p.z()));
      map_desc.push_back(kf.descriptors.row(static_cast<int>(i)));
    }
  }
  if (static_cast<int>(pts3.size()) < params_.min_inliers || descriptors.rows < 2) return res;
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_HAMMING).knnMatch(descriptors, map_desc, knn, 2);
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  std::vector<int> query;  // keypoint of each match
  std::vector<int> used(pts3.size(), 0);
  for (const auto& m : knn) {
    if (m.empty() || m[0].distance > params_.max_hamming) continue;
    if (m.size() > 1 && m[0].distance > params_.ratio * m[1].distance) continue;
    if (used[static_cast<size_t>(m[0].trainIdx)]++) continue;
    obj.push_back(pts3[static_cast<size_t>(m[0].trainIdx)]);
    img.push_back(keypoints[static_cast<size_t>(m[0].queryIdx)].pt);
    query.push_back(m[0].queryIdx);
  }
  res.matches = static_cast<int>(obj.size());
  if (res.matches < params_.min_inliers) return res;
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const auto& d = camera.distortion;
  const std::vector<double> dist{d.k1, d.k2, d.p1, d.p2, d.k3};
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const bool ok = cv::solvePnPRansac(
      obj, img, K, dist, rvec, tvec, false, params_.ransac_iterations,
      static_cast<float>(params_.reprojection_px), 0.99, inliers, cv::SOLVEPNP_EPNP);
  res.inliers = static_cast<int>(inliers.size());
  if (!ok || res.inliers < params_.min_inliers) return res;
  // Refine on the inliers.
  std::vector<cv::Point3f> obj_in;
  std::vector<cv::Point2f> img_in;
  for (int i : inliers) {
    obj_in.push_back(obj[static_cast<size_t>(i)]);
    img_in.push_back(img[static_cast<size_t>(i)]);
  }
  cv::solvePnP(obj_in, img_in, K, dist, rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d Re;
  cv::cv2eigen(R, Re);
  SE3 T_cam_world(SO3(Re),
                  Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  if (features && params_.use_depth)
    T_cam_world = refineWithDepth(T_cam_world, obj, query, inliers, *features, camera);
  res.T_world_cam = T_cam_world.inverse();
  res.localized = true;
  return res;
}

SE3 MapLocalizer::refineWithDepth(const SE3& T_cam_world, const std::vector<cv::Point3f>& obj,
                                  const std::vector<int>& query, const std::vector<int>& inliers,
                                  const vision::Features& f, const PinholeCamera& camera) const {
  const slam::StereoIntrinsics K = slam::stereoIntrinsics(camera, params_.orb);
  std::vector<slam::PoseObservation> obs;
  int with_depth = 0;
  for (int i : inliers) {
    const auto q = static_cast<size_t>(query[static_cast<size_t>(i)]);
    const cv::Point3f& p = obj[static_cast<size_t>(i)];
    slam::PoseObservation o;
    o.p_world = Eigen::Vector3d(p.x, p.y, p.z);
    o.uv = f.undist[q];
    o.has_right = f.depth[q] > 0;
    o.u_right = o.has_right ? f.u_right[q] : -1.0;
    o.sigma2 = std::pow(params_.orb.scale_factor, 2.0 * f.keypoints[q].octave);
    with_depth += o.has_right;
    obs.push_back(o);
  }
  if (with_depth < params_.min_inliers) return T_cam_world;  // no depth to speak of
  const slam::PoseOptimizationResult r =
      slam::optimizePose(T_cam_world, obs, K, slam::PoseOptimizerParams{});
  return r.num_inliers >= params_.min_inliers ? r.T_cam_world : T_cam_world;
}

LocalizationResult MapLocalizer::localize(const std::vector<cv::KeyPoint>& keypoints,
                                          const cv::Mat& descriptors, const PinholeCamera& camera) {
  return localize(keypoints, descriptors, camera, nullptr, std::nullopt);
}

std::optional<vision::Features> MapLocalizer::staticOnly(const vision::Features& features) {
  if (std::find(features.dynamic.begin(), features.dynamic.end(), 1) == features.dynamic.end())
    return std::nullopt;
  vision::Features f;
  for (size_t i = 0; i < features.size(); ++i) {
    if (i < features.dynamic.size() && features.dynamic[i]) continue;
    f.keypoints.push_back(features.keypoints[i]);
    f.undist.push_back(features.undist[i]);
    f.depth.push_back(features.depth[i]);
    f.u_right.push_back(features.u_right[i]);
    f.descriptors.push_back(features.descriptors.row(static_cast<int>(i)));
    f.dynamic.push_back(0);
  }
  return f;
}

// Features a filter flagged as on moving objects are neither matched nor used for the pose.
LocalizationResult MapLocalizer::localize(const vision::Features& features,
                                          const PinholeCamera& camera) {
  const auto f = staticOnly(features);
  const vision::Features& use = f ? *f : features;
  return localize(use.keypoints, use.descriptors, camera, &use, std::nullopt);
}

LocalizationResult MapLocalizer::localize(const vision::Features& features,
                                          const PinholeCamera& camera, TimeNs t_ns) {
  const auto f = staticOnly(features);
  const vision::Features& use = f ? *f : features;
  return localize(use.keypoints, use.descriptors, camera, &use, t_ns);
}

std::vector<int64_t> MapLocalizer::nearby(const SE3& T_world_cam, int n) const {
  std::vector<std::pair<double, int64_t>> near;
  const double max_rad = params_.nearby_deg * 3.14159265358979323846 / 180.0;
  for (const auto& kf : map_.keyframes) {
    const double d = (kf.T_world_cam.translation() - T_world_cam.translation()).norm();
    if (d > params_.nearby_m) continue;
    const double angle =
        Eigen::AngleAxisd(kf.T_world_cam.so3().matrix().transpose() * T_world_cam.so3().matrix())
            .angle();
    if (angle <= max_rad) near.emplace_back(d, kf.id);
  }
  std::sort(near.begin(), near.end());
  std::vector<int64_t> out;
  for (size_t i = 0; i < near.size() && static_cast<int>(i) < n; ++i) out.push_back(near[i].second);
  return out;
}

LocalizationResult MapLocalizer::localize(const std::vector<cv::KeyPoint>& keypoints,
                                          const cv::Mat& descriptors, const PinholeCamera& camera,
                                          const vision::Features* features,
                                          std::optional<TimeNs> t_ns) {
  WF_ASSERT(descriptors.rows == static_cast<int>(keypoints.size()),
            "one descriptor row per keypoint");
  // A recent fix is a prior: a new one far from it is a look-alike place, not a jump.
  const double dt =
      t_ns && has_prior_ ? static_cast<double>(*t_ns - prior_t_ns_) / kNsPerSecond : -1.0;
  const bool gated = params_.prior_s > 0 && dt >= 0 && dt <= params_.prior_s;
  auto inGate = [&](const SE3& T_world_cam) {
    const double d = (T_world_cam.translation() - prior_T_world_cam_.translation()).norm();
    const double deg = Eigen::AngleAxisd(prior_T_world_cam_.so3().matrix().transpose() *
                                         T_world_cam.so3().matrix())
                           .angle() *
                       180.0 / 3.14159265358979323846;
    return d <= params_.gate_m + params_.max_speed_mps * dt &&
           deg <= params_.gate_deg + params_.max_turn_dps * dt;
  };
  std::vector<std::pair<int64_t, double>> tries;
  auto tried = [&](int64_t id) {
    return std::any_of(tries.begin(), tries.end(), [&](const auto& t) { return t.first == id; });
  };
  if (last_keyframe_ >= 0) tries.emplace_back(last_keyframe_, 0.0);
  if (gated)
    for (int64_t id : nearby(prior_T_world_cam_, params_.nearby_candidates))
      if (!tried(id)) tries.emplace_back(id, 0.0);
  const size_t before_bow = tries.size();
  if (descriptors.rows > 0) {
    const place::PlaceRecognizer rec(
        index_,
        [this](place::KeyframeId id, int n) {
          std::vector<place::KeyframeId> out;
          for (int64_t nb : covisible(static_cast<int64_t>(id), n)) out.push_back(nb);
          return out;
        },
        params_.recognizer);
    for (const auto& c : rec.relocalizationCandidates(vocabulary_.transform(descriptors))) {
      if (tries.size() >= before_bow + static_cast<size_t>(params_.max_candidates)) break;
      if (!tried(static_cast<int64_t>(c.keyframe)))
        tries.emplace_back(static_cast<int64_t>(c.keyframe), c.score);
    }
  }
  LocalizationResult best, best_refused;
  int refused = 0;
  for (const auto& [kf, score] : tries) {
    LocalizationResult r = tryKeyframe(kf, keypoints, descriptors, camera, features);
    r.score = score;
    if (r.localized && gated && !inGate(r.T_world_cam)) {
      ++refused;
      if (r.inliers > best_refused.inliers) best_refused = r;
      r.localized = false;
    }
    if (r.localized && (!best.localized || r.inliers > best.inliers)) best = r;
    if (best.localized && best.inliers >= 3 * params_.min_inliers) break;  // clearly good
    if (!best.localized && r.matches > best.matches) best = r;
  }
  // A weak fix (a look-alike at a cold start) must not hold the gate shut against a far
  // stronger one: that one is taken and becomes the prior.
  if (!best.localized && best_refused.localized &&
      best_refused.inliers >= params_.override_inliers &&
      best_refused.inliers >= params_.override_ratio * prior_inliers_)
    best = best_refused;
  best.gated = refused;
  last_keyframe_ = best.localized ? best.keyframe : (gated ? last_keyframe_ : -1);
  if (best.localized && t_ns) {
    has_prior_ = true;
    prior_T_world_cam_ = best.T_world_cam;
    prior_t_ns_ = *t_ns;
    prior_inliers_ = best.inliers;
  }
  return best;
}

}  // namespace wayfinder::map
