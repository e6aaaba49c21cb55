#pragma once
/// @file Scoring route localization: ground-truth places of query frames, precision-recall
/// over a confidence threshold, recall at 100% precision, and heading error.

#include <wayfinder/io/image_folder.h>
#include <wayfinder/place/route.h>
#include <wayfinder/place/route_localizer.h>
#include <cstdint>
#include <string>
#include <vector>

namespace wayfinder::place {

/// Precision-recall curve: one point per distinct confidence threshold, most confident first.
struct PrCurve {
  std::vector<double> threshold;  ///< accept fixes with confidence >= threshold
  std::vector<double> precision;  ///< correct accepted / accepted
  std::vector<double> recall;     ///< correct accepted / all queries
  double recall_at_100 = 0.0;     ///< largest recall with precision exactly 1
  double auc = 0.0;               ///< area under the curve (step integration over recall)
};

/// Builds the curve from per-query confidence and correctness (equal confidences form one
/// threshold). Every query has a true place, so recall's denominator is the query count.
PrCurve precisionRecall(const std::vector<double>& confidence, const std::vector<uint8_t>& correct);

/// True place of each query frame: nearest place by position when the route and the query
/// both have positions, otherwise the place recorded from the same frame index (Nordland:
/// same image number). -1 when unknown.
std::vector<int> trueRoutePlaces(const Route& route, const io::ImageFolder& query,
                                 bool use_positions = true);

/// Direction (right positive, degrees) a query camera must turn to face a place's recorded
/// view; NaN when orientations are unknown.
double trueHeadingDeg(const Route& route, int place, const io::ImageFrame& query_frame);

/// Summary of one method on one query sequence.
struct RouteScore {
  std::string method;                ///< label
  int queries = 0;                   ///< fixes scored
  double within_tol = 0.0;           ///< fraction of fixes within `tolerance` places of truth
  double within_2 = 0.0;             ///< fraction within 2 places
  double recall_at_100 = 0.0;        ///< recall at 100% precision (match within tolerance)
  double auc = 0.0;                  ///< PR area under the curve
  double heading_within_5 = -1.0;    ///< fraction with heading error <= 5 degrees (-1 unknown)
  double median_heading_err = -1.0;  ///< degrees (-1 unknown)
  double heading_in_range = -1.0;    ///< share of frames whose true heading is inside the scan
  double heading_within_5_in_range = -1.0;  ///< heading_within_5 over those frames only
  /// Heading errors > 5 degrees by cause: true heading outside the scan; else the heading's
  /// place is not the true one; else at the true place.
  int heading_fail_beyond = 0, heading_fail_place = 0, heading_fail_at_true = 0;
  double ms_per_frame = 0.0;  ///< median processing time per query frame, ms
};

/// Scores fixes against truth (`tolerance` places counts as correct).
RouteScore scoreRoute(const std::string& method, const Route& route, const io::ImageFolder& query,
                      const std::vector<RouteFix>& fixes, const std::vector<int>& truth,
                      int tolerance);

}  // namespace wayfinder::place
