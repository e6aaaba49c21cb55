#include <SQLiteCpp/SQLiteCpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <opencv2/core.hpp>

#include <wayfinder/core/error.h>
#include <wayfinder/map/map_file.h>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

namespace wm = wayfinder::map;
namespace fs = std::filesystem;
using wayfinder::InputError;
using wayfinder::IoError;

namespace {

// A small but complete map: 6 keyframes along x, 40 points, chain covisibility, places.
wm::MapData sampleMap() {
  wm::MapData m;
  m.meta = {{"name", "unit test"}, {"dataset", "synthetic"}};
  m.cameras.push_back(wayfinder::PinholeCamera{});
  std::mt19937 rng(5);
  for (int k = 0; k < 6; ++k) {
    wm::MapKeyframe kf;
    kf.id = 10 + k;
    kf.t_ns = 1'000'000'000LL * k + 123;
    kf.T_world_cam =
        wayfinder::SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d(0.5 * k, 0.01 * k, 0));
    kf.parent = k ? kf.id - 1 : -1;
    const int n = 30;
    kf.descriptors.create(n, 32, CV_8U);
    for (int i = 0; i < n; ++i) {
      kf.keypoints.emplace_back(static_cast<float>(rng() % 640) + 0.25f,
                                static_cast<float>(rng() % 480) + 0.5f, 31.f, 12.5f * i, 0.01f * i,
                                i % 8);
      kf.depths.push_back(i % 5 ? 1.0f + 0.1f * i : 0.0f);
      for (int j = 0; j < 32; ++j) kf.descriptors.at<uint8_t>(i, j) = static_cast<uint8_t>(rng());
    }
    kf.point_ids.assign(n, -1);
    kf.thumbnail_jpeg = {0xff, 0xd8, 0xff, static_cast<uint8_t>(k)};
    m.keyframes.push_back(std::move(kf));
  }
  for (int p = 0; p < 40; ++p) {
    wm::MapPointData pt;
    pt.id = 1000 + p;
    pt.p_world = {0.1 * p, -0.2, 2.0 + 0.01 * p};
    pt.normal = Eigen::Vector3d(0.1, 0, -1).normalized();
    pt.min_distance = 0.5;
    pt.max_distance = 7.5;
    pt.descriptor = m.keyframes[0].descriptors.row(p % 30).clone();
    const int k0 = p % 5;
    pt.observations[m.keyframes[k0].id] = p % 30;
    pt.observations[m.keyframes[k0 + 1].id] = (p + 7) % 30;
    m.points.push_back(pt);
  }
  // Observations must not collide on one keypoint; keep the first claim per keypoint.
  std::map<std::pair<int64_t, int>, bool> used;
  for (auto& pt : m.points)
    for (auto it = pt.observations.begin(); it != pt.observations.end();)
      it = used[{it->first, it->second}] ? pt.observations.erase(it)
                                         : (used[{it->first, it->second}] = true, ++it);
  for (auto& kf : m.keyframes) kf.point_ids.assign(kf.keypoints.size(), -1);
  for (const auto& pt : m.points)
    for (const auto& [kf_id, idx] : pt.observations)
      m.keyframes[static_cast<size_t>(kf_id - 10)].point_ids[static_cast<size_t>(idx)] = pt.id;
  for (int k = 0; k + 1 < 6; ++k) m.covisibility.push_back({10 + k, 11 + k, 8 - k});
  m.vocabulary = {};  // filled by tests that need a real vocabulary
  m.floorplan_json = R"({"name": "test building", "floors": []})";
  return m;
}

class MapFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("wf-mapfile-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  static std::vector<char> bytes(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void writeBytes(const std::string& p, const std::vector<char>& b) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(b.data(), static_cast<std::streamsize>(b.size()));
  }
  fs::path dir_;
};

template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_F(MapFileTest, SaveLoadRoundTripsEveryField) {
  const wm::MapData m = sampleMap();
  ASSERT_EQ(m.validate(), "");
  wm::saveMap(path("a.wfmap"), m);
  const wm::MapData r = wm::loadMap(path("a.wfmap"));
  EXPECT_EQ(r.meta, m.meta);
  ASSERT_EQ(r.cameras.size(), 1u);
  EXPECT_EQ(r.cameras[0].fx, m.cameras[0].fx);
  ASSERT_EQ(r.keyframes.size(), m.keyframes.size());
  for (size_t k = 0; k < m.keyframes.size(); ++k) {
    const auto &a = m.keyframes[k], &b = r.keyframes[k];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.t_ns, b.t_ns);
    EXPECT_EQ(a.parent, b.parent);
    EXPECT_TRUE(a.T_world_cam.matrix().isApprox(b.T_world_cam.matrix(), 1e-15));
    ASSERT_EQ(a.keypoints.size(), b.keypoints.size());
    for (size_t i = 0; i < a.keypoints.size(); ++i) {
      EXPECT_EQ(a.keypoints[i].pt, b.keypoints[i].pt);
      EXPECT_EQ(a.keypoints[i].angle, b.keypoints[i].angle);
      EXPECT_EQ(a.keypoints[i].octave, b.keypoints[i].octave);
    }
    EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_HAMMING), 0);
    EXPECT_EQ(a.depths, b.depths);
    EXPECT_EQ(a.point_ids, b.point_ids);
    EXPECT_EQ(a.thumbnail_jpeg, b.thumbnail_jpeg);
  }
  ASSERT_EQ(r.points.size(), m.points.size());
  for (size_t p = 0; p < m.points.size(); ++p) {
    EXPECT_EQ(r.points[p].p_world, m.points[p].p_world);
    EXPECT_EQ(r.points[p].observations, m.points[p].observations);
    EXPECT_EQ(cv::norm(r.points[p].descriptor, m.points[p].descriptor, cv::NORM_HAMMING), 0);
  }
  ASSERT_EQ(r.covisibility.size(), m.covisibility.size());
  EXPECT_EQ(r.covisibility[2].weight, m.covisibility[2].weight);
  EXPECT_EQ(r.floorplan_json, m.floorplan_json);
}

TEST_F(MapFileTest, SaveLoadSaveIsIdentical) {
  wm::MapData m = sampleMap();
  m.vocabulary = {1, 2, 3};  // opaque to the file layer
  for (const auto& kf : m.keyframes) {
    wm::PlaceEntry e;
    e.keyframe_id = kf.id;
    e.bow.entries = {{static_cast<uint32_t>(kf.id), 0.75f}, {99, 0.25f}};
    m.places.push_back(e);
  }
  wm::saveMap(path("a.wfmap"), m);
  wm::saveMap(path("b.wfmap"), wm::loadMap(path("a.wfmap")));
  const std::string da = wm::dumpMapTables(path("a.wfmap"));
  EXPECT_EQ(da, wm::dumpMapTables(path("b.wfmap")));
  EXPECT_NE(da.find("## places"), std::string::npos);
  EXPECT_EQ(bytes(path("a.wfmap")), bytes(path("b.wfmap")));  // deterministic writer
  // Saving over an existing map replaces it.
  m.meta["name"] = "second";
  wm::saveMap(path("a.wfmap"), m);
  EXPECT_EQ(wm::loadMap(path("a.wfmap")).meta.at("name"), "second");
}

TEST_F(MapFileTest, NonexistentFileIsIoError) {
  EXPECT_THROW(wm::loadMap(path("missing.wfmap")), IoError);
  EXPECT_THROW(wm::readMapSummary(path("missing.wfmap")), IoError);
}

TEST_F(MapFileTest, TruncatedFileIsClearInputError) {
  wm::saveMap(path("a.wfmap"), sampleMap());
  const auto full = bytes(path("a.wfmap"));
  ASSERT_GT(full.size(), 8192u);
  for (size_t n : {size_t{0}, size_t{50}, size_t{4096}, full.size() / 2, full.size() - 1}) {
    writeBytes(path("t.wfmap"), std::vector<char>(full.begin(), full.begin() + n));
    const std::string err = errorOf([&] { wm::loadMap(path("t.wfmap")); });
    EXPECT_FALSE(err.empty()) << n;
    EXPECT_TRUE(err.find("truncated") != std::string::npos ||
                err.find("not a wayfinder map") != std::string::npos)
        << n << ": " << err;
    EXPECT_THROW(wm::loadMap(path("t.wfmap")), InputError);
  }
}

TEST_F(MapFileTest, RandomBytesAreInputError) {
  std::mt19937 rng(1);
  std::vector<char> junk(20000);
  for (char& c : junk) c = static_cast<char>(rng());
  writeBytes(path("junk.wfmap"), junk);
  EXPECT_THROW(wm::loadMap(path("junk.wfmap")), InputError);
  // Random bytes behind a valid SQLite header: damaged, caught by the checks.
  wm::saveMap(path("a.wfmap"), sampleMap());
  auto damaged = bytes(path("a.wfmap"));
  for (size_t i = 4096; i < damaged.size(); ++i) damaged[i] = static_cast<char>(rng());
  writeBytes(path("d.wfmap"), damaged);
  EXPECT_THROW(wm::loadMap(path("d.wfmap")), InputError);
  EXPECT_THROW(wm::dumpMapTables(path("d.wfmap")), InputError);
}

TEST_F(MapFileTest, OtherSqliteFileIsNotAMap) {
  {
    SQLite::Database db(path("other.db"), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    db.exec("CREATE TABLE t(x); INSERT INTO t VALUES(1);");
  }
  const std::string err = errorOf([&] { wm::loadMap(path("other.db")); });
  EXPECT_NE(err.find("not a wayfinder map"), std::string::npos) << err;
}

TEST_F(MapFileTest, WrongSchemaVersionNamesBoth) {
  wm::saveMap(path("a.wfmap"), sampleMap());
  {
    SQLite::Database db(path("a.wfmap"), SQLite::OPEN_READWRITE);
    db.exec("UPDATE schema_version SET version = 99");
  }
  const std::string err = errorOf([&] { wm::loadMap(path("a.wfmap")); });
  EXPECT_NE(err.find("schema version 99"), std::string::npos) << err;
  EXPECT_NE(err.find("reads versions 1 to 2"), std::string::npos) << err;
  EXPECT_THROW(wm::readMapSummary(path("a.wfmap")), InputError);
}

TEST_F(MapFileTest, SegmentsRoundTripAndVersion1StillLoads) {
  wm::MapData m = sampleMap();
  for (auto& kf : m.keyframes) kf.segment = kf.id >= 13 ? 2 : 0;
  m.keyframes[3].segment_start = true;  // id 13
  wm::saveMap(path("a.wfmap"), m);
  const wm::MapData back = wm::loadMap(path("a.wfmap"));
  ASSERT_EQ(back.keyframes.size(), 6u);
  for (const auto& kf : back.keyframes) {
    EXPECT_EQ(kf.segment, kf.id >= 13 ? 2 : 0) << kf.id;
    EXPECT_EQ(kf.segment_start, kf.id == 13) << kf.id;
  }
  EXPECT_EQ(wm::readMapSummary(path("a.wfmap")).segments, 2);
  // A version-1 file (written before segments were stored) loads with every keyframe in
  // segment 0.
  {
    SQLite::Database db(path("a.wfmap"), SQLite::OPEN_READWRITE);
    db.exec(
        "ALTER TABLE keyframes DROP COLUMN segment_start; ALTER TABLE keyframes DROP COLUMN "
        "segment; UPDATE schema_version SET version = 1");
  }
  const wm::MapData old = wm::loadMap(path("a.wfmap"));
  ASSERT_EQ(old.keyframes.size(), 6u);
  for (const auto& kf : old.keyframes) {
    EXPECT_EQ(kf.segment, 0);
    EXPECT_FALSE(kf.segment_start);
  }
  EXPECT_EQ(old.points.size(), m.points.size());
  const wm::MapSummary s = wm::readMapSummary(path("a.wfmap"));
  EXPECT_EQ(s.schema_version, 1);
  EXPECT_EQ(s.segments, 1);
  // A negative segment is refused before writing.
  m.keyframes[0].segment = -1;
  EXPECT_THROW(wm::saveMap(path("b.wfmap"), m), InputError);
}

TEST_F(MapFileTest, InconsistentRowsAreInputError) {
  wm::saveMap(path("a.wfmap"), sampleMap());
  {
    SQLite::Database db(path("a.wfmap"), SQLite::OPEN_READWRITE);
    db.exec("UPDATE keyframes SET descriptors = x'00112233' WHERE id = 12");
  }
  const std::string err = errorOf([&] { wm::loadMap(path("a.wfmap")); });
  EXPECT_NE(err.find("keyframe 12"), std::string::npos) << err;
}

TEST_F(MapFileTest, FailedSaveLeavesExistingMapIntact) {
  const wm::MapData m = sampleMap();
  wm::saveMap(path("a.wfmap"), m);
  const auto before = bytes(path("a.wfmap"));
  wm::MapData bigger = m;
  bigger.meta["name"] = "would replace";
  for (auto& kf : bigger.keyframes) kf.thumbnail_jpeg.assign(200000, 7);
  wm::MapSaveParams full_disk;
  full_disk.max_pages = 20;  // 80 KiB: the "disk" fills up during the write
  EXPECT_THROW(wm::saveMap(path("a.wfmap"), bigger, full_disk), IoError);
  EXPECT_EQ(bytes(path("a.wfmap")), before);
  EXPECT_EQ(wm::loadMap(path("a.wfmap")).meta.at("name"), "unit test");
  for (const auto& e : fs::directory_iterator(dir_))  // no temporary left behind
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  // Unwritable directory.
  EXPECT_THROW(wm::saveMap("/nonexistent-dir/x.wfmap", m), IoError);
  // An invalid map is refused before anything is written.
  wm::MapData bad = m;
  bad.points[0].observations[999] = 0;
  EXPECT_THROW(wm::saveMap(path("a.wfmap"), bad), InputError);
  EXPECT_EQ(bytes(path("a.wfmap")), before);
}

TEST_F(MapFileTest, SummaryCountsAndLength) {
  wm::saveMap(path("a.wfmap"), sampleMap());
  const wm::MapSummary s = wm::readMapSummary(path("a.wfmap"));
  EXPECT_EQ(s.schema_version, 2);
  EXPECT_EQ(s.keyframes, 6);
  EXPECT_EQ(s.segments, 1);
  EXPECT_EQ(s.keypoints, 180);
  EXPECT_EQ(s.points, 40);
  EXPECT_EQ(s.covisibility_edges, 5);
  EXPECT_GT(s.observations, 40);
  EXPECT_NEAR(s.route_length_m, 5 * std::hypot(0.5, 0.01), 1e-9);
  EXPECT_NEAR(s.duration_s, 5.0, 1e-9);
  EXPECT_EQ(s.meta.at("name"), "unit test");
  EXPECT_GT(s.floorplan_bytes, 0);
  EXPECT_NE(s.toText().find("keyframes       6"), std::string::npos) << s.toText();
}
