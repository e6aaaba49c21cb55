#pragma once
// Where the real data lives for tests: $WAYFINDER_DATA, else ../shared/data beside the
// source tree. Tests that need it call WF_REQUIRE_DATA("subdir") and skip when absent.

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include "wf_paths.h"

namespace wayfinder::test {

/// The real-data directory, or empty when it is not present.
inline std::optional<std::string> realDataDir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("WAYFINDER_DATA"); env && *env && fs::is_directory(env))
    return std::string(env);
  const fs::path beside = fs::path(WAYFINDER_SOURCE_DIR) / ".." / "shared" / "data";
  if (fs::is_directory(beside)) return fs::canonical(beside).string();
  return std::nullopt;
}

/// Path of a fixture under tests/data/.
inline std::string fixture(const std::string& rel) {
  return std::string(WAYFINDER_SOURCE_DIR) + "/tests/data/" + rel;
}

}  // namespace wayfinder::test

/// Skips the current test with a clear message when real data `sub` is absent;
/// otherwise declares `std::string data_path` = <data dir>/<sub>.
#define WF_REQUIRE_DATA(sub)                                                            \
  const auto wf_data_dir_ = ::wayfinder::test::realDataDir();                           \
  if (!wf_data_dir_ || !std::filesystem::exists(*wf_data_dir_ + "/" + (sub)))           \
    GTEST_SKIP() << "real data '" << (sub) << "' not found (set WAYFINDER_DATA or put " \
                 << "../shared/data beside the checkout); skipping";                    \
  const std::string data_path = *wf_data_dir_ + "/" + (sub)
