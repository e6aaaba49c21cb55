// Micro-benchmarks of the SLAM stages on one real TUM frame (skipped without the data):
// ORB extraction and motion-only optimization. End-to-end numbers: `wayfinder slam --bench`.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <wayfinder/core/so3.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/slam/pose_optimizer.h>
#include <wayfinder/vision/orb_extractor.h>
#include "wf_paths.h"

namespace {

std::string dataDir() {
  if (const char* env = std::getenv("WAYFINDER_DATA")) return env;
  return std::string(WAYFINDER_SOURCE_DIR) + "/../shared/data";
}

void BM_OrbExtract(benchmark::State& state) {
  const std::string dir = dataDir() + "/tum_fr3_sitting_static_short";
  if (!std::filesystem::exists(dir)) {
    state.SkipWithError("TUM clip not found");
    return;
  }
  const auto ds = wayfinder::io::TumDataset::open(dir);
  const cv::Mat rgb = ds.loadRgb(0), depth = ds.loadDepth(0);
  wayfinder::vision::OrbExtractorParams p;
  p.num_features = static_cast<int>(state.range(0));
  wayfinder::vision::OrbExtractor ex(p);
  size_t n = 0;
  for (auto _ : state) n = ex.extract(rgb, depth, ds.camera()).size();
  state.counters["features"] = static_cast<double>(n);
}
BENCHMARK(BM_OrbExtract)->Arg(500)->Arg(1000)->Unit(benchmark::kMillisecond);

// Reference for BM_OrbExtract: cv::ORB detecting 2.5x candidates (Harris, 8 levels, FAST 12)
// and describing the 1000 strongest, the two calls the extractor used before it built its
// own pyramid (cv::ORB builds the pyramid in each call).
void BM_CvOrbDetectCompute(benchmark::State& state) {
  const std::string dir = dataDir() + "/tum_fr3_sitting_static_short";
  if (!std::filesystem::exists(dir)) {
    state.SkipWithError("TUM clip not found");
    return;
  }
  const auto ds = wayfinder::io::TumDataset::open(dir);
  cv::Mat gray;
  cv::cvtColor(ds.loadRgb(0), gray, cv::COLOR_BGR2GRAY);
  auto orb = cv::ORB::create(2500, 1.2f, 8, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 12);
  for (auto _ : state) {
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    orb->detect(gray, kps);
    cv::KeyPointsFilter::retainBest(kps, 1000);
    orb->compute(gray, kps, desc);
    benchmark::DoNotOptimize(desc.data);
  }
}
BENCHMARK(BM_CvOrbDetectCompute)->Unit(benchmark::kMillisecond);

void BM_PoseOptimize(benchmark::State& state) {
  using namespace wayfinder;
  slam::StereoIntrinsics K;
  cv::RNG rng(1);
  const SE3 truth(SO3::exp(Eigen::Vector3d(0.1, 0.2, 0)), Eigen::Vector3d(0.1, 0, 0.2));
  std::vector<slam::PoseObservation> obs;
  while (obs.size() < static_cast<size_t>(state.range(0))) {
    const Eigen::Vector3d pc(rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(1.0, 4.0));
    const Eigen::Vector3d proj = slam::projectStereo(K, pc);
    slam::PoseObservation o;
    o.p_world = truth.inverse() * pc;
    o.uv = proj.head<2>() + Eigen::Vector2d(rng.gaussian(0.7), rng.gaussian(0.7));
    o.u_right = proj.z();
    o.has_right = true;
    obs.push_back(o);
  }
  const SE3 init =
      SE3(SO3::exp(Eigen::Vector3d(0.01, 0, 0.01)), Eigen::Vector3d(0.01, 0, 0)) * truth;
  for (auto _ : state)
    benchmark::DoNotOptimize(slam::optimizePose(init, obs, K, slam::PoseOptimizerParams{}));
}
BENCHMARK(BM_PoseOptimize)->Arg(300)->Arg(600)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
