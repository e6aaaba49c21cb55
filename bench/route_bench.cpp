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

// A textured wall 3 m ahead (x right, y down), seen by `cam` turned right by yaw_deg from
// (lateral, 0, 0); `depth` gets the z-depth, metres.
cv::Mat wallView(const wayfinder::PinholeCamera& cam, double yaw_deg, double lateral,
                 cv::Mat* depth) {
  static const cv::Mat wall = texture(2400, 1200, 11);  // 200 px per metre
  cv::Mat mx(cam.height, cam.width, CV_32F), my(cam.height, cam.width, CV_32F);
  if (depth) depth->create(cam.height, cam.width, CV_32F);
  const double a = yaw_deg * M_PI / 180.0, ca = std::cos(a), sa = std::sin(a);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const double x = (u - cam.cx) / cam.fx, y = (v - cam.cy) / cam.fy;
      const double dx = ca * x + sa, dz = -sa * x + ca;
      const double t = dz > 1e-6 ? 3.0 / dz : 1e9;
      mx.at<float>(v, u) = static_cast<float>(1200.0 + 200.0 * (lateral + t * dx));
      my.at<float>(v, u) = static_cast<float>(600.0 + 200.0 * t * y);
      if (depth) depth->at<float>(v, u) = static_cast<float>(t * dz);
    }
  }
  cv::Mat out;
  cv::remap(wall, out, mx, my, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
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

// The same with each place's ORB features (the default route record on RGB-D folders): of
// the wall the queries see (the feature pose then succeeds at the first place tried) or,
// with `matching` false, of another texture (it fails everywhere: the worst case, every
// fallback taken).
void addCameraRouteFeatures(wp::Route* r, bool matching) {
  wayfinder::PinholeCamera rec;
  rec.fx = 535.4;
  rec.fy = 539.2;
  rec.cx = r->geom.cx = 320.1;
  rec.cy = r->geom.cy = 247.6;
  r->geom.fy = rec.fy;
  cv::Mat depth;
  cv::Mat im = wallView(rec, 0.0, 0.0, &depth);
  if (!matching) im = texture(640, 480, 7);
  const wp::RouteRecordParams rp;
  const wayfinder::vision::OrbExtractor orb = wp::routeFeatureExtractor(rp);
  wp::Route one = *r;
  one.places.resize(1);
  wp::addPlaceFeatures(orb, im, depth, rp, &one);
  const int k = one.featureCount(0);
  r->feature_start = {0};
  for (size_t i = 0; i < r->size(); ++i) {
    r->feature_xyz.insert(r->feature_xyz.end(), one.feature_xyz.begin(), one.feature_xyz.end());
    r->feature_desc.insert(r->feature_desc.end(), one.feature_desc.begin(), one.feature_desc.end());
    r->feature_start.push_back(r->feature_start.back() + k);
  }
}

// views: the parallax scan's neighbour views each side (kDefaultViews: the default's);
// kPhotometric: the default with the photometric refinement.
constexpr int kDefaultViews = -1, kPhotometric = -2;
// features: the camera route's ORB features (the default on RGB-D routes) match the queries,
// match nothing, or there are none (the HOG scans only: rounds 4-7).
enum class Features { kNone, kMatching, kNotMatching };

void run(benchmark::State& state, bool improved, bool wide, bool camera = false,
         bool parallax = true, bool sampled_votes = true, int views = kDefaultViews,
         Features features = Features::kNone) {
  const int n = static_cast<int>(state.range(0));
  wp::Route route = camera ? makeCameraRoute(n) : makeRoute(n, wide);
  if (camera && features != Features::kNone)
    addCameraRouteFeatures(&route, features == Features::kMatching);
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
    cam.width = 640;
    cam.height = 480;
    loc.setQueryCamera(cam);
    if (features == Features::kNone) {
      for (int k = 0; k < 8; ++k) queries.push_back(texture(640, 480, 100 + k));
    } else {
      // The wall from beside the recorded camera, turned (the rotation scan then seeds it).
      for (int k = 0; k < 8; ++k)
        queries.push_back(wallView(cam, -12.0 + 3.0 * k, -0.3 + 0.08 * k, nullptr));
    }
  }
  for (int k = 0; k < 8 && !camera; ++k)
    queries.push_back(texture(wide ? 320 : 64, wide ? 240 : 32, 100 + k));
  size_t k = 0;
  int posed = 0;
  for (auto _ : state) {
    const wp::RouteFix f = loc.process(queries[k++ % queries.size()]);
    posed += f.feature_pose;
    benchmark::DoNotOptimize(f.place);
  }
  state.counters["places"] = n;
  // Share of the frames whose heading came from the feature pose.
  state.counters["feature_pose"] = k > 0 ? static_cast<double>(posed) / k : 0.0;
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
// The default on an RGB-D route: the feature pose (its features matching the query), the HOG
// scans' rotation seeding it.
void BM_Improved_640x480_hfov120(benchmark::State& s) {
  run(s, true, true, true, true, true, kDefaultViews, Features::kMatching);
}
// The default when the feature pose fails at every place tried (its features match nothing):
// guided matching at 5 places x 2 seeds, then the HOG scans' parallax fit and one more seeded
// try, the worst case.
void BM_ImprovedFeaturesFail_640x480_hfov120(benchmark::State& s) {
  run(s, true, true, true, true, true, kDefaultViews, Features::kNotMatching);
}
// A route without features (recorded before round 8, or `route record --features 0`): the
// HOG scans' multi-view parallax heading, the default of round 7.
void BM_ImprovedHogHeading_640x480_hfov120(benchmark::State& s) { run(s, true, true, true); }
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
BENCHMARK(BM_ImprovedFeaturesFail_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedHogHeading_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedRotationOnly_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedExactParallax_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedSingleView_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_ImprovedPhotometric_640x480_hfov120)->ROUTE_SIZES;
BENCHMARK(BM_DescribeOnly_640x480_hfov120)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlainSeqSlam_640x480_hfov120)->ROUTE_SIZES;

BENCHMARK_MAIN();
