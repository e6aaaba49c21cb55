#pragma once
// Shared by map_file.cpp and map_file_info.cpp; not part of the public interface.

#include <SQLiteCpp/SQLiteCpp.h>

#include <cstdint>
#include <memory>
#include <string>

namespace wayfinder::map::detail {

/// A column's blob bytes (valid while the statement row is).
struct BlobView {
  const uint8_t* data = nullptr;
  size_t size = 0;
};
inline BlobView blobOf(const SQLite::Column& c) {
  return {static_cast<const uint8_t*>(c.getBlob()), static_cast<size_t>(c.getBytes())};
}

/// Opens a map read-only after checking, in order: the file exists (IoError), it is an
/// SQLite database (InputError), it is not truncated, it passes PRAGMA quick_check, it has a
/// schema_version from kOldestReadableMapSchemaVersion to kMapSchemaVersion (InputError naming
/// the versions otherwise).
std::unique_ptr<SQLite::Database> openChecked(const std::string& path);

/// The schema version of a database openChecked accepted.
int schemaVersion(SQLite::Database& db);

/// 64-bit FNV-1a hash.
uint64_t fnv1a(const void* data, size_t n);

}  // namespace wayfinder::map::detail
