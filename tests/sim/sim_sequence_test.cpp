// Sequences on disk: the io reader loads them unchanged, the same seed gives the same bytes,
// the IMU agrees with the ground truth, presets and routes resolve.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <wayfinder/core/error.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/sequence.h>
#include "wf_paths.h"

namespace fs = std::filesystem;
namespace ws = wayfinder::sim;
namespace wm = wayfinder::map;

namespace {

wm::FloorPlan loadBuilding(const std::string& name) {
  return wm::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/" + name + ".json");
}

std::string tmpDir(const std::string& name) {
  const fs::path p = fs::path(WAYFINDER_BINARY_DIR) / "test_sim_out" / name;
  fs::remove_all(p);
  return p.string();
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

ws::SequenceStats render(const std::string& preset, double duration, int people, uint64_t seed,
                         const std::string& dir) {
  const ws::Preset* p = ws::findPreset(preset);
  const wm::FloorPlan plan = loadBuilding(p->building);
  const ws::PlannedPath path = ws::planPath(plan, *p, seed);
  ws::SequenceParams sp;
  sp.duration_s = duration;
  sp.people = people;
  sp.seed = seed;
  return ws::writeSequence(plan, path, sp, dir, preset);
}

}  // namespace

TEST(SimSequence, TheIoReaderLoadsTheOutputUnchanged) {
  const std::string dir = tmpDir("reader");
  const auto st = render("office_walk", 0.5, 3, 2, dir);
  ASSERT_EQ(st.frames, 15);
  const auto ds = wayfinder::io::TumDataset::open(dir);
  ASSERT_EQ(ds.frames().size(), 15u);
  EXPECT_EQ(ds.report().frames_with_gt, 15);
  EXPECT_EQ(ds.camera().fx, 535.4);
  EXPECT_GT(ds.accelerometer().size(), 90u);  // 200 Hz over 0.5 s
  const cv::Mat rgb = ds.loadRgb(7), depth = ds.loadDepth(7);
  EXPECT_EQ(rgb.cols, 640);
  EXPECT_EQ(rgb.rows, 480);
  EXPECT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(depth.type(), CV_32F);
  const double centre = depth.at<float>(240, 320);
  EXPECT_GT(centre, 0.3);
  EXPECT_LT(centre, 10.0);
  // Ground truth at frame 0: the walk starts at the lobby's exit node, eye height 1.6 m.
  const auto gt = wayfinder::io::readTumTrajectory(dir + "/groundtruth.txt");
  ASSERT_EQ(gt.size(), 15u);
  EXPECT_NEAR(gt[0].T_world_body.translation().z(), 1.6, 0.05);
  EXPECT_TRUE(fs::is_regular_file(dir + "/people.txt"));
  EXPECT_TRUE(fs::is_regular_file(dir + "/imu.txt"));
  EXPECT_TRUE(fs::is_regular_file(dir + "/sim.json"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir + "/masks"), fs::directory_iterator{}), 15);
}

TEST(SimSequence, SameSeedSameBytesOtherSeedOtherBytes) {
  const std::string a = tmpDir("seed_a"), b = tmpDir("seed_b"), c = tmpDir("seed_c");
  render("walking_xyz", 0.2, 4, 7, a);
  render("walking_xyz", 0.2, 4, 7, b);
  render("walking_xyz", 0.2, 4, 8, c);
  int compared = 0, differ_c = 0;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), a);
    ASSERT_EQ(slurp(e.path()), slurp(fs::path(b) / rel)) << rel;
    if (rel.string().rfind("rgb/", 0) == 0) differ_c += slurp(e.path()) != slurp(fs::path(c) / rel);
    ++compared;
  }
  EXPECT_GT(compared, 20);
  EXPECT_EQ(differ_c, 6);
}

TEST(SimSequence, ImuAgreesWithTheGroundTruth) {
  const wm::FloorPlan plan = loadBuilding("office");
  const ws::PlannedPath path = ws::planPath(plan, *ws::findPreset("office_walk"), 1);
  ws::ImuParams exact;
  exact.gyro_noise_density = exact.gyro_bias_sigma = exact.gyro_bias_walk = 0;
  exact.accel_noise_density = exact.accel_bias_sigma = exact.accel_bias_walk = 0;
  const auto imu = ws::simulateImu(*path.path, 10.0, 0, exact, 1);
  ASSERT_EQ(imu.size(), 2001u);
  // Integrating the gyro over 2 s reproduces the ground-truth rotation.
  wayfinder::SO3 R = path.path->pose(3.0).so3();
  for (size_t i = 600; i < 1000; ++i) R = R * wayfinder::SO3::exp(imu[i].gyro * 0.005);
  const double err = (R.inverse() * path.path->pose(5.0).so3()).angle();
  EXPECT_LT(err, 0.01);
  // Over a whole walk (from rest to rest) specific force averages to gravity, 1 g up.
  const auto full = ws::simulateImu(*path.path, path.path->duration(), 0, exact, 1);
  Eigen::Vector3d mean_world = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < full.size(); ++i)
    mean_world += path.path->pose(i * 0.005).so3() * full[i].accel;
  mean_world /= static_cast<double>(full.size());
  EXPECT_NEAR(mean_world.z(), 9.81, 0.02);
  EXPECT_NEAR(mean_world.head<2>().norm(), 0.0, 0.02);
  // With the default noise the biases show up but stay small.
  const auto noisy = ws::simulateImu(*path.path, 1.0, 0, {}, 1);
  double diff = 0;
  for (size_t i = 0; i < noisy.size(); ++i) diff += (noisy[i].gyro - imu[i].gyro).norm();
  diff /= static_cast<double>(noisy.size());
  EXPECT_GT(diff, 0.005);
  EXPECT_LT(diff, 0.3);
}

TEST(SimSequence, EveryPresetPlansAPathOnItsBuilding) {
  for (const auto& p : ws::presets()) {
    SCOPED_TRACE(p.name);
    const wm::FloorPlan plan = loadBuilding(p.building);
    const ws::PlannedPath path = ws::planPath(plan, p, 1);
    ASSERT_TRUE(path.path);
    EXPECT_GT(path.path->duration(), 5.0);
    // The camera stays inside the building and crosses walls only through doors.
    Eigen::Vector3d prev = path.path->pose(0).translation();
    for (double t = 0; t <= path.path->duration(); t += 0.25) {
      const Eigen::Vector3d c = path.path->pose(t).translation();
      EXPECT_GE(plan.areaAt(path.floor, c.head<2>()), 0) << "t=" << t;
      EXPECT_TRUE(plan.lineOfSight(path.floor, prev.head<2>(), c.head<2>(), true)) << "t=" << t;
      prev = c;
      EXPECT_GT(c.z(), 0.5);
      EXPECT_LT(c.z(), plan.floors()[path.floor].ceiling_height_m);
    }
  }
  for (const char* name : {"office_walk", "office_loop", "station_crowd", "walking_xyz",
                           "walking_halfsphere", "sitting_static", "repetitive_corridor"})
    EXPECT_NE(ws::findPreset(name), nullptr) << name;
  const wm::FloorPlan office = loadBuilding("office");
  EXPECT_THROW(ws::resolveRoute(office, {"exit", "no such room"}), wayfinder::InputError);
  EXPECT_EQ(ws::resolveRoute(office, {"305"})[0], office.findDestination("305")->node);
}

TEST(SimSequence, WalkingPeopleMoveAtHumanSpeeds) {
  const wm::FloorPlan plan = loadBuilding("station");
  const ws::PlannedPath path = ws::planPath(plan, *ws::findPreset("station_crowd"), 4);
  ws::SequenceParams sp;
  sp.people = 40;
  sp.seed = 4;
  auto world = ws::SimWorld::make(plan, path, sp);
  int walking = 0, standing = 0;
  for (size_t i = 0; i < world->crowd().people().size(); ++i) {
    const auto& p = world->crowd().people()[i];
    const ws::PersonState a = world->crowd().state(i, 3.0), b = world->crowd().state(i, 3.1);
    if (p.activity == ws::Activity::Walking) {
      ++walking;
      EXPECT_GE(p.speed_mps, 0.5);
      EXPECT_LE(p.speed_mps, 1.5);
      EXPECT_NEAR(a.velocity.norm(), p.speed_mps, 1e-9);
      EXPECT_LE((b.position - a.position).norm(), 0.1 * p.speed_mps + 1e-6);
    } else {
      ++standing;
      EXPECT_EQ(a.velocity.norm(), 0.0);
    }
    EXPECT_GE(p.height_m, 1.5);
    EXPECT_LE(p.height_m, 1.95);
    EXPECT_TRUE(plan.areaAt(path.floor, a.position) >= 0) << "person " << p.id << " outside";
  }
  EXPECT_GT(walking, 25);
  EXPECT_GT(standing, 0);
}
