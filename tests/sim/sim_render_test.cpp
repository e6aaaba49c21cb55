// Rendering checks against the floor plan: depth lands on the plan's geometry within the
// noise model, masks cover exactly the people, ORB finds enough features.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/sequence.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;
namespace wm = wayfinder::map;

namespace {

wm::FloorPlan loadBuilding(const std::string& name) {
  return wm::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/" + name + ".json");
}

// Distance from a world point (floor frame) to the nearest surface of the plan's floor:
// floors at their area's level, risers where levels differ, walls, ceiling, obstacles
// standing on their own floor level.
double distanceToPlan(const wm::FloorPlan& plan, int floor, const Eigen::Vector3d& p) {
  const auto& fl = plan.floors()[floor];
  const double H = fl.ceiling_height_m;
  const wm::Vec2 q = p.head<2>();
  double best = std::min(std::abs(p.z() - plan.floorOffsetAt(floor, q)), std::abs(p.z() - H));
  double lowest = 0;
  for (const auto& a : fl.areas) {
    lowest = std::min(lowest, a.floor_offset_m);
    if (a.floor_offset_m == 0.0) continue;
    const auto& poly = a.polygon;
    const double lo = std::min(0.0, a.floor_offset_m), hi = std::max(0.0, a.floor_offset_m);
    if (p.z() < lo - 0.01 || p.z() > hi + 0.01) continue;
    for (size_t i = 0; i < poly.size(); ++i)
      best = std::min(best, wm::pointSegmentDistance(q, poly[i], poly[(i + 1) % poly.size()]));
  }
  for (const auto& s : plan.wallSegments(floor))
    if (p.z() >= lowest - 0.01 && p.z() <= H + 0.01)
      best = std::min(best, wm::pointSegmentDistance(q, s.a, s.b));
  for (const auto& o : fl.obstacles) {
    const auto& fp = o.footprint;
    wm::Vec2 c = wm::Vec2::Zero();
    for (const auto& v : fp) c += v;
    const double base = plan.floorOffsetAt(floor, c / static_cast<double>(fp.size()));
    const double top = std::min(base + o.height_m, H);
    double d = 1e9;
    for (size_t i = 0; i < fp.size(); ++i)
      d = std::min(d, wm::pointSegmentDistance(q, fp[i], fp[(i + 1) % fp.size()]));
    if (p.z() <= top + 0.01 && p.z() >= base - 0.01) best = std::min(best, d);
    if (wm::pointInPolygon(q, fp)) best = std::min(best, std::abs(p.z() - top));
  }
  return best;
}

}  // namespace

void checkDepthOnPlan(const std::string& building, const std::string& preset,
                      const std::vector<double>& times);

TEST(SimRender, DepthBackProjectedLandsOnThePlanWithinTheNoiseModel) {
  checkDepthOnPlan("office", "office_walk", {1.0, 6.0, 12.0, 20.0, 30.0});
}

// The obstacle course: floors at two levels with a riser between, obstacles on both.
TEST(SimRender, ObstacleCourseDepthLandsOnBothFloorLevels) {
  checkDepthOnPlan("obstacle_course", "obstacle_course", {2.0, 8.0, 14.0, 17.0, 21.0});
}

void checkDepthOnPlan(const std::string& building, const std::string& preset,
                      const std::vector<double>& times) {
  SCOPED_TRACE(preset);
  const wm::FloorPlan plan = loadBuilding(building);
  const ws::PlannedPath path = ws::planPath(plan, *ws::findPreset(preset), 3);
  ws::SequenceParams sp;
  sp.people = 0;
  auto world = ws::SimWorld::make(plan, path, sp);
  const ws::SensorModel sensor(sp.camera, sp.depth_noise, sp.image_noise, 3);
  const auto& cam = sp.camera;
  const double k = sp.depth_noise.sigma_at_1m;
  const double q_step = sp.depth_noise.disparity_step_px / (cam.fx * sp.depth_noise.baseline_m);
  int checked = 0, within = 0, valid_frames = 0;
  std::vector<double> errors;
  for (double t : times) {
    const auto& fb = world->render(t);
    const cv::Mat depth = sensor.depthImage(fb, static_cast<int64_t>(t * 30));
    const wayfinder::SE3 T = world->pose(t);
    int valid = 0;
    for (int y = 2; y < depth.rows; y += 7)
      for (int x = 3; x < depth.cols; x += 7) {
        const uint16_t v = depth.at<uint16_t>(y, x);
        if (!v) continue;
        ++valid;
        const double z = v / sp.depth_noise.depth_scale;
        const Eigen::Vector3d pw = T * cam.unproject(Eigen::Vector2d(x, y), z);
        // Tolerance: 4 sigma of range noise plus one quantization step, plus the 1 cm
        // that decals stand in front of walls; measured along the ray, so allow for slant.
        const double tol = 4 * k * z * z + q_step * z * z + 0.015;
        const double d = distanceToPlan(plan, path.floor, pw);
        errors.push_back(d);
        ++checked;
        within += d <= tol;
      }
    valid_frames += valid > 1000;
  }
  ASSERT_GT(checked, 5000);
  EXPECT_EQ(valid_frames, 5);
  const double frac = static_cast<double>(within) / checked;
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  std::printf("depth points %d, within the noise model %.4f, median distance to plan %.4f m\n",
              checked, frac, errors[errors.size() / 2]);
  EXPECT_GT(frac, 0.99) << "median error " << errors[errors.size() / 2];
  EXPECT_LT(errors[errors.size() / 2], 0.01);
}

TEST(SimRender, MasksCoverExactlyThePeople) {
  const wm::FloorPlan plan = loadBuilding("library");
  const ws::PlannedPath path = ws::planPath(plan, *ws::findPreset("walking_static"), 5);
  ws::SequenceParams with, without;
  with.people = 8;
  with.seed = without.seed = 5;
  without.people = 0;
  auto a = ws::SimWorld::make(plan, path, with);
  auto b = ws::SimWorld::make(plan, path, without);
  int person_pixels = 0, frames_with_people = 0;
  for (double t = 0.5; t < 30; t += 3.5) {
    const ws::FrameBuffers fa = a->render(t);
    const ws::FrameBuffers& fb = b->render(t);
    int here = 0;
    for (int y = 0; y < fa.mask.rows; ++y)
      for (int x = 0; x < fa.mask.cols; ++x) {
        const uint8_t id = fa.mask.at<uint8_t>(y, x);
        const float za = fa.depth.at<float>(y, x), zb = fb.depth.at<float>(y, x);
        if (id == 0) {
          ASSERT_EQ(za, zb) << "background pixel changed at " << x << "," << y << " t=" << t;
          ASSERT_EQ(fa.color.at<cv::Vec3b>(y, x), fb.color.at<cv::Vec3b>(y, x));
        } else {
          ASSERT_LT(za, zb + 1e-6f) << "person pixel behind the building at " << x << "," << y;
          ASSERT_LE(id, static_cast<int>(a->crowd().people().size()));
          // The pixel lies on that person's body: within 0.5 m of where they stand.
          const Eigen::Vector3d pw = a->pose(t) * a->camera().unproject(Eigen::Vector2d(x, y), za);
          const ws::PersonState s = a->crowd().state(id - 1, t);
          ASSERT_LT((pw.head<2>() - s.position).norm(), 0.6) << "person " << int(id);
          ASSERT_GT(pw.z(), -0.01);
          ASSERT_LT(pw.z(), a->crowd().people()[id - 1].height_m + 0.05);
          ++here;
        }
      }
    person_pixels += here;
    frames_with_people += here > 500;
  }
  std::printf("person pixels %d in %d frames with people\n", person_pixels, frames_with_people);
  EXPECT_GE(frames_with_people, 4);
  EXPECT_GT(person_pixels, 20000);
}

TEST(SimRender, OrbFindsAtLeast500FeaturesOnTypicalFrames) {
  const wm::FloorPlan plan = loadBuilding("office");
  const ws::PlannedPath path = ws::planPath(plan, *ws::findPreset("office_walk"), 1);
  ws::SequenceParams sp;
  auto world = ws::SimWorld::make(plan, path, sp);
  const ws::SensorModel sensor(sp.camera, sp.depth_noise, sp.image_noise, 1);
  auto orb = cv::ORB::create(1000);
  std::vector<int> counts;
  for (double t = 2.0; t < world->duration(); t += 4.0) {
    const auto& fb = world->render(t);
    cv::Mat grey;
    cv::cvtColor(sensor.colorImage(fb, static_cast<int64_t>(t * 30), t, {0, 0}), grey,
                 cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> kp;
    orb->detect(grey, kp);
    counts.push_back(static_cast<int>(kp.size()));
  }
  ASSERT_GE(counts.size(), 8u);
  std::vector<int> sorted = counts;
  std::sort(sorted.begin(), sorted.end());
  std::string all;
  for (int c : counts) all += std::to_string(c) + " ";
  std::printf("ORB features per frame: %s\n", all.c_str());
  EXPECT_GE(sorted[sorted.size() / 2], 500) << all;
  // "Typical": at least three quarters of the frames.
  EXPECT_GE(sorted[sorted.size() / 4], 500) << all;
}

TEST(SimRender, SceneSeedKeepsTheBuildingAndChangesTheRest) {
  const wm::FloorPlan plan = loadBuilding("office");
  const ws::PlannedPath path = ws::planPath(plan, *ws::findPreset("office_loop"), 1);
  ws::SequenceParams first, again, other;
  first.people = again.people = other.people = 0;
  first.seed = 1;
  again.seed = 2;
  again.scene_seed = 1;  // the same building walked again
  other.seed = 2;        // another building's textures
  auto a = ws::SimWorld::make(plan, path, first);
  auto b = ws::SimWorld::make(plan, path, again);
  auto c = ws::SimWorld::make(plan, path, other);
  const cv::Mat ca = a->render(3.0).color.clone();
  const cv::Mat cb = b->render(3.0).color.clone();
  const cv::Mat cc = c->render(3.0).color.clone();
  EXPECT_EQ(cv::norm(ca, cb, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(ca, cc, cv::NORM_L1) / static_cast<double>(ca.total()), 5.0);
}
