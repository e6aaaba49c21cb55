// The real `wayfinder serve` process: starts, serves, and stops cleanly on SIGINT even with
// an event stream open; user errors exit 1 with a message.
// Eigen (via map_file.h) before httplib.h, whose <resolv.h> defines a macro `_res`.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wayfinder/map/map_file.h>
// clang-format off
#include <httplib.h>
// clang-format on

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>
#include "wf_paths.h"

using namespace std::chrono_literals;

namespace {

struct Child {
  pid_t pid = -1;
  int err_fd = -1;  ///< read end of the child's stderr
};

Child spawnServe(const std::vector<std::string>& extra, bool with_plan = true) {
  std::vector<std::string> args = {WAYFINDER_EXE, "serve", "--no-voice", "--web",
                                   std::string(WAYFINDER_SOURCE_DIR) + "/web"};
  if (with_plan) {
    args.push_back("--plan");
    args.push_back(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json");
  }
  args.insert(args.end(), extra.begin(), extra.end());
  int fds[2];
  EXPECT_EQ(pipe(fds), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], 2);
    close(fds[0]);
    close(fds[1]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(fds[1]);
  return {pid, fds[0]};
}

/// Reads the child's stderr until `pattern` matches or the time is up.
std::string readUntil(int fd, const std::regex& pattern, std::chrono::milliseconds limit) {
  std::string text;
  const auto end = std::chrono::steady_clock::now() + limit;
  char buf[512];
  while (std::chrono::steady_clock::now() < end && !std::regex_search(text, pattern)) {
    fd_set set;
    FD_ZERO(&set);
    FD_SET(fd, &set);
    timeval tv = {0, 50'000};
    if (select(fd + 1, &set, nullptr, nullptr, &tv) > 0) {
      const ssize_t n = read(fd, buf, sizeof buf);
      if (n <= 0) break;
      text.append(buf, static_cast<size_t>(n));
    }
  }
  return text;
}

/// Waits for the child; returns its wait status, or -1 on timeout (then kills it).
int waitFor(pid_t pid, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(pid, &status, WNOHANG) == pid) return status;
    std::this_thread::sleep_for(10ms);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;
}

}  // namespace

TEST(ServeCli, SigintStopsCleanlyWithAnOpenStream) {
  signal(SIGPIPE, SIG_IGN);
  Child c = spawnServe({"--listen", "127.0.0.1:0", "--time-scale", "5"});
  ASSERT_GT(c.pid, 0);
  std::string log = readUntil(c.err_fd, std::regex("listening on http://127.0.0.1:(\\d+)/"), 10s);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(log, m, std::regex("listening on http://127.0.0.1:(\\d+)/")))
      << log;
  const int port = std::stoi(m[1]);

  httplib::Client api("127.0.0.1", port);
  auto route = api.Post("/api/route", R"({"to":"Room 305"})", "application/json");
  ASSERT_TRUE(route);
  ASSERT_EQ(route->status, 200) << route->body;
  const std::string session = route->get_header_value("X-Wayfinder-Session");
  std::atomic<int> events{0};
  std::thread stream([&] {
    httplib::Client c2("127.0.0.1", port);
    c2.set_read_timeout(20, 0);
    c2.Get("/api/events", {{"X-Wayfinder-Session", session}}, [&](const char* d, size_t n) {
      if (std::string(d, n).find("data: ") != std::string::npos) ++events;
      return true;
    });
  });
  for (int i = 0; i < 200 && events.load() == 0; ++i) std::this_thread::sleep_for(25ms);
  EXPECT_GT(events.load(), 0) << "no guidance event arrived";

  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(c.pid, SIGINT), 0);
  const int status = waitFor(c.pid, 10s);
  const auto took = std::chrono::steady_clock::now() - t0;
  stream.join();  // the stream ended because the server closed it
  log += readUntil(c.err_fd, std::regex("stopped"), 1s);
  close(c.err_fd);
  ASSERT_NE(status, -1) << "server did not exit within 10 s of SIGINT";
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_LT(took, 3s) << std::chrono::duration<double>(took).count() << " s";
  EXPECT_NE(log.find("wayfinder serve: stopped"), std::string::npos) << log;
}

TEST(ServeCli, UserErrorsExitOneWithAMessage) {
  struct Case {
    std::vector<std::string> args;
    const char* says;
  };
  for (const Case& k : {Case{{"--listen", "nonsense"}, "--listen must be HOST:PORT"},
                        Case{{"--source", "camera:0"}, "only the simulated walker"},
                        Case{{"--source", "sim:fast"}, "bad walking speed"},
                        Case{{"--start", "nowhere"}, "neither a node nor a destination"},
                        Case{{"--listen", "203.0.113.9:8080"}, "cannot listen"}}) {
    Child c = spawnServe(k.args);
    const std::string log = readUntil(c.err_fd, std::regex("error: [^\\n]*\\n"), 10s);
    const int status = waitFor(c.pid, 10s);
    close(c.err_fd);
    ASSERT_NE(status, -1) << k.says;
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << k.says << ": " << log;
    EXPECT_NE(log.find("wayfinder: error: "), std::string::npos) << log;
    EXPECT_NE(log.find(k.says), std::string::npos) << log;
  }
}

TEST(ServeCli, ServesTheFloorPlanStoredInAMapFile) {
  namespace fs = std::filesystem;
  const std::string path =
      (fs::temp_directory_path() / ("wf_serve_" + std::to_string(getpid()) + ".wfmap")).string();
  wayfinder::map::MapData data;
  data.meta["name"] = "office test";
  std::ifstream in(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/library.json");
  std::ostringstream ss;
  ss << in.rdbuf();
  data.floorplan_json = ss.str();
  wayfinder::map::saveMap(path, data);

  Child c = spawnServe({"--map", path, "--listen", "127.0.0.1:0"}, /*with_plan=*/false);
  const std::regex listening("listening on http://127.0.0.1:(\\d+)/");
  const std::string log = readUntil(c.err_fd, listening, 10s);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(log, m, listening)) << log;
  EXPECT_NE(log.find("library"), std::string::npos) << log;
  kill(c.pid, SIGINT);
  EXPECT_EQ(waitFor(c.pid, 10s), 0);
  close(c.err_fd);
  fs::remove(path);

  Child both = spawnServe({"--map", path});  // --plan and --map together
  const std::string err = readUntil(both.err_fd, std::regex("error: [^\\n]*\\n"), 10s);
  EXPECT_NE(waitFor(both.pid, 10s), 0);
  close(both.err_fd);
  EXPECT_NE(err.find("either --map"), std::string::npos) << err;
}
