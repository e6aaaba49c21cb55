// Ground truth of the signs in view (the OCR bench's denominator).
#include <gtest/gtest.h>

#include <cmath>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/camera_path.h>
#include <wayfinder/sim/raster.h>
#include <wayfinder/sim/scene.h>
#include <wayfinder/sim/sign_truth.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;

TEST(SignTruth, ASignFacedFromOneAndAHalfMetresIsInViewWithItsSizeAndAngle) {
  const auto plan = wayfinder::map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                                                  "/data/buildings/office.json");
  const ws::Scene scene = ws::Scene::build(plan, 0, {}, 1);
  const ws::SignPlacement* sign = nullptr;
  for (const auto& s : scene.signs())
    if (s.text == "305") sign = &s;
  ASSERT_NE(sign, nullptr);
  EXPECT_NEAR(sign->width_m, 0.40, 1e-9);
  const wayfinder::PinholeCamera cam;
  ws::Rasterizer raster(cam);
  auto viewFrom = [&](double d, double turn_deg, double yaw_off) {
    const Eigen::Vector3d dir =
        Eigen::AngleAxisd(turn_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) * sign->facing;
    const Eigen::Vector3d eye = sign->centre + d * dir;
    const Eigen::Vector3d look = sign->centre - eye;
    const wayfinder::SE3 T(ws::lookRotation(std::atan2(look.y(), look.x()) + yaw_off, 0.0, 0.0),
                           eye);
    ws::FrameBuffers fb;
    raster.render({&scene.faces()}, scene.textures(), T, &fb);
    return std::make_pair(T, fb);
  };
  {
    const auto [T, fb] = viewFrom(1.5, 0.0, 0.0);
    const auto views = ws::signsInView(scene, T, cam, fb.depth);
    const ws::SignInView* v = nullptr;
    for (const auto& x : views)
      if (x.text == "305") v = &x;
    ASSERT_NE(v, nullptr);
    EXPECT_NEAR(v->range_m, 1.5, 1e-6);
    EXPECT_LT(v->angle_deg, 1.0);
    EXPECT_NEAR(v->height_px, 0.20 * cam.fy / 1.5, 1.5);
    EXPECT_NEAR(v->width_px, 0.40 * cam.fx / 1.5, 1.5);
    EXPECT_NEAR(v->box.x + v->box.width / 2.0, cam.cx, 2.0);
    // Nothing rendered (all depth 0): hidden.
    EXPECT_TRUE(ws::signsInView(scene, T, cam, cv::Mat::zeros(fb.depth.size(), CV_32F)).empty());
    // Beyond max range.
    EXPECT_TRUE(ws::signsInView(scene, T, cam, fb.depth, 1.2).empty());
  }
  {  // 50 deg off its normal: in view, foreshortened.
    const auto [T, fb] = viewFrom(1.5, 50.0, 0.0);
    bool seen = false;
    for (const auto& v : ws::signsInView(scene, T, cam, fb.depth))
      if (v.text == "305") {
        seen = true;
        EXPECT_NEAR(v.angle_deg, 50.0, 0.5);
        EXPECT_LT(v.width_px, 0.75 * 0.40 * cam.fx / 1.5);
      }
    EXPECT_TRUE(seen);
  }
  {  // Looking 90 deg away: the sign is out of the image.
    const auto [T, fb] = viewFrom(1.5, 0.0, M_PI / 2);
    for (const auto& v : ws::signsInView(scene, T, cam, fb.depth)) EXPECT_NE(v.text, "305");
  }
}
