#include <wayfinder/place/route_pose.h>

#include <wayfinder/core/error.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <string>
#include <vector>

namespace wayfinder::place {

std::string FeaturePoseParams::validate() const {
  if (query_features < 10) return "feature pose: query_features must be >= 10";
  if (query_levels < 1 || query_levels > 16) return "feature pose: query_levels must be in [1, 16]";
  if (min_inliers < 6) return "feature pose: min_inliers must be >= 6";
  if (!(threshold_px > 0.0)) return "feature pose: threshold_px must be > 0";
  if (iterations < 1) return "feature pose: iterations must be >= 1";
  if (seeds < 1) return "feature pose: seeds must be >= 1";
  if (strong_inliers < 0) return "feature pose: strong_inliers must be >= 0";
  if (views < 0 || reanchor < 0 || search < 0)
    return "feature pose: views, reanchor and search must be >= 0";
  if (!(max_offset_m > 0.0)) return "feature pose: max_offset_m must be > 0";
  if (std::string why = match.validate(); !why.empty()) return "feature pose: " + why;
  return "";
}

namespace {

// The query's features bucketed on a grid of cell_px cells (undistorted pixels).
struct QueryBuckets {
  int cols = 0, rows = 0, cell = 16;
  std::vector<int> start, idx;  // CSR: cell c holds idx[start[c] .. start[c + 1])
  QueryBuckets(const vision::Features& f, int width, int height, int cell_px) : cell(cell_px) {
    cols = std::max(1, (width + cell - 1) / cell);
    rows = std::max(1, (height + cell - 1) / cell);
    std::vector<int> of(f.size());
    start.assign(static_cast<size_t>(cols) * rows + 1, 0);
    for (size_t i = 0; i < f.size(); ++i) {
      const int cx = std::clamp(static_cast<int>(f.undist[i].x() / cell), 0, cols - 1);
      const int cy = std::clamp(static_cast<int>(f.undist[i].y() / cell), 0, rows - 1);
      of[i] = cy * cols + cx;
      ++start[of[i] + 1];
    }
    for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
    idx.resize(f.size());
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < f.size(); ++i) idx[fill[of[i]]++] = static_cast<int>(i);
  }
};

}  // namespace

double yawOfDirection(const Eigen::Vector3d& d) { return std::atan2(d.x(), d.z()) * 180.0 / M_PI; }

namespace {

// Reprojection inliers of a pose (threshold in pixels).
std::vector<int> inliersOf(const std::vector<cv::Point3f>& obj, const std::vector<cv::Point2f>& img,
                           const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                           const PinholeCamera& cam, double threshold_px) {
  std::vector<int> in;
  const double t2 = threshold_px * threshold_px;
  for (size_t i = 0; i < obj.size(); ++i) {
    const Eigen::Vector3d x = R * Eigen::Vector3d(obj[i].x, obj[i].y, obj[i].z) + t;
    if (!(x.z() > 0.05)) continue;
    const double u = cam.fx * x.x() / x.z() + cam.cx - img[i].x;
    const double v = cam.fy * x.y() / x.z() + cam.cy - img[i].y;
    if (u * u + v * v <= t2) in.push_back(static_cast<int>(i));
  }
  return in;
}

}  // namespace

namespace {

// Robust Gauss-Newton pose refinement (Cauchy weights of scale scale_px on the pixel
// residual), pose perturbed on the left: X_q = exp(w) (R X + t) + v.
void robustRefine(const std::vector<cv::Point3f>& obj, const std::vector<cv::Point2f>& img,
                  const PinholeCamera& cam, double scale_px, int iterations, Eigen::Matrix3d* R,
                  Eigen::Vector3d* t) {
  const double s2 = scale_px * scale_px;
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    int used = 0;
    for (size_t i = 0; i < obj.size(); ++i) {
      const Eigen::Vector3d x = *R * Eigen::Vector3d(obj[i].x, obj[i].y, obj[i].z) + *t;
      if (!(x.z() > 0.1)) continue;
      const double iz = 1.0 / x.z();
      const double u = cam.fx * x.x() * iz + cam.cx - img[i].x;
      const double v = cam.fy * x.y() * iz + cam.cy - img[i].y;
      const double w = 1.0 / (1.0 + (u * u + v * v) / s2);
      // d(pixel)/d(x) and d(x)/d(w, v) = [-[x]_x, I].
      Eigen::Matrix<double, 2, 3> Jp;
      Jp << cam.fx * iz, 0, -cam.fx * x.x() * iz * iz, 0, cam.fy * iz, -cam.fy * x.y() * iz * iz;
      Eigen::Matrix3d skew;
      skew << 0, -x.z(), x.y(), x.z(), 0, -x.x(), -x.y(), x.x(), 0;
      Eigen::Matrix<double, 2, 6> J;
      J.leftCols<3>() = -Jp * skew;
      J.rightCols<3>() = Jp;
      H += w * J.transpose() * J;
      g += w * J.transpose() * Eigen::Vector2d(u, v);
      ++used;
    }
    if (used < 4) return;
    const Eigen::Matrix<double, 6, 1> d =
        -(H + 1e-6 * Eigen::Matrix<double, 6, 6>::Identity()).ldlt().solve(g);
    if (!d.allFinite()) return;
    const Eigen::Vector3d w = d.head<3>();
    const double a = w.norm();
    const Eigen::Matrix3d dR =
        a > 1e-12 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
    *R = dR * *R;
    *t = dR * *t + d.tail<3>();
    if (a < 1e-6 && d.tail<3>().norm() < 1e-6) return;
  }
}

}  // namespace

namespace {

// Pose from correspondences by iterative PnP from (R, t), then its inliers; twice.
bool refinePose(const std::vector<cv::Point3f>& obj, const std::vector<cv::Point2f>& img,
                const PinholeCamera& cam, double threshold_px, int min_inliers, Eigen::Matrix3d* R,
                Eigen::Vector3d* t, std::vector<int>* inl) {
  for (int round = 0; round < 2; ++round) {
    if (static_cast<int>(inl->size()) < min_inliers) return false;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> p;
    for (int i : *inl) o.push_back(obj[i]), p.push_back(img[i]);
    robustRefine(o, p, cam, threshold_px, 10, R, t);
    *inl = inliersOf(obj, img, *R, *t, cam, threshold_px);
  }
  return static_cast<int>(inl->size()) >= min_inliers;
}

}  // namespace

FeaturePose featurePose(const Route& route, int place, const vision::Features& query,
                        const PinholeCamera& cam, const FeaturePoseParams& params,
                        const FeaturePose* seed) {
  FeaturePose res;
  if (!route.hasFeatures() || place < 0 || place >= static_cast<int>(route.size()) ||
      query.size() < 6) {
    return res;
  }
  // The place's features and, with views, its neighbours' in the place's camera frame.
  const RoutePlace& pp = route.places[place];
  const bool posed = pp.p_world && pp.q_world_cam;
  const int n = static_cast<int>(route.size());
  const int lo = posed ? std::max(0, place - params.views) : place;
  const int hi = posed ? std::min(n - 1, place + params.views) : place;
  std::vector<cv::Point3f> pts;
  std::vector<const uint8_t*> desc;
  size_t own_begin = 0, own_end = 0;  // the place's own points in pts
  for (int k = lo; k <= hi; ++k) {
    const RoutePlace& pk = route.places[k];
    if (k != place && !(pk.p_world && pk.q_world_cam)) continue;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    if (k != place) {
      R = (pp.q_world_cam->conjugate() * *pk.q_world_cam).toRotationMatrix();
      t = pp.q_world_cam->conjugate() * (*pk.p_world - *pp.p_world);
    }
    const uint32_t a = route.feature_start[k], b = route.feature_start[k + 1];
    if (k == place) own_begin = pts.size();
    for (uint32_t i = a; i < b; ++i) {
      const float* x = route.feature_xyz.data() + 3 * static_cast<size_t>(i);
      Eigen::Vector3d xk(x[0], x[1], x[2]);
      if (xk.norm() > 0.5 * kFarFeatureM) {
        if (params.far_depth_m <= 0.0) continue;
        xk *= params.far_depth_m / xk.norm();
      }
      const Eigen::Vector3d p = R * xk + t;
      pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                       static_cast<float>(p.z()));
    }
    for (uint32_t i = a; i < b; ++i) {
      const float* x = route.feature_xyz.data() + 3 * static_cast<size_t>(i);
      if (params.far_depth_m <= 0.0 &&
          Eigen::Vector3d(x[0], x[1], x[2]).norm() > 0.5 * kFarFeatureM)
        continue;
      desc.push_back(route.feature_desc.data() + 32 * static_cast<size_t>(i));
    }
    if (k == place) own_end = pts.size();
  }
  if (pts.size() < 6) return res;
  const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  // Guided matching: each recorded point searched among the query features near where the
  // pose projects it, with the ratio test among those candidates only (repeated texture -
  // tiles, ceiling panels - fails a ratio test over the whole image); a query feature keeps
  // its closest recorded point.
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  const QueryBuckets buckets(query, cam.width, cam.height, 16);
  const auto guided = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double radius,
                          size_t from, size_t to) {
    obj.clear();
    img.clear();
    std::vector<int> taken(query.size(), -1), dist;
    const double r2 = radius * radius;
    for (size_t i = from; i < to; ++i) {
      const Eigen::Vector3d x = R * Eigen::Vector3d(pts[i].x, pts[i].y, pts[i].z) + t;
      if (!(x.z() > 0.1)) continue;
      const double u = cam.fx * x.x() / x.z() + cam.cx, v = cam.fy * x.y() / x.z() + cam.cy;
      if (u < -radius || v < -radius || u > cam.width + radius || v > cam.height + radius) continue;
      // Best and second-best descriptor distance among the features within the radius.
      const int c0 = std::max(0, static_cast<int>((u - radius) / buckets.cell));
      const int c1 = std::min(buckets.cols - 1, static_cast<int>((u + radius) / buckets.cell));
      const int r0 = std::max(0, static_cast<int>((v - radius) / buckets.cell));
      const int r1 = std::min(buckets.rows - 1, static_cast<int>((v + radius) / buckets.cell));
      const uint8_t* di = desc[i];
      int best = 257, second = 257, bj = -1;
      for (int cy = r0; cy <= r1; ++cy) {
        for (int cx = c0; cx <= c1; ++cx) {
          const int c = cy * buckets.cols + cx;
          for (int k = buckets.start[c]; k < buckets.start[c + 1]; ++k) {
            const int j = buckets.idx[k];
            const double du = query.undist[j].x() - u, dv = query.undist[j].y() - v;
            if (du * du + dv * dv > r2) continue;
            const int d = vision::descriptorDistance(di, query.descriptors.ptr<uint8_t>(j));
            if (d < best) {
              second = best;
              best = d;
              bj = j;
            } else if (d < second) {
              second = d;
            }
          }
        }
      }
      if (bj < 0 || best > params.guided_match.max_distance ||
          !(second > 256 || best < params.guided_match.ratio * second)) {
        continue;
      }
      if (taken[bj] >= 0) {  // a query feature keeps its closest recorded point
        if (dist[taken[bj]] > best) obj[taken[bj]] = pts[i], dist[taken[bj]] = best;
        continue;
      }
      taken[bj] = static_cast<int>(obj.size());
      obj.push_back(pts[i]);
      const Eigen::Vector2d& q = query.undist[bj];
      img.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
      dist.push_back(best);
    }
  };
  // The first matches: guided around the seed, or descriptor matches over the whole query.
  if (seed && seed->valid) {
    // The widest search (its cost grows with the radius); with seed_own_only on the place's
    // own points only.
    guided(seed->R_q_p, seed->t_q_p, params.seed_radius_px, params.seed_own_only ? own_begin : 0,
           params.seed_own_only ? own_end : pts.size());
  } else {
    cv::Mat all(static_cast<int>(desc.size()), 32, CV_8U);
    for (size_t i = 0; i < desc.size(); ++i)
      std::memcpy(all.ptr<uint8_t>(static_cast<int>(i)), desc[i], 32);
    const std::vector<vision::Match> m =
        vision::matchBruteForce(all, {}, query.descriptors, params.match);
    obj.clear();
    img.clear();
    for (const vision::Match& mm : m) {
      obj.push_back(pts[mm.a]);
      const Eigen::Vector2d& u = query.undist[mm.b];
      img.emplace_back(static_cast<float>(u.x()), static_cast<float>(u.y()));
    }
  }
  res.matches = static_cast<int>(obj.size());
  if (res.matches < params.min_inliers) return res;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  if (seed && seed->valid && !params.seed_ransac) {
    // From the seed, robust Gauss-Newton at shrinking scales (the guided matches' outliers
    // are spread over the search radius), then the inliers at the threshold.
    R = seed->R_q_p;
    t = seed->t_q_p;
    for (double scale : {0.5 * params.seed_radius_px, 0.25 * params.seed_radius_px,
                         2.0 * params.threshold_px, params.threshold_px}) {
      robustRefine(obj, img, cam, scale, 5, &R, &t);
    }
    std::vector<int> inl = inliersOf(obj, img, R, t, cam, params.threshold_px);
    if (static_cast<int>(inl.size()) < params.min_inliers) return res;
    res.inliers = static_cast<int>(inl.size());
  } else {
    cv::Mat rvec, tvec;
    std::vector<int> inl;
    if (!cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, params.iterations,
                            static_cast<float>(params.threshold_px), 0.999, inl,
                            cv::SOLVEPNP_AP3P) ||
        static_cast<int>(inl.size()) < params.min_inliers) {
      return res;
    }
    cv::Mat Rm;
    cv::Rodrigues(rvec, Rm);
    cv::cv2eigen(Rm, R);
    cv::cv2eigen(tvec, t);
    if (!refinePose(obj, img, cam, params.threshold_px, params.min_inliers, &R, &t, &inl))
      return res;
    res.inliers = static_cast<int>(inl.size());
  }
  // Guided rounds at shrinking radii, the pose refined on each.
  for (double radius : params.guided_radii_px) {
    guided(R, t, radius, 0, pts.size());
    std::vector<int> inl =
        inliersOf(obj, img, R, t, cam, std::max(params.threshold_px, 0.5 * radius));
    Eigen::Matrix3d R2 = R;
    Eigen::Vector3d t2 = t;
    if (!refinePose(obj, img, cam, params.threshold_px, params.min_inliers, &R2, &t2, &inl)) {
      break;
    }
    R = R2;
    t = t2;
    res.matches = static_cast<int>(obj.size());
    res.inliers = static_cast<int>(inl.size());
  }
  if (res.inliers < params.min_inliers) return res;
  const Eigen::Vector3d c = -R.transpose() * t;  // query camera centre in the place's frame
  if (!R.allFinite() || !c.allFinite() || c.norm() > params.max_offset_m) return res;
  res.valid = true;
  res.R_q_p = R;
  res.t_q_p = t;
  res.yaw_deg = yawOfDirection(R * Eigen::Vector3d::UnitZ());
  res.lateral_m = c.x();
  res.forward_m = c.z();
  return res;
}

FeaturePose poseFromHeading(double yaw_deg, double lateral_m, double forward_m) {
  FeaturePose p;
  const double a = yaw_deg * M_PI / 180.0;
  p.R_q_p << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  p.t_q_p = -p.R_q_p * Eigen::Vector3d(lateral_m, 0.0, forward_m);
  p.valid = true;
  p.yaw_deg = yaw_deg;
  p.lateral_m = lateral_m;
  p.forward_m = forward_m;
  return p;
}

}  // namespace wayfinder::place
