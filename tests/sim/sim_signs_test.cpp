// Door signs are printed text legible at 1 to 3 m: the vision layer's reader gets the number.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/plan_localizer.h>
#include <wayfinder/sim/camera_path.h>
#include <wayfinder/sim/scene.h>
#include <wayfinder/sim/sensor.h>
#include <wayfinder/vision/door_sign.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;

TEST(SimSigns, DoorNumbersAreReadableFromOneToThreeMetres) {
  const auto plan = wayfinder::map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                                                  "/data/buildings/office.json");
  const ws::Scene scene = ws::Scene::build(plan, 0, {}, 1);
  const wayfinder::PinholeCamera cam;
  ws::Rasterizer raster(cam);
  const ws::SensorModel sensor(cam, {}, {}, 1);
  wayfinder::vision::DoorSignReader reader;
  int tried = 0, read = 0, near_read = 0;
  std::string log;
  for (const auto& sign : scene.signs()) {
    if (sign.text != "303" && sign.text != "305" && sign.text != "309") continue;
    for (double d : {1.0, 2.0, 3.0}) {
      // Stand d metres from the sign, as square-on as the corridor allows, looking at it.
      Eigen::Vector3d eye;
      bool free = false;
      for (double ang :
           {0.0, 0.35, -0.35, 0.6, -0.6, 0.8, -0.8, 0.95, -0.95, 1.05, -1.05, 1.15, -1.15}) {
        const Eigen::Vector3d dir = Eigen::AngleAxisd(ang, Eigen::Vector3d::UnitZ()) * sign.facing;
        eye = sign.centre + d * dir + Eigen::Vector3d(0, 0, 0.05);
        free = plan.lineOfSight(0, sign.centre.head<2>() + 0.05 * sign.facing.head<2>(),
                                eye.head<2>()) &&
               plan.distanceToWall(0, eye.head<2>()) > 0.25;
        if (free) break;
      }
      ASSERT_TRUE(free) << sign.text << " at " << d << " m";
      const Eigen::Vector3d look = sign.centre - eye;
      const double yaw = std::atan2(look.y(), look.x()) + 0.05;
      const double pitch = std::atan2(look.z(), look.head<2>().norm());
      const wayfinder::SE3 T(ws::lookRotation(yaw, pitch, 0.0), eye);
      ws::FrameBuffers fb;
      raster.render({&scene.faces()}, scene.textures(), T, &fb);
      const cv::Mat img = sensor.colorImage(fb, tried, 0.0, {0, 0});
      if (std::getenv("WF_SIGN_DUMP"))
        cv::imwrite(
            "/tmp/simdev/sign_" + sign.text + "_" + std::to_string(static_cast<int>(d)) + ".png",
            img);
      bool ok = false;
      for (const auto& r : reader.read(img)) ok |= r.text == sign.text;
      ++tried;
      read += ok;
      near_read += ok && d < 2.5;
      log += sign.text + "@" + std::to_string(static_cast<int>(d)) + "m:" + (ok ? "ok " : "miss ");
    }
  }
  std::printf("door signs read: %d of %d (%s)\n", read, tried, log.c_str());
  ASSERT_EQ(tried, 9);
  // Every sign at 1 and 2 m; at 3 m the 2 m wide corridor forces views about 60 degrees
  // off the sign's axis, where the reader (not the print) often fails.
  EXPECT_EQ(near_read, 6) << log;
  EXPECT_GE(read, 7) << log;
}

// The trials' plan filter and their "signs passed" score put a door's sign where the scene
// renders it (TrialParams::sign_beside_door_m < 0): beside the door, not at the door.
TEST(SimSigns, TheSignBesideADoorIsWhereTheTrialsPutIt) {
  for (const char* b : {"office", "corridor_repetitive"}) {
    const auto plan = wayfinder::map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                                                    "/data/buildings/" + b + ".json");
    const ws::SceneParams sp;
    const ws::Scene scene = ws::Scene::build(plan, 0, sp, 1);
    int checked = 0;
    for (const auto& d : plan.floors()[0].doors) {
      if (d.sign_side != wayfinder::map::SignSide::Left &&
          d.sign_side != wayfinder::map::SignSide::Right)
        continue;
      for (const auto& s : scene.signs()) {
        if (s.text != d.sign_text) continue;
        const Eigen::Vector2d rendered = s.centre.head<2>();
        EXPECT_LT((wayfinder::nav::signPosition(d, sp.signBesideDoorM()) - rendered).norm(), 0.02)
            << b << " " << d.sign_text;
        EXPECT_GT((wayfinder::nav::signPosition(d, 0.0) - rendered).norm(), 0.7);
        ++checked;
      }
    }
    EXPECT_GE(checked, 10) << b;
  }
}
