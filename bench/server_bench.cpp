// Load on the phone server: N concurrent Server-Sent Event streams on loopback for S
// seconds, every session guided and emitting 10 events/s; counts dropped events (gaps in
// each stream's sequence numbers, queue overflows) and measures event-to-delivery latency
// (queued by the ticker -> parsed by the client; same process, steady clock).
// The guide is synthetic so that only the server is measured. Args: {streams, seconds};
// WF_BENCH_SECONDS overrides the 60 s run, e.g. WF_BENCH_SECONDS=10 for a quick look.
#include <benchmark/benchmark.h>
#include <httplib.h>
#include <signal.h>

#include <wayfinder/server/phone_server.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include "wf_paths.h"

using namespace wayfinder;
using namespace wayfinder::server;

namespace {

TimeNs steadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// One event per tick while guiding.
class TickGuide : public SessionGuide {
 public:
  RouteSummary startRoute(const std::string& to) override {
    guiding_ = true;
    return {to, to, 10.0, 0, to};
  }
  void stop() override { guiding_ = false; }
  GuideStatus status() const override { return {}; }
  std::vector<GuideEvent> tick(TimeNs now) override {
    if (!guiding_) return {};
    GuideEvent e;
    e.t_ns = now;
    e.kind = "instruction";
    e.text = "In 6 metres, turn left.";
    e.haptic = "left";
    e.vibrate = {200, 100, 200};
    return {e};
  }

 private:
  bool guiding_ = false;
};

class TickFactory : public GuideFactory {
 public:
  std::vector<DestinationInfo> destinations() const override {
    return {{"a", "A", "room", "", ""}};
  }
  std::unique_ptr<SessionGuide> create(TimeNs) override { return std::make_unique<TickGuide>(); }
};

struct StreamResult {
  int64_t events = 0, gaps = 0;
  std::vector<double> latency_ms;
  std::atomic<bool> connected{false};
};

void runStream(int port, std::atomic<bool>* stop, StreamResult* out) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(10, 0);
  auto s = c.Post("/api/session");
  if (!s || s->status != 200) return;
  const std::string id = nlohmann::json::parse(s->body).at("session");
  const httplib::Headers h = {{"X-Wayfinder-Session", id}};
  std::string buf;
  int64_t last_seq = 0;
  c.Get("/api/events", h, [&](const char* data, size_t len) {
    if (!out->connected) {
      out->connected = true;
      httplib::Client c2("127.0.0.1", port);
      c2.Post("/api/route", h, R"({"to":"a"})", "application/json");
    }
    buf.append(data, len);
    size_t at;
    while ((at = buf.find("\n\n")) != std::string::npos) {
      const size_t d = buf.find("data: ");
      if (d != std::string::npos && d < at) {
        const auto j = nlohmann::json::parse(buf.substr(d + 6, at - d - 6));
        const int64_t seq = j.at("seq");
        out->gaps += seq - last_seq - 1;
        last_seq = seq;
        ++out->events;
        out->latency_ms.push_back((steadyNs() - j.at("emitted_ns").get<int64_t>()) * 1e-6);
      }
      buf.erase(0, at + 2);
    }
    return !stop->load();
  });
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

void BM_EventStreams(benchmark::State& state) {
  signal(SIGPIPE, SIG_IGN);
  const int streams = static_cast<int>(state.range(0));
  double seconds = static_cast<double>(state.range(1));
  if (const char* env = std::getenv("WF_BENCH_SECONDS"); env && state.range(1) >= 60)
    seconds = std::atof(env);
  for (auto _ : state) {
    TickFactory factory;
    PhoneServerParams p;
    p.port = 0;
    p.web_root = std::string(WAYFINDER_SOURCE_DIR) + "/web";
    p.threads = streams + 32;
    p.max_streams = streams + 8;
    p.tick_ms = 100;
    PhoneServer server(p, factory);
    const int port = server.bind();
    std::thread runner([&] { server.run(); });
    std::atomic<bool> stop{false};
    std::vector<StreamResult> results(streams);
    std::vector<std::thread> clients;
    for (int i = 0; i < streams; ++i)
      clients.emplace_back(runStream, port, &stop, &results[static_cast<size_t>(i)]);
    // The listen backlog is small: connections trickle in; measure once all are up.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < deadline &&
           std::count_if(results.begin(), results.end(),
                         [](const StreamResult& r) { return r.connected.load(); }) < streams)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const auto st = server.stats();  // before the clients hang up
    stop = true;
    for (auto& t : clients) t.join();
    server.stop();
    runner.join();

    std::vector<double> all;
    int64_t events = 0, gaps = 0, connected = 0;
    for (const auto& r : results) {
      events += r.events;
      gaps += r.gaps;
      connected += r.connected;
      all.insert(all.end(), r.latency_ms.begin(), r.latency_ms.end());
    }
    state.counters["streams_connected"] = static_cast<double>(connected);
    state.counters["events"] = static_cast<double>(events);
    state.counters["dropped"] = static_cast<double>(gaps);
    state.counters["p50_ms"] = percentile(all, 0.50);
    state.counters["p99_ms"] = percentile(all, 0.99);
    state.counters["max_ms"] = all.empty() ? 0 : *std::max_element(all.begin(), all.end());
    state.counters["write_failures"] = static_cast<double>(st.write_failures);
    state.counters["server_sent"] = static_cast<double>(st.events_sent);
    std::printf(
        "streams %d for %.0f s: %lld connected, %lld events, %lld dropped, "
        "latency p50 %.2f ms, p99 %.2f ms, max %.2f ms\n",
        streams, seconds, static_cast<long long>(connected), static_cast<long long>(events),
        static_cast<long long>(gaps), percentile(all, 0.5), percentile(all, 0.99),
        state.counters["max_ms"].value);
  }
}
// Baseline: one stream for 10 s; the load: 50 streams for 60 s.
BENCHMARK(BM_EventStreams)
    ->Args({1, 10})
    ->Args({50, 60})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
