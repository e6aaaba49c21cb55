#include <wayfinder/nav/route.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <wayfinder/core/error.h>
#include <wayfinder/map/floorplan.h>

namespace wayfinder::nav {

bool RouteArea::contains(const Eigen::Vector2d& p) const { return map::pointInPolygon(p, polygon); }

const RouteArea* Route::foreignAreaAt(const PlanPose& pose) const {
  for (const auto& a : foreign_areas)
    if (a.floor == pose.floor && a.contains(pose.p)) return &a;
  return nullptr;
}

void Route::finalize() {
  cum_s.assign(waypoints.size(), 0.0);
  for (size_t i = 1; i < waypoints.size(); ++i) {
    const double d = isFloorChange(i - 1) ? 0.0 : (waypoints[i].p - waypoints[i - 1].p).norm();
    cum_s[i] = cum_s[i - 1] + d;
  }
  for (auto& lm : landmarks) {
    PlanPose pose;
    pose.p = lm.p;
    pose.floor = lm.floor;
    if (auto proj = project(pose)) lm.s = proj->s;
  }
  std::stable_sort(landmarks.begin(), landmarks.end(),
                   [](const RouteLandmark& a, const RouteLandmark& b) { return a.s < b.s; });
}

bool Route::isFloorChange(size_t i) const {
  WF_ASSERT(i + 1 < waypoints.size(), "segment index out of range");
  return waypoints[i].floor != waypoints[i + 1].floor;
}

std::optional<RouteProjection> Route::project(const PlanPose& pose, double min_s) const {
  WF_ASSERT(cum_s.size() == waypoints.size(), "Route::finalize() not called");
  std::optional<RouteProjection> best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i + 1 < waypoints.size(); ++i) {
    if (isFloorChange(i) || waypoints[i].floor != pose.floor) continue;
    const Eigen::Vector2d a = waypoints[i].p, b = waypoints[i + 1].p;
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const double u = len2 > 0 ? std::clamp((pose.p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double s = cum_s[i] + u * std::sqrt(len2);
    const Eigen::Vector2d c = a + u * ab;
    const double lateral = (pose.p - c).norm();
    // Points behind min_s cost half a metre per metre behind, so that a route passing near
    // itself keeps the later part while walking back along the route still projects.
    const double cost = lateral + 0.5 * std::max(0.0, min_s - s);
    if (cost < best_cost) {
      best_cost = cost;
      RouteProjection r;
      r.s = s;
      r.lateral = lateral;
      r.segment = static_cast<int>(i);
      r.closest = c;
      r.direction = len2 > 0 ? std::atan2(ab.y(), ab.x()) : 0.0;
      best = r;
    }
  }
  return best;
}

std::string Route::floorLabel(int floor) const {
  if (floor >= 0 && floor < static_cast<int>(floor_labels.size())) return floor_labels[floor];
  return std::to_string(floor);
}

Eigen::Vector2d Route::pointAt(double s, int* floor) const {
  WF_ASSERT(!waypoints.empty() && cum_s.size() == waypoints.size(), "empty or unfinalized route");
  for (size_t i = 0; i + 1 < waypoints.size(); ++i) {
    if (s <= cum_s[i + 1] && !isFloorChange(i)) {
      const double len = cum_s[i + 1] - cum_s[i];
      const double u = len > 0 ? std::clamp((s - cum_s[i]) / len, 0.0, 1.0) : 0.0;
      if (floor) *floor = waypoints[i].floor;
      return waypoints[i].p + u * (waypoints[i + 1].p - waypoints[i].p);
    }
  }
  if (floor) *floor = waypoints.back().floor;
  return waypoints.back().p;
}

}  // namespace wayfinder::nav
