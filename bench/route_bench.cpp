// Per-query-frame cost of route localization against routes of 250..2000 places:
// improved SeqSLAM (HOG + DP + Markov + heading scan) and plain SeqSLAM, for Nordland-size
// 64x32 images, for 320x240 query images with a half-width recorded view (17-offset scan),
// and for the rendered-route setting: a 640x480 route camera (freiburg3, half-width view,
// with depth) queried by a 120-degree 640x480 camera, resampled through both camera models,
// with and without the parallax-aware heading scan.
#include <benchmark/benchmark.h>

#include <wayfinder/place/route.h>
#include <wayfinder/place/route_localizer.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <algorithm>
#include <cmath>
#include <random>

namespace wp = wayfinder::place;

namespace {

cv::Mat texture(int w, int h, int seed) {
  cv::Mat small(std::max(2, h / 4), std::max(2, w / 4), CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(small, cv::RNG::UNIFORM, 0, 255);
  cv::Mat im;
  cv::resize(small, im, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  return im;
}

// Route of n places described from textured images; wide: 320x240 with view_fraction 0.5.
wp::Route makeRoute(int n, bool wide) {
  wp::RouteViewParams vp;
  vp.view_fraction = wide ? 0.5 : 1.0;
  vp.desc_width = 64;
  vp.thumb_width = 64;
  const int w = wide ? 320 : 64, h = wide ? 240 : 32;
  wp::Route r;
  r.geom = wp::makeRouteGeometry(w, h, 0.0, vp);
  // Descriptors of a few real images, repeated with noise (content does not change the cost).
  std::vector<std::vector<float>> hogs, thumbs;
  for (int k = 0; k < 16; ++k) {
    const cv::Mat im = texture(w, h, k);
    hogs.push_back(wp::routeHogAt(im, r.geom, 0.5 * w));
    thumbs.push_back(wp::routeThumbAt(im, r.geom, 0.5 * w));
  }
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  for (int i = 0; i < n; ++i) {
    r.places.push_back(wp::RoutePlace{});
    r.places.back().source_index = i;
    for (float v : hogs[i % 16]) r.hog.push_back(v + noise(rng));
    for (float v : thumbs[i % 16]) r.thumbs.push_back(v + noise(rng));
  }
  return r;
}

// Route of n places recorded by a 640x480 freiburg3 camera with a half-width view.
wp::Route makeCameraRoute(int n) {
  wp::RouteViewParams vp;
  vp.view_fraction = 0.5;
  wp::Route r;
  r.geom = wp::makeRouteGeometry(640, 480, 535.4, vp);
  std::mt19937 rng(2);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  const std::vector<float> h = wp::routeHogAt(texture(640, 480, 7), r.geom, 320.0);
  const std::vector<float> t = wp::routeThumbAt(texture(640, 480, 7), r.geom, 320.0);
  // An RGB-D route: a depth grid per place (walls 1-10 m away), for the parallax-aware scan.
  r.geom.depth_width = r.geom.desc_width / 2;
  r.geom.depth_height = r.geom.desc_height / 2;
  std::uniform_real_distribution<float> inv_depth(0.1f, 1.0f);
  for (int i = 0; i < n; ++i) {
    r.places.push_back(wp::RoutePlace{});
    for (float v : h) r.hog.push_back(v + noise(rng));
    for (float v : t) r.thumbs.push_back(v + noise(rng));
    for (int k = 0; k < r.geom.depth_dim(); ++k) r.inv_depth.push_back(inv_depth(rng));
  }
  return r;
}

// views: the parallax scan's neighbour views each side (kDefaultViews: the default's);
// kPhotometric: the default with the photometric refinement.
constexpr int kDefaultViews = -1, kPhotometric = -2;

void run(benchmark::State& state, bool improved, bool wide, bool camera = false,
         bool parallax = true, bool sampled_votes = true, int views = kDefaultViews) {
  const int n = static_cast<int>(state.range(0));
  wp::Route route = camera ? makeCameraRoute(n) : makeRoute(n, wide);
  if (camera) {
    // Recorded camera poses (a straight route, a place per metre) for the multi-view fit.
    for (int i = 0; i < n; ++i) {
      route.places[i].p_world = Eigen::Vector3d(0.0, 0.0, static_cast<double>(i));
      route.places[i].q_world_cam = Eigen::Quaterniond::Identity();
    }
  }
  wp::RouteLocalizerParams params =
      improved ? wp::RouteLocalizerParams{} : wp::RouteLocalizerParams::plainSeqSlam();
  params.parallax_heading = parallax;
  params.parallax.sampled_votes = sampled_votes;
  if (views >= 0) params.parallax_views = views;
  params.photometric.enabled = views == kPhotometric;
  wp::RouteLocalizer loc(route, params);
  std::vector<cv::Mat> queries;
  if (camera) {
    wayfinder::PinholeCamera cam;
    cam.fx = cam.fy = 320.0 / std::tan(60.0 * M_PI / 180.0);
    cam.cx = 320.0;
    cam.cy = 240.0;
    loc.setQueryCamera(cam);
    for (int k = 0; k < 8; ++k) queries.push_back(texture(640, 480, 100 + k));
  }
  for (int k = 0; k < 8 && !camera; ++k)
    queries.push_back(texture(wide ? 320 : 64, wide ? 240 : 32, 100 + k));
  size_t k = 0;
  for (auto _ : state) {
    const wp::RouteFix f = loc.process(queries[k++ % queries.size()]);
    benchmark::DoNotOptimize(f.place);
  }
  state.counters["places"] = n;
}

// The fixed part of a wide-camera query: resampled views and their HOG at 17 offsets.
void BM_DescribeOnly_640x480_hfov120(benchmark::State& state) {
  const wp::Route route = makeCameraRoute(10);
  wp::RouteLocalizer loc(route, wp::RouteLocalizerParams{});
  wayfinder::PinholeCamera cam;
  cam.fx = cam.fy = 320.0 / std::tan(60.0 * M_PI / 180.0);
  cam.cx = 320.0;
  cam.cy = 240.0;
  loc.setQueryCamera(cam);
  const cv::Mat q = texture(640, 480, 100);
  loc.process(q);
  for (auto _ : state) benchmark::DoNotOptimize(loc.describe(q));
}

void BM_Improved_64x32(benchmark::State& s) { run(s, true, false); }
void BM_PlainSeqSlam_64x32(benchmark::State& s) { run(s, false, false); }
void BM_Improved_320x240_scan(benchmark::State& s) { run(s, true, true); }
void BM_PlainSeqSlam_320x240(benchmark::State& s) { run(s, false, true); }
void BM_Improved_640x480_hfov120(benchmark::State& s) { run(s, true, true, true); }
void BM_PlainSeqSlam_640x480_hfov120(benchmark::State& s) { run(s, false, true, true); }
// The same without the parallax-aware heading refinement (rotation-only scan).
void BM_ImprovedRotationOnly_640x480_hfov120(benchmark::State& s) {
  run(s, true, true, true, false);
}

// The parallax scan fitting the matched place's view only (the default up to round 6; the
// default now also fits its two neighbours' views).
void BM_ImprovedSingleView_640x480_hfov120(benchmark::State& s) {
  run(s, true, true, true, true, true, 0);
}
// With the photometric refinement of the parallax heading (off by default).
void BM_ImprovedPhotometric_640x480_hfov120(benchmark::State& s) {
  run(s, true, true, true, true, true, kPhotometric);
}

// The parallax scan with each candidate view resampled and differentiated (no sampled votes).
void BM_ImprovedExactParallax_640x480_hfov120(benchmark::State& s) {
  run(s, true, true, true, true, false);
}

}  // namespace

#define ROUTE_SIZES Arg(250)->Arg(500)->Arg(1000)->Arg(2000)->Unit(benchmark::kMillisecond)
BENCHMARK(BM_Improved_64x32)->ROUTE_SIZES;
BENCHMARK(BM_PlainSeqSlam_64x32)->ROUTE_SIZES;
BENCHMARK(BM_Improved_320x240_scan)->ROUTE_SIZES;
BENCHMARK(BM_PlainSeqSlam_320x240)->ROUTE_SIZES;
BENCHMARK(BM_Improved_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedRotationOnly_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedExactParallax_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedSingleView_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedPhotometric_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_DescribeOnly_640x480_hfov120)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlainSeqSlam_640x480_hfov120)->ROUTE_SIZES;

BENCHMARK_MAIN();
