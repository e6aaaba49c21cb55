#include <wayfinder/place/route_localizer.h>

#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/vision/hog.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

namespace wayfinder::place {

RouteLocalizerParams RouteLocalizerParams::plainSeqSlam() {
  RouteLocalizerParams p;
  p.seq.use_hog = false;
  p.seq.use_dp = false;
  p.use_markov = false;
  p.scan_in_matching = false;
  p.features.enabled = false;  // its own heading scan (thumbnails), not the feature pose
  return p;
}

SeqSlamParams RouteLocalizerParams::seqFor(const Route& route) const {
  SeqSlamParams s = seq;
  if (norm_window_m > 0.0 && route.size() > 1 && route.places.back().distance_m > 0.0) {
    const double spacing = route.places.back().distance_m / static_cast<double>(route.size() - 1);
    const double w = std::ceil(norm_window_m / spacing);
    if (w > s.norm_window) s.norm_window = static_cast<int>(std::min(w, 1e6));
  }
  return s;
}

std::string RouteLocalizerParams::validate() const {
  if (std::string why = seq.validate(); !why.empty()) return why;
  if (std::string why = markov.validate(); !why.empty()) return why;
  if (!(scan_range_deg >= 0.0 && scan_range_deg < 80.0)) return "scan range must be in [0, 80)";
  if (!(scan_step_deg > 0.0)) return "scan step must be > 0 degrees";
  if (match_offset_stride < 1) return "match_offset_stride must be >= 1";
  if (exclude < 0 || prob_radius < 0) return "exclude and prob_radius must be >= 0";
  if (heading_neighbours < 0) return "heading_neighbours must be >= 0";
  if (heading_fit_neighbours < 0) return "heading_fit_neighbours must be >= 0";
  if (parallax_views < 0) return "parallax_views must be >= 0";
  if (heading_fill_minima < 1) return "heading_fill_minima must be >= 1";
  if (!(heading_fit_margin >= 0.0f && heading_fit_margin < 1.0f))
    return "heading_fit_margin must be in [0, 1)";
  if (parallax_seeds < 1) return "parallax_seeds must be >= 1";
  if (start_spread < 1) return "start_spread must be >= 1";
  if (!(norm_window_m >= 0.0) || !std::isfinite(norm_window_m)) return "norm_window_m must be >= 0";
  if (speed_frames < 0) return "speed_frames must be >= 0";
  if (!(speed_min >= 0.0 && speed_max >= speed_min && speed_max <= 50.0))
    return "speed clamp must satisfy 0 <= speed_min <= speed_max <= 50";
  if (!(startup_penalty_scale >= 0.0)) return "startup_penalty_scale must be >= 0";
  if (std::string why = photometric.validate(); !why.empty()) return why;
  if (std::string why = features.validate(); !why.empty()) return why;
  return parallax.validate();
}

RouteLocalizer::RouteLocalizer(const Route& route, const RouteLocalizerParams& params)
    : route_(route),
      params_(params),
      matcher_(static_cast<int>(std::max<size_t>(route.size(), 1)), params.seqFor(route)),
      markov_(static_cast<int>(std::max<size_t>(route.size(), 1)), params.markov) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  if (route.size() < 1) throw InputError("route has no places");
  const int half = static_cast<int>(std::floor(params.scan_range_deg / params.scan_step_deg));
  for (int k = -half; k <= half; ++k) offsets_deg_.push_back(k * params.scan_step_deg);
  if (params.seq.use_hog)
    hog_q8_ = vision::quantizeHog(route.hog.data(), route.hog.size(), route.geom.hog.clip);
  if (params.features.enabled && route.hasFeatures()) {
    vision::OrbExtractorParams op;
    op.num_features = params.features.query_features;
    op.upright = params.features.upright;
    op.num_levels = params.features.query_levels;
    orb_ = std::make_shared<vision::OrbExtractor>(op);
  }
}

namespace {

// The query camera's intrinsics at an image size (the camera model may be for another).
PinholeCamera cameraAt(const PinholeCamera& c, int width, int height) {
  PinholeCamera s = c;
  if (c.width > 0 && c.height > 0 && (c.width != width || c.height != height)) {
    const double sx = static_cast<double>(width) / c.width;
    const double sy = static_cast<double>(height) / c.height;
    s.fx *= sx;
    s.cx = (c.cx + 0.5) * sx - 0.5;
    s.fy *= sy;
    s.cy = (c.cy + 0.5) * sy - 0.5;
  }
  s.width = width;
  s.height = height;
  return s;
}

}  // namespace

void RouteLocalizer::extractQueryFeatures(const cv::Mat& image) {
  have_query_features_ = false;
  if (!orb_ || !query_camera_) return;
  // Only the band of rows the recorded camera's view can reach (its vertical field of view
  // and a margin, through the query camera at the horizon) is searched.
  PinholeCamera cam = cameraAt(*query_camera_, image.cols, image.rows);
  const RouteGeometry& g = route_.geom;
  const double half = std::atan(0.5 * g.image_height / g.fy) * params_.features.row_band;
  const double dy = cam.fy * std::tan(std::min(half, 80.0 * M_PI / 180.0));
  const int y0 = std::clamp(static_cast<int>(std::floor(cam.cy - dy)), 0, image.rows - 1);
  const int y1 = std::clamp(static_cast<int>(std::ceil(cam.cy + dy)) + 1, y0 + 1, image.rows);
  cam.cy -= y0;
  cam.height = y1 - y0;
  const cv::Mat band = image.rowRange(y0, y1);
  query_features_ = orb_->extract(band, cv::Mat(), cam);
  query_features_camera_ = cam;
  have_query_features_ = true;
}

void RouteLocalizer::reanchorHeading(const HeadingFit& fit, RouteFix& fix) const {
  const int n = static_cast<int>(route_.size());
  const int place = fix.heading_place;
  const RoutePlace& pp = route_.places[place];
  if (!fit.feature_pose || params_.features.reanchor <= 0 || !pp.p_world || !pp.q_world_cam) return;
  // The query camera in the world, through the place's recorded pose.
  const Eigen::Matrix3d R_w_p = pp.q_world_cam->toRotationMatrix();
  const Eigen::Vector3d c_w = *pp.p_world - R_w_p * fit.R_q_p.transpose() * fit.t_q_p;
  const Eigen::Matrix3d R_q_w = fit.R_q_p * R_w_p.transpose();
  int best = place;
  double best_d = (*pp.p_world - c_w).norm();
  for (int k = std::max(0, place - params_.features.reanchor);
       k <= std::min(n - 1, place + params_.features.reanchor); ++k) {
    const RoutePlace& pk = route_.places[k];
    if (!pk.p_world || !pk.q_world_cam) continue;
    const double d = (*pk.p_world - c_w).norm();
    if (d < best_d) best_d = d, best = k;
  }
  if (best == place) return;
  fix.heading_place = best;
  fix.heading_deg =
      yawOfDirection(R_q_w * (*route_.places[best].q_world_cam * Eigen::Vector3d::UnitZ()));
}

int RouteLocalizer::dim() const {
  return params_.seq.use_hog ? route_.geom.hog_dim : route_.geom.thumb_dim();
}

const float* RouteLocalizer::placeDesc(int i) const {
  return params_.seq.use_hog ? route_.hogOf(i) : route_.thumbOf(i);
}

std::vector<std::vector<float>> RouteLocalizer::describe(const cv::Mat& image) const {
  if (query_camera_ && params_.seq.use_hog) {
    QueryLevels levels(image, warp_);
    return describe(image, &levels);
  }
  return describe(image, nullptr);
}

std::vector<std::vector<float>> RouteLocalizer::describe(const cv::Mat& image,
                                                         QueryLevels* levels) const {
  if (query_camera_) {
    WF_ASSERT(warp_.query_width == image.cols && warp_.query_height == image.rows,
              "describe() before the view warp was made for this image size");
    if (!params_.seq.use_hog) return routeThumbsWarped(image, route_.geom, warp_);
    WF_ASSERT(levels != nullptr, "describe() of a query camera needs its levels");
    return routeHogsWarped(*levels, route_.geom, warp_);
  }
  std::vector<double> centres(offsets_deg_.size());
  for (size_t k = 0; k < offsets_deg_.size(); ++k) {
    centres[k] = 0.5 * image.cols + route_.geom.fx * std::tan(offsets_deg_[k] * M_PI / 180.0);
  }
  return params_.seq.use_hog ? routeHogsAt(image, route_.geom, centres)
                             : routeThumbsAt(image, route_.geom, centres);
}

std::vector<float> RouteLocalizer::differences(const std::vector<std::vector<float>>& q) const {
  const int n = static_cast<int>(route_.size());
  const size_t d = static_cast<size_t>(dim());
  const int centre = static_cast<int>(offsets_deg_.size() / 2);
  std::vector<const float*> use;
  if (params_.scan_in_matching) {
    const int stride = params_.match_offset_stride;
    for (int k = centre % stride; k < static_cast<int>(q.size()); k += stride) {
      if (!q[k].empty()) use.push_back(q[k].data());
    }
  } else if (!q[centre].empty()) {
    use.push_back(q[centre].data());
  }
  WF_ASSERT(!use.empty(), "no query descriptor to compare");
  std::vector<float> diff(n, std::numeric_limits<float>::infinity());
  if (params_.seq.use_hog) {
    // Bytes and psadbw: one quantization step (clip / 255) is far below the differences
    // between places, and it is 4-8 times faster than floats over long routes.
    const float clip = route_.geom.hog.clip;
    std::vector<std::vector<uint8_t>> uq;
    for (const float* a : use) uq.push_back(vision::quantizeHog(a, d, clip));
    const float scale = clip / 255.0f / static_cast<float>(d);
    for (int i = 0; i < n; ++i) {
      const uint8_t* r = hog_q8_.data() + static_cast<size_t>(i) * d;
      uint32_t best = std::numeric_limits<uint32_t>::max();
      for (const auto& a : uq) best = std::min(best, vision::sumAbsDiffU8(a.data(), r, d));
      diff[i] = static_cast<float>(best) * scale;
    }
    return diff;
  }
  for (int i = 0; i < n; ++i) {
    const float* r = placeDesc(i);
    for (const float* a : use) diff[i] = std::min(diff[i], vision::meanAbsDiff(a, r, d));
  }
  return diff;
}

void RouteLocalizer::prepare(const cv::Mat& image) {
  if (image.empty()) throw InputError("empty query image");
  if (query_camera_) {
    if (warp_.query_width != image.cols || warp_.query_height != image.rows) {
      warp_ = makeViewWarp(route_.geom, *query_camera_, image.cols, image.rows, offsets_deg_,
                           !params_.seq.use_hog);
    }
    const int centre = static_cast<int>(offsets_deg_.size() / 2);
    if (warp_.map_x[centre].empty()) {
      throw InputError("the recorded view does not fit in the query camera's image");
    }
  } else if (image.cols < route_.geom.view_width) {
    throw InputError("query image is " + std::to_string(image.cols) +
                     " px wide, narrower than the recorded view (" +
                     std::to_string(route_.geom.view_width) + " px)");
  }
}

namespace {

// The scan's cost per heading offset: the query view's HOG difference to the place's
// (infinite where the offset was not evaluated).
std::vector<float> scanCosts(const std::vector<std::vector<float>>& q, const float* place,
                             size_t dim) {
  std::vector<float> c(q.size(), std::numeric_limits<float>::infinity());
  for (size_t k = 0; k < q.size(); ++k) {
    if (!q[k].empty()) c[k] = vision::meanAbsDiff(q[k].data(), place, dim);
  }
  return c;
}

// The scan's local minima (no costlier than their nearest evaluated neighbours), cheapest
// first, as (cost, offset index).
std::vector<std::pair<float, int>> scanMinima(const std::vector<float>& c) {
  const int m = static_cast<int>(c.size());
  std::vector<std::pair<float, int>> minima;
  for (int k = 0; k < m; ++k) {
    if (!std::isfinite(c[k])) continue;
    int a = k - 1, b = k + 1;  // nearest evaluated neighbours
    while (a >= 0 && !std::isfinite(c[a])) --a;
    while (b < m && !std::isfinite(c[b])) ++b;
    if ((a < 0 || c[a] >= c[k]) && (b >= m || c[b] >= c[k])) minima.emplace_back(c[k], k);
  }
  std::sort(minima.begin(), minima.end());
  return minima;
}

}  // namespace

std::vector<uint8_t> RouteLocalizer::matchingOffsets() const {
  // With a query camera only the offsets used in matching are resampled at first; the
  // heading scan adds the neighbours of its best (coarse to fine).
  std::vector<uint8_t> want(offsets_deg_.size(), 1);
  if (!params_.scan_in_matching) return want;
  const int centre = static_cast<int>(offsets_deg_.size() / 2);
  const int stride = params_.match_offset_stride;
  for (int k = 0; k < static_cast<int>(want.size()); ++k) want[k] = (k - centre) % stride == 0;
  return want;
}

RouteLocalizer::HeadingFit RouteLocalizer::fitHeading(std::vector<std::vector<float>>& q,
                                                      QueryLevels* levels, int place,
                                                      int search) const {
  if (!have_query_features_) {
    HeadingFit hog = fitHeadingHog(q, levels, place, false);
    hog.place = place;
    return hog;
  }
  // The feature pose seeded by the rotation-only scan (guided matching around where that
  // pose projects the recorded features); when that fails, at the places up to `search`
  // away (the most inliers wins: a sequence match is often a place or two off, and a view
  // a metre or two away may share few features); when all fail, seeded by the HOG scans'
  // parallax-aware pose at `place`; else the HOG fit.
  const PinholeCamera& cam = query_features_camera_;
  const int n = static_cast<int>(route_.size());
  FeaturePose fp;
  int fp_place = place;
  double fp_rotation = 0.0;
  const auto try_place = [&](int k) {
    if (k < 0 || k >= n) return;
    const HeadingFit rot = fitHeadingHog(q, levels, k, true);
    if (!rot.valid) return;
    // Seeds: the rotation scan's heading, then its next minima further than 10 degrees away.
    std::vector<double> seeds = {rot.heading_deg};
    const std::vector<float> costs = scanCosts(q, placeDesc(k), static_cast<size_t>(dim()));
    for (const auto& [c, m] : scanMinima(costs)) {
      if (static_cast<int>(seeds.size()) >= params_.features.seeds) break;
      bool apart = true;
      for (double sd : seeds) apart = apart && std::abs(offsets_deg_[m] - sd) > 10.0;
      if (apart) seeds.push_back(offsets_deg_[m]);
    }
    for (double sd : seeds) {
      // A further seed only when the pose so far is weak.
      if (fp.valid && fp.inliers >= params_.features.strong_inliers) break;
      const FeaturePose seed = poseFromHeading(sd, 0.0, 0.0);
      const FeaturePose f = featurePose(route_, k, query_features_, cam, params_.features,
                                        params_.features.brute_force ? nullptr : &seed);
      if (f.valid && (!fp.valid || f.inliers > fp.inliers)) {
        fp = f;
        fp_place = k;
        fp_rotation = rot.heading_deg;
      }
      if (params_.features.brute_force) break;
    }
  };
  try_place(place);
  // A weak or failed pose: the neighbours too (the sequence match is often a place or two off).
  for (int d = 1; d <= search && !(fp.valid && fp.inliers >= params_.features.strong_inliers);
       ++d) {
    try_place(place - d);
    try_place(place + d);
  }
  HeadingFit hog;
  bool have_hog = false;
  if (!fp.valid) {
    hog = fitHeadingHog(q, levels, place, false);
    hog.place = place;
    have_hog = true;
    if (!hog.valid || !params_.features.hog_seed) return hog;
    const FeaturePose seed = poseFromHeading(hog.heading_deg, hog.lateral_m, hog.forward_m);
    fp = featurePose(route_, place, query_features_, cam, params_.features, &seed);
    if (!fp.valid) return hog;
  }
  HeadingFit fit;
  fit.place = fp_place;
  fit.rotation_heading_deg = have_hog ? hog.rotation_heading_deg : fp_rotation;
  fit.valid = true;
  fit.feature_pose = true;
  fit.heading_deg = fp.yaw_deg;
  fit.lateral_m = fp.lateral_m;
  fit.forward_m = fp.forward_m;
  fit.inliers = fp.inliers;
  fit.R_q_p = fp.R_q_p;
  fit.t_q_p = fp.t_q_p;
  fit.cost = 1.0f / static_cast<float>(fp.inliers);
  return fit;
}

RouteLocalizer::HeadingFit RouteLocalizer::fitHeadingHog(std::vector<std::vector<float>>& q,
                                                         QueryLevels* levels, int place,
                                                         bool rotation_only) const {
  const float* r = placeDesc(place);
  const size_t d = static_cast<size_t>(dim());
  if (levels) {
    // Fill the neighbours of the coarse scan's best local minima (every second offset at
    // first) so that the parabola has its three points and a minimum between two coarse
    // offsets is not missed.
    const int m = static_cast<int>(q.size());
    auto minima = scanMinima(scanCosts(q, r, d));
    if (static_cast<int>(minima.size()) > params_.heading_fill_minima)
      minima.resize(std::max(0, params_.heading_fill_minima));
    std::vector<uint8_t> want(q.size(), 0);
    bool any = false;
    for (const auto& [cost, kbest] : minima) {
      for (int k : {kbest - 1, kbest + 1}) {
        if (k >= 0 && k < m && q[k].empty() && !warp_.map_x[k].empty()) {
          want[k] = 1;
          any = true;
        }
      }
    }
    if (params_.full_heading_scan) {
      // Every scan offset (5 degrees apart): the coarse best of every second one is often
      // not where the finer scan's minimum is.
      for (size_t k = 0; k < q.size(); ++k) {
        if (q[k].empty() && !warp_.map_x[k].empty()) want[k] = 1, any = true;
      }
    }
    if (any) {
      auto more = routeHogsWarped(*levels, route_.geom, warp_, &want);
      for (size_t k = 0; k < q.size(); ++k) {
        if (want[k]) q[k] = std::move(more[k]);
      }
    }
  }
  HeadingFit fit;
  fit.heading_deg = headingTo(q, place, &fit.valid);
  fit.rotation_heading_deg = fit.heading_deg;
  const std::vector<float> costs = scanCosts(q, r, d);
  for (float c : costs) fit.cost = std::min(fit.cost, c);
  if (rotation_only || !(fit.valid && levels && params_.parallax_heading && route_.hasDepth()))
    return fit;
  // Seeds: the rotation-only heading, then other local minima of the scan (the scan is
  // pulled off by parallax or by people, and its best minimum can be the wrong one).
  std::vector<double> seeds = {fit.heading_deg};
  if (params_.parallax_seeds > 1) {
    for (const auto& [cost, k] : scanMinima(costs)) {
      if (static_cast<int>(seeds.size()) >= params_.parallax_seeds) break;
      bool apart = true;
      for (double s : seeds) {
        apart = apart && std::abs(offsets_deg_[k] - s) > params_.parallax.yaw_half_range_deg;
      }
      if (apart) seeds.push_back(offsets_deg_[k]);
    }
  }
  // The views: this place's, and with parallax_views its neighbours' where the route knows
  // where their cameras were (ground truth or SLAM poses).
  std::vector<ParallaxView> views = {ParallaxView{route_.hogOf(place), route_.invDepthOf(place)}};
  const RoutePlace& pp = route_.places[place];
  if (params_.parallax_views > 0 && pp.p_world && pp.q_world_cam) {
    const int n = static_cast<int>(route_.size());
    for (int k = std::max(0, place - params_.parallax_views);
         k <= std::min(n - 1, place + params_.parallax_views); ++k) {
      const RoutePlace& pk = route_.places[k];
      if (k == place || !pk.p_world || !pk.q_world_cam) continue;
      const Eigen::Vector3d t = pp.q_world_cam->conjugate() * (*pk.p_world - *pp.p_world);
      const Eigen::Vector3d a =
          pp.q_world_cam->conjugate() * (*pk.q_world_cam * Eigen::Vector3d::UnitZ());
      views.push_back(ParallaxView{route_.hogOf(k), route_.invDepthOf(k), t.x(), t.z(),
                                   std::atan2(a.x(), a.z()) * 180.0 / M_PI});
    }
  }
  ParallaxHeading best;
  for (double s : seeds) {
    const ParallaxHeading ph =
        parallaxHeading(*levels, route_.geom, warp_, views, s, params_.parallax);
    if (ph.valid && (!best.valid || ph.cost < best.cost)) best = ph;
  }
  if (best.valid) {
    fit.heading_deg = best.yaw_deg;
    fit.parallax_heading_deg = best.yaw_deg;
    fit.parallax = true;
    fit.lateral_m = best.lateral_m;
    fit.forward_m = best.forward_m;
    fit.cost = best.cost;
    const RouteGeometry& g = route_.geom;
    if (params_.photometric.enabled && !route_.thumbs.empty()) {
      const PhotometricHeading ph =
          photometricHeading(*levels, g, warp_, route_.thumbOf(place), route_.invDepthOf(place),
                             best.yaw_deg, best.lateral_m, best.forward_m, params_.photometric);
      if (ph.valid) {
        fit.heading_deg = ph.yaw_deg;
        fit.lateral_m = ph.lateral_m;
        fit.photometric = true;
      }
    }
  }
  return fit;
}

void RouteLocalizer::heading(std::vector<std::vector<float>>& q, QueryLevels* levels,
                             RouteFix& fix) const {
  // The matched place's view and, with heading_fit_neighbours, its neighbours' are fitted;
  // the best fit (lowest cost) gives the heading and the place it refers to.
  const int n = static_cast<int>(route_.size());
  const int centre = fix.heading_place;
  HeadingFit chosen = fitHeading(q, levels, centre, params_.features.search);
  int chosen_place = chosen.place;
  const int radius = chosen.valid ? params_.heading_fit_neighbours : 0;
  for (int k = std::max(0, centre - radius); k <= std::min(n - 1, centre + radius); ++k) {
    if (k == centre) continue;
    const HeadingFit f = fitHeading(q, levels, k, 0);
    if (f.valid && f.cost < chosen.cost * (1.0f - params_.heading_fit_margin)) {
      chosen = f;
      chosen_place = f.place;
    }
  }
  fix.heading_place = chosen_place;
  fix.heading_valid = chosen.valid;
  fix.heading_deg = chosen.heading_deg;
  fix.rotation_heading_deg = chosen.rotation_heading_deg;
  fix.parallax = chosen.parallax;
  fix.photometric = chosen.photometric;
  fix.parallax_heading_deg = chosen.parallax_heading_deg;
  fix.lateral_m = chosen.lateral_m;
  fix.forward_m = chosen.forward_m;
  fix.heading_cost = chosen.cost;
  fix.feature_pose = chosen.feature_pose;
  fix.feature_inliers = chosen.inliers;
  reanchorHeading(chosen, fix);
  fix.heading_range_deg = headingRange(q);
  if (levels) {
    // The range is what fits in the query camera, whether resampled or not.
    fix.heading_range_deg = 0.0;
    for (size_t k = 0; k < warp_.map_x.size(); ++k) {
      if (!warp_.map_x[k].empty()) {
        fix.heading_range_deg = std::max(fix.heading_range_deg, std::abs(offsets_deg_[k]));
      }
    }
  }
}

void RouteLocalizer::updateSpeedModel() {
  const DpParams& dp = params_.seq.dp;
  float speed = dp.speed;
  if (params_.speed_frames > 0 && static_cast<int>(track_.size()) > params_.speed_frames) {
    // Advance per frame between the oldest and newest confident fixes of the last frames.
    const int last = static_cast<int>(track_.size()) - 1;
    int a = -1, b = -1;
    for (int k = last - params_.speed_frames; k <= last; ++k) {
      if (track_[k].second < params_.speed_min_prob) continue;
      if (a < 0) a = k;
      b = k;
    }
    if (a >= 0 && b - a >= params_.speed_frames / 2) {
      const double v = static_cast<double>(track_[b].first - track_[a].first) / (b - a);
      speed = static_cast<float>(std::clamp(v, params_.speed_min, params_.speed_max));
    }
  }
  float penalty = dp.step_penalty;
  if (matcher_.frames() + 1 < params_.seq.ds) {
    penalty = static_cast<float>(penalty * params_.startup_penalty_scale);
  }
  matcher_.setSpeedModel(speed, penalty);
}

RouteFix RouteLocalizer::headingAt(const cv::Mat& image, int place) {
  if (place < 0 || place >= static_cast<int>(route_.size())) throw InputError("no such place");
  prepare(image);
  std::optional<QueryLevels> levels;
  if (query_camera_ && params_.seq.use_hog) levels.emplace(image, warp_);
  auto q = describe(image, levels ? &*levels : nullptr);
  extractQueryFeatures(image);
  RouteFix fix;
  fix.place = place;
  fix.heading_place = place;
  // This place's view only (no neighbours), for diagnostics at a given place.
  const HeadingFit f = fitHeading(q, levels ? &*levels : nullptr, place, 0);
  fix.heading_valid = f.valid;
  fix.heading_deg = f.heading_deg;
  fix.rotation_heading_deg = f.rotation_heading_deg;
  fix.parallax = f.parallax;
  fix.photometric = f.photometric;
  fix.parallax_heading_deg = f.parallax_heading_deg;
  fix.lateral_m = f.lateral_m;
  fix.forward_m = f.forward_m;
  fix.heading_cost = f.cost;
  fix.feature_pose = f.feature_pose;
  fix.feature_inliers = f.inliers;
  return fix;
}

RouteFix RouteLocalizer::process(const cv::Mat& image, int query_index) {
  prepare(image);
  const auto t0 = std::chrono::steady_clock::now();
  std::optional<QueryLevels> levels;
  if (query_camera_ && params_.seq.use_hog) levels.emplace(image, warp_);
  std::vector<std::vector<float>> q;
  if (levels) {
    const std::vector<uint8_t> want = matchingOffsets();
    q = routeHogsWarped(*levels, route_.geom, warp_, &want);
  } else {
    q = describe(image, nullptr);
  }
  updateSpeedModel();
  const std::vector<float> diff = differences(q);
  const std::vector<float>& costs = matcher_.push(diff);
  const BestMatch bm = bestMatch(costs, params_.exclude);
  RouteFix fix;
  fix.query_index = query_index;
  fix.ratio = bm.ratio;
  if (params_.use_markov) {
    if (frames_ == 0) {
      if (params_.start_at_first) markov_.setPriorAtStart(params_.start_spread);
      markov_.update(costs);
    } else {
      markov_.step(costs);
    }
    fix.place = markov_.best();
    fix.probability = markov_.massNear(fix.place, params_.prob_radius);
  } else {
    fix.place = bm.index;
    fix.probability = std::clamp(1.0 - bm.ratio, 0.0, 1.0);
  }
  fix.confidence = fix.probability;
  ++frames_;
  track_.emplace_back(fix.place, fix.probability);

  fix.heading_place = fix.place;
  const int n = static_cast<int>(route_.size());
  for (int k = std::max(0, fix.place - params_.heading_neighbours);
       k <= std::min(n - 1, fix.place + params_.heading_neighbours); ++k) {
    if (diff[k] < diff[fix.heading_place]) fix.heading_place = k;
  }
  extractQueryFeatures(image);
  heading(q, levels ? &*levels : nullptr, fix);
  fix.process_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return fix;
}

double RouteLocalizer::headingTo(const std::vector<std::vector<float>>& q, int place,
                                 bool* valid) const {
  // Slide the place's view across the query; parabola through the minimum for sub-step.
  WF_ASSERT(q.size() == offsets_deg_.size(), "query descriptors do not match the scan offsets");
  WF_ASSERT(place >= 0 && place < static_cast<int>(route_.size()), "place out of range");
  const float* r = placeDesc(place);
  const size_t d = static_cast<size_t>(dim());
  std::vector<float> sad(q.size(), std::numeric_limits<float>::infinity());
  int n_valid = 0;
  for (size_t k = 0; k < q.size(); ++k) {
    if (q[k].empty()) continue;
    sad[k] = vision::meanAbsDiff(q[k].data(), r, d);
    ++n_valid;
  }
  if (valid) *valid = n_valid > 1;
  if (n_valid <= 1) return 0.0;
  const int kbest = static_cast<int>(std::min_element(sad.begin(), sad.end()) - sad.begin());
  double offset = offsets_deg_[kbest];
  if (kbest > 0 && kbest + 1 < static_cast<int>(sad.size()) && std::isfinite(sad[kbest - 1]) &&
      std::isfinite(sad[kbest + 1])) {
    const double a = sad[kbest - 1], b = sad[kbest], c = sad[kbest + 1];
    const double den = a - 2.0 * b + c;
    if (den > 1e-12) offset += std::clamp(0.5 * (a - c) / den, -0.5, 0.5) * params_.scan_step_deg;
  }
  return offset;
}

double RouteLocalizer::headingRange(const std::vector<std::vector<float>>& q) const {
  double r = 0.0;
  for (size_t k = 0; k < q.size(); ++k) {
    if (!q[k].empty()) r = std::max(r, std::abs(offsets_deg_[k]));
  }
  return r;
}

std::vector<RouteFix> followRoute(const Route& route, const io::ImageFolder& query,
                                  const RouteLocalizerParams& params, int every,
                                  bool show_progress) {
  if (every < 1) throw InputError("every must be >= 1");
  RouteLocalizer loc(route, params);
  if (query.camera()) loc.setQueryCamera(*query.camera());
  std::vector<RouteFix> fixes;
  std::optional<ProgressReporter> progress;
  if (show_progress) progress.emplace("route follow", static_cast<int64_t>(query.size()));
  for (size_t i = 0; i < query.size(); i += static_cast<size_t>(every)) {
    fixes.push_back(loc.process(query.load(i), static_cast<int>(i)));
    if (progress) progress->update(static_cast<int64_t>(i + 1));
  }
  if (progress) progress->finish();
  return fixes;
}

}  // namespace wayfinder::place
