#include <wayfinder/slam/dynamic_filter.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <wayfinder/core/time.h>
#include <wayfinder/core/error.h>

namespace wayfinder::slam {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
float depthAt(const cv::Mat& d, cv::Point2f p) {
  const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
  if (d.empty() || x < 0 || y < 0 || x >= d.cols || y >= d.rows) return 0.f;
  const float v = d.at<float>(y, x);
  return std::isfinite(v) && v > 0.f ? v : 0.f;
}

bool maskAt(const cv::Mat& m, cv::Point2f p) {
  if (m.empty()) return false;
  const int x = std::clamp(static_cast<int>(std::lround(p.x)), 0, m.cols - 1);
  const int y = std::clamp(static_cast<int>(std::lround(p.y)), 0, m.rows - 1);
  return m.at<uint8_t>(y, x) != 0;
}

/// Grows the region at the seeds' depth (4-connected, |d - seed_d| <= tol) inside `win`;
/// writes `label` into `labels` for the pixels reached. Returns the pixel count.
int growRegion(const cv::Mat& depth, const std::vector<cv::Point>& seeds, float seed_d, float tol,
               cv::Rect win, int label, cv::Mat* labels) {
  win &= cv::Rect(0, 0, depth.cols, depth.rows);
  std::vector<cv::Point> stack;
  for (const auto& q : seeds)
    if (win.contains(q) && labels->at<int>(q) == 0) {
      labels->at<int>(q) = label;
      stack.push_back(q);
    }
  int n = 0;
  while (!stack.empty()) {
    const cv::Point q = stack.back();
    stack.pop_back();
    ++n;
    const cv::Point nb[4] = {{q.x + 1, q.y}, {q.x - 1, q.y}, {q.x, q.y + 1}, {q.x, q.y - 1}};
    for (const auto& r : nb) {
      if (!win.contains(r) || labels->at<int>(r) != 0) continue;
      const float v = depth.at<float>(r);
      if (!(v > 0.f) || std::abs(v - seed_d) > tol) continue;
      labels->at<int>(r) = label;
      stack.push_back(r);
    }
  }
  return n;
}

/// Clears the pixels of region `label` inside `win` that were not on `prev` (the previous
/// frame's regions) when moved back by `flow`: a carried region follows its object, it does
/// not spread over the surface around it.
void keepWhereItWas(const cv::Mat& prev, cv::Point flow, cv::Rect win, int label, cv::Mat* labels) {
  win &= cv::Rect(0, 0, labels->cols, labels->rows);
  const cv::Rect inside(0, 0, prev.cols, prev.rows);
  for (int y = win.y; y < win.y + win.height; ++y)
    for (int x = win.x; x < win.x + win.width; ++x) {
      int& l = labels->at<int>(y, x);
      if (l != label) continue;
      const cv::Point from(x - flow.x, y - flow.y);
      if (!inside.contains(from) || !prev.at<uint8_t>(from)) l = 0;
    }
}

/// Pixels (CV_8U, 255) whose current surface lies in front of everything the previous frame
/// saw around where they project: a static scene never shows a point in front of the surface
/// that was visible along its ray a frame earlier, so these are the leading edges (and, for
/// people walking towards the camera, the bodies) of moving objects. `R`, `t` map previous to
/// current camera coordinates; `K` holds work-resolution intrinsics; `prev_min` is the previous
/// depth min-filtered over 3x3 (so edges do not fire); no reading (0) is no evidence.
cv::Mat appearedInFront(const cv::Mat& depth, const cv::Mat& prev_min, const cv::Matx33d& R,
                        const cv::Vec3d& t, const cv::Matx33d& K, double abs_m, double rel) {
  cv::Mat out = cv::Mat::zeros(depth.size(), CV_8U);
  const double fx = K(0, 0), fy = K(1, 1), cx = K(0, 2), cy = K(1, 2);
  const cv::Matx33d Rt = R.t();
  const cv::Vec3d tb = -(Rt * t);
  // Pp = z Rt (rx, ry, 1) + tb with the ray (rx, ry) of the pixel: per row, Rt (0, ry, 1) is
  // fixed and each pixel adds rx times Rt's first column.
  const cv::Vec3d c0(Rt(0, 0), Rt(1, 0), Rt(2, 0));
  for (int y = 0; y < depth.rows; ++y) {
    const float* d = depth.ptr<float>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    const double ry = (y - cy) / fy;
    const cv::Vec3d row(Rt(0, 1) * ry + Rt(0, 2), Rt(1, 1) * ry + Rt(1, 2),
                        Rt(2, 1) * ry + Rt(2, 2));
    for (int x = 0; x < depth.cols; ++x) {
      const double z = d[x];
      if (!(z > 0)) continue;
      const double rx = (x - cx) / fx;
      const double pz = z * (row[2] + rx * c0[2]) + tb[2];
      if (pz <= 0) continue;
      const double inv = 1.0 / pz;
      const int u = cvRound(fx * (z * (row[0] + rx * c0[0]) + tb[0]) * inv + cx);
      const int v = cvRound(fy * (z * (row[1] + rx * c0[1]) + tb[1]) * inv + cy);
      if (u < 0 || v < 0 || u >= prev_min.cols || v >= prev_min.rows) continue;
      const float dp = prev_min.at<float>(v, u);
      if (dp > 0.f && pz < dp - std::max(abs_m, rel * dp)) o[x] = 255;
    }
  }
  return out;
}
/// How widely points spread over the image: over a grid of `cells` x (3/4 cells) cells, the
/// sum per cell of its points counted up to `cap`.
int imageSpread(const std::vector<cv::Point2f>& pts, int width, int height, int cells, int cap) {
  const int gx = cells, gy = std::max(1, cells * 3 / 4);
  std::vector<int> n(static_cast<size_t>(gx * gy), 0);
  int score = 0;
  for (const auto& q : pts) {
    const int cx = std::clamp(static_cast<int>(q.x * gx / width), 0, gx - 1);
    const int cy = std::clamp(static_cast<int>(q.y * gy / height), 0, gy - 1);
    if (n[cy * gx + cx]++ < cap) ++score;
  }
  return score;
}
}  // namespace

DynamicMode parseDynamicMode(const std::string& s) {
  if (s == "off") return DynamicMode::kOff;
  if (s == "detect") return DynamicMode::kDetect;
  if (s == "geometry") return DynamicMode::kGeometry;
  if (s == "both") return DynamicMode::kBoth;
  throw InputError("dynamic mode must be off, detect, geometry or both, not '" + s + "'");
}

const char* toString(DynamicMode m) {
  switch (m) {
    case DynamicMode::kOff:
      return "off";
    case DynamicMode::kDetect:
      return "detect";
    case DynamicMode::kGeometry:
      return "geometry";
    case DynamicMode::kBoth:
      return "both";
  }
  return "?";
}

std::string MotionConsistencyParams::validate() const {
  if (max_corners < 10) return "max_corners must be >= 10";
  if (!(corner_quality > 0 && corner_quality < 1)) return "corner_quality must be in (0, 1)";
  if (lk_window_px < 5 || lk_levels < 0) return "lk_window_px >= 5 and lk_levels >= 0";
  if (lk_iterations < 1 || !(lk_epsilon_px > 0)) return "lk_iterations >= 1 and lk_epsilon_px > 0";
  if (!(fb_max_px > 0 && ransac_px > 0 && epipolar_px > 0 && reproj_px > 0 && pnp_ransac_px > 0))
    return "pixel thresholds must be > 0";
  if (!(depth_rel > 0 && depth_abs_m >= 0)) return "depth_rel > 0 and depth_abs_m >= 0";
  if (min_static_points < 8) return "min_static_points must be >= 8";
  if (!(flow_scale >= 0)) return "flow_scale must be >= 0";
  if (!(max_moving_fraction > 0 && max_moving_fraction <= 1))
    return "max_moving_fraction must be in (0, 1]";
  if (!(grow_tolerance_m > 0 && grow_radius_m > 0)) return "grow tolerance and radius > 0";
  if (min_seeds < 1) return "min_seeds must be >= 1";
  if (!(region_moving_fraction >= 0 && region_moving_fraction <= 1))
    return "region_moving_fraction must be in [0, 1]";
  if (!(region_strong_fraction >= 0 && region_strong_fraction <= 1))
    return "region_strong_fraction must be in [0, 1]";
  if (work_width_px < 80) return "work_width_px must be >= 80";
  if (!(dense_abs_m >= 0 && dense_rel >= 0)) return "dense_abs_m and dense_rel must be >= 0";
  if (dense_min_px < 1 || dense_min_tracks < 0) return "dense_min_px >= 1, dense_min_tracks >= 0";
  if (!(dense_moving_fraction >= 0 && dense_moving_fraction <= 1))
    return "dense_moving_fraction must be in [0, 1]";
  if (carry_frames < 0 || carry_frames > 250) return "carry_frames must be in [0, 250]";
  if (dense_gap_frames < 0 || dense_gap_frames > 60) return "dense_gap_frames must be in [0, 60]";
  if (spread_cells < 0 || spread_cells > 64 || spread_cap < 1)
    return "spread_cells must be in [0, 64] and spread_cap >= 1";
  if (!(carry_radius_m > 0) || veto_radius_px < 0) return "carry_radius_m > 0, veto_radius_px >= 0";
  if (carry_slack_px < -1) return "carry_slack_px must be >= -1 (-1: off)";
  return {};
}

MotionConsistency::MotionConsistency(const MotionConsistencyParams& params,
                                     const PinholeCamera& camera)
    : p_(params), cam_(camera) {
  if (const auto e = p_.validate(); !e.empty()) throw InputError("motion consistency: " + e);
  if (const auto e = cam_.validate(); !e.empty()) throw InputError("motion consistency: " + e);
  scale_ = std::min(1.0, static_cast<double>(p_.work_width_px) / cam_.width);
}

MotionResult MotionConsistency::update(const cv::Mat& grey_full, const cv::Mat& depth_full,
                                       const cv::Mat& prior_dynamic) {
  MotionResult r;
  const double s = scale_;
  cv::Mat grey, depth;
  if (s < 1.0) {
    cv::resize(grey_full, grey, cv::Size(), s, s, cv::INTER_AREA);
    if (!depth_full.empty()) cv::resize(depth_full, depth, cv::Size(), s, s, cv::INTER_NEAREST);
  } else {
    grey = grey_full;
    depth = depth_full;
  }
  r.moving_mask = cv::Mat::zeros(grey_full.size(), CV_8U);
  if (prev_grey_.empty() || prev_grey_.size() != grey.size()) {
    prev_grey_ = grey.clone();
    prev_depth_ = depth.clone();
    prev_pyr_.clear();
    return r;
  }
  std::vector<cv::Point2f> p0, p1, pb;
  cv::goodFeaturesToTrack(prev_grey_, p0, p_.max_corners, p_.corner_quality,
                          std::max(2.0, p_.corner_min_distance_px * s));
  const bool lk_ran = p0.size() >= 8;
  if (lk_ran) {
    std::vector<uint8_t> st1, st2;
    std::vector<float> err;
    const cv::Size win(p_.lk_window_px, p_.lk_window_px);
    // One pyramid (with derivatives) per frame, kept for the next: the forward and backward
    // passes and the next frame's forward pass share it.
    cv::buildOpticalFlowPyramid(grey, cur_pyr_, win, p_.lk_levels);
    if (prev_pyr_.empty()) cv::buildOpticalFlowPyramid(prev_grey_, prev_pyr_, win, p_.lk_levels);
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, p_.lk_iterations,
                                p_.lk_epsilon_px);
    cv::calcOpticalFlowPyrLK(prev_pyr_, cur_pyr_, p0, p1, st1, err, win, p_.lk_levels, crit);
    cv::calcOpticalFlowPyrLK(cur_pyr_, prev_pyr_, p1, pb, st2, err, win, p_.lk_levels, crit);
    std::vector<cv::Point2f> a, b;  // previous / current, work pixels
    for (size_t i = 0; i < p0.size(); ++i) {
      if (!st1[i] || !st2[i] || cv::norm(pb[i] - p0[i]) > p_.fb_max_px * s) continue;
      if (p1[i].x < 0 || p1[i].y < 0 || p1[i].x > grey.cols - 1 || p1[i].y > grey.rows - 1)
        continue;
      a.push_back(p0[i]);
      b.push_back(p1[i]);
    }
    // Likely static: not on the prior dynamic mask of the previous frame.
    std::vector<cv::Point2f> sa, sb;
    for (size_t i = 0; i < a.size(); ++i)
      if (!maskAt(prior_dynamic, a[i] * (1.0 / s))) {
        sa.push_back(a[i]);
        sb.push_back(b[i]);
      }
    r.points.resize(b.size());
    for (size_t i = 0; i < b.size(); ++i) r.points[i] = b[i] * (1.0 / s);
    r.moving.assign(b.size(), 0);
    std::vector<uint8_t> checked(b.size(), 0);  // passed the reprojection and depth checks
    std::vector<uint8_t> edge(b.size(), 0);     // on a depth edge: the epipolar check only
    cv::Mat appeared;  // work resolution: surfaces in front of what the previous frame saw
    if (static_cast<int>(sa.size()) >= p_.min_static_points) {
      // Camera motion from the likely-static tracks with depth (PnP RANSAC): it predicts
      // each point's pixel and depth and gives F = K^-T [t]x R K^-1. Without enough depth,
      // F comes from the 2D tracks alone (RANSAC), which is degenerate on planar scenes.
      std::vector<cv::Point3f> X;
      std::vector<cv::Point2f> u;
      std::vector<cv::Point2f> nd0, nd1;  // tracks without depth, full resolution
      for (size_t i = 0; i < sa.size(); ++i) {
        const float d0 = depthAt(prev_depth_, sa[i]);
        if (d0 <= 0) {
          nd0.push_back(sa[i] * (1.0 / s));
          nd1.push_back(sb[i] * (1.0 / s));
          continue;
        }
        const Eigen::Vector3d P = cam_.unproject(Eigen::Vector2d(sa[i].x / s, sa[i].y / s), d0);
        X.emplace_back(P.x(), P.y(), P.z());
        u.push_back(sb[i] * (1.0 / s));
      }
      const cv::Matx33d K(cam_.fx, 0, cam_.cx, 0, cam_.fy, cam_.cy, 0, 0, 1);
      cv::Matx33d Fm;
      bool have_f = false, have_pose = false;
      cv::Matx33d R;
      cv::Vec3d t;
      if (static_cast<int>(X.size()) >= p_.min_static_points) {
        cv::Mat rvec, tvec;
        std::vector<int> pin;
        const auto ransac = [&](const std::vector<int>& sub, int min_inliers, cv::Mat* rv,
                                cv::Mat* tv, std::vector<int>* inl) {
          std::vector<cv::Point3f> Xs;
          std::vector<cv::Point2f> us;
          for (int k : sub) Xs.push_back(X[k]), us.push_back(u[k]);
          std::vector<int> in_sub;
          inl->clear();
          if (static_cast<int>(sub.size()) < min_inliers ||
              !cv::solvePnPRansac(Xs, us, K, cv::noArray(), *rv, *tv, false, 100,
                                  static_cast<float>(p_.pnp_ransac_px), 0.99, in_sub,
                                  cv::SOLVEPNP_AP3P))
            return false;
          for (int k : in_sub) inl->push_back(sub[k]);
          return static_cast<int>(inl->size()) >= min_inliers;
        };
        // Support of a camera motion: its PnP inliers plus the tracks without depth on their
        // epipolar lines (or, without translation, where the rotation puts them), by spread.
        const auto support = [&](const cv::Mat& rv, const cv::Mat& tv,
                                 const std::vector<int>& inl) {
          cv::Matx33d Rh;
          cv::Rodrigues(rv, Rh);
          const cv::Vec3d th(tv);
          const cv::Matx33d Ki = K.inv();
          const cv::Matx33d tx(0, -th[2], th[1], th[2], 0, -th[0], -th[1], th[0], 0);
          const cv::Matx33d F = Ki.t() * tx * Rh * Ki, H = K * Rh * Ki;
          const bool moved = cv::norm(th) > 1e-4;
          std::vector<cv::Point2f> pts;
          for (int k : inl) pts.push_back(u[k]);
          for (size_t j = 0; j < nd0.size(); ++j) {
            const cv::Vec3d x0(nd0[j].x, nd0[j].y, 1.0);
            double d;
            if (moved) {
              const cv::Vec3d l = F * x0;
              const double den = std::hypot(l[0], l[1]);
              d = den > 0 ? std::abs(l[0] * nd1[j].x + l[1] * nd1[j].y + l[2]) / den : 0;
            } else {
              const cv::Vec3d q = H * x0;
              d = q[2] > 0 ? std::hypot(q[0] / q[2] - nd1[j].x, q[1] / q[2] - nd1[j].y) : 1e9;
            }
            if (d <= p_.epipolar_px) pts.push_back(nd1[j]);
          }
          return imageSpread(pts, cam_.width, cam_.height, p_.spread_cells, p_.spread_cap);
        };
        std::vector<int> all(X.size());
        for (size_t k = 0; k < X.size(); ++k) all[k] = static_cast<int>(k);
        bool found = ransac(all, p_.min_static_points, &rvec, &tvec, &pin);
        // The largest consensus is not always the static scene: a textured person near the
        // camera can hold most of the corners with depth. The tracks it leaves out get a
        // hypothesis of their own, and the one with the wider support wins.
        const int min2 = std::max(8, p_.min_static_points / 2);
        if (found && p_.spread_cells > 0 && static_cast<int>(X.size() - pin.size()) >= min2) {
          std::vector<uint8_t> used(X.size(), 0);
          for (int k : pin) used[k] = 1;
          std::vector<int> rest;
          for (size_t k = 0; k < X.size(); ++k)
            if (!used[k]) rest.push_back(static_cast<int>(k));
          cv::Mat rvec2, tvec2;
          std::vector<int> pin2;
          if (ransac(rest, min2, &rvec2, &tvec2, &pin2)) {
            const int s1 = support(rvec, tvec, pin), s2 = support(rvec2, tvec2, pin2);
            if (s2 > s1) {
              rvec = rvec2, tvec = tvec2, pin = std::move(pin2);
              r.second_hypothesis = 1;
            }
          }
        }
        if (found) {
          std::vector<cv::Point3f> Xi;
          std::vector<cv::Point2f> ui;
          for (int k : pin) Xi.push_back(X[k]), ui.push_back(u[k]);
          cv::solvePnP(Xi, ui, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
          cv::Rodrigues(rvec, R);
          t = cv::Vec3d(tvec);
          have_pose = true;
          r.static_used = static_cast<int>(pin.size());
          const cv::Matx33d tx(0, -t[2], t[1], t[2], 0, -t[0], -t[1], t[0], 0);
          if (cv::norm(t) > 1e-4) {
            Fm = K.inv().t() * tx * R * K.inv();
            have_f = true;
          }
        }
      }
      if (!have_pose) {
        std::vector<uint8_t> inl;
        const cv::Mat F =
            cv::findFundamentalMat(sa, sb, cv::FM_RANSAC, p_.ransac_px * s, 0.99, inl);
        if (F.rows == 3 && F.cols == 3) {
          // F in full-resolution pixels: x_work = s x_full.
          const cv::Matx33d S(s, 0, 0, 0, s, 0, 0, 0, 1);
          Fm = S.t() * cv::Matx33d(F) * S;
          have_f = true;
          r.static_used = static_cast<int>(std::count(inl.begin(), inl.end(), 1));
        }
      }
      r.valid = have_f || have_pose;
      // Thresholds grow with the image motion (blur and LK error on a bobbing walking camera).
      std::vector<float> flow;
      for (size_t i = 0; i < sa.size(); ++i) flow.push_back(cv::norm(sb[i] - sa[i]) / s);
      std::nth_element(flow.begin(), flow.begin() + flow.size() / 2, flow.end());
      const double flow_med = flow[flow.size() / 2];
      const double epi_thr = std::max(p_.epipolar_px, p_.flow_scale * flow_med);
      const double rep_thr = std::max(p_.reproj_px, p_.flow_scale * flow_med * 1.5);
      cv::Mat prev_lo, prev_hi, cur_lo, cur_hi;  // 3x3 min / max of the depth (0: no reading)
      if (have_pose && !prev_depth_.empty()) {
        cv::erode(prev_depth_, prev_lo, cv::Mat());
        cv::dilate(prev_depth_, prev_hi, cv::Mat());
      }
      if (have_pose && !depth.empty()) {
        cv::erode(depth, cur_lo, cv::Mat());
        cv::dilate(depth, cur_hi, cv::Mat());
      }
      for (size_t i = 0; i < a.size(); ++i) {
        const cv::Point2f fa = a[i] * (1.0 / s), fb = b[i] * (1.0 / s);
        if (have_f) {
          const cv::Vec3d l = Fm * cv::Vec3d(fa.x, fa.y, 1.0);
          const double den = std::hypot(l[0], l[1]);
          const double d = den > 0 ? std::abs(l[0] * fb.x + l[1] * fb.y + l[2]) / den : 0;
          if (d > epi_thr) {
            r.moving[i] = 1;
            ++r.by_epipolar;
          }
        }
        if (!have_pose) continue;
        const float d0 = depthAt(prev_depth_, a[i]);
        if (d0 <= 0) continue;
        // On a depth edge the track's depth is ambiguous (LK may follow either side): the
        // reprojection and depth checks need that depth, so the track is left to the epipolar
        // test. Corners sit on such edges often (a desk's rim against the floor).
        const float lo0 = depthAt(prev_lo, a[i]), hi0 = depthAt(prev_hi, a[i]);
        if (lo0 <= 0 || hi0 - lo0 > std::max(p_.depth_abs_m, p_.depth_rel * d0)) {
          ++r.on_edge;
          edge[i] = 1;
          continue;
        }
        const Eigen::Vector3d P = cam_.unproject(Eigen::Vector2d(fa.x, fa.y), d0);
        const cv::Vec3d Q = R * cv::Vec3d(P.x(), P.y(), P.z()) + t;
        if (Q[2] <= 0) continue;
        const double ex = cam_.fx * Q[0] / Q[2] + cam_.cx - fb.x;
        const double ey = cam_.fy * Q[1] / Q[2] + cam_.cy - fb.y;
        if (std::hypot(ex, ey) > rep_thr) {
          r.moving[i] = 1;
          ++r.by_reprojection;
        }
        // Moving in depth when the predicted depth is off every reading around the track.
        const float lo1 = depthAt(cur_lo, b[i]), hi1 = depthAt(cur_hi, b[i]);
        const double tol = std::max(p_.depth_abs_m, p_.depth_rel * Q[2]);
        if (lo1 > 0 && (Q[2] < lo1 - tol || Q[2] > hi1 + tol)) {
          r.moving[i] = 1;
          ++r.by_depth;
        }
        checked[i] = lo1 > 0 && !r.moving[i];
      }
      if (have_pose && p_.dense_check && !depth.empty() && !prev_depth_.empty()) {
        const cv::Matx33d Kw(cam_.fx * s, 0, (cam_.cx + 0.5) * s - 0.5, 0, cam_.fy * s,
                             (cam_.cy + 0.5) * s - 0.5, 0, 0, 1);
        appeared = appearedInFront(depth, prev_lo, R, t, Kw, p_.dense_abs_m, p_.dense_rel);
        // Against the frame dense_gap_frames back (camera motion chained): people walking
        // towards the camera move a few cm per frame, below the noise, but far more over the gap.
        if (p_.dense_gap_frames > 1) {
          for (auto& e : past_) {
            e.t = R * e.t + t;
            e.R = R * e.R;
          }
          cv::Mat lo5;
          cv::erode(prev_depth_, lo5, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
          past_.push_back({lo5, R, t});
          while (static_cast<int>(past_.size()) > p_.dense_gap_frames) past_.pop_front();
          if (static_cast<int>(past_.size()) == p_.dense_gap_frames) {
            const PastDepth& e = past_.front();
            appeared |= appearedInFront(depth, e.lo, e.R, e.t, Kw, p_.dense_abs_m, p_.dense_rel);
          }
        }
        r.appeared_px = cv::countNonZero(appeared);
      } else {
        past_.clear();  // the chain of camera motions is broken
      }
    }
    // Most tracks inconsistent: the motion estimate, not the world, is wrong (and flagging
    // them would starve the next frame's static set). No decision this frame.
    if (r.valid && !r.moving.empty() &&
        std::count(r.moving.begin(), r.moving.end(), 1) > p_.max_moving_fraction * r.moving.size())
      r.valid = false;
    if (!r.valid) std::fill(r.moving.begin(), r.moving.end(), 0);
    // Grow moving seeds over depth: first the components of surfaces that appeared in front
    // (each within grow_radius of its bounding box), then moving tracks not yet covered.
    if (r.valid && !depth.empty()) {
      cv::Mat labels = cv::Mat::zeros(depth.size(), CV_32S);
      std::vector<int> seeds(1, 0), strong(1, 0);  // moving tracks, and those off depth edges
      std::vector<uint8_t> dense(1, 0);
      if (!appeared.empty()) {
        cv::Mat cl, cs, cc;
        const int n = cv::connectedComponentsWithStats(appeared, cl, cs, cc, 8, CV_32S);
        std::vector<std::vector<cv::Point>> px(static_cast<size_t>(n));
        for (int y = 0; y < cl.rows; ++y)
          for (int x = 0; x < cl.cols; ++x)
            if (const int l = cl.at<int>(y, x);
                l > 0 && cs.at<int>(l, cv::CC_STAT_AREA) >= p_.dense_min_px)
              px[l].emplace_back(x, y);
        for (int l = 1; l < n; ++l) {
          if (px[l].empty()) continue;
          std::vector<float> ds;
          for (const auto& q : px[l]) ds.push_back(depth.at<float>(q));
          std::nth_element(ds.begin(), ds.begin() + ds.size() / 2, ds.end());
          const float d = ds[ds.size() / 2];
          const int half = std::max(3, static_cast<int>(p_.grow_radius_m * cam_.fx * s / d));
          const cv::Rect box(cs.at<int>(l, cv::CC_STAT_LEFT) - half,
                             cs.at<int>(l, cv::CC_STAT_TOP) - half,
                             cs.at<int>(l, cv::CC_STAT_WIDTH) + 2 * half,
                             cs.at<int>(l, cv::CC_STAT_HEIGHT) + 2 * half);
          const int label = static_cast<int>(seeds.size());
          if (growRegion(depth, px[l], d, static_cast<float>(p_.grow_tolerance_m), box, label,
                         &labels) == 0)
            continue;
          seeds.push_back(0);
          strong.push_back(0);
          dense.push_back(1);
        }
      }
      for (size_t i = 0; i < b.size(); ++i) {
        if (!r.moving[i]) continue;
        const cv::Point q(static_cast<int>(std::lround(b[i].x)),
                          static_cast<int>(std::lround(b[i].y)));
        if (q.x < 0 || q.y < 0 || q.x >= depth.cols || q.y >= depth.rows) continue;
        const int existing = labels.at<int>(q);
        if (existing > 0) {
          ++seeds[existing];
          strong[existing] += !edge[i];
          continue;
        }
        const float d = depth.at<float>(q);
        if (!(d > 0.f)) continue;
        const int half = std::max(3, static_cast<int>(p_.grow_radius_m * cam_.fx * s / d));
        // A region is only kept with min_seeds seeds, all inside this window at this depth:
        // an isolated moving track (a depth edge, noise) is not worth a flood fill.
        if (p_.min_seeds > 1) {
          int partners = 0;
          for (size_t j = 0; j < b.size() && partners + 1 < p_.min_seeds; ++j) {
            if (j == i || !r.moving[j]) continue;
            if (std::abs(b[j].x - q.x) > half || std::abs(b[j].y - q.y) > half) continue;
            const float dj = depthAt(depth, b[j]);
            if (dj > 0.f && std::abs(dj - d) <= p_.grow_tolerance_m) ++partners;
          }
          if (partners + 1 < p_.min_seeds) continue;
        }
        const int label = static_cast<int>(seeds.size());
        growRegion(depth, {q}, d, static_cast<float>(p_.grow_tolerance_m),
                   cv::Rect(q.x - half, q.y - half, 2 * half + 1, 2 * half + 1), label, &labels);
        seeds.push_back(1);
        strong.push_back(!edge[i]);
        dense.push_back(0);
      }
      // Carried over: consistent tracks that started on the last frame's moving regions keep a
      // region of their own for up to carry_frames (a person who stops, or whose motion
      // happens to agree with the camera's for a frame, stays rejected).
      const size_t fresh = seeds.size();
      std::vector<int> carried(seeds.size(), 0), age(seeds.size(), 0);
      if (p_.carry_frames > 0 && !prev_moving_.empty()) {
        cv::Mat prev_near = prev_moving_;  // the previous regions, widened by carry_slack_px
        if (p_.carry_slack_px > 0) {
          const int k = 2 * p_.carry_slack_px + 1;
          prev_near = cv::Mat();  // a new buffer: prev_moving_ is read again below
          cv::dilate(prev_moving_, prev_near, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
        }
        for (size_t i = 0; i < b.size(); ++i) {
          const cv::Point q0(static_cast<int>(std::lround(a[i].x)),
                             static_cast<int>(std::lround(a[i].y)));
          const cv::Point q(static_cast<int>(std::lround(b[i].x)),
                            static_cast<int>(std::lround(b[i].y)));
          if (!cv::Rect(0, 0, depth.cols, depth.rows).contains(q) ||
              !cv::Rect(0, 0, prev_moving_.cols, prev_moving_.rows).contains(q0) ||
              !prev_moving_.at<uint8_t>(q0))
            continue;
          const int a1 = prev_age_.at<uint8_t>(q0) + 1;
          if (a1 > p_.carry_frames) continue;
          if (const int l = labels.at<int>(q); l > 0) {
            ++carried[l];
            if (static_cast<size_t>(l) >= fresh) age[l] = std::min(age[l], a1);
            continue;
          }
          const float d = depth.at<float>(q);
          if (!(d > 0.f)) continue;
          // Only around the track: a carried region must not spread frame after frame.
          const int half = std::max(2, static_cast<int>(p_.carry_radius_m * cam_.fx * s / d));
          const int label = static_cast<int>(seeds.size());
          const cv::Rect win(q.x - half, q.y - half, 2 * half + 1, 2 * half + 1);
          growRegion(depth, {q}, d, static_cast<float>(p_.grow_tolerance_m), win, label, &labels);
          if (p_.carry_slack_px >= 0) keepWhereItWas(prev_near, q - q0, win, label, &labels);
          seeds.push_back(0);
          strong.push_back(0);
          dense.push_back(0);
          carried.push_back(1);
          age.push_back(a1);
        }
      }
      // Tracks of any kind per region: a region is moving when its moving share is high
      // (a few occlusion-edge tracks do not mark a whole static object).
      std::vector<int> tracks(seeds.size(), 0);
      for (const auto& q : b) {
        const int x = static_cast<int>(std::lround(q.x)), y = static_cast<int>(std::lround(q.y));
        if (x >= 0 && y >= 0 && x < labels.cols && y < labels.rows && labels.at<int>(y, x) > 0)
          ++tracks[labels.at<int>(y, x)];
      }
      // A region of appeared surface is kept unless most of its many tracks are consistent.
      std::vector<uint8_t> keep(seeds.size(), 0);
      for (size_t l = 1; l < seeds.size(); ++l)
        keep[l] = l >= fresh ? carried[l] >= p_.min_seeds
                  : dense[l] ? (tracks[l] < p_.dense_min_tracks ||
                                seeds[l] >= p_.dense_moving_fraction * tracks[l])
                             : (seeds[l] >= p_.min_seeds &&
                                (seeds[l] >= p_.region_moving_fraction * tracks[l] ||
                                 (strong[l] >= p_.min_seeds &&
                                  strong[l] >= p_.region_strong_fraction * tracks[l])));
      cv::Mat small = cv::Mat::zeros(depth.size(), CV_8U);
      for (int y = 0; y < labels.rows; ++y)
        for (int x = 0; x < labels.cols; ++x) {
          const int l = labels.at<int>(y, x);
          if (l > 0 && keep[l]) small.at<uint8_t>(y, x) = 255;
        }
      // Static evidence carves the grown regions: a track that passed every check and did not
      // start on a moving region marks its surroundings static (a region grown from a
      // person's feet over the floor at the same depth, a desk touched by an arm).
      if (p_.veto_radius_px > 0)
        for (size_t i = 0; i < b.size(); ++i) {
          if (!checked[i] || maskAt(prev_moving_, a[i])) continue;
          const cv::Point q(static_cast<int>(std::lround(b[i].x)),
                            static_cast<int>(std::lround(b[i].y)));
          cv::circle(small, q, std::max(1, static_cast<int>(p_.veto_radius_px * s)), 0, cv::FILLED);
        }
      cv::Mat ages = cv::Mat::zeros(depth.size(), CV_8U);
      for (int y = 0; y < labels.rows; ++y)
        for (int x = 0; x < labels.cols; ++x)
          if (const int l = labels.at<int>(y, x); l > 0 && keep[l])
            ages.at<uint8_t>(y, x) = static_cast<uint8_t>(age[l]);
      prev_moving_ = small;
      prev_age_ = ages;
      cv::resize(small, r.moving_mask, grey_full.size(), 0, 0, cv::INTER_NEAREST);
    }
  }
  if (!r.valid) {
    prev_moving_.release();
    past_.clear();
  }
  prev_grey_ = grey.clone();
  prev_depth_ = depth.clone();
  if (lk_ran) {
    std::swap(prev_pyr_, cur_pyr_);  // cur_pyr_'s buffers are reused by the next frame
  } else {
    prev_pyr_.clear();
  }
  return r;
}

std::string DynamicFilterParams::validate() const {
  if (const auto e = motion.validate(); !e.empty()) return e;
  if (const auto e = hog.validate(); !e.empty()) return e;
  if (!(person_moving_fraction > 0 && person_moving_fraction <= 1))
    return "person_moving_fraction must be in (0, 1]";
  if (!(detect_scale > 0 && detect_scale <= 1)) return "detect_scale must be in (0, 1]";
  if (detect_every < 1) return "detect_every must be >= 1";
  if (person_min_tracks < 0 || hold_frames < 0 || dilate_px < 0)
    return "person_min_tracks, hold_frames and dilate_px must be >= 0";
  return {};
}

void setDynamicParam(DynamicFilterParams* p, const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("dynamic parameter must be name=value, not '" + kv + "'");
  const std::string name = kv.substr(0, eq), text = kv.substr(eq + 1);
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end == nullptr || *end != '\0' || !std::isfinite(v))
    throw InputError("dynamic parameter " + name + ": '" + text + "' is not a number");
  MotionConsistencyParams& m = p->motion;
  const std::pair<const char*, double*> reals[] = {
      {"corner_quality", &m.corner_quality},
      {"fb_max_px", &m.fb_max_px},
      {"epipolar_px", &m.epipolar_px},
      {"reproj_px", &m.reproj_px},
      {"pnp_ransac_px", &m.pnp_ransac_px},
      {"depth_rel", &m.depth_rel},
      {"depth_abs_m", &m.depth_abs_m},
      {"grow_tolerance_m", &m.grow_tolerance_m},
      {"grow_radius_m", &m.grow_radius_m},
      {"region_moving_fraction", &m.region_moving_fraction},
      {"region_strong_fraction", &m.region_strong_fraction},
      {"dense_abs_m", &m.dense_abs_m},
      {"dense_rel", &m.dense_rel},
      {"dense_moving_fraction", &m.dense_moving_fraction},
      {"carry_radius_m", &m.carry_radius_m},
      {"veto_radius_px", &m.veto_radius_px},
      {"person_moving_fraction", &p->person_moving_fraction},
      {"detect_scale", &p->detect_scale}};
  const std::pair<const char*, int*> ints[] = {
      {"max_corners", &m.max_corners},
      {"corner_min_distance_px", &m.corner_min_distance_px},
      {"lk_window_px", &m.lk_window_px},
      {"lk_levels", &m.lk_levels},
      {"min_static_points", &m.min_static_points},
      {"min_seeds", &m.min_seeds},
      {"work_width_px", &m.work_width_px},
      {"dense_min_px", &m.dense_min_px},
      {"dense_min_tracks", &m.dense_min_tracks},
      {"carry_frames", &m.carry_frames},
      {"carry_slack_px", &m.carry_slack_px},
      {"dense_gap_frames", &m.dense_gap_frames},
      {"spread_cells", &m.spread_cells},
      {"spread_cap", &m.spread_cap},
      {"detect_every", &p->detect_every},
      {"person_min_tracks", &p->person_min_tracks},
      {"hold_frames", &p->hold_frames},
      {"dilate_px", &p->dilate_px}};
  for (const auto& [n, f] : reals)
    if (name == n) {
      *f = v;
      return;
    }
  for (const auto& [n, f] : ints)
    if (name == n) {
      if (v != std::floor(v)) throw InputError("dynamic parameter " + name + " must be an integer");
      *f = static_cast<int>(v);
      return;
    }
  if (name == "dense_check" || name == "mask_extraction") {
    (name == "dense_check" ? m.dense_check : p->mask_extraction) = v != 0;
    return;
  }
  throw InputError("unknown dynamic parameter '" + name + "'");
}

DynamicFeatureFilter::DynamicFeatureFilter(const DynamicFilterParams& params,
                                           const PinholeCamera& camera)
    : p_(params), cam_(camera) {
  if (const auto e = p_.validate(); !e.empty()) throw InputError("dynamic filter: " + e);
  if (p_.mode == DynamicMode::kDetect || p_.mode == DynamicMode::kBoth) {
    vision::HogPersonParams hog = p_.hog;
    hog.image_scale = p_.detect_scale;
    detector_ = vision::makePersonDetector("hog", hog);
  }
  if (p_.mode == DynamicMode::kGeometry || p_.mode == DynamicMode::kBoth)
    motion_ = std::make_unique<MotionConsistency>(p_.motion, cam_);
  if (!p_.debug_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(p_.debug_dir + "/masks", ec);
    if (ec) throw IoError("dynamic filter: cannot create " + p_.debug_dir + "/masks");
    std::FILE* f = std::fopen((p_.debug_dir + "/stats.csv").c_str(), "w");
    if (!f) throw IoError("dynamic filter: cannot write " + p_.debug_dir + "/stats.csv");
    std::fprintf(f,
                 "frame,t,features,flagged,people,people_moving,tracks,tracks_moving,"
                 "detect_ms,motion_ms,total_ms,detect_cpu_ms,motion_cpu_ms,total_cpu_ms,"
                 "by_epipolar,by_reprojection,by_depth,on_edge,appeared_px,second_hypothesis\n");
    std::fclose(f);
    f = std::fopen((p_.debug_dir + "/features.csv").c_str(), "w");
    if (!f) throw IoError("dynamic filter: cannot write " + p_.debug_dir + "/features.csv");
    std::fprintf(f, "frame,t,x,y,dynamic\n");
    std::fclose(f);
  }
}

DynamicFeatureFilter::~DynamicFeatureFilter() = default;

cv::Mat DynamicFeatureFilter::dynamicMask(const FrameInput& in) {
  computeMask(in);
  return p_.mask_extraction ? mask_ : cv::Mat();
}

void DynamicFeatureFilter::computeMask(const FrameInput& in) {
  const auto t0 = Clock::now();
  const double c0 = 1e3 * threadCpuSeconds();
  DynamicFrameStats st;
  cv::Mat grey;
  if (in.rgb.channels() == 3)
    cv::cvtColor(in.rgb, grey, cv::COLOR_BGR2GRAY);
  else
    grey = in.rgb;
  cv::Mat mask = cv::Mat::zeros(grey.size(), CV_8U);
  // People, as full-size masks.
  std::vector<vision::PersonDetection> people;
  std::vector<cv::Mat> person_masks;
  if (detector_) {
    const auto td = Clock::now();
    const double cd = 1e3 * threadCpuSeconds();
    if (frame_ % p_.detect_every == 0) {
      cv::Mat bgr = in.rgb;
      if (bgr.channels() == 1) cv::cvtColor(in.rgb, bgr, cv::COLOR_GRAY2BGR);
      people = detector_->detect(bgr, in.depth_m, cam_);
      last_people_ = people;
    } else {
      // Between detections: the last boxes, grown by a margin for the motion since, refined
      // to the person's region in the current depth.
      for (auto d : last_people_) {
        const int mx = d.box.width / 8, my = d.box.height / 16;
        d.box = cv::Rect(d.box.x - mx, d.box.y - my, d.box.width + 2 * mx, d.box.height + 2 * my) &
                cv::Rect(0, 0, grey.cols, grey.rows);
        if (d.box.area() <= 0) continue;
        vision::refinePersonMask(in.depth_m, cam_, p_.hog.mask, &d);
        people.push_back(std::move(d));
      }
    }
    for (const auto& d : people) {
      cv::Mat m = cv::Mat::zeros(grey.size(), CV_8U);
      if (d.has_depth && !d.mask.empty())
        d.mask.copyTo(m(d.box));
      else
        m(d.box).setTo(255);
      person_masks.push_back(m);
    }
    st.detect_ms = msSince(td);
    st.detect_cpu_ms = (1e3 * threadCpuSeconds()) - cd;
  }
  st.people = static_cast<int>(people.size());
  MotionResult mr;
  if (motion_) {
    const auto tm = Clock::now();
    const double cm = 1e3 * threadCpuSeconds();
    cv::Mat prior = mask_.empty() ? cv::Mat::zeros(grey.size(), CV_8U) : mask_.clone();
    for (const auto& pm : person_masks) prior |= pm;
    mr = motion_->update(grey, in.depth_m, prior);
    st.tracks = static_cast<int>(mr.points.size());
    st.tracks_moving = static_cast<int>(std::count(mr.moving.begin(), mr.moving.end(), 1));
    st.motion_ms = msSince(tm);
    st.motion_cpu_ms = (1e3 * threadCpuSeconds()) - cm;
  }
  // Fusion.
  std::vector<Held> next_held;
  for (size_t k = 0; k < people.size(); ++k) {
    bool moving = true;
    if (p_.mode == DynamicMode::kBoth && mr.valid) {
      int n = 0, nm = 0;
      for (size_t i = 0; i < mr.points.size(); ++i)
        if (maskAt(person_masks[k], mr.points[i])) {
          ++n;
          nm += mr.moving[i];
        }
      moving = n < p_.person_min_tracks || nm >= p_.person_moving_fraction * n;
      for (const auto& h : held_)
        if (h.frames_left > 0) {
          const double inter = (h.box & people[k].box).area();
          const double uni = h.box.area() + people[k].box.area() - inter;
          if (uni > 0 && inter / uni > 0.3) moving = true;
        }
    }
    if (!moving) continue;
    ++st.people_moving;
    mask |= person_masks[k];
    if (p_.mode == DynamicMode::kBoth && mr.valid)
      next_held.push_back({people[k].box, p_.hold_frames});
  }
  for (const auto& h : held_)
    if (h.frames_left > 1) {
      bool renewed = false;
      for (const auto& n : next_held) renewed |= (n.box & h.box).area() > 0;
      if (!renewed) next_held.push_back({h.box, h.frames_left - 1});
    }
  held_ = std::move(next_held);
  if (mr.valid) mask |= mr.moving_mask;
  if (p_.dilate_px > 0 && cv::countNonZero(mask) > 0) {
    const int k = 2 * p_.dilate_px + 1;
    cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  }
  mask_ = mask;
  st.total_ms = msSince(t0);
  st.total_cpu_ms = (1e3 * threadCpuSeconds()) - c0;
  st.by_epipolar = mr.by_epipolar;
  st.by_reprojection = mr.by_reprojection;
  st.by_depth = mr.by_depth;
  st.on_edge = mr.on_edge;
  st.appeared_px = mr.appeared_px;
  st.second_hypothesis = mr.second_hypothesis;
  pending_ = st;
  pending_t_ = in.t_ns;
  has_pending_ = true;
}

void DynamicFeatureFilter::flagDynamic(const FrameInput& in, vision::Features* f) {
  if (!has_pending_ || pending_t_ != in.t_ns) computeMask(in);
  has_pending_ = false;
  DynamicFrameStats st = pending_;
  const cv::Mat& mask = mask_;
  st.features = static_cast<int>(f->size());
  for (size_t i = 0; i < f->size(); ++i)
    if (maskAt(mask, f->keypoints[i].pt)) {
      f->dynamic[i] = 1;
      ++st.flagged;
    }
  if (!p_.debug_dir.empty()) {
    char name[64];
    std::snprintf(name, sizeof name, "/masks/%06lld.png", static_cast<long long>(frame_));
    cv::imwrite(p_.debug_dir + name, mask);
    const double t = static_cast<double>(in.t_ns) * 1e-9;
    if (std::FILE* o = std::fopen((p_.debug_dir + "/stats.csv").c_str(), "a")) {
      std::fprintf(
          o, "%lld,%.6f,%d,%d,%d,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d,%d,%d,%d,%d,%d\n",
          static_cast<long long>(frame_), t, st.features, st.flagged, st.people, st.people_moving,
          st.tracks, st.tracks_moving, st.detect_ms, st.motion_ms, st.total_ms, st.detect_cpu_ms,
          st.motion_cpu_ms, st.total_cpu_ms, st.by_epipolar, st.by_reprojection, st.by_depth,
          st.on_edge, st.appeared_px, st.second_hypothesis);
      std::fclose(o);
    }
    if (std::FILE* o = std::fopen((p_.debug_dir + "/features.csv").c_str(), "a")) {
      for (size_t i = 0; i < f->size(); ++i)
        std::fprintf(o, "%lld,%.6f,%.1f,%.1f,%d\n", static_cast<long long>(frame_), t,
                     f->keypoints[i].pt.x, f->keypoints[i].pt.y, f->dynamic[i]);
      std::fclose(o);
    }
  }
  stats_.push_back(st);
  ++frame_;
}

TruthMaskFilter::TruthMaskFilter(const io::TumDataset& ds, int dilate_px) : dilate_px_(dilate_px) {
  const std::filesystem::path dir = std::filesystem::path(ds.directory()) / "masks";
  if (!std::filesystem::is_directory(dir))
    throw InputError("truth masks: no folder " + dir.string() +
                     " (only simulator renders have one)");
  if (dilate_px < 0) throw InputError("truth masks: dilate_px must be >= 0");
  for (const auto& f : ds.frames())
    paths_[f.t_ns] = (dir / std::filesystem::path(f.rgb_path).stem()).string() + ".png";
}

cv::Mat TruthMaskFilter::dynamicMask(const FrameInput& input) {
  if (has_last_ && last_t_ == input.t_ns) return last_mask_;  // flagDynamic follows: read once
  const auto it = paths_.find(input.t_ns);
  if (it == paths_.end()) throw IoError("truth masks: no frame at this time in the dataset");
  const cv::Mat ids = cv::imread(it->second, cv::IMREAD_UNCHANGED);
  if (ids.empty()) throw IoError("truth masks: cannot read " + it->second);
  cv::Mat grey = ids;
  if (ids.channels() > 1) cv::extractChannel(ids, grey, 0);
  cv::Mat mask = grey > 0;
  if (dilate_px_ > 0) {
    const int k = 2 * dilate_px_ + 1;
    cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  }
  last_mask_ = mask;
  last_t_ = input.t_ns;
  has_last_ = true;
  return mask;
}

void TruthMaskFilter::flagDynamic(const FrameInput& input, vision::Features* features) {
  FrameInput in = input;
  in.dynamic_mask = dynamicMask(input);
  MaskFeatureFilter().flagDynamic(in, features);
}

std::shared_ptr<DynamicFeatureFilter> makeDynamicFilter(const DynamicFilterParams& params,
                                                        const PinholeCamera& camera) {
  if (params.mode == DynamicMode::kOff) return nullptr;
  return std::make_shared<DynamicFeatureFilter>(params, camera);
}

}  // namespace wayfinder::slam
