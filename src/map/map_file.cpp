// Map file: SQLite schema, atomic save, checked load. Summary and dump: map_file_info.cpp.
#include <wayfinder/map/map_file.h>

#include <fcntl.h>
#include <unistd.h>

#include <SQLiteCpp/SQLiteCpp.h>

#include <wayfinder/core/error.h>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <set>
#include <sstream>

#include "map_file_internal.h"

namespace wayfinder::map {

namespace fs = std::filesystem;
using detail::blobOf;

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE schema_version(version INTEGER NOT NULL);
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID;
CREATE TABLE cameras(id INTEGER PRIMARY KEY, width INTEGER, height INTEGER, fx REAL, fy REAL,
  cx REAL, cy REAL, k1 REAL, k2 REAL, p1 REAL, p2 REAL, k3 REAL);
CREATE TABLE keyframes(id INTEGER PRIMARY KEY, t_ns INTEGER NOT NULL, camera_id INTEGER NOT NULL,
  tx REAL, ty REAL, tz REAL, qx REAL, qy REAL, qz REAL, qw REAL, parent INTEGER NOT NULL,
  num_keypoints INTEGER NOT NULL, keypoints BLOB NOT NULL, descriptors BLOB NOT NULL,
  depths BLOB NOT NULL, thumbnail BLOB NOT NULL, segment INTEGER NOT NULL,
  segment_start INTEGER NOT NULL);
CREATE TABLE map_points(id INTEGER PRIMARY KEY, x REAL, y REAL, z REAL, nx REAL, ny REAL,
  nz REAL, min_distance REAL, max_distance REAL, descriptor BLOB NOT NULL);
CREATE TABLE observations(point_id INTEGER NOT NULL, keyframe_id INTEGER NOT NULL,
  keypoint INTEGER NOT NULL, PRIMARY KEY(point_id, keyframe_id)) WITHOUT ROWID;
CREATE TABLE covisibility(kf_a INTEGER NOT NULL, kf_b INTEGER NOT NULL, weight INTEGER NOT NULL,
  PRIMARY KEY(kf_a, kf_b)) WITHOUT ROWID;
CREATE TABLE vocabulary(id INTEGER PRIMARY KEY CHECK(id = 0), data BLOB NOT NULL);
CREATE TABLE places(keyframe_id INTEGER PRIMARY KEY, bow BLOB NOT NULL);
CREATE TABLE floorplan(id INTEGER PRIMARY KEY CHECK(id = 0), json TEXT NOT NULL);
)sql";

constexpr size_t kKeypointBytes = 24;  // x, y, size, angle, response (f32), octave (i32)

template <typename T>
void append(std::vector<uint8_t>& out, const T& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

template <typename T>
T readAt(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

void bindBlob(SQLite::Statement& st, int index, const void* data, size_t size) {
  static const uint8_t kEmpty = 0;  // a zero-length blob, not NULL
  st.bind(index, size ? data : &kEmpty, static_cast<int>(size));
}

std::vector<uint8_t> keypointBlob(const std::vector<cv::KeyPoint>& kps) {
  std::vector<uint8_t> out;
  out.reserve(kps.size() * kKeypointBytes);
  for (const cv::KeyPoint& k : kps) {
    append(out, k.pt.x);
    append(out, k.pt.y);
    append(out, k.size);
    append(out, k.angle);
    append(out, k.response);
    append(out, static_cast<int32_t>(k.octave));
  }
  return out;
}

std::vector<uint8_t> bowBlob(const place::BowVector& bow) {
  std::vector<uint8_t> out;
  out.reserve(bow.entries.size() * 8);
  for (const auto& [w, v] : bow.entries) {
    append(out, w);
    append(out, v);
  }
  return out;
}

void fsyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) {
    if (directory) return;  // some file systems refuse; the rename is still atomic
    throw IoError("cannot reopen '" + path + "' to sync it");
  }
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0 && !directory) throw IoError("fsync failed on '" + path + "'");
}

void writeAll(SQLite::Database& db, const MapData& m) {
  db.exec(kSchema);
  {
    SQLite::Statement st(db, "INSERT INTO schema_version VALUES(?)");
    st.bind(1, kMapSchemaVersion);
    st.exec();
  }
  {
    SQLite::Statement st(db, "INSERT INTO meta VALUES(?, ?)");
    for (const auto& [k, v] : m.meta) {
      st.bind(1, k);
      st.bind(2, v);
      st.exec();
      st.reset();
    }
  }
  {
    SQLite::Statement st(db, "INSERT INTO cameras VALUES(?,?,?,?,?,?,?,?,?,?,?,?)");
    for (size_t i = 0; i < m.cameras.size(); ++i) {
      const PinholeCamera& c = m.cameras[i];
      st.bind(1, static_cast<int64_t>(i));
      st.bind(2, c.width);
      st.bind(3, c.height);
      const double vals[] = {c.fx,
                             c.fy,
                             c.cx,
                             c.cy,
                             c.distortion.k1,
                             c.distortion.k2,
                             c.distortion.p1,
                             c.distortion.p2,
                             c.distortion.k3};
      for (int j = 0; j < 9; ++j) st.bind(4 + j, vals[j]);
      st.exec();
      st.reset();
    }
  }
  std::vector<const MapKeyframe*> kfs;
  for (const auto& kf : m.keyframes) kfs.push_back(&kf);
  std::sort(kfs.begin(), kfs.end(), [](auto* a, auto* b) { return a->id < b->id; });
  {
    SQLite::Statement st(db, "INSERT INTO keyframes VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
    for (const MapKeyframe* kf : kfs) {
      st.bind(1, kf->id);
      st.bind(2, static_cast<int64_t>(kf->t_ns));
      st.bind(3, kf->camera_id);
      const Eigen::Vector3d& t = kf->T_world_cam.translation();
      const Eigen::Quaterniond& q = kf->T_world_cam.quaternion();
      const double pose[] = {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()};
      for (int j = 0; j < 7; ++j) st.bind(4 + j, pose[j]);
      st.bind(11, kf->parent);
      st.bind(12, static_cast<int64_t>(kf->keypoints.size()));
      const auto kp = keypointBlob(kf->keypoints);
      bindBlob(st, 13, kp.data(), kp.size());
      const cv::Mat desc =
          kf->descriptors.isContinuous() ? kf->descriptors : kf->descriptors.clone();
      bindBlob(st, 14, desc.data, desc.total() * desc.elemSize());
      bindBlob(st, 15, kf->depths.data(), kf->depths.size() * sizeof(float));
      bindBlob(st, 16, kf->thumbnail_jpeg.data(), kf->thumbnail_jpeg.size());
      st.bind(17, kf->segment);
      st.bind(18, kf->segment_start ? 1 : 0);
      st.exec();
      st.reset();
    }
  }
  std::vector<const MapPointData*> pts;
  for (const auto& p : m.points) pts.push_back(&p);
  std::sort(pts.begin(), pts.end(), [](auto* a, auto* b) { return a->id < b->id; });
  {
    SQLite::Statement st(db, "INSERT INTO map_points VALUES(?,?,?,?,?,?,?,?,?,?)");
    SQLite::Statement obs(db, "INSERT INTO observations VALUES(?,?,?)");
    for (const MapPointData* p : pts) {
      st.bind(1, p->id);
      const double vals[] = {p->p_world.x(), p->p_world.y(), p->p_world.z(),  p->normal.x(),
                             p->normal.y(),  p->normal.z(),  p->min_distance, p->max_distance};
      for (int j = 0; j < 8; ++j) st.bind(2 + j, vals[j]);
      bindBlob(st, 10, p->descriptor.data, p->descriptor.total() * p->descriptor.elemSize());
      st.exec();
      st.reset();
      for (const auto& [kf, idx] : p->observations) {
        obs.bind(1, p->id);
        obs.bind(2, kf);
        obs.bind(3, idx);
        obs.exec();
        obs.reset();
      }
    }
  }
  {
    SQLite::Statement st(db, "INSERT INTO covisibility VALUES(?,?,?)");
    for (const auto& e : m.covisibility) {
      st.bind(1, e.kf_a);
      st.bind(2, e.kf_b);
      st.bind(3, e.weight);
      st.exec();
      st.reset();
    }
  }
  if (!m.vocabulary.empty()) {
    SQLite::Statement st(db, "INSERT INTO vocabulary VALUES(0, ?)");
    bindBlob(st, 1, m.vocabulary.data(), m.vocabulary.size());
    st.exec();
  }
  {
    SQLite::Statement st(db, "INSERT INTO places VALUES(?,?)");
    for (const auto& p : m.places) {
      st.bind(1, p.keyframe_id);
      const auto b = bowBlob(p.bow);
      bindBlob(st, 2, b.data(), b.size());
      st.exec();
      st.reset();
    }
  }
  if (!m.floorplan_json.empty()) {
    SQLite::Statement st(db, "INSERT INTO floorplan VALUES(0, ?)");
    st.bind(1, m.floorplan_json);
    st.exec();
  }
}

}  // namespace

std::string MapData::validate() const {
  std::ostringstream os;
  std::set<int64_t> kf_ids;
  std::map<int64_t, size_t> kf_sizes;
  for (const auto& kf : keyframes) {
    const size_t n = kf.keypoints.size();
    if (kf.id < 0) return "keyframe id " + std::to_string(kf.id) + " is negative";
    if (!kf_ids.insert(kf.id).second) return "duplicate keyframe id " + std::to_string(kf.id);
    if (kf.camera_id < 0 || static_cast<size_t>(kf.camera_id) >= cameras.size())
      return "keyframe " + std::to_string(kf.id) + " refers to a missing camera";
    if (!kf.descriptors.empty() && (kf.descriptors.type() != CV_8U || kf.descriptors.cols != 32 ||
                                    static_cast<size_t>(kf.descriptors.rows) != n))
      return "keyframe " + std::to_string(kf.id) + ": descriptors must be " + std::to_string(n) +
             " x 32 CV_8U";
    if (kf.descriptors.empty() && n > 0)
      return "keyframe " + std::to_string(kf.id) + " has keypoints but no descriptors";
    if (!kf.depths.empty() && kf.depths.size() != n)
      return "keyframe " + std::to_string(kf.id) + ": depths size differs from keypoints";
    kf_sizes[kf.id] = n;
  }
  for (const auto& kf : keyframes) {
    if (kf.parent >= 0 && !kf_ids.count(kf.parent))
      return "keyframe " + std::to_string(kf.id) + " has a missing parent";
    if (kf.segment < 0) return "keyframe " + std::to_string(kf.id) + " has a negative segment";
  }
  std::set<int64_t> pt_ids;
  for (const auto& p : points) {
    if (p.id < 0 || !pt_ids.insert(p.id).second)
      return "negative or duplicate point id " + std::to_string(p.id);
    if (!p.descriptor.empty() && (p.descriptor.type() != CV_8U || p.descriptor.total() != 32))
      return "point " + std::to_string(p.id) + ": descriptor must be 1 x 32 CV_8U";
    for (const auto& [kf, idx] : p.observations) {
      auto it = kf_sizes.find(kf);
      if (it == kf_sizes.end())
        return "point " + std::to_string(p.id) + " is observed by missing keyframe " +
               std::to_string(kf);
      if (idx < 0 || static_cast<size_t>(idx) >= it->second)
        return "point " + std::to_string(p.id) + " observation keypoint index out of range";
    }
  }
  std::set<std::pair<int64_t, int64_t>> edges;
  for (const auto& e : covisibility) {
    if (!(e.kf_a < e.kf_b) || !kf_ids.count(e.kf_a) || !kf_ids.count(e.kf_b))
      return "covisibility edge (" + std::to_string(e.kf_a) + ", " + std::to_string(e.kf_b) +
             ") must join two existing keyframes with kf_a < kf_b";
    if (!edges.insert({e.kf_a, e.kf_b}).second) return "duplicate covisibility edge";
  }
  std::set<int64_t> place_ids;
  for (const auto& p : places) {
    if (!kf_ids.count(p.keyframe_id) || !place_ids.insert(p.keyframe_id).second)
      return "place entry for missing or duplicate keyframe " + std::to_string(p.keyframe_id);
  }
  if (!places.empty() && vocabulary.empty()) return "place entries without a vocabulary";
  return {};
}

std::string MapSaveParams::validate() const {
  return max_pages < 0 ? "max_pages must be >= 0" : "";
}

void saveMap(const std::string& path, const MapData& map, const MapSaveParams& params) {
  if (auto err = map.validate(); !err.empty()) throw InputError("map not saved: " + err);
  if (auto err = params.validate(); !err.empty()) throw InputError("MapSaveParams: " + err);
  const fs::path target = fs::absolute(path);
  const std::string tmp = target.string() + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove(tmp, ec);
  try {
    {
      SQLite::Database db(tmp, SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
      // The temporary is discarded on any failure, so it needs no journal.
      db.exec("PRAGMA page_size = 4096; PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF;");
      if (params.max_pages > 0)
        db.exec("PRAGMA max_page_count = " + std::to_string(params.max_pages));
      SQLite::Transaction tx(db);
      writeAll(db, map);
      tx.commit();
    }
    fsyncPath(tmp, false);
    if (std::rename(tmp.c_str(), target.c_str()) != 0)
      throw IoError(std::string("rename failed: ") + std::strerror(errno));
    fsyncPath(target.parent_path().string(), true);
  } catch (const std::exception& e) {
    fs::remove(tmp, ec);
    throw IoError("cannot save map '" + path + "' (" + e.what() +
                  "); any existing file there is unchanged");
  }
}

MapData loadMap(const std::string& path) {
  auto db = detail::openChecked(path);
  MapData m;
  try {
    const int version = detail::schemaVersion(*db);
    {
      SQLite::Statement st(*db, "SELECT key, value FROM meta ORDER BY key");
      while (st.executeStep()) m.meta[st.getColumn(0).getString()] = st.getColumn(1).getString();
    }
    {
      SQLite::Statement st(*db, "SELECT * FROM cameras ORDER BY id");
      while (st.executeStep()) {
        if (st.getColumn(0).getInt64() != static_cast<int64_t>(m.cameras.size()))
          throw InputError("camera ids are not 0..n-1");
        PinholeCamera c;
        c.width = st.getColumn(1).getInt();
        c.height = st.getColumn(2).getInt();
        c.fx = st.getColumn(3).getDouble();
        c.fy = st.getColumn(4).getDouble();
        c.cx = st.getColumn(5).getDouble();
        c.cy = st.getColumn(6).getDouble();
        c.distortion = {st.getColumn(7).getDouble(), st.getColumn(8).getDouble(),
                        st.getColumn(9).getDouble(), st.getColumn(10).getDouble(),
                        st.getColumn(11).getDouble()};
        m.cameras.push_back(c);
      }
    }
    std::map<int64_t, size_t> kf_index;
    {
      SQLite::Statement st(*db, "SELECT * FROM keyframes ORDER BY id");
      while (st.executeStep()) {
        MapKeyframe kf;
        kf.id = st.getColumn(0).getInt64();
        const std::string where = "keyframe " + std::to_string(kf.id) + ": ";
        kf.t_ns = st.getColumn(1).getInt64();
        kf.camera_id = st.getColumn(2).getInt();
        double v[7];
        for (int j = 0; j < 7; ++j) v[j] = st.getColumn(3 + j).getDouble();
        const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
        if (!(std::fabs(q.norm() - 1.0) < 1e-3))
          throw InputError(where + "pose quaternion is not unit length");
        kf.T_world_cam = SE3(q, Eigen::Vector3d(v[0], v[1], v[2]));
        kf.parent = st.getColumn(10).getInt64();
        const int64_t n = st.getColumn(11).getInt64();
        if (n < 0 || n > 1000000) throw InputError(where + "implausible keypoint count");
        const auto kp = blobOf(st.getColumn(12));
        if (kp.size != static_cast<size_t>(n) * kKeypointBytes)
          throw InputError(where + "keypoints blob has the wrong size");
        kf.keypoints.resize(static_cast<size_t>(n));
        for (int64_t i = 0; i < n; ++i) {
          const uint8_t* p = kp.data + i * kKeypointBytes;
          cv::KeyPoint& k = kf.keypoints[static_cast<size_t>(i)];
          k.pt.x = readAt<float>(p);
          k.pt.y = readAt<float>(p + 4);
          k.size = readAt<float>(p + 8);
          k.angle = readAt<float>(p + 12);
          k.response = readAt<float>(p + 16);
          k.octave = readAt<int32_t>(p + 20);
        }
        const auto desc = blobOf(st.getColumn(13));
        if (desc.size != static_cast<size_t>(n) * 32)
          throw InputError(where + "descriptors blob has the wrong size");
        if (n > 0) {
          kf.descriptors.create(static_cast<int>(n), 32, CV_8U);
          std::memcpy(kf.descriptors.data, desc.data, desc.size);
        }
        const auto depth = blobOf(st.getColumn(14));
        if (depth.size != 0 && depth.size != static_cast<size_t>(n) * sizeof(float))
          throw InputError(where + "depths blob has the wrong size");
        kf.depths.resize(depth.size / sizeof(float));
        if (depth.size) std::memcpy(kf.depths.data(), depth.data, depth.size);
        const auto thumb = blobOf(st.getColumn(15));
        kf.thumbnail_jpeg.assign(thumb.data, thumb.data + thumb.size);
        if (version >= 2) {  // version 1 has no segments: all keyframes in segment 0
          kf.segment = st.getColumn(16).getInt();
          kf.segment_start = st.getColumn(17).getInt() != 0;
        }
        kf.point_ids.assign(static_cast<size_t>(n), -1);
        kf_index[kf.id] = m.keyframes.size();
        m.keyframes.push_back(std::move(kf));
      }
    }
    {
      SQLite::Statement st(*db, "SELECT * FROM map_points ORDER BY id");
      while (st.executeStep()) {
        MapPointData p;
        p.id = st.getColumn(0).getInt64();
        double v[8];
        for (int j = 0; j < 8; ++j) v[j] = st.getColumn(1 + j).getDouble();
        p.p_world = {v[0], v[1], v[2]};
        p.normal = {v[3], v[4], v[5]};
        p.min_distance = v[6];
        p.max_distance = v[7];
        const auto d = blobOf(st.getColumn(9));
        if (d.size != 0 && d.size != 32)
          throw InputError("point " + std::to_string(p.id) + ": descriptor is not 32 bytes");
        if (d.size) {
          p.descriptor.create(1, 32, CV_8U);
          std::memcpy(p.descriptor.data, d.data, 32);
        }
        m.points.push_back(std::move(p));
      }
    }
    {
      std::map<int64_t, size_t> pt_index;
      for (size_t i = 0; i < m.points.size(); ++i) pt_index[m.points[i].id] = i;
      SQLite::Statement st(*db, "SELECT * FROM observations ORDER BY point_id, keyframe_id");
      while (st.executeStep()) {
        const int64_t pid = st.getColumn(0).getInt64(), kid = st.getColumn(1).getInt64();
        const int idx = st.getColumn(2).getInt();
        auto pi = pt_index.find(pid);
        auto ki = kf_index.find(kid);
        if (pi == pt_index.end() || ki == kf_index.end())
          throw InputError("observation of point " + std::to_string(pid) + " by keyframe " +
                           std::to_string(kid) + " refers to a missing row");
        MapKeyframe& kf = m.keyframes[ki->second];
        if (idx < 0 || static_cast<size_t>(idx) >= kf.point_ids.size())
          throw InputError("observation keypoint index out of range");
        m.points[pi->second].observations[kid] = idx;
        kf.point_ids[static_cast<size_t>(idx)] = pid;
      }
    }
    {
      SQLite::Statement st(*db, "SELECT * FROM covisibility ORDER BY kf_a, kf_b");
      while (st.executeStep())
        m.covisibility.push_back(
            {st.getColumn(0).getInt64(), st.getColumn(1).getInt64(), st.getColumn(2).getInt()});
    }
    {
      SQLite::Statement st(*db, "SELECT data FROM vocabulary WHERE id = 0");
      if (st.executeStep()) {
        const auto b = blobOf(st.getColumn(0));
        m.vocabulary.assign(b.data, b.data + b.size);
      }
    }
    {
      SQLite::Statement st(*db, "SELECT keyframe_id, bow FROM places ORDER BY keyframe_id");
      while (st.executeStep()) {
        PlaceEntry e;
        e.keyframe_id = st.getColumn(0).getInt64();
        const auto b = blobOf(st.getColumn(1));
        if (b.size % 8 != 0) throw InputError("place entry blob has the wrong size");
        for (size_t i = 0; i < b.size; i += 8)
          e.bow.entries.emplace_back(readAt<uint32_t>(b.data + i), readAt<float>(b.data + i + 4));
        m.places.push_back(std::move(e));
      }
    }
    {
      SQLite::Statement st(*db, "SELECT json FROM floorplan WHERE id = 0");
      if (st.executeStep()) m.floorplan_json = st.getColumn(0).getString();
    }
  } catch (const InputError& e) {
    throw InputError("map '" + path + "' is inconsistent: " + e.what());
  } catch (const SQLite::Exception& e) {
    throw InputError("map '" + path + "' cannot be read: " + e.what());
  }
  if (auto err = m.validate(); !err.empty())
    throw InputError("map '" + path + "' is inconsistent: " + err);
  return m;
}

}  // namespace wayfinder::map
