// Map file checks on open, summary (`wayfinder map info`), table dump, thumbnails.
#include <wayfinder/map/map_file.h>

#include <wayfinder/core/error.h>
#include <wayfinder/place/vocabulary.h>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "map_file_internal.h"

namespace wayfinder::map {

namespace fs = std::filesystem;

namespace detail {

uint64_t fnv1a(const void* data, size_t n) {
  const auto* p = static_cast<const uint8_t*>(data);
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

namespace {
uint32_t be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}
}  // namespace

std::unique_ptr<SQLite::Database> openChecked(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError("map file '" + path + "' does not exist");
  if (!fs::is_regular_file(path, ec)) throw IoError("'" + path + "' is not a file");
  const auto file_size = static_cast<uint64_t>(fs::file_size(path, ec));
  uint8_t header[100] = {};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("cannot read map file '" + path + "'");
    in.read(reinterpret_cast<char*>(header), sizeof(header));
    if (in.gcount() < static_cast<std::streamsize>(sizeof(header)) ||
        std::memcmp(header, "SQLite format 3", 16) != 0) {
      throw InputError("'" + path + "' is not a wayfinder map (not an SQLite database" +
                       std::string(file_size < 100
                                       ? ", or truncated to " + std::to_string(file_size) + " bytes"
                                       : "") +
                       ")");
    }
  }
  // Header: page size at 16 (1 means 65536), page count at 28, valid when the change
  // counter (24) equals version-valid-for (92).
  uint32_t page_size = (uint32_t{header[16]} << 8) | header[17];
  if (page_size == 1) page_size = 65536;
  const uint32_t pages = be32(header + 28);
  if (be32(header + 24) == be32(header + 92) && pages > 0 &&
      file_size < static_cast<uint64_t>(page_size) * pages) {
    throw InputError("map '" + path + "' is truncated: " + std::to_string(file_size) +
                     " bytes, its header says " +
                     std::to_string(static_cast<uint64_t>(page_size) * pages));
  }
  std::unique_ptr<SQLite::Database> db;
  try {
    db = std::make_unique<SQLite::Database>(path, SQLite::OPEN_READONLY);
    SQLite::Statement check(*db, "PRAGMA quick_check(1)");
    if (check.executeStep()) {
      const std::string res = check.getColumn(0).getString();
      if (res != "ok") throw InputError("map '" + path + "' is damaged: " + res);
    }
    if (!db->tableExists("schema_version"))
      throw InputError("'" + path + "' is an SQLite file but not a wayfinder map " +
                       "(no schema_version table)");
    SQLite::Statement v(*db, "SELECT version FROM schema_version");
    if (!v.executeStep()) throw InputError("map '" + path + "' has an empty schema_version");
    const int64_t version = v.getColumn(0).getInt64();
    if (version < kOldestReadableMapSchemaVersion || version > kMapSchemaVersion) {
      throw InputError(
          "map '" + path + "' has schema version " + std::to_string(version) +
          "; this wayfinder reads versions " + std::to_string(kOldestReadableMapSchemaVersion) +
          " to " + std::to_string(kMapSchemaVersion) + " (rebuild the map with `wayfinder map`)");
    }
  } catch (const SQLite::Exception& e) {
    throw InputError("map '" + path + "' is damaged or not a map: " + e.what());
  }
  return db;
}

int schemaVersion(SQLite::Database& db) {
  return db.execAndGet("SELECT version FROM schema_version").getInt();
}

}  // namespace detail

MapSummary readMapSummary(const std::string& path) {
  auto db = detail::openChecked(path);
  MapSummary s;
  s.schema_version = detail::schemaVersion(*db);
  s.file_bytes = static_cast<int64_t>(fs::file_size(path));
  try {
    auto count = [&](const char* sql) { return db->execAndGet(sql).getInt64(); };
    {
      SQLite::Statement st(*db, "SELECT key, value FROM meta ORDER BY key");
      while (st.executeStep()) s.meta[st.getColumn(0).getString()] = st.getColumn(1).getString();
    }
    s.cameras = count("SELECT count(*) FROM cameras");
    s.keyframes = count("SELECT count(*) FROM keyframes");
    s.keypoints = count("SELECT coalesce(sum(num_keypoints), 0) FROM keyframes");
    s.points = count("SELECT count(*) FROM map_points");
    s.observations = count("SELECT count(*) FROM observations");
    s.covisibility_edges = count("SELECT count(*) FROM covisibility");
    s.places = count("SELECT count(*) FROM places");
    s.segments = s.schema_version >= 2 ? count("SELECT count(DISTINCT segment) FROM keyframes")
                                       : (s.keyframes > 0 ? 1 : 0);
    s.vocabulary_bytes = count("SELECT coalesce(sum(length(data)), 0) FROM vocabulary");
    s.floorplan_bytes = count("SELECT coalesce(sum(length(json)), 0) FROM floorplan");
    {
      SQLite::Statement st(*db, "SELECT data FROM vocabulary WHERE id = 0");
      if (st.executeStep()) {
        const auto b = detail::blobOf(st.getColumn(0));
        try {
          s.vocabulary_words =
              static_cast<int64_t>(place::Vocabulary::deserialize(b.data, b.size).wordCount());
        } catch (const InputError& e) {
          throw InputError("map '" + path + "': stored " + e.what());
        }
      }
    }
    {
      SQLite::Statement st(*db, "SELECT t_ns, tx, ty, tz FROM keyframes ORDER BY id");
      bool first = true;
      Eigen::Vector3d prev = Eigen::Vector3d::Zero();
      int64_t t0 = 0, t1 = 0;
      while (st.executeStep()) {
        const Eigen::Vector3d c(st.getColumn(1).getDouble(), st.getColumn(2).getDouble(),
                                st.getColumn(3).getDouble());
        const int64_t t = st.getColumn(0).getInt64();
        if (first) {
          s.min_corner = s.max_corner = c;
          t0 = t;
          first = false;
        } else {
          s.route_length_m += (c - prev).norm();
          s.min_corner = s.min_corner.cwiseMin(c);
          s.max_corner = s.max_corner.cwiseMax(c);
        }
        t1 = t;
        prev = c;
      }
      s.duration_s = nsToSeconds(t1 - t0);
    }
  } catch (const SQLite::Exception& e) {
    throw InputError("map '" + path + "' cannot be read: " + e.what());
  }
  return s;
}

std::string MapSummary::toText() const {
  std::ostringstream os;
  os << "schema version  " << schema_version << "\n";
  os << "file size       " << file_bytes << " bytes (" << std::fixed;
  os.precision(2);
  os << file_bytes / 1048576.0 << " MiB)\n";
  for (const auto& [k, v] : meta) os << "meta " << k << " = " << v << "\n";
  os << "cameras         " << cameras << "\n";
  os << "keyframes       " << keyframes << " (" << keypoints << " keypoints, " << segments
     << (segments == 1 ? " segment" : " segments") << ")\n";
  os << "map points      " << points << " (" << observations << " observations)\n";
  os << "covisibility    " << covisibility_edges << " edges\n";
  os << "places          " << places << " (vocabulary " << vocabulary_bytes << " bytes, "
     << vocabulary_words << " words)\n";
  os << "floor plan      "
     << (floorplan_bytes ? std::to_string(floorplan_bytes) + " bytes" : std::string("none"))
     << "\n";
  os << "route length    " << route_length_m << " m over " << duration_s << " s\n";
  os << "extent          [" << min_corner.x() << ", " << min_corner.y() << ", " << min_corner.z()
     << "] .. [" << max_corner.x() << ", " << max_corner.y() << ", " << max_corner.z() << "] m\n";
  if (route_length_m > 0)
    os << "size per metre  " << file_bytes / 1024.0 / route_length_m << " KiB/m\n";
  return os.str();
}

std::string dumpMapTables(const std::string& path) {
  auto db = detail::openChecked(path);
  static const char* kTables[][2] = {{"schema_version", "version"},
                                     {"meta", "key"},
                                     {"cameras", "id"},
                                     {"keyframes", "id"},
                                     {"map_points", "id"},
                                     {"observations", "point_id, keyframe_id"},
                                     {"covisibility", "kf_a, kf_b"},
                                     {"vocabulary", "id"},
                                     {"places", "keyframe_id"},
                                     {"floorplan", "id"}};
  std::ostringstream os;
  char buf[64];
  try {
    for (const auto& [table, order] : kTables) {
      os << "## " << table << "\n";
      SQLite::Statement st(*db, std::string("SELECT * FROM ") + table + " ORDER BY " + order);
      while (st.executeStep()) {
        for (int c = 0; c < st.getColumnCount(); ++c) {
          const SQLite::Column col = st.getColumn(c);
          if (c) os << "|";
          if (col.isNull()) {
            os << "NULL";
          } else if (col.isInteger()) {
            os << col.getInt64();
          } else if (col.isFloat()) {
            std::snprintf(buf, sizeof(buf), "%.17g", col.getDouble());
            os << buf;
          } else if (col.isBlob()) {
            std::snprintf(buf, sizeof(buf), "blob[%d]:%016" PRIx64, col.getBytes(),
                          detail::fnv1a(col.getBlob(), static_cast<size_t>(col.getBytes())));
            os << buf;
          } else {
            os << col.getString();
          }
        }
        os << "\n";
      }
    }
  } catch (const SQLite::Exception& e) {
    throw InputError("map '" + path + "' cannot be read: " + e.what());
  }
  return os.str();
}

std::vector<uint8_t> makeThumbnail(const cv::Mat& image, int width, int quality) {
  WF_ASSERT(!image.empty() && width > 0, "makeThumbnail needs an image and width > 0");
  cv::Mat small;
  const int height = std::max(
      1, static_cast<int>(std::lround(image.rows * static_cast<double>(width) / image.cols)));
  cv::resize(image, small, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  std::vector<uint8_t> out;
  cv::imencode(".jpg", small, out, {cv::IMWRITE_JPEG_QUALITY, quality});
  return out;
}

}  // namespace wayfinder::map
