// End-to-end checks of `wayfinder eval` on the bundled sample; skipped when the app has not
// been built into the same build directory.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include "wf_paths.h"

using ::testing::HasSubstr;
namespace fs = std::filesystem;

namespace {

struct AppRun {
  int code = -1;
  std::string out;
};

AppRun run(const std::string& args) {
  const std::string cmd = std::string(WAYFINDER_BINARY_DIR) + "/wayfinder " + args + " 2>&1";
  AppRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

const std::string kSample = std::string(WAYFINDER_SOURCE_DIR) + "/data/sample/";

}  // namespace

#define REQUIRE_APP()                                                \
  if (!fs::exists(std::string(WAYFINDER_BINARY_DIR) + "/wayfinder")) \
  GTEST_SKIP() << "wayfinder not built in " << WAYFINDER_BINARY_DIR << "; skipping"

TEST(EvalCli, AteAndRpeOnTheBundledSample) {
  REQUIRE_APP();
  const std::string gt = kSample + "freiburg1_xyz-groundtruth.txt";
  const std::string est = kSample + "freiburg1_xyz-rgbdslam.txt";
  const AppRun ate = run("eval ate " + gt + " " + est);
  EXPECT_EQ(ate.code, 0) << ate.out;
  EXPECT_THAT(ate.out, HasSubstr("ATE RMSE 0.013473 m (786 pairs"));
  const AppRun rpe = run("eval rpe " + gt + " " + est + " --json");
  ASSERT_EQ(rpe.code, 0) << rpe.out;
  const nlohmann::json j = nlohmann::json::parse(rpe.out);
  EXPECT_NEAR(j["rpe"]["trans"]["rmse"].get<double>(), 0.021554, 1e-6);
  EXPECT_NEAR(j["rpe"]["rot_deg"]["rmse"].get<double>(), 0.934480, 1e-6);
  const fs::path report = fs::temp_directory_path() / "wf_cli_report" / "r.html";
  fs::remove_all(report.parent_path());
  const AppRun rep = run("eval ate " + gt + " " + est + " --report " + report.string());
  EXPECT_EQ(rep.code, 0) << rep.out;
  EXPECT_GT(fs::file_size(report), 10000u);
  fs::remove_all(report.parent_path());
}

TEST(EvalCli, BadInputExitsOneWithAMessage) {
  REQUIRE_APP();
  const std::string gt = kSample + "freiburg1_xyz-groundtruth.txt";
  const fs::path far = fs::temp_directory_path() / "wf_cli_far.txt";
  std::ofstream(far) << "1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n3 0 1 0 0 0 0 1\n";
  const AppRun r = run("eval ate " + gt + " " + far.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("wayfinder: error: no estimate pose lies within 0.02 s"));
  const AppRun a = run("eval ate " + gt + " " + far.string() + " --align affine");
  EXPECT_EQ(a.code, 1);
  EXPECT_THAT(a.out, HasSubstr("unknown alignment 'affine'"));
  fs::remove(far);
}
