#include <wayfinder/slam/slam_runner.h>

#include <sys/resource.h>

#include <wayfinder/core/time.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/slam/bounded_queue.h>
#include <algorithm>
#include <chrono>
#include <exception>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>
#include <thread>

namespace wayfinder::slam {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
size_t frameCount(const io::TumDataset& ds, const RunOptions& o) {
  size_t n = ds.frames().size();
  if (o.max_frames >= 0) n = std::min(n, static_cast<size_t>(o.max_frames));
  return n;
}
}  // namespace

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  if (v.size() % 2 == 1) return v[mid];
  const double hi = v[mid];
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + mid));
}

double peakRssMiB() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

SlamRun runSlam(const io::TumDataset& ds, const SlamParams& params, const RunOptions& o) {
  SlamRun run;
  const auto t0 = Clock::now();
  SlamSystem slam(params, ds.camera(), o.log, o.filter);
  const size_t n = frameCount(ds, o);
  ProgressReporter progress("slam", static_cast<int64_t>(n), o.progress ? stderr : nullptr);
  auto load = [&ds](size_t i) {
    FrameInput in;
    in.t_ns = ds.frames()[i].t_ns;
    in.rgb = ds.loadRgb(i);
    in.depth_m = ds.loadDepth(i);
    return in;
  };
  auto t_run = Clock::now();  // the processing starts here (after preloading, if any)
  if (o.preload) {
    std::vector<FrameInput> frames;
    frames.reserve(n);
    for (size_t i = 0; i < n; ++i) frames.push_back(load(i));
    run.load_ms_total = msSince(t_run);
    t_run = Clock::now();
    for (size_t i = 0; i < n; ++i) {
      slam.process(frames[i]);
      frames[i] = FrameInput();  // release the images as they are used
      if (o.progress) progress.update(static_cast<int64_t>(i + 1));
    }
  } else if (o.prefetch == 0) {
    for (size_t i = 0; i < n; ++i) {
      const auto tl = Clock::now();
      FrameInput in = load(i);
      run.load_ms_total += msSince(tl);
      slam.process(in);
      if (o.progress) progress.update(static_cast<int64_t>(i + 1));
    }
  } else {
    // Decoding runs on its own thread, at most `prefetch` frames ahead. Frames arrive in
    // order, so the result is the same as loading inline. A load error is handed over and
    // rethrown here, after the loader has been joined.
    BoundedQueue<FrameInput> queue(o.prefetch);
    std::exception_ptr load_error;
    double loader_ms = 0;
    std::thread loader([&] {
      try {
        for (size_t i = 0; i < n; ++i) {
          const auto tl = Clock::now();
          FrameInput in = load(i);
          loader_ms += msSince(tl);
          if (!queue.push(std::move(in))) break;  // consumer gave up
        }
      } catch (...) {
        load_error = std::current_exception();
      }
      queue.close();
    });
    try {
      FrameInput in;
      size_t i = 0;
      for (;;) {
        const auto tw = Clock::now();
        if (!queue.pop(&in)) break;
        run.load_wait_ms_total += msSince(tw);
        slam.process(in);
        ++i;
        if (o.progress) progress.update(static_cast<int64_t>(i));
      }
    } catch (...) {
      queue.close();
      loader.join();
      throw;
    }
    loader.join();
    run.load_ms_total = loader_ms;
    if (load_error) std::rethrow_exception(load_error);
  }
  slam.finish();
  if (o.progress) progress.finish();
  run.trajectory = slam.trajectory();
  run.keyframes = slam.keyFrameTrajectory();
  run.stats = slam.stats();
  run.wall_s = msSince(o.preload ? t_run : t0) / 1000.0;
  return run;
}

BaselineRun runRgbdOdometry(const io::TumDataset& ds, const RunOptions& o) {
  BaselineRun run;
  const auto t0 = Clock::now();
  const PinholeCamera& c = ds.camera();
  const cv::Mat K = (cv::Mat_<float>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  cv::Ptr<cv::rgbd::RgbdOdometry> odo = cv::rgbd::RgbdOdometry::create(K);
  const size_t n = frameCount(ds, o);
  cv::Ptr<cv::rgbd::OdometryFrame> prev;
  SE3 T_world_cam;
  for (size_t i = 0; i < n; ++i) {
    cv::Mat gray;
    cv::cvtColor(ds.loadRgb(i), gray, cv::COLOR_BGR2GRAY);
    cv::Mat depth = ds.loadDepth(i);
    depth.setTo(std::numeric_limits<float>::quiet_NaN(), depth == 0);  // no reading
    const auto tf = Clock::now();
    const double cpu0 = 1e3 * processCpuSeconds();
    auto cur = cv::rgbd::OdometryFrame::create(gray, depth);
    if (prev) {
      cv::Mat Rt;
      // Rt maps source (current) camera points into the destination (previous) camera:
      // Rt = T_prev_cur.
      const bool ok = odo->compute(cur, prev, Rt);
      if (ok) {
        Eigen::Matrix4d M;
        for (int r = 0; r < 4; ++r)
          for (int k = 0; k < 4; ++k) M(r, k) = Rt.at<double>(r, k);
        T_world_cam = T_world_cam * SE3(M);
      } else {
        ++run.failures;
      }
    }
    run.frame_ms.push_back(msSince(tf));
    run.frame_cpu_ms.push_back((1e3 * processCpuSeconds()) - cpu0);
    prev = cur;
    run.trajectory.push_back({ds.frames()[i].t_ns, T_world_cam});
  }
  run.wall_s = msSince(t0) / 1000.0;
  return run;
}

}  // namespace wayfinder::slam
