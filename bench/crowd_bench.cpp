// Cost of the dynamic-feature filter (issue 5) per frame, over consecutive frames of the real
// TUM clip, or of a render given by WAYFINDER_CROWD_SEQ (a `wayfinder sim render` folder).
// Arg: 0 = geometry, 1 = both. Counters: medians of the filter's own per-frame wall and thread
// CPU times (detect / motion / total), so the figure holds on a loaded machine.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <wayfinder/core/time.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/dynamic_filter.h>
#include <wayfinder/vision/orb_extractor.h>
#include "wf_paths.h"

namespace {

std::string sequence() {
  if (const char* s = std::getenv("WAYFINDER_CROWD_SEQ")) return s;
  const char* env = std::getenv("WAYFINDER_DATA");
  return (env ? std::string(env) : std::string(WAYFINDER_SOURCE_DIR) + "/../shared/data") +
         "/tum_fr3_sitting_static_short";
}

double med(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void BM_DynamicFilter(benchmark::State& state) {
  using namespace wayfinder;
  const std::string dir = sequence();
  if (!std::filesystem::exists(dir + "/rgb.txt")) {
    state.SkipWithError("sequence not found (set WAYFINDER_CROWD_SEQ)");
    return;
  }
  const auto ds = io::TumDataset::open(dir);
  const size_t n = std::min<size_t>(60, ds.frames().size());
  std::vector<slam::FrameInput> frames(n);
  std::vector<vision::Features> feats(n);
  vision::OrbExtractor orb(vision::OrbExtractorParams{});
  for (size_t i = 0; i < n; ++i) {
    frames[i].rgb = ds.loadRgb(i);
    frames[i].depth_m = ds.loadDepth(i);
    frames[i].t_ns = ds.frames()[i].t_ns;
    feats[i] = orb.extract(frames[i].rgb, frames[i].depth_m, ds.camera());
  }
  slam::DynamicFilterParams p;
  p.mode = state.range(0) == 0 ? slam::DynamicMode::kGeometry : slam::DynamicMode::kBoth;
  slam::DynamicFeatureFilter filter(p, ds.camera());
  size_t i = 0;
  std::vector<double> proc;  // process CPU: includes OpenCV's worker threads
  for (auto _ : state) {
    vision::Features f = feats[i % n];
    std::fill(f.dynamic.begin(), f.dynamic.end(), 0);
    const double c0 = processCpuSeconds();
    filter.flagDynamic(frames[i % n], &f);
    proc.push_back(1e3 * (processCpuSeconds() - c0));
    ++i;
  }
  std::vector<double> wall, cpu, det, mot;
  for (const auto& s : filter.stats()) {
    wall.push_back(s.total_ms), cpu.push_back(s.total_cpu_ms);
    det.push_back(s.detect_cpu_ms), mot.push_back(s.motion_cpu_ms);
  }
  state.counters["wall_ms_med"] = med(wall);
  state.counters["cpu_ms_med"] = med(cpu);
  state.counters["proc_cpu_ms_med"] = med(proc);
  state.counters["detect_cpu_ms_med"] = med(det);
  state.counters["motion_cpu_ms_med"] = med(mot);
}
BENCHMARK(BM_DynamicFilter)->Arg(0)->Arg(1)->Iterations(60)->Unit(benchmark::kMillisecond);

}  // namespace
BENCHMARK_MAIN();
