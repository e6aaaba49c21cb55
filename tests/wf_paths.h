#pragma once
// Where the checkout, its build tree and the built `wayfinder` are, for tests and
// benchmarks. They are set in one file generated per build tree (wf_paths.cpp, see
// cmake/Wayfinder.cmake) rather than as compile definitions on every test file: an
// absolute path in the definitions made every test object differ between checkouts, so
// ccache could share none of them between git worktrees.

namespace wayfinder::test {
extern const char* const kSourceDir;
extern const char* const kBinaryDir;
extern const char* const kWayfinderExe;
}  // namespace wayfinder::test

#define WAYFINDER_SOURCE_DIR (::wayfinder::test::kSourceDir)
#define WAYFINDER_BINARY_DIR (::wayfinder::test::kBinaryDir)
#define WAYFINDER_EXE (::wayfinder::test::kWayfinderExe)
