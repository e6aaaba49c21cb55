// POST /api/voice end to end: espeak-ng synthesizes a spoken command, the server decodes it
// with the nav layer's pocketsphinx grammar and acts on it for that session.
// Eigen (via the floor plan) before httplib.h: <resolv.h>, which httplib pulls in, defines a
// macro `_res` that breaks Eigen's headers.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <wayfinder/map/floorplan.h>
#include <wayfinder/nav/speech.h>
#include <wayfinder/server/nav_guide.h>
#include <wayfinder/server/nav_voice.h>
#include <wayfinder/server/phone_server.h>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
// clang-format off
#include <httplib.h>
#include "wf_paths.h"
// clang-format on

using namespace wayfinder;
using namespace wayfinder::server;
using nlohmann::json;

namespace {
std::string spokenWav(const std::string& text) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("wf_voice_" + std::to_string(getpid()) + ".wav"))
          .string();
  nav::SpeechSynthesizer().writeWav(path, text);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  std::filesystem::remove(path);
  return ss.str();
}
}  // namespace

TEST(Voice, SpokenDestinationStartsARouteForThatSession) {
  signal(SIGPIPE, SIG_IGN);
  std::unique_ptr<NavVoiceRecognizer> asr;
  try {
    asr = std::make_unique<NavVoiceRecognizer>();
  } catch (const IoError& e) {
    GTEST_SKIP() << "no pocketsphinx model: " << e.what();
  }
  auto plan = std::make_shared<const map::FloorPlan>(
      map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/office.json"));
  NavGuideFactory factory(plan);
  PhoneServerParams p;
  p.port = 0;
  p.web_root = std::string(WAYFINDER_SOURCE_DIR) + "/web";
  p.threads = 8;
  p.max_streams = 4;
  PhoneServer server(p, factory, asr.get());
  const int port = server.bind();
  std::thread runner([&] { server.run(); });
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(20, 0);

  auto r = c.Post("/api/voice", spokenWav("destination three zero five"), "audio/wav");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json j = json::parse(r->body);
  EXPECT_EQ(j.at("action"), "route") << r->body;
  EXPECT_EQ(j.at("destination"), "305") << r->body;
  EXPECT_EQ(j.at("route").at("destination_name"), "Room 305") << r->body;
  const httplib::Headers same = {{"X-Wayfinder-Session", j.at("session").get<std::string>()}};
  EXPECT_TRUE(json::parse(c.Get("/api/status", same)->body).at("guiding").get<bool>());

  auto stop = c.Post("/api/voice", same, spokenWav("stop"), "audio/wav");
  ASSERT_TRUE(stop);
  EXPECT_EQ(json::parse(stop->body).at("action"), "stop") << stop->body;
  EXPECT_FALSE(json::parse(c.Get("/api/status", same)->body).at("guiding").get<bool>());

  auto bad = c.Post("/api/voice", same, "not a wav file", "audio/wav");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  server.stop();
  runner.join();
}
