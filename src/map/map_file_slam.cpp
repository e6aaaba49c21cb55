#include <wayfinder/map/map_file_slam.h>

#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/slam/slam_system.h>
#include <algorithm>
#include <chrono>
#include <set>

namespace wayfinder::map {

std::string MapBuildParams::validate() const {
  std::string err = slam.validate() + loop_detector.validate();
  if (thumbnail_width < 0 || thumbnail_width > 1024) err += "thumbnail_width must be 0..1024; ";
  return err;
}

MapData mapDataFromSlam(const slam::Map& map, const PinholeCamera& camera,
                        const place::Vocabulary* vocabulary,
                        const std::map<int64_t, std::vector<uint8_t>>& thumbnails) {
  MapData m;
  m.cameras.push_back(camera);
  std::vector<slam::KeyFrameId> ids = map.keyFrameIds();
  std::sort(ids.begin(), ids.end());
  std::set<int64_t> present(ids.begin(), ids.end());
  std::map<int64_t, size_t> kf_size;
  for (slam::KeyFrameId id : ids) {
    const slam::KeyFrame* kf = map.keyFrame(id);
    if (!kf) continue;
    MapKeyframe out;
    out.id = id;
    out.t_ns = kf->t_ns;
    out.T_world_cam = kf->T_cam_world.inverse();
    out.parent = present.count(kf->parent) ? kf->parent : -1;
    out.segment = kf->segment;
    out.segment_start = kf->segment_start;
    out.keypoints = kf->features.keypoints;
    out.descriptors = kf->features.descriptors.clone();
    out.depths = kf->features.depth;
    if (auto it = thumbnails.find(kf->frame_index); it != thumbnails.end())
      out.thumbnail_jpeg = it->second;
    for (const auto& [nb, w] : kf->covisibility)
      if (id < nb && present.count(nb) && w > 0) m.covisibility.push_back({id, nb, w});
    if (vocabulary && !vocabulary->empty())
      m.places.push_back({id, vocabulary->transform(out.descriptors)});
    kf_size[id] = out.keypoints.size();
    m.keyframes.push_back(std::move(out));
  }
  std::vector<std::pair<slam::PointId, const slam::MapPoint*>> pts;
  for (const auto& [pid, p] : map.points()) pts.emplace_back(pid, &p);
  std::sort(pts.begin(), pts.end());
  std::set<std::pair<int64_t, int>> claimed;  // one point per keyframe feature
  for (const auto& [pid, p] : pts) {
    MapPointData out;
    out.id = pid;
    out.p_world = p->p_world;
    out.normal = p->normal;
    out.min_distance = p->min_distance;
    out.max_distance = std::min(p->max_distance, 1e6);
    if (!p->descriptor.empty()) out.descriptor = p->descriptor.clone();
    for (const auto& [kf, idx] : p->observations) {
      auto it = kf_size.find(kf);
      if (it == kf_size.end() || idx < 0 || static_cast<size_t>(idx) >= it->second) continue;
      if (!claimed.insert({kf, idx}).second) continue;
      out.observations[kf] = idx;
    }
    if (!out.observations.empty()) m.points.push_back(std::move(out));
  }
  if (vocabulary && !vocabulary->empty()) m.vocabulary = vocabulary->serialize();
  return m;
}

MapData buildMapFromDataset(const io::TumDataset& ds, const place::Vocabulary* vocabulary,
                            const MapBuildParams& params, MapBuildReport* report) {
  if (auto err = params.validate(); !err.empty()) throw InputError("map build: " + err);
  const auto t0 = std::chrono::steady_clock::now();
  std::shared_ptr<slam::LoopDetector> detector;
  if (params.loop_closing && vocabulary && !vocabulary->empty())
    detector = std::make_shared<place::BowLoopDetector>(
        std::shared_ptr<const place::Vocabulary>(vocabulary, [](const place::Vocabulary*) {}),
        params.loop_detector);
  slam::SlamSystem slam(params.slam, ds.camera(), {}, params.filter, detector);
  size_t n = ds.frames().size();
  if (params.max_frames >= 0) n = std::min(n, static_cast<size_t>(params.max_frames));
  ProgressReporter progress("map", static_cast<int64_t>(n), params.progress ? stderr : nullptr);
  std::map<int64_t, std::vector<uint8_t>> thumbnails;
  MapBuildReport rep;
  for (size_t i = 0; i < n; ++i) {
    slam::FrameInput in;
    in.t_ns = ds.frames()[i].t_ns;
    in.rgb = ds.loadRgb(i);
    in.depth_m = ds.loadDepth(i);
    const slam::FrameResult r = slam.process(in);
    rep.frames++;
    rep.frames_tracked += r.tracked;
    if (r.keyframe && params.thumbnail_width > 0)
      thumbnails[r.index] = makeThumbnail(in.rgb, params.thumbnail_width);
    if (params.progress) progress.update(static_cast<int64_t>(i + 1));
  }
  slam.finish();
  if (params.progress) progress.finish();
  MapData m;
  {
    auto lock = slam.map().lock();
    m = mapDataFromSlam(slam.map(), ds.camera(), vocabulary, thumbnails);
  }
  rep.trajectory = slam.trajectory();
  rep.loops = slam.stats().loops;
  rep.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  m.meta["dataset"] = ds.directory();
  m.meta["frames"] = std::to_string(rep.frames);
  m.meta["frames_tracked"] = std::to_string(rep.frames_tracked);
  if (!m.vocabulary.empty()) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%016llx",
                  static_cast<unsigned long long>(vocabulary->fingerprint()));
    m.meta["vocabulary_fingerprint"] = buf;
  }
  if (report) *report = rep;
  return m;
}

}  // namespace wayfinder::map
