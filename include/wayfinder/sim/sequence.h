#pragma once
/// @file Rendering whole RGB-D sequences to disk in the TUM layout (rgb/, depth/, rgb.txt,
/// depth.txt, groundtruth.txt, masks/, people.txt, imu.txt, accelerometer.txt,
/// camera.yaml, sim.json), and the named presets of `wayfinder sim render`.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/camera_path.h>
#include <wayfinder/sim/imu.h>
#include <wayfinder/sim/people.h>
#include <wayfinder/sim/scene.h>
#include <wayfinder/sim/sensor.h>

namespace wayfinder::sim {

/// Everything that shapes a rendered sequence.
struct SequenceParams {
  double fps = 30.0;        ///< frames per second
  double duration_s = 0.0;  ///< length, s; 0 = the camera path's natural length
  int people = 5;           ///< people besides the sitting ones
  uint64_t seed = 1;        ///< one seed for textures, people, noise, IMU
  uint64_t scene_seed = 0;  ///< seed of the building's textures instead (0: `seed`), so that
                            ///< two runs can see the same building with other people and noise
  PinholeCamera camera;     ///< intrinsics (default TUM freiburg3), no distortion
  SceneParams scene;
  CrowdParams crowd;
  DepthNoiseParams depth_noise;
  ImageNoiseParams image_noise;
  bool imu = true;  ///< write imu.txt and accelerometer.txt
  ImuParams imu_params;
  int png_compression = 1;             ///< 0..9 (1: fast)
  int writer_threads = 2;              ///< threads encoding PNGs
  double start_time_s = 1700000000.0;  ///< timestamp of the first frame, s
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// A camera path with the floor it is on.
struct PlannedPath {
  std::unique_ptr<CameraPath> path;
  int floor = 0;
  std::string description;
};

/// A named scenario: building, camera motion, route and crowd.
struct Preset {
  std::string name;
  std::string building;            ///< bundled building name (data/buildings/<name>.json)
  std::string motion;              ///< walk | robot | static | xyz | rpy | halfsphere
  std::vector<std::string> route;  ///< walk/robot: node ids or destination ids/numbers/names
  bool closed = false;             ///< walk the route as a loop
  double laps = 1.0;
  std::vector<double> centre;  ///< in-place motions: x, y, z (m), yaw (rad)
  double duration_s = 0.0;     ///< 0 = natural
  int people = 5;
  int sitting = 0;
  double sitting_distance_m = 2.2;  ///< see CrowdParams
  double eye_height_m = 0.0;        ///< walk: camera height, m (0 = default 1.6; robot 0.8)
  std::string description;
  double pitch_rad = 0.0;        ///< walk: camera pitch, rad, negative = down (0 = default)
  double zigzag_m = 0.0;         ///< walk: zig-zag amplitude across the route, m (0: none)
  double zigzag_period_m = 8.0;  ///< walk: metres of travel per zig-zag cycle
  double speed_min_mps = 0.0;    ///< walk: varying speed, slowest, m/s (0: constant)
  double speed_max_mps = 0.0;    ///< walk: varying speed, fastest, m/s
  double head_turn_rad = -1.0;   ///< walk: head turn amplitude, rad (< 0: the default)
};

/// The presets (office_walk, office_loop, station_crowd, walking_xyz, walking_static,
/// walking_rpy, walking_halfsphere, sitting_static, repetitive_corridor, library_walk).
const std::vector<Preset>& presets();
/// Preset by name, or nullptr.
const Preset* findPreset(const std::string& name);

/// Resolves route tokens (node id, destination id, number or name) to node indices.
/// Throws InputError naming the token that matches nothing.
std::vector<int> resolveRoute(const map::FloorPlan& plan, const std::vector<std::string>& tokens);
/// Builds the camera path of a preset (or of a custom motion/route) on `plan`.
PlannedPath planPath(const map::FloorPlan& plan, const Preset& preset, uint64_t seed);

/// What a render did.
struct SequenceStats {
  int frames = 0;
  double wall_s = 0.0;            ///< total time, s
  double render_ms_median = 0.0;  ///< rasterization alone, per frame
  double sensor_ms_median = 0.0;  ///< noise models, per frame
  double fps = 0.0;               ///< frames written per second of wall time
};

/// Renders and writes a sequence into out_dir (created; existing frame files overwritten).
/// `progress(done, total)` is called from the rendering thread (may be empty).
/// Throws IoError when writing fails.
SequenceStats writeSequence(const map::FloorPlan& plan, const PlannedPath& path,
                            const SequenceParams& params, const std::string& out_dir,
                            const std::string& description,
                            const std::function<void(int, int)>& progress = {});

/// Renders one frame at time t without noise (for tests and benchmarks): a world set up by
/// SimWorld::make, then render(t).
class SimWorld {
 public:
  /// Builds the scene of the path's floor and the crowd (params.people, params.crowd).
  static std::unique_ptr<SimWorld> make(const map::FloorPlan& plan, const PlannedPath& path,
                                        const SequenceParams& params);
  /// Renders the exact (noise-free) buffers at time t, s. Not thread-safe.
  const FrameBuffers& render(double t);
  /// Renders the exact buffers at time t, s, from T_world_cam (floor frame) instead of the
  /// path's pose: closed-loop trials, where the walker decides where the camera goes.
  const FrameBuffers& renderAt(double t, const SE3& T_world_cam);
  /// T_world_cam at t in the floor's frame (z from the floor level).
  SE3 pose(double t) const { return path_->pose(t); }
  const Scene& scene() const { return scene_; }
  const Crowd& crowd() const { return crowd_; }
  double duration() const { return duration_; }
  const PinholeCamera& camera() const { return camera_; }

 private:
  SimWorld(const PinholeCamera& cam) : camera_(cam), raster_(cam) {}
  PinholeCamera camera_;
  Scene scene_;
  Crowd crowd_;
  Rasterizer raster_;
  const CameraPath* path_ = nullptr;
  double duration_ = 0;
  FrameBuffers fb_;
  std::vector<Face> people_faces_;
};

/// Writes the hazard ground truth of a floor as text (hazards.txt, docs/sim.md): one line per
/// obstacle ("<id> obstacle <height_m> <n> x1 y1 ... xn yn", footprint in the plan frame, m,
/// height above its own floor) and per step edge ("step_<k> step <rise_m> 2 x1 y1 x2 y2":
/// an area edge where two areas' floor levels differ by rise_m). Throws IoError.
void writeHazardTruth(const map::FloorPlan& plan, int floor, const std::string& path);

}  // namespace wayfinder::sim
