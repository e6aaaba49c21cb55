// Simulator speed: rasterization alone (office, 5 people, 640x480), the sensor models, and
// PNG encoding of one frame. Report the median of repetitions; CPU time is per core.
#include <benchmark/benchmark.h>

#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/sequence.h>
#include "wf_paths.h"

namespace ws = wayfinder::sim;

namespace {

struct World {
  wayfinder::map::FloorPlan plan;
  ws::PlannedPath path;
  std::unique_ptr<ws::SimWorld> world;
  ws::SequenceParams params;
  explicit World(const std::string& preset, int people) {
    const ws::Preset* p = ws::findPreset(preset);
    plan = wayfinder::map::loadFloorPlan(std::string(WAYFINDER_SOURCE_DIR) + "/data/buildings/" +
                                         p->building + ".json");
    path = ws::planPath(plan, *p, 1);
    params.people = people;
    world = ws::SimWorld::make(plan, path, params);
  }
};

World& office() {
  static World w("office_walk", 5);
  return w;
}

void BM_RenderOffice5People(benchmark::State& state) {
  World& w = office();
  const double dur = w.world->duration();
  int i = 0;
  for (auto _ : state) {
    const auto& fb = w.world->render(std::fmod(0.37 * i++, dur));
    benchmark::DoNotOptimize(fb.color.data);
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderOffice5People)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_RenderStation40People(benchmark::State& state) {
  static World w("station_crowd", 40);
  const double dur = w.world->duration();
  int i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(w.world->render(std::fmod(0.37 * i++, dur)).color.data);
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderStation40People)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_SensorModels(benchmark::State& state) {
  World& w = office();
  const auto& fb = w.world->render(5.0);
  const ws::SensorModel sensor(w.params.camera, {}, {}, 1);
  int64_t i = 0;
  for (auto _ : state) {
    cv::Mat c = sensor.colorImage(fb, i, 0.1 * i, Eigen::Vector2d(30, 0));
    cv::Mat d = sensor.depthImage(fb, i++);
    benchmark::DoNotOptimize(c.data);
    benchmark::DoNotOptimize(d.data);
  }
}
BENCHMARK(BM_SensorModels)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_PngEncodeFrame(benchmark::State& state) {
  World& w = office();
  const auto& fb = w.world->render(5.0);
  const ws::SensorModel sensor(w.params.camera, {}, {}, 1);
  const cv::Mat c = sensor.colorImage(fb, 0, 0, Eigen::Vector2d(0, 0));
  const cv::Mat d = sensor.depthImage(fb, 0);
  const std::vector<int> opts = {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY,
                                 static_cast<int>(state.range(0))};
  std::vector<uchar> buf;
  size_t bytes = 0;
  for (auto _ : state) {
    bytes = 0;
    for (const cv::Mat* m : {&c, &d, &fb.mask}) {
      cv::imencode(".png", *m, buf, opts);
      bytes += buf.size();
      benchmark::DoNotOptimize(buf.data());
    }
  }
  state.counters["kB"] = static_cast<double>(bytes) / 1000.0;
}
// Argument: zlib strategy (0 default, 2 Huffman only, 3 RLE).
BENCHMARK(BM_PngEncodeFrame)->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->MinTime(1.0);

}  // namespace

BENCHMARK_MAIN();
