// Obstacle pipeline: (1) an obstacle-course evaluation on ray-cast depth (furniture,
// pillars, low boxes, steps, a person, an empty corridor) against the hazards' true
// positions, for the targets; (2) Google Benchmark timings of one frame.
// Run: build/obstacles_bench [--course-only | --no-course] [benchmark flags]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>
#include <wayfinder/nav/obstacle.h>

#include "../tests/nav/obstacle_scene.h"

namespace {

using namespace wayfinder;

constexpr double kHz = 10.0;    // processing rate in the course runs
constexpr double kSpeed = 1.0;  // walking speed, m/s
constexpr double kBody = 0.3;   // the body's front is this far ahead of the camera, m

test::Scene corridor() {
  test::Scene s;
  s.camera_height = 1.4;
  s.pitch_down_deg = 25;
  s.noise_per_m2 = 0.002;
  s.boxes.push_back({{-1.8, -5, 0}, {-1.5, 80, 2.8}});  // corridor walls, 3 m apart
  s.boxes.push_back({{1.5, -5, 0}, {1.8, 80, 2.8}});
  return s;
}

struct Hazard {
  std::string name;
  nav::HazardKind kind;
  double near_y;  // the hazard's near edge along the walk, m
  bool person = false;
  std::function<void(test::Scene*)> add;
};

struct RunResult {
  bool warned = false;
  double warn_distance = 0;  // camera-to-hazard distance along y at the first warning, m
  double lead_s = 0;         // time from first warning until the body would touch it, s
  double est_error = 0;      // |said distance - true distance| at the first warning, m
  std::string text;
};

// Walks towards one hazard from 6 m before it to 0.5 m before it.
RunResult approach(const Hazard& h) {
  test::Scene s = corridor();
  h.add(&s);
  nav::ObstacleParams params;
  params.plan = false;
  nav::ObstaclePipeline pipe(params);
  PinholeCamera cam;
  RunResult r;
  const double y0 = h.near_y - 6.0, y1 = h.near_y - kBody - 0.2;
  int frame = 0;
  for (double y = y0; y < y1; y += kSpeed / kHz, ++frame) {
    s.camera_y = y;
    s.seed = 100 + frame;
    const cv::Mat depth = test::renderDepth(s, cam);
    std::vector<vision::PersonDetection> people;
    if (h.person) {  // an ideal detector box, refined by depth as the vision layer does
      std::vector<Eigen::Vector3d> corners;
      for (double dx : {-0.35, 0.35})
        for (double z : {0.0, 1.85}) corners.emplace_back(0.2 + dx, h.near_y - 0.1, z);
      vision::PersonDetection det;
      det.box = test::projectBox(s, cam, corners);
      det.score = 1.0;
      if (det.box.area() > 0) {
        vision::refinePersonMask(depth, cam, {}, &det);
        if (det.has_depth) people.push_back(det);
      }
    }
    const auto f = pipe.process(static_cast<TimeNs>(frame * 1e9 / kHz), depth, cam, people);
    for (const auto& w : f.warnings) {
      if (w.kind != h.kind || r.warned) continue;
      r.warned = true;
      r.warn_distance = h.near_y - y;
      r.lead_s = (h.near_y - y - kBody) / kSpeed;
      r.est_error = std::abs(w.distance_m - (h.near_y - y));
      r.text = w.text;
    }
  }
  return r;
}

std::vector<Hazard> course() {
  using K = nav::HazardKind;
  return {
      {"sofa 1.8x0.9 m, 0.45 m high", K::kObstacle, 8.0, false,
       [](test::Scene* s) {
         s->boxes.push_back({{-0.9, 8.0, 0}, {0.9, 8.9, 0.45}});
       }},
      {"pillar r 0.25 m, 0.3 m right", K::kObstacle, 8.0, false,
       [](test::Scene* s) {
         s->cylinders.push_back({{0.3, 8.25}, 0.25, 0.0, 2.8});
       }},
      {"low table 0.6x0.6 m, 0.40 m", K::kObstacle, 8.0, false,
       [](test::Scene* s) {
         s->boxes.push_back({{-0.5, 8.0, 0}, {0.1, 8.6, 0.40}});
       }},
      {"box 0.5x0.4 m, 0.18 m high", K::kObstacle, 8.0, false,
       [](test::Scene* s) {
         s->boxes.push_back({{-0.25, 8.0, 0}, {0.25, 8.4, 0.18}});
       }},
      {"step down 0.15 m", K::kStepDown, 8.0, false,
       [](test::Scene* s) {
         s->zones.push_back({8.0, -0.15});
       }},
      {"step down 0.10 m", K::kStepDown, 8.0, false,
       [](test::Scene* s) {
         s->zones.push_back({8.0, -0.10});
       }},
      {"step up 0.10 m", K::kStepUp, 8.0, false,
       [](test::Scene* s) {
         s->zones.push_back({8.0, 0.10});
       }},
      {"step up 0.15 m (obstacle course)", K::kStepUp, 8.0, false,
       [](test::Scene* s) {
         s->zones.push_back({8.0, 0.15});
       }},
      {"standing person, 0.2 m right", K::kPerson, 8.0, true,
       [](test::Scene* s) {
         s->cylinders.push_back({{0.2, 8.15}, 0.22, 0.0, 1.75});
       }},
  };
}

// Walks an empty 3 m corridor for `seconds`; returns the number of warnings.
int emptyCorridorWarnings(double seconds, double* median_ms) {
  test::Scene s = corridor();
  nav::ObstacleParams params;
  nav::ObstaclePipeline pipe(params);
  PinholeCamera cam;
  int warnings = 0;
  std::vector<double> ms;
  const int frames = static_cast<int>(seconds * kHz);
  for (int i = 0; i < frames; ++i) {
    s.camera_y = i * kSpeed / kHz;
    s.camera_x = 0.15 * std::sin(i * 0.05);           // a little sway
    s.pitch_down_deg = 25 + 2.0 * std::sin(i * 0.3);  // and bob
    s.seed = 7 + i;
    const auto f = pipe.process(static_cast<TimeNs>(i * 1e9 / kHz), test::renderDepth(s, cam), cam);
    ms.push_back(f.floor_ms + f.map_ms + f.warn_ms + f.plan_ms);
    warnings += static_cast<int>(f.warnings.size());
    for (const auto& w : f.warnings)
      std::printf("  false warning at %.1f s: %s\n", nsToSeconds(w.t_ns), w.text.c_str());
  }
  std::sort(ms.begin(), ms.end());
  *median_ms = ms[ms.size() / 2];
  return warnings;
}

void runCourse() {
  std::printf(
      "obstacle course (ray-cast depth, fr3 intrinsics, camera 1.4 m pitched 25 deg, "
      "noise 0.002 z^2, %g Hz, walking %g m/s)\n",
      kHz, kSpeed);
  std::printf("%-32s %-9s %-10s %-8s %-9s %s\n", "hazard", "warned", "at m", "lead s", "dist err",
              "text");
  int ok_obstacles = 0, n_obstacles = 0, ok_steps = 0, n_steps = 0;
  for (const auto& h : course()) {
    const RunResult r = approach(h);
    std::printf("%-32s %-9s %-10.2f %-8.2f %-9.2f %s\n", h.name.c_str(), r.warned ? "yes" : "NO",
                r.warn_distance, r.lead_s, r.est_error, r.text.c_str());
    if (h.kind == nav::HazardKind::kObstacle || h.kind == nav::HazardKind::kPerson) {
      ++n_obstacles;
      ok_obstacles += r.warned && r.lead_s >= 1.0;
    } else {
      ++n_steps;
      ok_steps += r.warned && r.warn_distance >= 2.0;
    }
  }
  double ms = 0;
  const double seconds = 60.0;
  const int false_warnings = emptyCorridorWarnings(seconds, &ms);
  std::printf(
      "targets: obstacles warned >= 1 s before: %d/%d; steps found at >= 2 m: %d/%d; "
      "empty corridor: %d warnings in %.0f s (target <= 1/min); pipeline median %.2f "
      "ms/frame with planning (target <= 10)\n",
      ok_obstacles, n_obstacles, ok_steps, n_steps, false_warnings, seconds, ms);
}

// One frame of the pipeline on a corridor with a sofa and a step (frames pre-rendered).
void BM_ObstacleFrame(benchmark::State& state) {
  test::Scene s = corridor();
  s.boxes.push_back({{-0.9, 4.0, 0}, {0.9, 4.9, 0.45}});
  s.zones.push_back({6.0, -0.15});
  PinholeCamera cam;
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 10; ++i) {
    s.camera_y = 0.1 * i;
    s.seed = i;
    frames.push_back(test::renderDepth(s, cam));
  }
  nav::ObstacleParams params;
  params.plan = state.range(0) != 0;
  nav::ObstaclePipeline pipe(params);
  int64_t i = 0;
  for (auto _ : state) {
    auto f = pipe.process(i * 33'333'333, frames[i % frames.size()], cam);
    benchmark::DoNotOptimize(f);
    ++i;
  }
}
BENCHMARK(BM_ObstacleFrame)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);

}  // namespace

int main(int argc, char** argv) {
  bool course_only = false, no_course = false;
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--course-only") == 0)
      course_only = true;
    else if (std::strcmp(argv[i], "--no-course") == 0)
      no_course = true;
    else
      args.push_back(argv[i]);
  }
  if (!no_course) runCourse();
  if (course_only) return 0;
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
