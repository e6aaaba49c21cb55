#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/nav/ground_plane.h>

#include "nav/obstacle_scene.h"

namespace wayfinder::nav {
namespace {

TEST(GroundPlane, FitsFloorAtCameraHeightAndPitch) {
  PinholeCamera cam;
  for (double h : {1.2, 1.4, 1.6}) {
    for (double pitch : {5.0, 15.0, 30.0}) {
      test::Scene s;
      s.camera_height = h;
      s.pitch_down_deg = pitch;
      s.noise_per_m2 = 0.002;
      s.boxes.push_back({{-0.3, 2.0, 0}, {0.3, 2.5, 0.6}});  // clutter must not pull the fit
      GroundPlaneTracker tracker;
      const GroundPlane& g = tracker.update(test::renderDepth(s, cam), cam);
      ASSERT_TRUE(g.valid) << "h " << h << " pitch " << pitch;
      EXPECT_NEAR(g.camera_height_m, h, 0.02);
      EXPECT_NEAR(g.pitchDownDeg(), pitch, 0.7);
      // A point 2 m ahead on the floor maps to (0, 2, 0) in the floor frame.
      const Eigen::Vector3d q = g.toFloor(g.toCamera({0.5, 2.0, 0.0}));
      EXPECT_NEAR((q - Eigen::Vector3d(0.5, 2.0, 0.0)).norm(), 0.0, 1e-9);
      EXPECT_NEAR(g.height(g.toCamera({0.3, 3.0, 0.25})), 0.25, 1e-9);
    }
  }
}

TEST(GroundPlane, TracksPitchChangesAndCoastsThroughEmptyFrames) {
  PinholeCamera cam;
  GroundPlaneTracker tracker;
  test::Scene s;
  for (int i = 0; i < 20; ++i) {
    s.pitch_down_deg = 12.0 + 0.3 * i;  // slow nod
    const GroundPlane& g = tracker.update(test::renderDepth(s, cam), cam);
    ASSERT_TRUE(g.valid);
    EXPECT_NEAR(g.pitchDownDeg(), s.pitch_down_deg, 1.0) << i;
  }
  // No depth at all: keep the last plane for a while, then give up.
  const cv::Mat empty(cam.height, cam.width, CV_32F, cv::Scalar(0));
  for (int i = 0; i < 15; ++i) EXPECT_TRUE(tracker.update(empty, cam).valid) << i;
  EXPECT_EQ(tracker.plane().frames_since_fit, 15);
  EXPECT_FALSE(tracker.update(empty, cam).valid);
  // And it finds the floor again from scratch.
  EXPECT_TRUE(tracker.update(test::renderDepth(s, cam), cam).valid);
}

TEST(GroundPlane, NoFloorWhenCameraLooksAtAWall) {
  PinholeCamera cam;
  test::Scene s;
  s.pitch_down_deg = -10;                           // looking up a bit
  s.boxes.push_back({{-5, 1.0, -1}, {5, 1.2, 4}});  // a wall 1 m ahead fills the view
  GroundPlaneTracker tracker;
  EXPECT_FALSE(tracker.update(test::renderDepth(s, cam), cam).valid);
}

TEST(GroundPlane, AKnownCameraHeightKeepsASofaSeatFromBeingTheFloor) {
  // Up close to a sofa (seat 0.45 m high filling the lower view), the fit without a height
  // prior takes the seat for the floor (camera 0.95 m above it); with the chest camera's
  // known 1.4 m the seat is refused: the floor beyond it, or no floor on this frame.
  PinholeCamera cam;
  test::Scene s;
  s.camera_height = 1.4;
  s.pitch_down_deg = 25;
  s.boxes.push_back({{-2.0, 0.3, 0}, {2.0, 2.2, 0.45}});
  const cv::Mat depth = test::renderDepth(s, cam);
  GroundPlaneTracker blind;
  const GroundPlane& seat = blind.update(depth, cam);
  ASSERT_TRUE(seat.valid);
  EXPECT_NEAR(seat.camera_height_m, 0.95, 0.03);
  GroundPlaneParams p;
  p.camera_height_m = 1.4;
  GroundPlaneTracker known(p);
  const GroundPlane& g = known.update(depth, cam);
  if (g.valid) {
    EXPECT_NEAR(g.camera_height_m, 1.4, 0.1);
  }
  // Tracked from the true floor, the seat coming into view is refused as well.
  test::Scene open;
  open.camera_height = 1.4;
  open.pitch_down_deg = 25;
  GroundPlaneTracker tracked(p);
  ASSERT_TRUE(tracked.update(test::renderDepth(open, cam), cam).valid);
  for (int i = 0; i < 20; ++i) {
    const GroundPlane& t = tracked.update(depth, cam);
    if (t.valid) {
      EXPECT_NEAR(t.camera_height_m, 1.4, 0.1) << i;
    }
  }
}

TEST(GroundPlane, RejectsInvalidParams) {
  GroundPlaneParams p;
  p.inlier_threshold_m = 0;
  EXPECT_FALSE(p.validate().empty());
  EXPECT_THROW(GroundPlaneTracker{p}, InputError);  // NOLINT
}

}  // namespace
}  // namespace wayfinder::nav
