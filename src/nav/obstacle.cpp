#include <wayfinder/nav/obstacle.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {

std::string ObstacleParams::validate() const {
  if (auto e = ground.validate(); !e.empty()) return "ground: " + e;
  if (auto e = map.validate(); !e.empty()) return "map: " + e;
  if (auto e = people.validate(); !e.empty()) return "people: " + e;
  if (auto e = warnings.validate(); !e.empty()) return "warnings: " + e;
  if (auto e = planner.validate(); !e.empty()) return "planner: " + e;
  if (!(walk_window_s > 0 && walk_min_travel_m > 0))
    return "walk_window_s and walk_min_travel_m must be > 0";
  if (!(memory_s >= 0 && memory_range_m > 0)) return "memory_s must be >= 0 and memory_range_m > 0";
  return {};
}

namespace {
const ObstacleParams& checked(const ObstacleParams& p) {
  if (auto e = p.validate(); !e.empty()) throw InputError("ObstacleParams: " + e);
  return p;
}
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

ObstaclePipeline::ObstaclePipeline(const ObstacleParams& params)
    : params_(checked(params)),
      ground_(params.ground),
      map_(params.map),
      people_(params.people),
      warner_(params.warnings),
      planner_(params.planner) {}

ObstacleFrame ObstaclePipeline::process(TimeNs t_ns, const cv::Mat& depth_m,
                                        const PinholeCamera& camera,
                                        const std::vector<vision::PersonDetection>& people,
                                        double goal_bearing_deg,
                                        const std::optional<Eigen::Vector3d>& up_prior,
                                        const std::optional<SE3>& T_world_cam) {
  using Clock = std::chrono::steady_clock;
  ObstacleFrame out;
  out.t_ns = t_ns;
  auto t0 = Clock::now();
  out.floor = ground_.update(depth_m, camera, up_prior);
  out.floor_ms = msSince(t0);

  t0 = Clock::now();
  cv::Mat person_mask;
  std::vector<PersonObservation> observations;
  for (const auto& d : people) {
    if (!d.has_depth) continue;
    if (person_mask.empty()) person_mask = cv::Mat::zeros(depth_m.size(), CV_8U);
    const cv::Rect box = d.box & cv::Rect(0, 0, depth_m.cols, depth_m.rows);
    if (box.size() == d.mask.size()) person_mask(box).setTo(255, d.mask);
    if (out.floor.valid) {
      const Eigen::Vector3d q = out.floor.toFloor(d.p_cam);
      observations.push_back({Eigen::Vector2d(q.x(), q.y()), d.score});
    }
  }
  if (!person_mask.empty())  // the mask's rim: mixed depths that are the person's too
    cv::dilate(person_mask, person_mask, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  map_.build(depth_m, camera, out.floor, person_mask);
  out.hazards = map_.hazards();
  out.map_ms = msSince(t0);

  t0 = Clock::now();
  if (T_world_cam) {
    // Walking direction: the displacement over the last walk_window_s, in the floor frame.
    const Eigen::Vector3d p_now = T_world_cam->translation();
    positions_.emplace_back(t_ns, p_now);
    const TimeNs window = static_cast<TimeNs>(params_.walk_window_s * 1e9);
    while (positions_.size() > 2 && t_ns - positions_[1].first >= window) positions_.pop_front();
    if (out.floor.valid && t_ns - positions_.front().first <= 2 * window) {
      const Eigen::Vector3d d_cam =
          T_world_cam->rotationMatrix().transpose() * (p_now - positions_.front().second);
      const double x = out.floor.right().dot(d_cam), y = out.floor.forward().dot(d_cam);
      if (std::hypot(x, y) >= params_.walk_min_travel_m && y > 0) {
        out.walk_bearing_deg = std::atan2(x, y) * 180.0 / M_PI;
        out.walk_known = true;
      }
    }
  }
  people_.update(t_ns, observations);
  out.people = people_.tracks();
  for (auto& h : people_.hazards()) out.hazards.push_back(std::move(h));
  out.warnings = warner_.update(t_ns, out.hazards, out.walk_bearing_deg);
  out.warn_ms = msSince(t0);

  if (params_.plan) {
    t0 = Clock::now();
    if (params_.memory_s > 0 && T_world_cam && out.floor.valid)
      out.remembered = recall(t_ns, out.floor, *T_world_cam, out.hazards);
    out.plan = planner_.plan(map_, goal_bearing_deg, out.remembered);
    out.plan_ms = msSince(t0);
  }
  return out;
}

std::vector<Eigen::Vector2d> ObstaclePipeline::recall(TimeNs t_ns, const GroundPlane& floor,
                                                      const SE3& T_world_cam,
                                                      const std::vector<Hazard>& hazards) {
  // Remember this frame's obstacle / person edge points (thinned to one per 0.1 m cell).
  std::vector<Eigen::Vector3d> now;
  std::vector<std::pair<int, int>> seen;
  for (const auto& h : hazards) {
    if (h.kind != HazardKind::kObstacle && h.kind != HazardKind::kPerson) continue;
    for (const auto& q : h.points) {
      const std::pair<int, int> key(static_cast<int>(std::floor(q.x() / 0.1)),
                                    static_cast<int>(std::floor(q.y() / 0.1)));
      if (std::find(seen.begin(), seen.end(), key) != seen.end()) continue;
      seen.push_back(key);
      now.push_back(T_world_cam * floor.toCamera(Eigen::Vector3d(q.x(), q.y(), 0.0)));
    }
  }
  const TimeNs keep = static_cast<TimeNs>(params_.memory_s * 1e9);
  while (!memory_.empty() && t_ns - memory_.front().first > keep) memory_.pop_front();
  // Earlier frames' points, now in this floor frame: kept where this view does not see
  // (outside the map, or an unknown cell); a cell seen free or occupied now decides itself.
  std::vector<Eigen::Vector2d> out;
  const SE3 T_cam_world = T_world_cam.inverse();
  const double r2 = params_.memory_range_m * params_.memory_range_m;
  for (const auto& [t, pts] : memory_) {
    for (const auto& w : pts) {
      const Eigen::Vector3d f = floor.toFloor(T_cam_world * w);
      const Eigen::Vector2d q(f.x(), f.y());
      if (q.squaredNorm() > r2) continue;
      if (const auto bin = map_.binOf(q))
        if (map_.cell(bin->first, bin->second).state != CellState::kUnknown) continue;
      out.push_back(q);
    }
  }
  memory_.emplace_back(t_ns, std::move(now));
  return out;
}

cv::Mat drawObstacleFrame(const PolarHeightMap& map, const ObstacleFrame& frame, double mpp) {
  const double R = map.params().max_range_m;
  const int W = static_cast<int>(2 * R / mpp), H = static_cast<int>((R + 0.5) / mpp);
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(40, 40, 40));
  auto px = [&](const Eigen::Vector2d& q) {
    return cv::Point(static_cast<int>(W / 2 + q.x() / mpp),
                     static_cast<int>(H - 0.5 / mpp - q.y() / mpp));
  };
  auto polar = [](double bearing_deg, double range) {
    const double b = bearing_deg * M_PI / 180.0;
    return Eigen::Vector2d(range * std::sin(b), range * std::cos(b));
  };
  const auto& p = map.params();
  for (int b = 0; b < map.bearingBins(); ++b) {
    const double b0 = p.bearing_min_deg + b * p.bearing_step_deg, b1 = b0 + p.bearing_step_deg;
    for (int r = 0; r < map.rangeBins(); ++r) {
      const PolarCell& c = map.cell(b, r);
      cv::Scalar col;
      switch (c.state) {
        case CellState::kUnknown:
          continue;
        case CellState::kFree:
          col = cv::Scalar(235, 235, 235);
          break;
        case CellState::kObstacle:
          col = cv::Scalar(40, 40, 220);
          break;
        case CellState::kPerson:
          col = cv::Scalar(0, 150, 255);
          break;
        case CellState::kLower:
          col = cv::Scalar(200, 90, 20);
          break;
        case CellState::kRaised:
          col = cv::Scalar(200, 200, 0);
          break;
      }
      const double r0 = r * p.range_step_m, r1 = r0 + p.range_step_m;
      std::vector<cv::Point> poly{px(polar(b0, r0)), px(polar(b1, r0)), px(polar(b1, r1)),
                                  px(polar(b0, r1))};
      cv::fillConvexPoly(img, poly, col);
    }
  }
  for (double r = 1; r <= R; r += 1)
    cv::circle(img, px({0, 0}), static_cast<int>(r / mpp), cv::Scalar(110, 110, 110), 1);
  for (const auto& f : frame.plan.frontiers)
    cv::circle(img, px(f.centre), 6, cv::Scalar(0, 220, 255), 2);
  for (size_t s = 1; s < frame.plan.path.size(); ++s)
    cv::line(img, px(frame.plan.path[s - 1]), px(frame.plan.path[s]), cv::Scalar(255, 0, 255), 3);
  if (frame.plan.subgoal)
    cv::drawMarker(img, px(*frame.plan.subgoal), cv::Scalar(255, 0, 255), cv::MARKER_STAR, 18, 2);
  for (const auto& h : frame.hazards) {
    const Eigen::Vector2d q = polar(h.bearing_deg, h.distance_m);
    cv::drawMarker(img, px(q), cv::Scalar(0, 0, 0), cv::MARKER_TILTED_CROSS, 14, 2);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s %.1fm %+.0fdeg", hazardKindName(h.kind), h.distance_m,
                  h.bearing_deg);
    cv::putText(img, buf, px(q) + cv::Point(8, -6), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 3);
    cv::putText(img, buf, px(q) + cv::Point(8, -6), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(255, 255, 255), 1);
  }
  if (frame.walk_known)  // the walking direction (from the camera poses)
    cv::arrowedLine(img, px({0, 0}), px(polar(frame.walk_bearing_deg, 2.0)), cv::Scalar(0, 200, 0),
                    2);
  cv::circle(img, px({0, 0}), 8, cv::Scalar(0, 255, 0), -1);
  char head[160];
  std::snprintf(head, sizeof head, "t=%.2fs floor %s h=%.2fm pitch %.0fdeg  cue %s",
                nsToSeconds(frame.t_ns), frame.floor.valid ? "ok" : "NONE",
                frame.floor.camera_height_m, frame.floor.pitchDownDeg(),
                localCueName(frame.plan.cue));
  cv::putText(img, head, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1);
  int y = 42;
  for (const auto& w : frame.warnings) {
    cv::putText(img, "\"" + w.text + "\"", {8, y}, cv::FONT_HERSHEY_SIMPLEX, 0.55,
                cv::Scalar(80, 255, 255), 1);
    y += 20;
  }
  return img;
}

}  // namespace wayfinder::nav
