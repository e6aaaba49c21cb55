// Sequence rendering: one thread renders and applies the sensor models, a small pool encodes
// PNGs. Every random draw is keyed by (seed, frame), so the bytes do not depend on threading.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>
#include <wayfinder/core/error.h>
#include <wayfinder/io/trajectory.h>
#include <wayfinder/io/tum_dataset.h>
#include <wayfinder/sim/sequence.h>

namespace wayfinder::sim {

namespace fs = std::filesystem;

std::string SequenceParams::validate() const {
  if (!(fps > 0 && fps <= 120)) return "fps must be in (0, 120]";
  if (duration_s < 0 || duration_s > 3600) return "duration_s must be in [0, 3600]";
  if (people < 0 || people > 250) return "people must be in [0, 250]";
  if (png_compression < 0 || png_compression > 9) return "png_compression must be in [0, 9]";
  if (writer_threads < 1 || writer_threads > 16) return "writer_threads must be in [1, 16]";
  for (const std::string& e :
       {camera.validate(), scene.validate(), crowd.validate(), depth_noise.validate(),
        image_noise.validate(), imu_params.validate()})
    if (!e.empty()) return e;
  if (!camera.distortion.isZero()) return "the simulator renders undistorted images only";
  return {};
}

const std::vector<Preset>& presets() {
  static const std::vector<Preset> all = [] {
    std::vector<Preset> v;
    auto add = [&](Preset p) { v.push_back(std::move(p)); };
    add({"office_walk",
         "office",
         "walk",
         {"exit", "303", "306", "309"},
         false,
         1,
         {},
         0,
         5,
         0,
         2.2,
         0,
         "a person walks from the lobby past rooms 303 and 306 to room 309, camera at eye height"});
    add({"office_loop",
         "office",
         "walk",
         {"f3_j_sw", "f3_j_se", "f3_j_ne", "f3_j_nw"},
         true,
         2,
         {},
         0,
         5,
         0,
         2.2,
         0,
         "two laps of the office corridor loop (loop closure)"});
    add({"office_robot",
         "office",
         "robot",
         {"exit", "306", "312"},
         false,
         1,
         {},
         0,
         5,
         0,
         2.2,
         0,
         "a robot drives from the lobby to room 306 and on to 312 (smooth, level, 0.8 m)"});
    add({"station_crowd",
         "station",
         "walk",
         {"exit", "gates", "platforms"},
         false,
         1,
         {},
         0,
         40,
         0,
         2.2,
         0,
         "walk from the south exit through the ticket gates to the platform stairs, 40 people"});
    add({"library_walk",
         "library",
         "walk",
         {"exit", "shelf_row_3", "B102", "help_desk"},
         false,
         1,
         {},
         0,
         6,
         0,
         2.2,
         1.3,
         "walk through the dim library with a chest camera (1.3 m)"});
    add({"obstacle_course",
         "obstacle_course",
         "walk",
         {"start", "end"},
         false,
         1,
         {},
         0,
         3,
         0,
         2.2,
         1.4,
         "walk 22 m past a sofa, two pillars, a low table, a box and a 15 cm step down, 3 people, "
         "chest camera 1.4 m pitched 25 deg down (hazards.txt: ground truth)",
         -25.0 * M_PI / 180});
    add({"repetitive_corridor",
         "corridor_repetitive",
         "walk",
         {"end_w", "end_e"},
         false,
         1,
         {},
         0,
         3,
         0,
         2.2,
         0,
         "walk the 64 m corridor of identical doors"});
    const std::vector<double> desk = {21.0, 3.2, 1.35, M_PI / 2};
    add({"walking_xyz",
         "library",
         "xyz",
         {},
         false,
         1,
         desk,
         30,
         6,
         0,
         2.2,
         0,
         "hand-held camera moved along x, y, z while people walk across the view"});
    add({"walking_static",
         "library",
         "static",
         {},
         false,
         1,
         desk,
         30,
         6,
         0,
         2.2,
         0,
         "nearly static camera, people walking across the view"});
    add({"walking_rpy",
         "library",
         "rpy",
         {},
         false,
         1,
         desk,
         30,
         6,
         0,
         2.2,
         0,
         "camera rotated about roll, pitch and yaw while people walk"});
    add({"walking_halfsphere",
         "library",
         "halfsphere",
         {},
         false,
         1,
         desk,
         30,
         6,
         0,
         2.2,
         0,
         "camera moved on a half sphere of 1 m radius while people walk"});
    add({"sitting_static",
         "library",
         "static",
         {},
         false,
         1,
         {18.7, 4.3, 1.25, M_PI / 2},
         30,
         0,
         2,
         3.2,
         0,
         "two people sit behind a table, talk and gesture; the camera barely moves"});
    return v;
  }();
  return all;
}

void writeHazardTruth(const map::FloorPlan& plan, int floor, const std::string& path) {
  std::ofstream f(path);
  if (!f) throw IoError("cannot write '" + path + "'");
  const map::Floor& fl = plan.floors().at(floor);
  f << "# hazards ground truth, floor '" << fl.id
    << "' (plan frame, m): id kind height_m n x1 y1 .. xn yn\n"
    << "# obstacle: footprint, height above its floor; step: the edge, level change; "
       "wall: a wall segment\n";
  for (const auto& o : fl.obstacles) {
    f << o.id << " obstacle " << o.height_m << ' ' << o.footprint.size();
    for (const auto& p : o.footprint) f << ' ' << p.x() << ' ' << p.y();
    f << '\n';
  }
  int k = 0;
  for (size_t ai = 0; ai < fl.areas.size(); ++ai) {
    const map::Area& a = fl.areas[ai];
    if (a.floor_offset_m == 0.0) continue;
    const auto& poly = a.polygon;
    const bool ccw = map::polygonArea(poly) > 0;
    for (size_t i = 0; i < poly.size(); ++i) {
      const map::Vec2& p = poly[i];
      const map::Vec2& q = poly[(i + 1) % poly.size()];
      const double len = (q - p).norm();
      if (len < 1e-4) continue;
      const map::Vec2 d = (q - p) / len;
      const map::Vec2 out = ccw ? map::Vec2(d.y(), -d.x()) : map::Vec2(-d.y(), d.x());
      const int other = plan.areaAt(floor, 0.5 * (p + q) + 0.02 * out);
      if (other < 0 || other == static_cast<int>(ai)) continue;  // walls, not steps
      const double rise = std::abs(fl.areas[other].floor_offset_m - a.floor_offset_m);
      if (rise < 1e-4) continue;
      f << "step_" << k++ << " step " << rise << " 2 " << p.x() << ' ' << p.y() << ' ' << q.x()
        << ' ' << q.y() << '\n';
    }
  }
  // Walls (not hazards to be warned of, but what a warning may truly be about: the end wall
  // of a corridor walked towards).
  int w = 0;
  for (const auto& seg : plan.wallSegments(floor))
    f << "wall_" << w++ << " wall 0 2 " << seg.a.x() << ' ' << seg.a.y() << ' ' << seg.b.x() << ' '
      << seg.b.y() << '\n';
  if (!f) throw IoError("cannot write '" + path + "'");
}

const Preset* findPreset(const std::string& name) {
  for (const auto& p : presets())
    if (p.name == name) return &p;
  return nullptr;
}

std::vector<int> resolveRoute(const map::FloorPlan& plan, const std::vector<std::string>& tokens) {
  std::vector<int> out;
  for (const auto& tok : tokens) {
    int n = plan.nodeIndex(tok);
    if (n < 0)
      if (const map::Destination* d = plan.findDestination(tok)) n = d->node;
    if (n < 0)
      throw InputError("route: '" + tok + "' is neither a graph node nor a destination of '" +
                       plan.name() + "'");
    out.push_back(n);
  }
  return out;
}

PlannedPath planPath(const map::FloorPlan& plan, const Preset& preset, uint64_t seed) {
  PlannedPath pp;
  pp.description = preset.description;
  if (preset.motion == "walk" || preset.motion == "robot") {
    if (preset.route.size() < 2) throw InputError("route: give at least two places");
    const std::vector<int> nodes = resolveRoute(plan, preset.route);
    pp.floor = plan.nodes()[nodes.front()].floor;
    std::vector<int> seq = nodes;
    if (preset.closed) seq.push_back(nodes.front());
    std::vector<map::Vec2> pts = routeThrough(plan, seq);
    if (preset.closed && pts.size() > 1) pts.pop_back();
    WalkParams wp = preset.motion == "robot" ? robotWalkParams() : WalkParams{};
    if (preset.eye_height_m > 0) wp.eye_height_m = preset.eye_height_m;
    if (preset.pitch_rad != 0.0) wp.pitch_rad = preset.pitch_rad;
    wp.zigzag_m = preset.zigzag_m;
    wp.zigzag_period_m = preset.zigzag_period_m;
    wp.speed_min_mps = preset.speed_min_mps;
    wp.speed_max_mps = preset.speed_max_mps;
    if (preset.head_turn_rad >= 0.0) wp.head_turn_rad = preset.head_turn_rad;
    wp.closed = preset.closed;
    wp.laps = preset.laps;
    const int fl = pp.floor;
    pp.path = makeWalkPath(pts, 0.0, wp, seed,
                           [&plan, fl](const map::Vec2& p) { return plan.floorOffsetAt(fl, p); });
    return pp;
  }
  if (preset.centre.size() != 4)
    throw InputError("motion '" + preset.motion + "': needs x, y, z, yaw");
  const double dur = preset.duration_s > 0 ? preset.duration_s : 30.0;
  pp.path = makeMotionPath(preset.motion,
                           Eigen::Vector3d(preset.centre[0], preset.centre[1], preset.centre[2]),
                           preset.centre[3], dur, seed);
  if (!pp.path)
    throw InputError("unknown motion '" + preset.motion +
                     "' (one of: walk, robot, static, xyz, rpy, halfsphere)");
  pp.floor = 0;
  return pp;
}

std::unique_ptr<SimWorld> SimWorld::make(const map::FloorPlan& plan, const PlannedPath& path,
                                         const SequenceParams& params) {
  if (std::string e = params.validate(); !e.empty()) throw InputError("sim: " + e);
  std::unique_ptr<SimWorld> w(new SimWorld(params.camera));
  w->path_ = path.path.get();
  w->duration_ = params.duration_s > 0 ? params.duration_s : path.path->duration();
  w->scene_ = Scene::build(plan, path.floor, params.scene,
                           params.scene_seed != 0 ? params.scene_seed : params.seed);
  w->crowd_ = Crowd::make(plan, path.floor, params.crowd, params.people, path.path.get(),
                          w->duration_, &w->scene_, params.seed);
  return w;
}

const FrameBuffers& SimWorld::render(double t) { return renderAt(t, path_->pose(t)); }

const FrameBuffers& SimWorld::renderAt(double t, const SE3& T_world_cam) {
  people_faces_.clear();
  crowd_.faces(t, &people_faces_);
  raster_.render({&scene_.faces(), &people_faces_}, scene_.textures(), T_world_cam, &fb_);
  return fb_;
}

namespace {

struct Job {
  std::string stamp;
  cv::Mat color, depth, mask;
};

// Bounded queue of frames for the PNG writers.
class WriterPool {
 public:
  WriterPool(std::string dir, int threads, int level) : dir_(std::move(dir)), level_(level) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { run(); });
  }
  ~WriterPool() { finish(); }
  void push(Job j) {
    std::unique_lock<std::mutex> lk(m_);
    not_full_.wait(lk, [&] { return q_.size() < 6; });
    q_.push_back(std::move(j));
    not_empty_.notify_one();
  }
  // Waits for all frames; returns the first error, empty if none.
  std::string finish() {
    {
      std::lock_guard<std::mutex> lk(m_);
      done_ = true;
    }
    not_empty_.notify_all();
    for (auto& t : threads_)
      if (t.joinable()) t.join();
    return error_;
  }

 private:
  void run() {
    // Huffman-only deflate: a little faster and smaller than the default on noisy images.
    const std::vector<int> opts = {cv::IMWRITE_PNG_COMPRESSION, level_, cv::IMWRITE_PNG_STRATEGY,
                                   cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY};
    for (;;) {
      Job j;
      {
        std::unique_lock<std::mutex> lk(m_);
        not_empty_.wait(lk, [&] { return done_ || !q_.empty(); });
        if (q_.empty()) return;
        j = std::move(q_.front());
        q_.pop_front();
        not_full_.notify_one();
      }
      bool ok = cv::imwrite(dir_ + "/rgb/" + j.stamp + ".png", j.color, opts) &&
                cv::imwrite(dir_ + "/depth/" + j.stamp + ".png", j.depth, opts) &&
                cv::imwrite(dir_ + "/masks/" + j.stamp + ".png", j.mask, opts);
      if (!ok) {
        std::lock_guard<std::mutex> lk(m_);
        if (error_.empty()) error_ = "cannot write frame " + j.stamp + " under '" + dir_ + "'";
      }
    }
  }
  std::string dir_;
  int level_;
  std::mutex m_;
  std::condition_variable not_full_, not_empty_;
  std::deque<Job> q_;
  bool done_ = false;
  std::string error_;
  std::vector<std::thread> threads_;
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::ofstream openOut(const fs::path& p) {
  std::ofstream f(p);
  if (!f) throw IoError("cannot write '" + p.string() + "'");
  return f;
}

}  // namespace

SequenceStats writeSequence(const map::FloorPlan& plan, const PlannedPath& path,
                            const SequenceParams& params, const std::string& out_dir,
                            const std::string& description,
                            const std::function<void(int, int)>& progress) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  auto world = SimWorld::make(plan, path, params);
  const fs::path dir(out_dir);
  std::error_code ec;
  for (const char* sub : {"rgb", "depth", "masks"}) {
    fs::create_directories(dir / sub, ec);
    if (ec) throw IoError("cannot create '" + (dir / sub).string() + "': " + ec.message());
  }
  const double elevation = plan.floors()[path.floor].elevation_m;
  const SensorModel sensor(params.camera, params.depth_noise, params.image_noise, params.seed);
  const int n = std::max(1, static_cast<int>(std::floor(world->duration() * params.fps + 1e-9)));
  const TimeNs t0 = secondsToNs(params.start_time_s);
  std::ofstream rgb_txt = openOut(dir / "rgb.txt"), depth_txt = openOut(dir / "depth.txt");
  std::ofstream people_txt = openOut(dir / "people.txt");
  rgb_txt << "# color images\n# file: 'wayfinder sim'\n# timestamp filename\n";
  depth_txt << "# depth maps\n# file: 'wayfinder sim'\n# timestamp filename\n";
  people_txt << "# people ground truth: timestamp id x y vx vy (floor frame: m, m/s)\n";
  io::Trajectory gt;
  std::vector<double> render_ms, sensor_ms;
  SequenceStats st;
  {
    WriterPool pool(dir.string(), params.writer_threads, params.png_compression);
    for (int i = 0; i < n; ++i) {
      const double t = i / params.fps;
      const TimeNs t_ns = t0 + secondsToNs(t);
      const std::string stamp = formatSeconds(t_ns);
      const auto a = Clock::now();
      const FrameBuffers& fb = world->render(t);
      const auto b = Clock::now();
      Eigen::Vector3d w, v;
      pathVelocity(*path.path, t, 1.0 / params.fps, &w, &v);
      const SE3 T = world->pose(t);
      const Eigen::Vector3d v_cam = T.so3().inverse() * v;
      const double z_nom = 3.0;
      const Eigen::Vector2d motion(params.camera.fx * (-w.y() - v_cam.x() / z_nom),
                                   params.camera.fy * (w.x() - v_cam.y() / z_nom));
      Job job{stamp, sensor.colorImage(fb, i, t, motion), sensor.depthImage(fb, i),
              fb.mask.clone()};
      const auto c = Clock::now();
      render_ms.push_back(std::chrono::duration<double, std::milli>(b - a).count());
      sensor_ms.push_back(std::chrono::duration<double, std::milli>(c - b).count());
      pool.push(std::move(job));
      rgb_txt << stamp << " rgb/" << stamp << ".png\n";
      depth_txt << stamp << " depth/" << stamp << ".png\n";
      gt.push_back({t_ns, SE3(T.so3(), T.translation() + Eigen::Vector3d(0, 0, elevation))});
      const auto& people = world->crowd().people();
      for (size_t k = 0; k < people.size(); ++k) {
        const PersonState s = world->crowd().state(k, t);
        people_txt << stamp << ' ' << people[k].id << ' ' << s.position.x() << ' ' << s.position.y()
                   << ' ' << s.velocity.x() << ' ' << s.velocity.y() << '\n';
      }
      if (progress) progress(i + 1, n);
    }
    if (std::string e = pool.finish(); !e.empty()) throw IoError(e);
  }
  io::writeTumTrajectory((dir / "groundtruth.txt").string(), gt);
  writeHazardTruth(plan, path.floor, (dir / "hazards.txt").string());
  io::writeCameraYaml((dir / "camera.yaml").string(), params.camera);
  if (params.imu) {
    const auto imu = simulateImu(*path.path, world->duration(), t0, params.imu_params, params.seed);
    std::ofstream f = openOut(dir / "imu.txt"), acc = openOut(dir / "accelerometer.txt");
    f << "# imu (camera frame): timestamp gx gy gz [rad/s] ax ay az [m/s^2]\n";
    acc << "# accelerometer data\n# file: 'wayfinder sim' (camera frame)\n# timestamp ax ay az\n";
    f.precision(9);
    acc.precision(7);
    for (const auto& s : imu) {
      const std::string ts = formatSeconds(s.t_ns);
      f << ts << ' ' << s.gyro.x() << ' ' << s.gyro.y() << ' ' << s.gyro.z() << ' ' << s.accel.x()
        << ' ' << s.accel.y() << ' ' << s.accel.z() << '\n';
      acc << ts << ' ' << s.accel.x() << ' ' << s.accel.y() << ' ' << s.accel.z() << '\n';
    }
  }
  {
    std::ofstream f = openOut(dir / "sim.json");
    std::ostringstream people;
    for (const auto& p : world->crowd().people())
      people << (people.tellp() > 0 ? ", " : "") << "{\"id\": " << p.id << ", \"activity\": \""
             << (p.activity == Activity::Walking    ? "walking"
                 : p.activity == Activity::Standing ? "standing"
                                                    : "sitting")
             << "\", \"height_m\": " << p.height_m << ", \"speed_mps\": " << p.speed_mps << "}";
    f << "{\n  \"generator\": \"wayfinder sim\",\n  \"building\": \"" << plan.name()
      << "\",\n  \"floor\": \"" << plan.floors()[path.floor].id
      << "\",\n  \"elevation_m\": " << elevation << ",\n  \"description\": \"" << description
      << "\",\n  \"seed\": " << params.seed
      << ",\n  \"scene_seed\": " << (params.scene_seed != 0 ? params.scene_seed : params.seed)
      << ",\n  \"fps\": " << params.fps << ",\n  \"frames\": " << n
      << ",\n  \"depth_scale\": " << params.depth_noise.depth_scale
      << ",\n  \"masks\": \"8-bit PNG, person id per pixel, 0 = background\""
      << ",\n  \"noise\": {\"depth\": " << (params.depth_noise.enabled ? "true" : "false")
      << ", \"image\": " << (params.image_noise.enabled ? "true" : "false")
      << ", \"exposure_gain\": " << sensor.gain() << "},\n  \"people\": [" << people.str()
      << "]\n}\n";
  }
  st.frames = n;
  st.wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  st.render_ms_median = median(render_ms);
  st.sensor_ms_median = median(sensor_ms);
  st.fps = n / std::max(st.wall_s, 1e-9);
  return st;
}

}  // namespace wayfinder::sim
