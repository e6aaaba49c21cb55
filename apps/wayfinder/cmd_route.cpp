// `wayfinder route record|follow|eval`: view-based localization along a recorded route
// (improved SeqSLAM), with plain SeqSLAM as a mode of the same code.
#include <unistd.h>
#include <wayfinder/core/error.h>
#include <wayfinder/io/image_folder.h>
#include <wayfinder/place/route.h>
#include <wayfinder/place/route_eval.h>
#include <wayfinder/place/route_localizer.h>
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace wp = wayfinder::place;
namespace wio = wayfinder::io;

namespace {

struct RouteCliOptions {
  // record
  std::string dataset, out, route;
  double spacing = 1.0;
  int every_nth = 0;
  double view_fraction = 1.0;
  int desc_width = 64;
  int thumb_width = 64;
  double hfov = 60.0;
  int first = 0, count = 0;
  // follow / eval
  std::string mode = "improved";
  bool json = false;
  int every = 1;
  int ds = 10;
  int max_step = 3;
  int tolerance = 10;
  bool by_index = false;
  bool ablation = false;
  bool start_at_first = false;
  float step_penalty = -1.0f, change_penalty = -1.0f, markov_power = -1.0f;
  int no_double_stop = -1;
  int parallax = 1;  // parallax-aware heading on RGB-D routes
  int norm_window = 0;
  double norm_window_m = -1.0;
  double parallax_yaw = -1.0, parallax_yaw_step = -1.0;
  int parallax_refine = -1;
  int parallax_sampled = -1;
  double soft_yaw = -1.0;
  int speed_frames = -1;
  int heading_neighbours = -1;
  int heading_fit = -1;
  double heading_fit_margin = -1.0;
  int parallax_seeds = -1;
  int photometric = -1;
  int full_scan = -1;
  int fill_minima = -1;
  int parallax_views = -1;
  double speed_min = -1.0, speed_max = -1.0;
  std::string dp_speeds;  // "none" or a comma-separated list
  double dp_speed_prior = -1.0;
  double photometric_yaw = -1.0, photometric_step = -1.0;
  std::vector<double> photometric_lateral, photometric_forward, photo_grid_lat, photo_grid_fwd;
  double startup_scale = -1.0, speed_min_prob = -1.0;
  std::vector<double> parallax_lateral, parallax_forward, multi_forward;
  int multi_top = -1;
  bool no_depth = false;
  int features = -1;  // record: ORB features per place (RGB-D folders)
  double feature_scale = -1.0;
  int feature_pose = -1, feature_views = -1, feature_reanchor = -1, feature_min_inliers = -1;
  int query_features = -1, query_levels = -1;
  double feature_threshold = -1.0;
  double far_depth = -2.0, feature_depth_share = -1.0;
  int feature_search = -1, feature_brute = -1, feature_seeds = -1, strong_inliers = -1;
  int seed_own = -1, hog_seed = -1;
  double seed_radius = -1.0, row_band = -1.0, max_offset = -1.0;
  std::string methods;  // eval: comma-separated list instead of the default pair
};

void check(const std::string& why) {
  if (!why.empty()) throw wayfinder::InputError(why);
}

// "none" or comma-separated speeds (places per query frame).
std::vector<float> parseSpeeds(const std::string& text) {
  std::vector<float> v;
  if (text == "none") return v;
  size_t a = 0;
  while (a <= text.size()) {
    const size_t b = std::min(text.find(',', a), text.size());
    const std::string item = text.substr(a, b - a);
    char* end = nullptr;
    const float x = std::strtof(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(x)) {
      throw wayfinder::InputError("--dp-speeds: '" + item +
                                  "' is not a number (give none or e.g. 1.25,1.5)");
    }
    v.push_back(x);
    a = b + 1;
  }
  return v;
}

wp::RouteLocalizerParams methodParams(const std::string& name, const RouteCliOptions& o) {
  wp::RouteLocalizerParams p;
  if (name == "seqslam") {
    p = wp::RouteLocalizerParams::plainSeqSlam();
  } else if (name == "improved") {
  } else if (name == "hog-line") {  // ablation: HOG descriptors, SeqSLAM's line search
    p.seq.use_dp = false;
    p.use_markov = false;
  } else if (name == "hog-dp") {  // ablation: HOG + DP, no Markov
    p.use_markov = false;
  } else if (name == "patch-dp-markov") {  // ablation: intensity patches with DP and Markov
    p.seq.use_hog = false;
    p.scan_in_matching = false;
  } else if (name == "hog-wline-markov") {  // variant: wide-speed lines (0.2..2.5) + Markov
    p.seq.use_dp = false;
    p.seq.line.v_min = 0.2f;
    p.seq.line.v_max = 2.5f;
  } else {
    throw wayfinder::InputError(
        "unknown mode '" + name +
        "' (improved, seqslam, hog-line, hog-dp, patch-dp-markov, hog-wline-markov)");
  }
  p.seq.ds = o.ds;
  p.seq.dp.max_step = o.max_step;
  p.markov.max_step = o.max_step;
  p.start_at_first = o.start_at_first;
  if (o.step_penalty >= 0) p.seq.dp.step_penalty = o.step_penalty;
  if (o.change_penalty >= 0) p.seq.dp.change_penalty = o.change_penalty;
  if (o.no_double_stop >= 0) p.seq.dp.no_double_stop = o.no_double_stop != 0;
  if (o.markov_power > 0) p.markov.power = o.markov_power;
  p.parallax_heading = o.parallax != 0;
  if (o.norm_window > 0) p.seq.norm_window = o.norm_window;
  if (o.norm_window_m >= 0) p.norm_window_m = o.norm_window_m;
  if (o.parallax_yaw >= 0) p.parallax.yaw_half_range_deg = o.parallax_yaw;
  if (o.parallax_yaw_step > 0) p.parallax.yaw_step_deg = o.parallax_yaw_step;
  if (o.parallax_refine >= 0) p.parallax.refine = o.parallax_refine;
  if (o.speed_frames >= 0) p.speed_frames = o.speed_frames;
  if (o.heading_neighbours >= 0) p.heading_neighbours = o.heading_neighbours;
  if (o.heading_fit >= 0) p.heading_fit_neighbours = o.heading_fit;
  if (o.heading_fit_margin >= 0) p.heading_fit_margin = static_cast<float>(o.heading_fit_margin);
  if (o.parallax_seeds >= 0) p.parallax_seeds = o.parallax_seeds;
  if (o.speed_min_prob >= 0) p.speed_min_prob = o.speed_min_prob;
  if (o.startup_scale >= 0) p.startup_penalty_scale = o.startup_scale;
  if (o.soft_yaw >= 0) p.parallax.soft_yaw = o.soft_yaw;
  if (o.parallax_sampled >= 0) p.parallax.sampled_votes = o.parallax_sampled != 0;
  if (!o.parallax_lateral.empty()) p.parallax.lateral_m = o.parallax_lateral;
  if (!o.parallax_forward.empty()) p.parallax.forward_m = o.parallax_forward;
  if (!o.multi_forward.empty()) p.parallax.multi_forward_m = o.multi_forward;
  if (o.multi_top >= 0) p.parallax.multi_top = o.multi_top;
  if (o.photometric >= 0) p.photometric.enabled = o.photometric != 0;
  if (o.full_scan >= 0) p.full_heading_scan = o.full_scan != 0;
  if (o.fill_minima >= 0) p.heading_fill_minima = o.fill_minima;
  if (o.parallax_views >= 0) p.parallax_views = o.parallax_views;
  if (o.speed_min >= 0) p.speed_min = o.speed_min;
  if (o.speed_max >= 0) p.speed_max = o.speed_max;
  if (!o.dp_speeds.empty()) p.seq.dp.speeds = parseSpeeds(o.dp_speeds);
  if (o.dp_speed_prior >= 0) p.seq.dp.speed_prior = static_cast<float>(o.dp_speed_prior);
  if (o.photometric_yaw >= 0) p.photometric.yaw_half_range_deg = o.photometric_yaw;
  if (o.photometric_step > 0) p.photometric.yaw_step_deg = o.photometric_step;
  if (!o.photometric_lateral.empty()) p.photometric.lateral_m = o.photometric_lateral;
  if (!o.photometric_forward.empty()) p.photometric.forward_m = o.photometric_forward;
  if (!o.photo_grid_lat.empty()) p.photometric.grid_lateral_m = o.photo_grid_lat;
  if (!o.photo_grid_fwd.empty()) p.photometric.grid_forward_m = o.photo_grid_fwd;
  if (o.feature_pose >= 0) p.features.enabled = o.feature_pose != 0;
  if (o.feature_views >= 0) p.features.views = o.feature_views;
  if (o.feature_reanchor >= 0) p.features.reanchor = o.feature_reanchor;
  if (o.feature_min_inliers >= 0) p.features.min_inliers = o.feature_min_inliers;
  if (o.query_features >= 0) p.features.query_features = o.query_features;
  if (o.query_levels >= 0) p.features.query_levels = o.query_levels;
  if (o.feature_threshold >= 0) p.features.threshold_px = o.feature_threshold;
  if (o.far_depth > -1.0) p.features.far_depth_m = o.far_depth;
  if (o.feature_search >= 0) p.features.search = o.feature_search;
  if (o.feature_brute >= 0) p.features.brute_force = o.feature_brute != 0;
  if (o.feature_seeds >= 0) p.features.seeds = o.feature_seeds;
  if (o.strong_inliers >= 0) p.features.strong_inliers = o.strong_inliers;
  if (o.seed_radius >= 0) p.features.seed_radius_px = o.seed_radius;
  if (o.row_band >= 0) p.features.row_band = o.row_band;
  if (o.max_offset >= 0) p.features.max_offset_m = o.max_offset;
  if (o.seed_own >= 0) p.features.seed_own_only = o.seed_own != 0;
  if (o.hog_seed >= 0) p.features.hog_seed = o.hog_seed != 0;
  check(p.validate());
  return p;
}

wio::ImageFolder openDataset(const RouteCliOptions& o) {
  wio::ImageFolderParams fp;
  fp.first = o.first;
  fp.count = o.count;
  return wio::ImageFolder::open(o.dataset, fp);
}

void runRecord(const RouteCliOptions& o) {
  wp::RouteRecordParams p;
  p.spacing_m = o.spacing;
  p.every_nth = o.every_nth;
  p.view.view_fraction = o.view_fraction;
  p.view.desc_width = o.desc_width;
  p.view.thumb_width = o.thumb_width;
  p.view.hfov_deg = o.hfov;
  p.with_depth = !o.no_depth;
  if (o.features >= 0) p.features = o.features;
  if (o.feature_scale >= 0) p.feature_scale = o.feature_scale;
  if (o.feature_depth_share >= 0) p.feature_depth_share = o.feature_depth_share;
  check(p.validate());
  const wio::ImageFolder seq = openDataset(o);
  const wp::Route r = wp::recordRoute(seq, p, isatty(fileno(stderr)));
  wp::writeRoute(o.out, r);
  const bool by_distance = p.every_nth == 0 && r.places.front().p_world.has_value();
  std::printf("route: %zu places from %zu frames (%s), view %dx%d px -> HOG %dx%d cells, %s\n",
              r.size(), seq.size(),
              by_distance
                  ? ("every " + std::to_string(p.spacing_m) + " m by ground truth").c_str()
                  : ("every " + std::to_string(std::max(1, p.every_nth)) + " frame(s)").c_str(),
              r.geom.view_width, r.geom.image_height, r.geom.desc_width / r.geom.hog.cell_size,
              r.geom.desc_height / r.geom.hog.cell_size, o.out.c_str());
}

void runFollow(const RouteCliOptions& o) {
  const wp::Route route = wp::readRoute(o.route);
  const wio::ImageFolder q = openDataset(o);
  const auto fixes =
      wp::followRoute(route, q, methodParams(o.mode, o), o.every, isatty(fileno(stderr)));
  const std::vector<int> truth = wp::trueRoutePlaces(route, q, true);
  // Diagnostics: the heading scan at the true place (apart from place errors).
  std::optional<wp::RouteLocalizer> at_truth;
  if (o.json) {
    at_truth.emplace(route, methodParams(o.mode, o));
    if (q.camera()) at_truth->setQueryCamera(*q.camera());
  }
  if (!o.json) std::printf("# query place probability heading_deg ms\n");
  for (const wp::RouteFix& f : fixes) {
    if (o.json) {
      nlohmann::json j = {{"query", f.query_index},
                          {"place", f.place},
                          {"source_index", route.places[f.place].source_index},
                          {"probability", f.probability},
                          {"heading_place", f.heading_place},
                          {"heading_cost", f.heading_cost},
                          {"ratio", f.ratio},
                          {"ms", f.process_ms}};
      j["heading_deg"] = f.heading_valid ? nlohmann::json(f.heading_deg) : nlohmann::json();
      if (f.parallax) {
        j["rotation_heading_deg"] = f.rotation_heading_deg;
        j["lateral_m"] = f.lateral_m;
        j["forward_m"] = f.forward_m;
      }
      if (f.photometric) j["parallax_heading_deg"] = f.parallax_heading_deg;
      if (f.feature_pose) {
        j["feature_inliers"] = f.feature_inliers;
        j["rotation_heading_deg"] = f.rotation_heading_deg;
        j["lateral_m"] = f.lateral_m;
        j["forward_m"] = f.forward_m;
      }
      // Ground truth, when the query has poses (rendered or TUM folders).
      if (truth[f.query_index] >= 0 && q.frames()[f.query_index].T_world_cam_gt) {
        j["true_place"] = truth[f.query_index];
        const double th =
            wp::trueHeadingDeg(route, truth[f.query_index], q.frames()[f.query_index]);
        if (std::isfinite(th)) j["true_heading_deg"] = th;
        const double th_own = wp::trueHeadingDeg(route, f.heading_place, q.frames()[f.query_index]);
        if (std::isfinite(th_own)) j["true_heading_to_heading_place_deg"] = th_own;
        const wp::RoutePlace& tp = route.places[truth[f.query_index]];
        if (tp.p_world && tp.q_world_cam) {
          // The query camera in the true place's camera frame (x right, z forward).
          const Eigen::Vector3d off =
              tp.q_world_cam->conjugate() *
              (q.frames()[f.query_index].T_world_cam_gt->translation() - *tp.p_world);
          j["true_lateral_m"] = off.x();
          j["true_forward_m"] = off.z();
        }
        const cv::Mat qim = q.load(f.query_index);
        const wp::RouteFix h = at_truth->headingAt(qim, truth[f.query_index]);
        if (getenv("WF_ROUTE_DIAG") && std::isfinite(th) && j.contains("true_lateral_m") &&
            route.hasDepth() && q.camera()) {
          // Cost of the parallax model at the true pose (diagnostics).
          const wp::ViewWarp w =
              wp::makeViewWarp(route.geom, *q.camera(), qim.cols, qim.rows, {0.0}, false);
          wp::QueryLevels lv(qim, w);
          wp::ParallaxScanParams pp;
          pp.lateral_m = {j["true_lateral_m"].get<double>()};
          pp.forward_m = {j["true_forward_m"].get<double>()};
          pp.yaw_half_range_deg = 0.0;
          const auto ph = wp::parallaxHeading(lv, route.geom, w, route.hogOf(truth[f.query_index]),
                                              route.invDepthOf(truth[f.query_index]), th, pp);
          if (ph.valid) j["cost_at_truth"] = ph.cost;
          pp.forward_m = {0.0};
          const auto p0 = wp::parallaxHeading(lv, route.geom, w, route.hogOf(truth[f.query_index]),
                                              route.invDepthOf(truth[f.query_index]), th, pp);
          if (p0.valid) j["cost_at_truth_fwd0"] = p0.cost;
          // The yaw each cost prefers with the offsets known (+-10 degrees of the truth).
          pp.forward_m = {j["true_forward_m"].get<double>()};
          pp.yaw_half_range_deg = 10.0;
          const auto py = wp::parallaxHeading(lv, route.geom, w, route.hogOf(truth[f.query_index]),
                                              route.invDepthOf(truth[f.query_index]), th, pp);
          if (py.valid) j["hog_yaw_at_true_offsets_deg"] = py.yaw_deg;
          wp::PhotometricRefineParams rp;
          rp.yaw_half_range_deg = 10.0;
          rp.lateral_m.clear();
          const auto ry = wp::photometricHeading(
              lv, route.geom, w, route.thumbOf(truth[f.query_index]),
              route.invDepthOf(truth[f.query_index]), th, j["true_lateral_m"].get<double>(),
              j["true_forward_m"].get<double>(), rp);
          if (ry.valid) j["photo_yaw_at_true_offsets_deg"] = ry.yaw_deg;
          j["cost_at_true_place"] = h.heading_cost;
        }
        if (h.heading_valid) {
          j["heading_at_true_place_deg"] = h.heading_deg;
          j["rotation_heading_at_true_place_deg"] = h.rotation_heading_deg;
          if (h.parallax) j["lateral_at_true_place_m"] = h.lateral_m;
          if (h.photometric) j["parallax_heading_at_true_place_deg"] = h.parallax_heading_deg;
          if (h.feature_pose) j["feature_inliers_at_true_place"] = h.feature_inliers;
        }
      }
      std::printf("%s\n", j.dump().c_str());
    } else {
      std::printf("%d %d %.4f %s %.3f\n", f.query_index, f.place, f.probability,
                  f.heading_valid ? std::to_string(f.heading_deg).c_str() : "-", f.process_ms);
    }
  }
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void runEval(const RouteCliOptions& o) {
  const wp::Route route = wp::readRoute(o.route);
  const wio::ImageFolder q = openDataset(o);
  const std::vector<int> truth = wp::trueRoutePlaces(route, q, !o.by_index);
  std::vector<std::string> methods = {"seqslam", "improved"};
  if (o.ablation)
    methods = {"seqslam", "hog-line", "hog-dp", "patch-dp-markov", "hog-wline-markov", "improved"};
  if (!o.methods.empty()) {
    methods.clear();
    size_t a = 0;
    while (a <= o.methods.size()) {
      const size_t b = std::min(o.methods.find(',', a), o.methods.size());
      if (b > a) methods.push_back(o.methods.substr(a, b - a));
      a = b + 1;
    }
  }
  std::vector<wp::RouteScore> scores;
  for (const std::string& m : methods) {
    const auto fixes =
        wp::followRoute(route, q, methodParams(m, o), o.every, isatty(fileno(stderr)));
    wp::RouteScore s = wp::scoreRoute(m, route, q, fixes, truth, o.tolerance);
    std::vector<double> ms;
    for (const auto& f : fixes) ms.push_back(f.process_ms);
    s.ms_per_frame = median(ms);
    scores.push_back(s);
  }
  if (o.json) {
    for (const auto& s : scores) {
      nlohmann::json j = {{"method", s.method},       {"queries", s.queries},
                          {"tolerance", o.tolerance}, {"within_tol", s.within_tol},
                          {"within_2", s.within_2},   {"recall_at_100", s.recall_at_100},
                          {"pr_auc", s.auc},          {"ms_per_frame", s.ms_per_frame}};
      if (s.heading_within_5 >= 0) {
        j["heading_within_5deg"] = s.heading_within_5;
        j["median_heading_err_deg"] = s.median_heading_err;
        j["heading_in_scan_range"] = s.heading_in_range;
        j["heading_within_5deg_in_range"] = s.heading_within_5_in_range;
        j["heading_failures"] = {{"beyond_scan", s.heading_fail_beyond},
                                 {"other_place", s.heading_fail_place},
                                 {"at_true_place", s.heading_fail_at_true}};
      }
      std::printf("%s\n", j.dump().c_str());
    }
    return;
  }
  std::printf("route %s: %zu places; query %s: %d frames scored; correct = within %d places\n",
              o.route.c_str(), route.size(), o.dataset.c_str(), scores[0].queries, o.tolerance);
  std::printf("%-16s %8s %8s %10s %8s %11s %16s %9s\n", "method", "R@100%P", "PR-AUC", "within_tol",
              "within2", "heading<=5d", "<=5d in range", "ms/frame");
  auto frac = [](double v) { return v >= 0 ? std::to_string(v).substr(0, 5) : std::string("-"); };
  for (const auto& s : scores) {
    const std::string in_range = s.heading_in_range >= 0 ? frac(s.heading_within_5_in_range) +
                                                               " (" + frac(s.heading_in_range) + ")"
                                                         : "-";
    std::printf("%-16s %8.3f %8.3f %10.3f %8.3f %11s %16s %9.3f\n", s.method.c_str(),
                s.recall_at_100, s.auc, s.within_tol, s.within_2, frac(s.heading_within_5).c_str(),
                in_range.c_str(), s.ms_per_frame);
  }
  if (scores[0].heading_in_range >= 0) {
    std::printf("(in range: frames whose true heading lies inside the scan; their share in ())\n");
    for (const auto& s : scores) {
      std::printf(
          "%-16s heading > 5 deg off: %d beyond the scan, %d at another place, %d at the "
          "true place\n",
          s.method.c_str(), s.heading_fail_beyond, s.heading_fail_place, s.heading_fail_at_true);
    }
  }
}

}  // namespace

void addCommand_route(CLI::App& app) {
  auto opts = std::make_shared<RouteCliOptions>();
  auto* route = app.add_subcommand("route", "View-based route localization (improved SeqSLAM)");
  route->require_subcommand(1);

  auto* rec = route->add_subcommand("record", "Record a route: HOG views about every metre");
  rec->add_option("--dataset", opts->dataset, "image folder or TUM folder")->required();
  rec->add_option("--out", opts->out, "route file to write (.wfroute)")->required();
  rec->add_option("--spacing", opts->spacing, "metres between places (needs poses)");
  rec->add_option("--every-nth", opts->every_nth, "keep every Nth frame instead (0: auto)");
  rec->add_option("--view-fraction", opts->view_fraction,
                  "recorded view width / image width (< 1 leaves room for the heading scan)");
  rec->add_option("--desc-width", opts->desc_width, "view width for HOG, px (8-px cells)");
  rec->add_option("--thumb-width", opts->thumb_width, "thumbnail width for plain SeqSLAM, px");
  rec->add_option("--hfov", opts->hfov, "horizontal field of view of a plain folder, degrees");
  rec->add_flag("--no-depth", opts->no_depth, "do not store depth grids (RGB-D folders)");
  rec->add_option("--features", opts->features,
                  "ORB features with depth kept per place (RGB-D folders; default 500, 0: none)")
      ->check(CLI::NonNegativeNumber);
  rec->add_option("--feature-scale", opts->feature_scale,
                  "the recorded image is resized by this before its ORB features (default 0.5)");
  rec->add_option("--feature-depth-share", opts->feature_depth_share,
                  "share of the features reserved for keypoints with depth (default 0.5; the "
                  "others are kept as rays)");
  rec->add_option("--first", opts->first, "first frame index");
  rec->add_option("--count", opts->count, "number of frames (0: all)");
  rec->callback([opts] { runRecord(*opts); });

  auto add_query = [&](CLI::App* c) {
    c->add_option("--route", opts->route, "route file (.wfroute)")->required();
    c->add_option("--dataset", opts->dataset, "query image folder or TUM folder")->required();
    c->add_option("--every", opts->every, "use every Nth query frame");
    c->add_option("--ds", opts->ds, "sequence length, query frames");
    c->add_option("--max-step", opts->max_step, "most places advanced per query frame");
    c->add_option("--first", opts->first, "first query frame index");
    c->add_option("--count", opts->count, "number of query frames (0: all)");
    c->add_flag("--json", opts->json, "JSON lines output");
    c->add_option("--step-penalty", opts->step_penalty, "DP cost per place of |step - 1|");
    c->add_option("--change-penalty", opts->change_penalty,
                  "DP cost per place of step change (> 0: (place, speed) states)");
    c->add_option("--no-double-stop", opts->no_double_stop,
                  "1: DP forbids two zero steps in a row; 0: allows them");
    c->add_option("--markov-power", opts->markov_power, "Markov likelihood (best/cost)^power");
    c->add_option("--parallax", opts->parallax,
                  "1: parallax-aware heading on RGB-D routes (default); 0: rotation-only scan");
    c->add_option("--norm-window", opts->norm_window,
                  "local normalization window, places (default 10)");
    c->add_option(
        "--norm-window-m", opts->norm_window_m,
        "... widened to this much route when places have distances (default 30 m; 0 off)");
    c->add_option("--parallax-yaw", opts->parallax_yaw,
                  "parallax scan: yaw tried around the rotation-only heading, +-degrees");
    c->add_option("--parallax-yaw-step", opts->parallax_yaw_step, "parallax scan: yaw step");
    c->add_option("--parallax-refine", opts->parallax_refine,
                  "parallax scan: refinement rounds around the grid's best");
    c->add_option("--heading-neighbours", opts->heading_neighbours,
                  "heading to the most alike view of the matched place +- N");
    c->add_option("--heading-fit", opts->heading_fit,
                  "heading fitted to the heading place's view and N neighbours each side; "
                  "the best fit wins");
    c->add_option("--heading-fit-margin", opts->heading_fit_margin,
                  "a neighbour wins only with a fit cost lower by this fraction");
    c->add_option("--parallax-seeds", opts->parallax_seeds,
                  "parallax scan around this many minima of the rotation-only scan");
    c->add_option("--speed-frames", opts->speed_frames,
                  "online speed ratio from the last N confident fixes (0: 1 place per frame)");
    c->add_option("--speed-min-prob", opts->speed_min_prob,
                  "fixes used for the speed estimate: probability at least this");
    c->add_option("--speed-min", opts->speed_min, "clamp of the online speed, places per frame");
    c->add_option("--speed-max", opts->speed_max, "clamp of the online speed, places per frame");
    c->add_option("--dp-speeds", opts->dp_speeds,
                  "more DP speed hypotheses, places per frame (comma-separated; none: the "
                  "DP's speed only; default 1.25)");
    c->add_option("--dp-speed-prior", opts->dp_speed_prior,
                  "per-frame cost of a DP speed hypothesis per place/frame off the speed")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--startup-penalty", opts->startup_scale,
                  "DP step penalty scale while the sequence window fills");
    c->add_option("--parallax-sampled", opts->parallax_sampled,
                  "parallax scan: 1 samples the query's HOG votes (default), 0 resamples and "
                  "differentiates each candidate view");
    c->add_option("--parallax-soft-yaw", opts->soft_yaw,
                  "parallax scan: soft minimum of the yaw profile, temperature as a fraction "
                  "of the best cost (0: best candidate + parabola)");
    c->add_option("--parallax-lateral", opts->parallax_lateral,
                  "parallax scan: lateral offsets tried, m (list)")
        ->delimiter(',');
    c->add_option("--parallax-forward", opts->parallax_forward,
                  "parallax scan: forward offsets tried, m (list)")
        ->delimiter(',');
    c->add_option("--parallax-multi-forward", opts->multi_forward,
                  "multi-view parallax scan: forward offsets of the views' mean cost, m (list; "
                  "default: the grid's)")
        ->delimiter(',');
    c->add_option("--parallax-multi-top", opts->multi_top,
                  "multi-view parallax scan: grid rows of the first view kept for the views' "
                  "mean cost (0: all)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--photometric", opts->photometric,
                  "1: refine the parallax heading against the place's grey thumbnail; 0: keep "
                  "the HOG heading (default)");
    c->add_option("--full-scan", opts->full_scan,
                  "1: the heading scan takes every offset; 0: coarse to fine (default)");
    c->add_option("--fill-minima", opts->fill_minima,
                  "coarse-to-fine heading scan: neighbours of this many coarse minima (2)");
    c->add_option("--parallax-views", opts->parallax_views,
                  "parallax scan: one pose fitted to the heading place's view and N neighbours' "
                  "each side");
    c->add_option("--photometric-yaw", opts->photometric_yaw,
                  "photometric refinement: yaw tried around the HOG heading, +-degrees");
    c->add_option("--photometric-step", opts->photometric_step,
                  "photometric refinement: first yaw step, degrees");
    c->add_option("--photometric-lateral", opts->photometric_lateral,
                  "photometric refinement: lateral offsets added to the HOG estimate, m (list)")
        ->delimiter(',');
    c->add_option("--photometric-forward", opts->photometric_forward,
                  "photometric refinement: forward offsets added, m (list)")
        ->delimiter(',');
    c->add_option("--photometric-grid-lateral", opts->photo_grid_lat,
                  "photometric refinement: first pass over these lateral offsets, m (list)")
        ->delimiter(',');
    c->add_option("--photometric-grid-forward", opts->photo_grid_fwd,
                  "photometric refinement: ... and these forward offsets, m (list)")
        ->delimiter(',');
    c->add_option("--feature-pose", opts->feature_pose,
                  "1: heading from the PnP pose of matched ORB features when the route has "
                  "them (default); 0: the HOG scans only");
    c->add_option("--feature-views", opts->feature_views,
                  "feature pose: also the features of N places each side (default 1)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-reanchor", opts->feature_reanchor,
                  "feature pose: heading re-expressed at the place nearest the fitted position "
                  "within +- N places (default 2; 0 off)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-min-inliers", opts->feature_min_inliers,
                  "feature pose: fewest PnP inliers (default 12)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-threshold", opts->feature_threshold,
                  "feature pose: RANSAC threshold, query px (default 3)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-search", opts->feature_search,
                  "feature pose: places up to N from the heading place tried when its pose fails "
                  "(default 1)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-seeds", opts->feature_seeds,
                  "feature pose: seeds per place from the rotation scan's minima (default 2)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-strong-inliers", opts->strong_inliers,
                  "feature pose: a pose with fewer inliers also tries the neighbours (default 40)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-brute-force", opts->feature_brute,
                  "feature pose: 1 starts from descriptor matches over the whole query (slow); "
                  "0 from guided matches around the rotation scan's pose (default)");
    c->add_option("--feature-seed-radius", opts->seed_radius,
                  "feature pose: guided radius around the seed pose, query px (default 40)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-row-band", opts->row_band,
                  "feature pose: query rows searched, times the recorded vertical half field of "
                  "view (default 1.3)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--feature-hog-seed", opts->hog_seed,
                  "feature pose: 1 tries once more from the HOG scans' pose when every place "
                  "fails; 0: the HOG heading then (default)");
    c->add_option("--feature-seed-own", opts->seed_own,
                  "feature pose: 1 searches the seed's radius with the place's own features only "
                  "(default 0: with its neighbours')");
    c->add_option("--feature-max-offset", opts->max_offset,
                  "feature pose: a pose further than this from its place is rejected, m "
                  "(default 1.2)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--far-depth", opts->far_depth,
                  "feature pose: recorded features without depth used this far along their ray, "
                  "m (default 20; 0: not used)");
    c->add_option("--query-levels", opts->query_levels,
                  "feature pose: ORB pyramid levels of the query (default 8)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--query-features", opts->query_features,
                  "feature pose: ORB features per query frame (default 1000)")
        ->check(CLI::NonNegativeNumber);
    c->add_flag("--start-at-first", opts->start_at_first,
                "the walker starts at the route's first place (Markov prior)");
  };
  auto* fol = route->add_subcommand("follow", "Localize query frames along a route");
  add_query(fol);
  fol->add_option("--mode", opts->mode,
                  "improved | seqslam | hog-line | hog-dp | patch-dp-markov | hog-wline-markov");
  fol->callback([opts] { runFollow(*opts); });

  auto add_eval = [&](CLI::App* parent, const std::string& name) {
    auto* ev = parent->add_subcommand(name, "Precision-recall of plain vs improved SeqSLAM");
    add_query(ev);
    ev->add_option("--tolerance", opts->tolerance, "a match within this many places is correct");
    ev->add_flag("--by-index", opts->by_index,
                 "truth by frame index even when poses exist (Nordland: same image number)");
    ev->add_flag("--ablation", opts->ablation, "also run the intermediate variants");
    ev->add_option("--methods", opts->methods, "comma-separated modes instead (see follow --mode)");
    ev->callback([opts] { runEval(*opts); });
  };
  add_eval(route, "eval");
  // `wayfinder eval route` is the same command (cmd_eval.cpp registers `eval` first).
  try {
    add_eval(app.get_subcommand("eval"), "route");
  } catch (const CLI::Error&) {
  }
}
