// The obstacle_course preset: the walker's camera follows the floor down the 15 cm step,
// and the hazard ground truth lists every obstacle and the step edge.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/sequence.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;
namespace wm = wayfinder::map;

namespace {

wm::FloorPlan course() {
  return wm::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) +
                           "/data/buildings/obstacle_course.json");
}

}  // namespace

TEST(SimCourse, CameraHeightFollowsTheStepDown) {
  const wm::FloorPlan plan = course();
  const ws::Preset* preset = ws::findPreset("obstacle_course");
  ASSERT_NE(preset, nullptr);
  const ws::PlannedPath path = ws::planPath(plan, *preset, 1);
  const double T = path.path->duration();
  ASSERT_GT(T, 15.0);
  // Mean height over a second (head bob averages out) well before and after the step at x = 16.
  auto meanZ = [&](double x_lo, double x_hi) {
    double sum = 0;
    int n = 0;
    for (double t = 0; t < T; t += 0.02) {
      const Eigen::Vector3d p = path.path->pose(t).translation();
      if (p.x() > x_lo && p.x() < x_hi) sum += p.z(), ++n;
    }
    EXPECT_GT(n, 20);
    return sum / std::max(n, 1);
  };
  const double before = meanZ(12.0, 15.0), after = meanZ(17.0, 21.0);
  EXPECT_NEAR(before, 1.4, 0.03);  // chest camera
  EXPECT_NEAR(before - after, 0.15, 0.01);
  // The descent is spread over a stride, not a jump: no 2 cm change within 20 ms.
  double max_dz = 0;
  for (double t = 0.02; t < T; t += 0.02)
    max_dz = std::max(max_dz, std::abs(path.path->pose(t).translation().z() -
                                       path.path->pose(t - 0.02).translation().z()));
  EXPECT_LT(max_dz, 0.02);
}

TEST(SimCourse, HazardTruthListsObstaclesAndTheStepEdge) {
  const wm::FloorPlan plan = course();
  const std::string file =
      (std::filesystem::temp_directory_path() / "wf_course_hazards_test.txt").string();
  ws::writeHazardTruth(plan, 0, file);
  std::ifstream in(file);
  std::string line;
  int obstacles = 0, steps = 0, walls = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::string id, kind;
    double h = 0;
    int n = 0;
    ss >> id >> kind >> h >> n;
    ASSERT_TRUE(ss) << line;
    std::vector<double> xy(2 * n);
    for (double& v : xy) ss >> v;
    ASSERT_TRUE(ss) << line;
    if (kind == "obstacle") {
      ++obstacles;
      if (id == "box") {
        EXPECT_NEAR(h, 0.18, 1e-9);
      }
    } else if (kind == "wall") {
      ++walls;
      ASSERT_EQ(n, 2);
    } else {
      ASSERT_EQ(kind, "step");
      ++steps;
      EXPECT_NEAR(h, 0.15, 1e-9);
      ASSERT_EQ(n, 2);
      EXPECT_NEAR(xy[0], 16.0, 1e-9);  // the edge across the corridor at x = 16
      EXPECT_NEAR(xy[2], 16.0, 1e-9);
      EXPECT_NEAR(std::abs(xy[1] - xy[3]), 3.0, 1e-9);
    }
  }
  EXPECT_EQ(obstacles, 5);
  EXPECT_EQ(steps, 1);  // the risers along the outer walls are not hazards
  EXPECT_EQ(walls, 4);  // the closed outer wall: 4 segments
  std::filesystem::remove(file);
}
