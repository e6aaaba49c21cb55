#include <wayfinder/place/route_eval.h>

#include <wayfinder/core/error.h>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace wayfinder::place {

PrCurve precisionRecall(const std::vector<double>& confidence,
                        const std::vector<uint8_t>& correct) {
  WF_ASSERT(confidence.size() == correct.size(), "confidence and correctness differ in size");
  PrCurve c;
  const size_t n = confidence.size();
  if (n == 0) return c;
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return confidence[a] > confidence[b]; });
  size_t tp = 0, k = 0;
  double prev_recall = 0.0;
  while (k < n) {
    const double t = confidence[order[k]];
    while (k < n && confidence[order[k]] == t) {
      tp += correct[order[k]] ? 1 : 0;
      ++k;
    }
    const double p = static_cast<double>(tp) / static_cast<double>(k);
    const double r = static_cast<double>(tp) / static_cast<double>(n);
    c.threshold.push_back(t);
    c.precision.push_back(p);
    c.recall.push_back(r);
    if (tp == k) c.recall_at_100 = r;
    c.auc += p * (r - prev_recall);
    prev_recall = r;
  }
  return c;
}

std::vector<int> trueRoutePlaces(const Route& route, const io::ImageFolder& query,
                                 bool use_positions) {
  const bool route_pos = std::all_of(route.places.begin(), route.places.end(),
                                     [](const RoutePlace& p) { return p.p_world.has_value(); });
  std::vector<int> truth(query.size(), -1);
  for (size_t q = 0; q < query.size(); ++q) {
    const io::ImageFrame& f = query.frames()[q];
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < route.size(); ++i) {
      double d;
      if (use_positions && route_pos && f.T_world_cam_gt) {
        d = (*route.places[i].p_world - f.T_world_cam_gt->translation()).norm();
      } else if (!use_positions || !route_pos) {
        d = std::abs(route.places[i].source_index - f.index);
      } else {
        continue;
      }
      if (d < best) {
        best = d;
        truth[q] = static_cast<int>(i);
      }
    }
  }
  return truth;
}

double trueHeadingDeg(const Route& route, int place, const io::ImageFrame& qf) {
  if (place < 0 || place >= static_cast<int>(route.size()) || !qf.T_world_cam_gt ||
      !route.places[place].q_world_cam) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  // Recorded optical axis in the query camera frame (x right, z forward).
  const Eigen::Vector3d d = qf.T_world_cam_gt->quaternion().conjugate() *
                            (*route.places[place].q_world_cam * Eigen::Vector3d::UnitZ());
  return std::atan2(d.x(), d.z()) * 180.0 / M_PI;
}

RouteScore scoreRoute(const std::string& method, const Route& route, const io::ImageFolder& query,
                      const std::vector<RouteFix>& fixes, const std::vector<int>& truth,
                      int tolerance) {
  RouteScore s;
  s.method = method;
  std::vector<double> conf;
  std::vector<uint8_t> ok;
  int tol = 0, two = 0, head_ok = 0, head_n = 0, in_n = 0, in_ok = 0;
  std::vector<double> head_err;
  for (const RouteFix& f : fixes) {
    const int t = truth.at(f.query_index);
    if (t < 0) continue;
    const int e = std::abs(f.place - t);
    conf.push_back(f.confidence);
    ok.push_back(e <= tolerance ? 1 : 0);
    tol += e <= tolerance;
    two += e <= 2;
    const double th = trueHeadingDeg(route, t, query.frames()[f.query_index]);
    if (std::isfinite(th) && f.heading_valid) {
      const double err = std::abs(f.heading_deg - th);
      head_err.push_back(err);
      head_ok += err <= 5.0;
      ++head_n;
      const bool in_range = std::abs(th) <= f.heading_range_deg + 1e-9;
      if (in_range) {
        ++in_n;
        in_ok += err <= 5.0;
      }
      if (err > 5.0) {
        const int hp = f.heading_place >= 0 ? f.heading_place : f.place;
        if (!in_range) {
          ++s.heading_fail_beyond;
        } else if (hp != t) {
          ++s.heading_fail_place;
        } else {
          ++s.heading_fail_at_true;
        }
      }
    }
  }
  s.queries = static_cast<int>(conf.size());
  if (s.queries == 0) return s;
  s.within_tol = static_cast<double>(tol) / s.queries;
  s.within_2 = static_cast<double>(two) / s.queries;
  const PrCurve c = precisionRecall(conf, ok);
  s.recall_at_100 = c.recall_at_100;
  s.auc = c.auc;
  if (head_n > 0) {
    s.heading_within_5 = static_cast<double>(head_ok) / head_n;
    std::nth_element(head_err.begin(), head_err.begin() + head_err.size() / 2, head_err.end());
    s.median_heading_err = head_err[head_err.size() / 2];
    s.heading_in_range = static_cast<double>(in_n) / head_n;
    if (in_n > 0) s.heading_within_5_in_range = static_cast<double>(in_ok) / in_n;
  }
  return s;
}

}  // namespace wayfinder::place
