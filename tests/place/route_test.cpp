#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/place/route.h>
#include <wayfinder/place/route_eval.h>
#include <wayfinder/place/route_localizer.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <tuple>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "wf_test_data.h"
#include "wf_paths.h"

namespace fs = std::filesystem;
using namespace wayfinder::place;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::path(WAYFINDER_BINARY_DIR) / "test_tmp" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A textured "scene" image: smoothed random blobs, different for each seed.
cv::Mat scene(int w, int h, int seed) {
  cv::Mat noise(h / 4, w / 4, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
  cv::Mat im;
  cv::resize(noise, im, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  return im;
}

Route smallRoute() {
  RouteViewParams vp;
  vp.desc_width = 32;
  vp.thumb_width = 16;
  Route r;
  r.geom = makeRouteGeometry(64, 32, 0.0, vp);
  r.source = "synthetic";
  for (int i = 0; i < 5; ++i) {
    const cv::Mat im = scene(64, 32, i);
    const auto h = routeHogAt(im, r.geom, 32.0);
    const auto t = routeThumbAt(im, r.geom, 32.0);
    RoutePlace p;
    p.t_ns = 1000 * i;
    p.source_index = i;
    p.distance_m = 1.5 * i;
    if (i % 2 == 0) p.p_world = Eigen::Vector3d(i, 2.0 * i, -1.0);
    if (i == 4)
      p.q_world_cam = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
    r.places.push_back(p);
    r.hog.insert(r.hog.end(), h.begin(), h.end());
    r.thumbs.insert(r.thumbs.end(), t.begin(), t.end());
  }
  return r;
}

}  // namespace

TEST(RouteFile, RoundTrip) {
  const Route r = smallRoute();
  EXPECT_EQ(r.geom.hog_dim, 4 * 2 * 9);
  EXPECT_EQ(r.geom.thumb_dim(), 16 * 8);
  const fs::path path = tempDir("route_file") / "r.wfroute";
  writeRoute(path.string(), r);
  const Route b = readRoute(path.string());
  ASSERT_EQ(b.size(), r.size());
  EXPECT_EQ(b.source, "synthetic");
  EXPECT_EQ(b.geom.view_width, r.geom.view_width);
  EXPECT_DOUBLE_EQ(b.geom.fx, r.geom.fx);
  EXPECT_EQ(b.hog, r.hog);
  EXPECT_EQ(b.thumbs, r.thumbs);
  for (size_t i = 0; i < r.size(); ++i) {
    EXPECT_EQ(b.places[i].t_ns, r.places[i].t_ns);
    EXPECT_EQ(b.places[i].source_index, r.places[i].source_index);
    EXPECT_DOUBLE_EQ(b.places[i].distance_m, r.places[i].distance_m);
    EXPECT_EQ(b.places[i].p_world.has_value(), r.places[i].p_world.has_value());
    if (r.places[i].p_world) {
      EXPECT_EQ(*b.places[i].p_world, *r.places[i].p_world);
    }
  }
  ASSERT_TRUE(b.places[4].q_world_cam.has_value());
  EXPECT_NEAR(b.places[4].q_world_cam->angularDistance(*r.places[4].q_world_cam), 0.0, 1e-12);
}

TEST(RouteFile, BadFilesGiveInputErrors) {
  const Route r = smallRoute();
  const fs::path dir = tempDir("route_bad");
  const fs::path good = dir / "good.wfroute";
  writeRoute(good.string(), r);
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto write = [&](const std::string& name, const std::string& content) {
    std::ofstream o(dir / name, std::ios::binary);
    o << content;
    return (dir / name).string();
  };
  auto message = [](const std::string& p) {
    try {
      readRoute(p);
    } catch (const wayfinder::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_NE(message(write("empty.wfroute", "")).find("not a wayfinder route"), std::string::npos);
  EXPECT_NE(message(write("text.wfroute", "hello world, not a route")).find("not a wayfinder"),
            std::string::npos);
  std::string v9 = bytes;
  v9[8] = 9;
  EXPECT_NE(message(write("v9.wfroute", v9)).find("version 9"), std::string::npos);
  EXPECT_NE(message(write("half.wfroute", bytes.substr(0, bytes.size() / 2))).find("truncated"),
            std::string::npos);
  EXPECT_NE(message(write("cut.wfroute", bytes.substr(0, bytes.size() - 2))).find("truncated"),
            std::string::npos);
  EXPECT_NE(message(write("long.wfroute", bytes + "x")).find("corrupt"), std::string::npos);
  EXPECT_THROW(readRoute((dir / "missing.wfroute").string()), wayfinder::IoError);
}

TEST(RouteRecord, EveryNthAndByDistance) {
  const fs::path dir = tempDir("route_record");
  for (int i = 0; i < 9; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "img%03d.png", i);
    cv::imwrite((dir / name).string(), scene(64, 32, 100 + i));
  }
  const auto seq = wayfinder::io::ImageFolder::open(dir.string());
  RouteRecordParams p;
  p.every_nth = 3;
  const Route r = recordRoute(seq, p);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r.places[1].source_index, 3);
  EXPECT_EQ(r.hog.size(), 3u * r.geom.hog_dim);
  // No poses and every_nth = 0: every frame.
  p.every_nth = 0;
  EXPECT_EQ(recordRoute(seq, p).size(), 9u);
}

TEST(RouteRecord, TumClipByGroundTruthDistance) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  const auto seq = wayfinder::io::ImageFolder::open(data_path);
  // The clip barely moves: with 1 m spacing only the first frame is kept; with 1 cm more.
  RouteRecordParams p;
  p.spacing_m = 1.0;
  EXPECT_EQ(recordRoute(seq, p).size(), 1u);
  p.spacing_m = 0.01;
  const Route fine = recordRoute(seq, p);
  EXPECT_GT(fine.size(), 2u);
  EXPECT_LT(fine.size(), seq.size());
  ASSERT_TRUE(fine.places.back().p_world.has_value());
  EXPECT_GT(fine.places.back().distance_m, 0.01 * (fine.size() - 1) - 1e-9);
  EXPECT_NEAR(fine.geom.fx, 535.4, 1e-9);
  // An RGB-D folder: each view's inverse depth (a seated desk scene: 0.5-5 m mostly).
  ASSERT_TRUE(fine.hasDepth());
  ASSERT_EQ(fine.inv_depth.size(), fine.size() * fine.geom.depth_dim());
  int in_range = 0;
  for (float v : fine.inv_depth) in_range += v > 0.2f && v < 2.0f;
  EXPECT_GT(in_range, static_cast<int>(fine.inv_depth.size()) / 2);
  p.with_depth = false;
  EXPECT_FALSE(recordRoute(seq, p).hasDepth());
}

namespace {

// Recorded views are narrower crops of wide images at a known yaw; the query is the wide
// image, so the scan must report that yaw. With distinct places the online pipeline must
// also match each frame to its own place.
void expectHeading(const std::vector<cv::Mat>& wide, double fx, double yaw_deg, double tol,
                   bool distinct_places) {
  const int w = wide[0].cols, h = wide[0].rows, vw = w / 2;
  RouteViewParams vp;
  vp.desc_width = 64;
  Route r;
  r.geom = makeRouteGeometry(vw, h, fx, vp);
  const double centre = 0.5 * w + fx * std::tan(yaw_deg * M_PI / 180.0);
  for (size_t i = 0; i < wide.size(); ++i) {
    const cv::Mat crop =
        wide[i](cv::Rect(static_cast<int>(std::lround(centre - 0.5 * vw)), 0, vw, h));
    const auto d = routeHogAt(crop, r.geom, 0.5 * vw);
    const auto t = routeThumbAt(crop, r.geom, 0.5 * vw);
    r.places.push_back(RoutePlace{});
    r.places.back().source_index = static_cast<int>(i);
    r.hog.insert(r.hog.end(), d.begin(), d.end());
    r.thumbs.insert(r.thumbs.end(), t.begin(), t.end());
  }
  RouteLocalizer loc(r, RouteLocalizerParams{});
  int good = 0;
  for (size_t i = 0; i < wide.size(); ++i) {
    bool valid = false;
    const double head = loc.headingTo(loc.describe(wide[i]), static_cast<int>(i), &valid);
    ASSERT_TRUE(valid);
    good += std::abs(head - yaw_deg) <= tol;
  }
  EXPECT_EQ(good, static_cast<int>(wide.size())) << "yaw " << yaw_deg;
  if (!distinct_places) return;
  // The whole pipeline on the same frames: matched place and heading.
  RouteLocalizerParams lp;
  lp.seq.ds = 3;
  lp.match_offset_stride = 1;
  RouteLocalizer online(r, lp);
  int matched = 0, heading_ok = 0;
  for (size_t i = 0; i < wide.size(); ++i) {
    const RouteFix f = online.process(wide[i], static_cast<int>(i));
    matched += f.place == static_cast<int>(i);
    heading_ok += f.place == static_cast<int>(i) && std::abs(f.heading_deg - yaw_deg) <= tol;
  }
  EXPECT_GE(matched, static_cast<int>(wide.size()) - 1) << "yaw " << yaw_deg;
  EXPECT_EQ(heading_ok, matched) << "yaw " << yaw_deg;
}

}  // namespace

TEST(RouteHeading, ScanFindsKnownCropOffsetSynthetic) {
  std::vector<cv::Mat> wide;
  for (int i = 0; i < 4; ++i) wide.push_back(scene(640, 240, 200 + i));
  for (double yaw : {-15.0, -5.0, 0.0, 10.0, 20.0}) expectHeading(wide, 400.0, yaw, 1.0, true);
}

TEST(RouteHeading, ScanFindsKnownCropOffsetOnTumImages) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  const auto seq = wayfinder::io::ImageFolder::open(data_path);
  std::vector<cv::Mat> wide;
  for (size_t i = 0; i < seq.size(); i += 30) wide.push_back(seq.load(i));
  for (double yaw : {-15.0, -10.0, 0.0, 5.0, 15.0}) expectHeading(wide, 535.4, yaw, 2.5, false);
}

TEST(RouteEval, PrecisionRecallCurve) {
  const std::vector<double> conf = {0.9, 0.8, 0.8, 0.5, 0.3};
  const std::vector<uint8_t> ok = {1, 1, 1, 0, 1};
  const PrCurve c = precisionRecall(conf, ok);
  ASSERT_EQ(c.threshold.size(), 4u);  // 0.8 appears twice: one threshold
  EXPECT_DOUBLE_EQ(c.precision[1], 1.0);
  EXPECT_DOUBLE_EQ(c.recall[1], 3.0 / 5.0);
  EXPECT_DOUBLE_EQ(c.recall_at_100, 3.0 / 5.0);
  EXPECT_DOUBLE_EQ(c.precision[2], 3.0 / 4.0);
  EXPECT_DOUBLE_EQ(c.recall.back(), 4.0 / 5.0);
  EXPECT_NEAR(c.auc, 1.0 * 0.6 + 0.8 * 0.2, 1e-12);
  // A wrong most-confident fix: no recall at 100% precision.
  EXPECT_DOUBLE_EQ(precisionRecall({0.9, 0.5}, {0, 1}).recall_at_100, 0.0);
}

namespace {

// A pinhole view of a textured cylinder around the camera (radius 1, every direction
// visible), turned by yaw_deg to the right: rotations are then exact, as for a walker
// turning on the spot.
cv::Mat cylinderView(const cv::Mat& pano, const wayfinder::PinholeCamera& cam, double yaw_deg) {
  cv::Mat mx(cam.height, cam.width, CV_32F), my(cam.height, cam.width, CV_32F);
  const double a = yaw_deg * M_PI / 180.0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const double x = (u - cam.cx) / cam.fx, y = (v - cam.cy) / cam.fy;
      const double wx = std::cos(a) * x + std::sin(a), wz = -std::sin(a) * x + std::cos(a);
      const double phi = std::atan2(wx, wz), r = std::hypot(wx, wz);
      mx.at<float>(v, u) = static_cast<float>((phi / (2 * M_PI) + 0.5) * pano.cols);
      my.at<float>(v, u) = static_cast<float>((0.5 + 0.25 * y / r) * pano.rows);
    }
  }
  cv::Mat out;
  cv::remap(pano, out, mx, my, cv::INTER_LINEAR, cv::BORDER_WRAP);
  return out;
}

// A route recording the central half of `rec`'s images.
RouteGeometry halfViewGeometry(const wayfinder::PinholeCamera& rec) {
  RouteViewParams vp;
  vp.view_fraction = 0.5;
  RouteGeometry g = makeRouteGeometry(rec.width, rec.height, rec.fx, vp);
  g.cx = rec.cx;
  g.cy = rec.cy;
  return g;
}

wayfinder::PinholeCamera cameraWithHfov(double hfov_deg) {
  wayfinder::PinholeCamera c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 320.0 / std::tan(0.5 * hfov_deg * M_PI / 180.0);
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

}  // namespace

// The route camera is a 62-degree pinhole (half of it recorded); the query camera a
// 120-degree one turned away from the recorded view. Resampling through both camera models
// must find the turn to within 2 degrees over the whole +-40-degree scan, and the online
// pipeline must match each frame to its place.
TEST(RouteHeading, WideQueryCameraFindsTurnAcrossScanRange) {
  const wayfinder::PinholeCamera rec = cameraWithHfov(61.7), wide = cameraWithHfov(120.0);
  std::vector<cv::Mat> panos;
  for (int i = 0; i < 5; ++i) panos.push_back(scene(2048, 512, 300 + i));
  Route r;
  r.geom = halfViewGeometry(rec);
  for (size_t i = 0; i < panos.size(); ++i) {
    const cv::Mat im = cylinderView(panos[i], rec, 0.0);
    const auto d = routeHogAt(im, r.geom, 0.5 * im.cols);
    const auto t = routeThumbAt(im, r.geom, 0.5 * im.cols);
    r.places.push_back(RoutePlace{});
    r.hog.insert(r.hog.end(), d.begin(), d.end());
    r.thumbs.insert(r.thumbs.end(), t.begin(), t.end());
  }
  for (double turn : {-37.0, -20.0, -7.5, 0.0, 12.0, 25.0, 38.0}) {
    RouteLocalizerParams lp;
    lp.seq.ds = 2;
    lp.match_offset_stride = 1;  // this fine random texture decorrelates within 5 degrees
    RouteLocalizer loc(r, lp);
    loc.setQueryCamera(wide);
    int matched = 0, heading_ok = 0;
    for (size_t i = 0; i < panos.size(); ++i) {
      // The camera looks `turn` to the left of the recorded view: turn right by `turn`.
      const RouteFix f = loc.process(cylinderView(panos[i], wide, -turn), static_cast<int>(i));
      ASSERT_TRUE(f.heading_valid);
      EXPECT_GE(f.heading_range_deg, 40.0);
      matched += f.place == static_cast<int>(i);
      heading_ok += std::abs(f.heading_deg - turn) <= 2.0;
    }
    EXPECT_EQ(matched, static_cast<int>(panos.size())) << "turn " << turn;
    EXPECT_EQ(heading_ok, static_cast<int>(panos.size())) << "turn " << turn;
  }
  // Fitting the heading to the neighbours' views as well keeps each frame's own view (the
  // others are other scenes and fit worse) and its heading.
  {
    RouteLocalizerParams lp;
    lp.seq.ds = 2;
    lp.match_offset_stride = 1;
    lp.heading_fit_neighbours = 1;
    RouteLocalizer loc(r, lp);
    loc.setQueryCamera(wide);
    for (size_t i = 0; i < panos.size(); ++i) {
      const RouteFix f = loc.process(cylinderView(panos[i], wide, -12.0), static_cast<int>(i));
      EXPECT_EQ(f.heading_place, static_cast<int>(i));
      EXPECT_NEAR(f.heading_deg, 12.0, 2.0);
    }
  }
  // A query camera too narrow for the recorded view is an input error.
  RouteLocalizer narrow(r, RouteLocalizerParams{});
  narrow.setQueryCamera(cameraWithHfov(20.0));
  EXPECT_THROW(narrow.process(cylinderView(panos[0], cameraWithHfov(20.0), 0.0)),
               wayfinder::InputError);
}

namespace {

// A corridor 2.4 m wide and 2.6 m high ending in a wall 15 m ahead, each surface with its own
// smooth texture (25 px per metre), rendered by ray casting from a camera at `pos` (x right,
// y down, z along the corridor) turned right by yaw_deg; `depth` gets the z-depth, metres.
struct Corridor {
  std::vector<cv::Mat> tex;  // end wall, left, right, floor, ceiling
  explicit Corridor(int seed) {
    for (int k = 0; k < 5; ++k) tex.push_back(scene(1024, 256, seed * 10 + k));
  }
  cv::Mat render(const wayfinder::PinholeCamera& cam, double yaw_deg, const Eigen::Vector3d& pos,
                 cv::Mat* depth) const {
    cv::Mat out(cam.height, cam.width, CV_8UC3);
    if (depth) depth->create(cam.height, cam.width, CV_32F);
    const double a = yaw_deg * M_PI / 180.0, ca = std::cos(a), sa = std::sin(a);
    for (int v = 0; v < cam.height; ++v) {
      for (int u = 0; u < cam.width; ++u) {
        const double x = (u - cam.cx) / cam.fx, y = (v - cam.cy) / cam.fy;
        const Eigen::Vector3d d(ca * x + sa, y, -sa * x + ca);  // z-depth = t
        double best = 1e9;
        int surf = -1;
        auto hit = [&](int k, double t) {
          if (t > 1e-6 && t < best) best = t, surf = k;
        };
        if (d.z() > 0) hit(0, (15.0 - pos.z()) / d.z());
        if (d.x() < 0) hit(1, (-1.2 - pos.x()) / d.x());
        if (d.x() > 0) hit(2, (1.2 - pos.x()) / d.x());
        if (d.y() > 0) hit(3, (1.3 - pos.y()) / d.y());
        if (d.y() < 0) hit(4, (-1.3 - pos.y()) / d.y());
        const Eigen::Vector3d p = pos + best * d;
        double s = 0, t = 0;
        if (surf == 0) s = p.x(), t = p.y();
        if (surf == 1 || surf == 2) s = p.z(), t = p.y();
        if (surf >= 3) s = p.z(), t = p.x();
        const cv::Mat& tx = tex[surf];
        const int tu =
            ((static_cast<int>(std::floor(s * 25.0 + 512)) % tx.cols) + tx.cols) % tx.cols;
        const int tv =
            ((static_cast<int>(std::floor(t * 25.0 + 128)) % tx.rows) + tx.rows) % tx.rows;
        out.at<cv::Vec3b>(v, u) = tx.at<cv::Vec3b>(tv, tu);
        if (depth) depth->at<float>(v, u) = static_cast<float>(best);
      }
    }
    return out;
  }
};

}  // namespace

// A query 0.4 m beside the recorded camera sees the near corridor walls shifted by up to ~15
// degrees, the end wall by ~1.5: a rotation-only scan is pulled off the turn, the parallax-
// aware scan (the place's depth, yaw with lateral offset) finds it.
TEST(RouteHeading, ParallaxScanUndoesLateralOffset) {
  const wayfinder::PinholeCamera rec = cameraWithHfov(61.7), wide = cameraWithHfov(120.0);
  Route r;
  r.geom = halfViewGeometry(rec);
  r.geom.depth_width = r.geom.desc_width / 2;
  r.geom.depth_height = r.geom.desc_height / 2;
  const Corridor corridor(7);
  cv::Mat depth;
  const cv::Mat im = corridor.render(rec, 0.0, Eigen::Vector3d::Zero(), &depth);
  const auto h = routeHogAt(im, r.geom, 0.5 * im.cols);
  const auto t = routeThumbAt(im, r.geom, 0.5 * im.cols);
  const auto z = routeInvDepthAt(depth, r.geom);
  ASSERT_EQ(z.size(), static_cast<size_t>(r.geom.depth_dim()));
  r.places.push_back(RoutePlace{});
  r.hog = h;
  r.thumbs = t;
  r.inv_depth = z;
  ASSERT_TRUE(r.hasDepth());
  // A round trip keeps the depth grid.
  const fs::path path = tempDir("route_depth") / "r.wfroute";
  writeRoute(path.string(), r);
  const Route b = readRoute(path.string());
  EXPECT_EQ(b.inv_depth, r.inv_depth);
  EXPECT_EQ(b.geom.depth_width, r.geom.depth_width);
  double rot_worst = 0.0;
  for (const auto& [lateral, turn] : std::vector<std::pair<double, double>>{
           {0.4, 0.0}, {-0.4, 10.0}, {0.4, -15.0}, {0.25, 20.0}, {0.0, 8.0}}) {
    RouteLocalizerParams lp;
    lp.seq.ds = 1;
    RouteLocalizer loc(b, lp);
    loc.setQueryCamera(wide);
    // The camera looks `turn` to the left of the recorded view: turn right by `turn`.
    const cv::Mat q = corridor.render(wide, -turn, Eigen::Vector3d(lateral, 0.0, 0.0), nullptr);
    const RouteFix f = loc.process(q);
    ASSERT_TRUE(f.heading_valid);
    EXPECT_TRUE(f.parallax);
    EXPECT_NEAR(f.heading_deg, turn, 2.0) << "lateral " << lateral << " turn " << turn;
    EXPECT_NEAR(f.lateral_m, lateral, 0.2) << "lateral " << lateral << " turn " << turn;
    rot_worst = std::max(rot_worst, std::abs(f.rotation_heading_deg - turn));
    // Candidates from each view's own gradients (resampled images; the sampled votes of the
    // query levels are the default) find the turn as well.
    lp.parallax.sampled_votes = false;
    RouteLocalizer exact(b, lp);
    exact.setQueryCamera(wide);
    const RouteFix e = exact.process(q);
    EXPECT_NEAR(e.heading_deg, turn, 2.0) << "exact, lateral " << lateral << " turn " << turn;
  }
  EXPECT_GT(rot_worst, 4.0);  // the rotation-only scan is fooled (why the depth is stored)
}

// The photometric refinement (the place's grey thumbnail through its depth, sub-degree
// steps): with the walker's offset known it finds turns between the HOG scans' grid steps to
// within half a degree, from a start 3 degrees off; in the localizer it refines the parallax
// scan's heading when switched on (off by default: on the rendered runs the offsets, not the
// cost's resolution, limit the heading).
TEST(RouteHeading, PhotometricRefinementFindsTheTurnWhenTheOffsetIsKnown) {
  const wayfinder::PinholeCamera rec = cameraWithHfov(61.7), wide = cameraWithHfov(120.0);
  Route r;
  r.geom = halfViewGeometry(rec);
  r.geom.depth_width = r.geom.desc_width / 2;
  r.geom.depth_height = r.geom.desc_height / 2;
  const Corridor corridor(11);
  cv::Mat depth;
  const cv::Mat im = corridor.render(rec, 0.0, Eigen::Vector3d::Zero(), &depth);
  r.places.push_back(RoutePlace{});
  r.hog = routeHogAt(im, r.geom, 0.5 * im.cols);
  r.thumbs = routeThumbAt(im, r.geom, 0.5 * im.cols);
  r.inv_depth = routeInvDepthAt(depth, r.geom);
  const ViewWarp w = makeViewWarp(r.geom, wide, wide.width, wide.height, {0.0}, false);
  for (const auto& [lateral, turn] : std::vector<std::pair<double, double>>{
           {0.3, 3.7}, {-0.2, -11.3}, {0.1, 16.8}, {0.35, -6.2}, {-0.3, 8.9}}) {
    const cv::Mat q = corridor.render(wide, -turn, Eigen::Vector3d(lateral, 0.0, 0.0), nullptr);
    QueryLevels levels(q, w);
    PhotometricRefineParams pp;
    pp.enabled = true;
    pp.lateral_m.clear();
    const PhotometricHeading ph = photometricHeading(
        levels, r.geom, w, r.thumbs.data(), r.inv_depth.data(), turn + 3.0, lateral, 0.0, pp);
    ASSERT_TRUE(ph.valid);
    EXPECT_NEAR(ph.yaw_deg, turn, 0.5) << "lateral " << lateral << " turn " << turn;
    EXPECT_GT(ph.candidates, 8);
    // In the localizer: the refinement starts from the parallax scan's estimate.
    RouteLocalizerParams lp;
    lp.seq.ds = 1;
    lp.photometric.enabled = true;
    RouteLocalizer loc(r, lp);
    loc.setQueryCamera(wide);
    const RouteFix f = loc.process(q);
    ASSERT_TRUE(f.parallax);
    ASSERT_TRUE(f.photometric);
    EXPECT_NEAR(f.heading_deg, turn, 2.0) << "lateral " << lateral << " turn " << turn;
    EXPECT_NEAR(f.heading_deg, f.parallax_heading_deg, lp.photometric.yaw_half_range_deg + 1.0);
    // Off (the default), the parallax scan's heading is reported.
    RouteLocalizer off(r, RouteLocalizerParams{});
    off.setQueryCamera(wide);
    const RouteFix g = off.process(q);
    EXPECT_FALSE(g.photometric);
    EXPECT_DOUBLE_EQ(g.heading_deg, f.parallax_heading_deg);
  }
  // Bad parameters are input errors.
  RouteLocalizerParams bad;
  bad.photometric.yaw_step_deg = 0.0;
  EXPECT_FALSE(bad.validate().empty());
  bad = RouteLocalizerParams{};
  bad.photometric.lateral_m = {3.0};
  EXPECT_THROW(RouteLocalizer(r, bad), wayfinder::InputError);
}

namespace {

// Three places recorded a metre apart along `corridor` (poses known, looking along it); with
// `orb`, each place also keeps its ORB features with depth, as `route record` does.
Route threePlaceCorridorRoute(const wayfinder::PinholeCamera& rec, const Corridor& corridor,
                              const wayfinder::vision::OrbExtractor* orb = nullptr,
                              const RouteRecordParams& rp = {}) {
  Route r;
  r.geom = halfViewGeometry(rec);
  r.geom.depth_width = r.geom.desc_width / 2;
  r.geom.depth_height = r.geom.desc_height / 2;
  for (int i = 0; i < 3; ++i) {
    cv::Mat depth;
    const Eigen::Vector3d at(0.0, 0.0, static_cast<double>(i));
    const cv::Mat im = corridor.render(rec, 0.0, at, &depth);
    RoutePlace p;
    p.p_world = at;
    p.q_world_cam = Eigen::Quaterniond::Identity();
    p.distance_m = i;
    r.places.push_back(p);
    const auto h = routeHogAt(im, r.geom, 0.5 * im.cols);
    const auto t = routeThumbAt(im, r.geom, 0.5 * im.cols);
    const auto z = routeInvDepthAt(depth, r.geom);
    r.hog.insert(r.hog.end(), h.begin(), h.end());
    r.thumbs.insert(r.thumbs.end(), t.begin(), t.end());
    r.inv_depth.insert(r.inv_depth.end(), z.begin(), z.end());
    if (orb) addPlaceFeatures(*orb, im, depth, rp, &r);
  }
  return r;
}

}  // namespace

// Three places recorded a metre apart along the corridor (poses known): one pose fitted to
// all three views (each seen from its own camera) finds the walker's turn and offset, beside
// and between the places; the neighbours' views are turned into the heading place's frame.
TEST(RouteHeading, MultiViewParallaxFitsOnePoseToNeighbouringViews) {
  const wayfinder::PinholeCamera rec = cameraWithHfov(61.7), wide = cameraWithHfov(120.0);
  const Corridor corridor(5);
  const Route r = threePlaceCorridorRoute(rec, corridor);
  RouteLocalizerParams lp;
  lp.parallax_views = 1;
  RouteLocalizer loc(r, lp);
  loc.setQueryCamera(wide);
  for (const auto& [lateral, forward, turn] : std::vector<std::tuple<double, double, double>>{
           {0.3, 0.0, 6.0}, {-0.35, 0.3, -12.0}, {0.2, -0.3, 15.0}}) {
    const cv::Mat q =
        corridor.render(wide, -turn, Eigen::Vector3d(lateral, 0.0, 1.0 + forward), nullptr);
    const RouteFix f = loc.headingAt(q, 1);
    ASSERT_TRUE(f.parallax);
    EXPECT_NEAR(f.heading_deg, turn, 2.0) << "lateral " << lateral << " turn " << turn;
    EXPECT_NEAR(f.lateral_m, lateral, 0.2) << "lateral " << lateral << " turn " << turn;
  }
  // The neighbours' poses enter the fit: with place 2's pose moved 2 m sideways (a wrong
  // record) its view no longer agrees, and the fitted lateral offset is pulled off.
  Route wrong = r;
  wrong.places[2].p_world = Eigen::Vector3d(2.0, 0.0, 2.0);
  wrong.places[0].p_world = Eigen::Vector3d(2.0, 0.0, 0.0);
  RouteLocalizer off(wrong, lp);
  off.setQueryCamera(wide);
  const cv::Mat q = corridor.render(wide, -6.0, Eigen::Vector3d(0.3, 0.0, 1.0), nullptr);
  const RouteFix f = off.headingAt(q, 1);
  const RouteFix g = loc.headingAt(q, 1);
  EXPECT_GT(std::abs(f.heading_deg - 6.0) + std::abs(f.lateral_m - 0.3),
            std::abs(g.heading_deg - 6.0) + std::abs(g.lateral_m - 0.3));
  // Forward offsets: the views' mean cost is also tried half a metre ahead and behind the
  // grid (parallax.multi_forward_m, the default) around the first view's 3 cheapest grid rows
  // (multi_top): a walker half-way to the next place is found there, with the turn; with
  // the grid's forward offset only (round 6) the fit cannot move ahead.
  const cv::Mat ahead = corridor.render(wide, -8.0, Eigen::Vector3d(-0.2, 0.0, 1.5), nullptr);
  const RouteFix h = loc.headingAt(ahead, 1);
  ASSERT_TRUE(h.parallax);
  EXPECT_NEAR(h.forward_m, 0.5, 1e-9);
  EXPECT_NEAR(h.heading_deg, 8.0, 2.0);
  RouteLocalizerParams grid_only = lp;
  grid_only.parallax.multi_forward_m.clear();
  grid_only.parallax.multi_top = 0;
  RouteLocalizer round6(r, grid_only);
  round6.setQueryCamera(wide);
  EXPECT_NEAR(round6.headingAt(ahead, 1).forward_m, 0.0, 1e-9);
  RouteLocalizerParams bad;
  bad.parallax_views = -1;
  EXPECT_FALSE(bad.validate().empty());
  bad = RouteLocalizerParams{};
  bad.parallax.multi_top = -1;
  EXPECT_FALSE(bad.validate().empty());
  bad = RouteLocalizerParams{};
  bad.parallax.multi_forward_m = {6.0};
  EXPECT_FALSE(bad.validate().empty());
}

// Three places recorded a metre apart along the corridor with their ORB features (3D from
// the rendered depth, file version 4): the feature pose (guided matching around the rotation
// scan's pose, robust Gauss-Newton) finds the walker's turn to within a degree and the offset
// to a decimetre, also half a metre ahead of the place and 25 degrees off, where the HOG
// scans' grid cannot follow; with the feature pose off, the HOG scans give the heading.
TEST(RouteHeading, FeaturePoseFindsTurnAndOffsetFromRecordedFeatures) {
  const wayfinder::PinholeCamera rec = cameraWithHfov(61.7), wide = cameraWithHfov(120.0);
  const RouteRecordParams rp;
  const wayfinder::vision::OrbExtractor orb = routeFeatureExtractor(rp);
  const Corridor corridor(5);
  Route r = threePlaceCorridorRoute(rec, corridor, &orb, rp);
  ASSERT_TRUE(r.hasFeatures());
  EXPECT_GT(r.featureCount(1), 100);
  // The features survive a round trip; a file cut inside them is an input error.
  const fs::path path = tempDir("route_features") / "r.wfroute";
  writeRoute(path.string(), r);
  const Route b = readRoute(path.string());
  EXPECT_EQ(b.feature_start, r.feature_start);
  EXPECT_EQ(b.feature_xyz, r.feature_xyz);
  EXPECT_EQ(b.feature_desc, r.feature_desc);
  {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const fs::path cut = path.parent_path() / "cut.wfroute";
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() - 1000);
    EXPECT_THROW(readRoute(cut.string()), wayfinder::InputError);
  }
  RouteLocalizer loc(b, RouteLocalizerParams{});
  loc.setQueryCamera(wide);
  RouteLocalizerParams hog_only;
  hog_only.features.enabled = false;
  RouteLocalizer hog(b, hog_only);
  hog.setQueryCamera(wide);
  double hog_worst = 0.0;
  for (const auto& [lateral, forward, turn] : std::vector<std::tuple<double, double, double>>{
           {0.3, 0.0, 6.0}, {-0.35, 0.3, -12.0}, {0.2, -0.4, 15.0}, {0.45, 0.5, -25.0}}) {
    const cv::Mat q =
        corridor.render(wide, -turn, Eigen::Vector3d(lateral, 0.0, 1.0 + forward), nullptr);
    const RouteFix f = loc.headingAt(q, 1);
    ASSERT_TRUE(f.feature_pose) << "lateral " << lateral << " turn " << turn;
    EXPECT_GE(f.feature_inliers, 12);
    EXPECT_NEAR(f.heading_deg, turn, 1.0) << "lateral " << lateral << " turn " << turn;
    EXPECT_NEAR(f.lateral_m, lateral, 0.1) << "lateral " << lateral << " turn " << turn;
    EXPECT_NEAR(f.forward_m, forward, 0.15) << "lateral " << lateral << " turn " << turn;
    const RouteFix g = hog.headingAt(q, 1);
    EXPECT_FALSE(g.feature_pose);
    hog_worst = std::max(hog_worst, std::abs(g.heading_deg - turn));
  }
  EXPECT_GT(hog_worst, 1.0);  // the HOG scans are coarser
  RouteLocalizerParams bad;
  bad.features.min_inliers = 3;
  EXPECT_THROW(RouteLocalizer(b, bad), wayfinder::InputError);
  bad = RouteLocalizerParams{};
  bad.features.seeds = 0;
  EXPECT_THROW(RouteLocalizer(b, bad), wayfinder::InputError);
}

// The query's half-octave levels (area averaging, our separable taps) agree with OpenCV's
// INTER_AREA resize to within one grey level.
TEST(RouteHeading, QueryLevelsAreAreaAverages) {
  cv::Mat grey;
  cv::cvtColor(scene(640, 480, 5), grey, cv::COLOR_BGR2GRAY);
  ViewWarp w;
  w.query_width = 640;
  w.query_height = 480;
  w.pre_scale = 0.58;
  QueryLevels levels(grey, w);
  cv::Mat prev = grey;
  for (int l = 0; l < 3; ++l) {
    const cv::Mat& got = levels.at(l);
    const double p = 0.58 * std::pow(2.0, -0.5 * l);
    ASSERT_EQ(got.cols, static_cast<int>(std::lround(640 * p)));
    ASSERT_EQ(got.rows, static_cast<int>(std::lround(480 * p)));
    cv::Mat ref, diff;
    cv::resize(prev, ref, got.size(), 0, 0, cv::INTER_AREA);
    cv::absdiff(got, ref, diff);
    double worst = 0.0;
    cv::minMaxLoc(diff, nullptr, &worst);
    EXPECT_LE(worst, 1.0) << "level " << l;
    prev = got;
  }
  // The votes of a level are its HOG gradients.
  const wayfinder::vision::HogGradients& v = levels.votes(0, wayfinder::vision::HogParams{});
  EXPECT_EQ(v.width, levels.at(0).cols);
  EXPECT_EQ(v.height, levels.at(0).rows);
}

// The parallax scan's packed votes, computed for growing rectangles (strips added at odd
// offsets, SSE and scalar tails), equal the whole level's votes bit for bit.
TEST(RouteHeading, PackedVotesOfRectanglesEqualTheWholeLevels) {
  cv::Mat grey;
  cv::cvtColor(scene(640, 480, 9), grey, cv::COLOR_BGR2GRAY);
  ViewWarp w;
  w.query_width = 640;
  w.query_height = 480;
  w.pre_scale = 0.58;
  QueryLevels levels(grey, w);
  const wayfinder::vision::HogParams hog;
  const wayfinder::vision::HogGradients& whole = levels.votes(0, hog);
  const std::vector<cv::Rect> needs = {cv::Rect(101, 57, 33, 21), cv::Rect(90, 40, 10, 80),
                                       cv::Rect(0, 0, 5, 3), cv::Rect(300, 200, 200, 200)};
  cv::Rect covered;
  for (const cv::Rect& need : needs) {
    const LevelVotes& lv = levels.packedVotes(0, hog, need);
    const cv::Rect in_level = need & cv::Rect(0, 0, lv.width, lv.height);
    ASSERT_EQ(lv.valid & in_level, in_level);
    covered = covered.empty() ? in_level : (covered | in_level);
    int wrong = 0;
    for (int y = covered.y; y < covered.br().y; ++y) {
      for (int x = covered.x; x < covered.br().x; ++x) {
        const size_t i = static_cast<size_t>(y) * lv.width + x;
        const PackedVote& p = lv.v[i];
        wrong += p.b0 != whole.b0[i] || p.b1 != whole.b1[i] || p.w0 != whole.w0[i] ||
                 p.w1 != whole.w1[i];
      }
    }
    EXPECT_EQ(wrong, 0) << "after rectangle " << need;
  }
}

// The speed-model options of the localizer say what is wrong; the default is the start-up
// phase (a weaker step penalty while the window fills) without the online speed estimate.
TEST(RouteLocalizerParams, SpeedModelOptionsAreChecked) {
  RouteLocalizerParams p;
  EXPECT_EQ(p.validate(), "");
  EXPECT_LT(p.startup_penalty_scale, 1.0);
  EXPECT_EQ(p.speed_frames, 0);
  p.startup_penalty_scale = -0.1;
  EXPECT_NE(p.validate().find("startup_penalty_scale"), std::string::npos);
  p = RouteLocalizerParams{};
  p.speed_min = 2.0;
  p.speed_max = 1.0;
  EXPECT_NE(p.validate().find("speed clamp"), std::string::npos);
  p = RouteLocalizerParams{};
  p.parallax_seeds = 0;
  EXPECT_NE(p.validate().find("parallax_seeds"), std::string::npos);
  p = RouteLocalizerParams{};
  p.heading_fit_neighbours = -1;
  EXPECT_NE(p.validate().find("heading_fit_neighbours"), std::string::npos);
  p = RouteLocalizerParams{};
  p.parallax.soft_yaw = -1.0;
  EXPECT_NE(p.validate().find("soft"), std::string::npos);
  p = RouteLocalizerParams{};
  p.seq.dp.speed = -1.0f;
  EXPECT_NE(p.validate().find("speed"), std::string::npos);
}
