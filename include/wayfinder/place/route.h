#pragma once
/// @file A recorded route for view-based localization (improved SeqSLAM): about one view per
/// metre of travel, each stored as a HOG descriptor and a patch-normalized grey thumbnail,
/// in a small versioned binary file (.wfroute).

#include <wayfinder/core/camera.h>
#include <wayfinder/core/time.h>
#include <wayfinder/io/image_folder.h>
#include <wayfinder/vision/hog.h>
#include <wayfinder/vision/orb_extractor.h>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace wayfinder::place {

/// How a view is cut from a camera image and described.
struct RouteViewParams {
  double view_fraction = 1.0;  ///< recorded view width / image width, in (0, 1]; < 1 leaves
                               ///< room for the heading scan on wider query images
  int desc_width = 64;         ///< the view is resized to this width before HOG, px
  int thumb_width = 64;        ///< width of the grey thumbnail for plain SeqSLAM, px
  int patch_size = 8;          ///< patch-normalization side of the thumbnail, px
  double hfov_deg = 60.0;      ///< horizontal field of view of a plain image folder, degrees
  vision::HogParams hog;       ///< HOG cells of the resized view
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Geometry shared by the route and its queries: sizes of the view, descriptor and thumbnail.
struct RouteGeometry {
  int image_width = 0;                    ///< width of the recorded camera images, px
  int image_height = 0;                   ///< height of the recorded camera images, px
  int view_width = 0;                     ///< width of the recorded view cut from them, px
  double fx = 0.0;                        ///< focal length of the camera images, px
  double fy = 0.0;                        ///< vertical focal length, px (file version 1: fx)
  double cx = 0.0, cy = 0.0;              ///< principal point, px (version 1: image centre)
  int desc_width = 0, desc_height = 0;    ///< size the view is resized to for HOG, px
  int thumb_width = 0, thumb_height = 0;  ///< thumbnail size, px
  int patch_size = 8;                     ///< thumbnail patch-normalization side, px
  vision::HogParams hog;                  ///< HOG parameters
  int hog_dim = 0;                        ///< floats per HOG descriptor
  /// Inverse-depth grid of each place's view (RGB-D routes; 0 x 0 when the route has no
  /// depth): the HOG view at half resolution, 1/z in 1/m, 0 where there was no reading.
  int depth_width = 0, depth_height = 0;
  int thumb_dim() const { return thumb_width * thumb_height; }
  int depth_dim() const { return depth_width * depth_height; }
};

/// Derives the geometry of views of `view_fraction` cut from width x height images.
/// fx <= 0 takes it from params.hfov_deg. Throws InputError if the sizes do not fit.
RouteGeometry makeRouteGeometry(int width, int height, double fx, const RouteViewParams& params);

/// Cuts the view of `geom.view_width` centred at x = centre_x (px) out of `image`, resizes it,
/// and returns its HOG. Empty if the view leaves the image. Thread-safe.
std::vector<float> routeHogAt(const cv::Mat& image, const RouteGeometry& geom, double centre_x);
/// HOG of the views centred at each of `centres_x` (px) with one gradient pass; views that
/// leave the image are empty. Thread-safe.
std::vector<std::vector<float>> routeHogsAt(const cv::Mat& image, const RouteGeometry& geom,
                                            const std::vector<double>& centres_x);
/// Same cut, as a patch-normalized grey thumbnail (zero-mean, unit-std patches). Thread-safe.
std::vector<float> routeThumbAt(const cv::Mat& image, const RouteGeometry& geom, double centre_x);
/// Thumbnails of the views centred at each of `centres_x` (px) from one resize; views that
/// leave the image are empty. Thread-safe.
std::vector<std::vector<float>> routeThumbsAt(const cv::Mat& image, const RouteGeometry& geom,
                                              const std::vector<double>& centres_x);
/// Resampling of a query camera's image into the recorded view turned by yaw offsets (right
/// positive) through both pinhole models, so that a wider or other query camera can be
/// scanned at the recorded view's angular resolution. Plain value type.
struct ViewWarp {
  int query_width = 0, query_height = 0;  ///< query image size the maps are for, px
  double pre_scale = 1.0;                 ///< the query is first resized by this (anti-aliasing)
  /// Per offset: the query is resized by pre_scale * 2^(-level/2) before sampling, so that
  /// the view far off the axis (where a pinhole's pixels grow) is not aliased.
  std::vector<int> level;
  int out_width = 0, out_height = 0;          ///< size of each resampled view, px
  std::vector<cv::Mat> map_x, map_y;          ///< per offset (CV_32F); empty: leaves the query
  double qfx = 0, qfy = 0, qcx = 0, qcy = 0;  ///< query intrinsics at the given image size
};
/// Half-octave level (0..4) to sample a view turned by yaw_deg from (see ViewWarp::level).
int viewWarpLevel(double yaw_deg);
/// HOG votes of one pixel packed together (two bins and their weights), so that a gather
/// of a pixel's votes reads one place in memory.
struct PackedVote {
  float w0 = 0.0f, w1 = 0.0f;  ///< magnitude-weighted votes
  uint8_t b0 = 0, b1 = 0;      ///< their bins
};
/// Packed votes of a query level, valid inside `valid` (level pixels); elsewhere undefined.
struct LevelVotes {
  int width = 0, height = 0, bins = 0;  ///< level size, px; orientation bins
  cv::Rect valid;                       ///< pixels whose votes are computed
  std::unique_ptr<PackedVote[]> v;      ///< width * height, row-major
};
/// A query image prepared for resampling: grey, area-averaged to the warp's half-octave
/// levels (built when first needed). Not thread-safe.
class QueryLevels {
 public:
  QueryLevels(const cv::Mat& image, const ViewWarp& warp);
  /// The query at level l (0..4): resized by pre_scale * 2^(-l/2).
  const cv::Mat& at(int l);
  /// HOG votes (per-pixel orientation bins and weights) of the whole level l, computed when
  /// first asked for.
  const vision::HogGradients& votes(int l, const vision::HogParams& hog);
  /// Packed votes of level l with (at least) the pixels of `need` computed (clamped to the
  /// level; equal to the whole level's votes there): the parallax scan samples them instead
  /// of taking each candidate's gradients. Grows the computed rectangle as needed.
  const LevelVotes& packedVotes(int l, const vision::HogParams& hog, cv::Rect need);

 private:
  cv::Mat grey_;
  double pre_scale_;
  std::vector<cv::Mat> levels_;
  std::vector<vision::HogGradients> votes_;
  std::vector<LevelVotes> packed_;
};
/// Maps for `yaw_deg` offsets of a query camera (intrinsics scaled to width x height) into
/// the route's HOG view (`thumb` false; one extra column each side for the gradients) or
/// its thumbnail (`thumb` true). Throws InputError on a bad camera.
ViewWarp makeViewWarp(const RouteGeometry& geom, const PinholeCamera& query, int width, int height,
                      const std::vector<double>& yaw_deg, bool thumb);
/// HOG of each resampled view (empty where the view leaves the query). Thread-safe.
std::vector<std::vector<float>> routeHogsWarped(const cv::Mat& image, const RouteGeometry& geom,
                                                const ViewWarp& warp);
/// The same from prepared levels (which it fills as needed); with `want`, only the offsets
/// k with want[k] != 0 (the others stay empty).
std::vector<std::vector<float>> routeHogsWarped(QueryLevels& levels, const RouteGeometry& geom,
                                                const ViewWarp& warp,
                                                const std::vector<uint8_t>* want = nullptr);

/// Search of the parallax-aware heading (RGB-D routes): the recorded view's pixels are
/// placed in 3D by the place's inverse depth and projected into a query camera turned by
/// yaw and moved by (lateral, forward) metres in the recorded camera's frame (x right,
/// z forward); near structure then moves with the offset, far structure only with yaw.
/// Coarse grid (lateral_m x forward_m x yaw0 +- yaw_half_range_deg in yaw_step_deg), then
/// `refine` rounds around the best: lateral +-lateral_step, yaw +-yaw_step, halved each round.
/// (Default: a 7 x 9 grid, no refinement: refined steps followed the noise of the HOG cost.)
struct ParallaxScanParams {
  std::vector<double> lateral_m = {-0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6};  ///< grid, m
  std::vector<double> forward_m = {0.0};  ///< forward offsets of the grid, m
  double yaw_half_range_deg = 10.0;       ///< yaw tried around the rotation-only estimate
  double yaw_step_deg = 2.5;              ///< yaw step of the grid, degrees
  int refine = 0;                         ///< refinement rounds
  double lateral_step_m = 0.25;           ///< first refinement's lateral step, m
  /// Each candidate's HOG from the query level's votes at its nearest pixels (gradients of
  /// the level taken once) instead of from the candidate view resampled and differentiated
  /// (false; about 10 times the cost).
  bool sampled_votes = true;
  /// > 0: the yaw is the soft minimum of the yaw profile (each grid yaw's lowest cost over
  /// the offsets): weights exp(-(c - c_min) / (soft_yaw * c_min)); 0: the best candidate's
  /// yaw with a parabolic sub-step.
  double soft_yaw = 0.0;
  /// Several views (parallaxHeading() with more than one view): the forward offsets tried in
  /// the views' mean cost, around each kept grid candidate (the grid itself, on the first view,
  /// is at forward_m); empty: forward_m only (round 6's multi-view fit).
  std::vector<double> multi_forward_m = {-0.5, 0.0, 0.5};
  /// Several views: only this many (lateral, forward) grid rows of the first view, the
  /// cheapest at their best yaw, go on to the views' mean cost; 0: all (round 6).
  int multi_top = 3;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};
/// Result of parallaxHeading().
struct ParallaxHeading {
  bool valid = false;      ///< false: no candidate fitted in the query
  double yaw_deg = 0.0;    ///< best yaw (right positive, parabolic sub-step)
  double lateral_m = 0.0;  ///< best lateral offset (query right of the recording: positive)
  double forward_m = 0.0;  ///< best forward offset
  float cost = 0.0f;       ///< its mean absolute HOG difference
  int candidates = 0;      ///< candidates evaluated
};
/// One recorded view for a multi-view parallax scan: its HOG and inverse depth, and its camera
/// in the first view's camera frame (ground plane: x right, z forward, turned right by yaw).
struct ParallaxView {
  const float* hog = nullptr;
  const float* inv_depth = nullptr;
  double x_m = 0.0, z_m = 0.0, yaw_deg = 0.0;
};
/// The parallax scan over a pose in the first view's frame, its cost the mean of the views'
/// costs at that pose (a view the pose's camera leaves is left out; the first must fit). The
/// yaw, lateral and forward offsets trade against each other in one view (near walls shift
/// with both); views recorded a metre apart tell them apart.
ParallaxHeading parallaxHeading(QueryLevels& levels, const RouteGeometry& geom,
                                const ViewWarp& warp, const std::vector<ParallaxView>& views,
                                double yaw0_deg, const ParallaxScanParams& params);
/// Best (yaw, lateral, forward) for `place_hog` / `place_inv_depth` (geom.depth_dim() values)
/// around yaw0_deg, sampling the query from `levels` with `warp`'s intrinsics.
ParallaxHeading parallaxHeading(QueryLevels& levels, const RouteGeometry& geom,
                                const ViewWarp& warp, const float* place_hog,
                                const float* place_inv_depth, double yaw0_deg,
                                const ParallaxScanParams& params);
/// Photometric refinement of a heading (RGB-D routes): around a (yaw, lateral, forward)
/// estimate of the HOG scans, the place's grey thumbnail (patch-normalized, stored in the
/// route) is compared pixel by pixel with the query resampled through the place's depth into
/// the candidate camera and patch-normalized the same way (mean absolute difference). The
/// thumbnail's pixels are about 0.5 degrees apart where HOG's cells are 4, so the yaw is
/// found at sub-degree steps: yaw at yaw_step_deg within +-yaw_half_range_deg at the
/// estimate's offsets, then the lateral offsets tried at the best yaw, then yaw again at half
/// the step around the best, with a parabolic sub-step.
struct PhotometricRefineParams {
  /// Off by default: on the six rendered runs it moved the heading at the true place by
  /// fractions of a degree and changed 2-5 frames per run in both directions (the offsets the
  /// HOG scan gives it, not the cost's resolution, limit the heading; docs/route_localization.md).
  bool enabled = false;
  double yaw_half_range_deg = 4.0;  ///< yaw tried around the estimate, +-degrees
  double yaw_step_deg = 1.0;        ///< first pass's yaw step, degrees
  std::vector<double> lateral_m = {-0.2, -0.1, 0.1, 0.2};  ///< offsets tried, m (added)
  std::vector<double> forward_m = {};                      ///< forward offsets tried, m (added)
  /// Non-empty: a first pass over the grid of these lateral x grid_forward_m offsets (m,
  /// absolute) x the yaw range instead of the estimate's offsets only.
  std::vector<double> grid_lateral_m = {};
  std::vector<double> grid_forward_m = {0.0};  ///< forward offsets of that grid, m
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};
/// Result of photometricHeading().
struct PhotometricHeading {
  bool valid = false;      ///< false: no candidate fitted in the query
  double yaw_deg = 0.0;    ///< best yaw (right positive, parabolic sub-step)
  double lateral_m = 0.0;  ///< best lateral offset, m
  double forward_m = 0.0;  ///< best forward offset, m
  float cost = 0.0f;       ///< mean absolute difference of patch-normalized grey values
  int candidates = 0;      ///< candidates evaluated
};
/// Refines (yaw0, lateral0, forward0) against `place_thumb` (geom.thumb_dim() values) with
/// `place_inv_depth` (geom.depth_dim() values), sampling the query from `levels` with
/// `warp`'s intrinsics (a HOG warp: its levels are used for the thumbnail's resolution).
PhotometricHeading photometricHeading(QueryLevels& levels, const RouteGeometry& geom,
                                      const ViewWarp& warp, const float* place_thumb,
                                      const float* place_inv_depth, double yaw0_deg,
                                      double lateral0_m, double forward0_m,
                                      const PhotometricRefineParams& params);
/// Thumbnails of each resampled view (empty where the view leaves the query). Thread-safe.
std::vector<std::vector<float>> routeThumbsWarped(const cv::Mat& image, const RouteGeometry& geom,
                                                  const ViewWarp& warp);
/// Inverse-depth grid (geom.depth_dim() values, row-major) of the centred view of a depth
/// image (CV_32FC1, metres, 0 = no reading) of the route camera's size.
std::vector<float> routeInvDepthAt(const cv::Mat& depth_m, const RouteGeometry& geom);
/// Patch normalization of a float grey image in place: each patch x patch block gets
/// zero mean and unit standard deviation (flat blocks become 0).
void patchNormalize(cv::Mat& grey_f32, int patch);

/// One recorded place.
struct RoutePlace {
  TimeNs t_ns = 0;                                ///< stamp of its image
  int source_index = 0;                           ///< index of its image in the recorded sequence
  std::optional<Eigen::Vector3d> p_world;         ///< camera position (ground truth or SLAM), m
  std::optional<Eigen::Quaterniond> q_world_cam;  ///< camera orientation, if known
  double distance_m = 0.0;  ///< path length from the first place, m (0 unknown)
};

/// Distance at which a recorded feature without depth is stored (its ray times this), m: a
/// point at least this far is "far" (see FeaturePoseParams::far_depth_m).
constexpr double kFarFeatureM = 1000.0;

/// A recorded route. Plain value type.
struct Route {
  RouteGeometry geom;              ///< view geometry
  std::string source;              ///< dataset it was recorded from
  std::vector<RoutePlace> places;  ///< in order of travel
  std::vector<float> hog;          ///< places * geom.hog_dim HOG values
  std::vector<float> thumbs;       ///< places * geom.thumb_dim() thumbnail values
  std::vector<float> inv_depth;    ///< places * geom.depth_dim() inverse depths (may be empty)
  /// ORB features of each place's whole recorded image with a depth reading (RGB-D routes,
  /// file version 4; empty: none): place i's are feature_start[i] .. feature_start[i + 1],
  /// each a 3D point in its camera frame (x right, y down, z forward, metres) and a 32-byte
  /// descriptor. They are not cut to the view: the heading is fitted to all the surveyor's
  /// camera saw.
  std::vector<uint32_t> feature_start;  ///< places + 1 offsets (empty without features)
  std::vector<float> feature_xyz;       ///< 3 per feature, m
  std::vector<uint8_t> feature_desc;    ///< 32 per feature
  size_t size() const { return places.size(); }
  bool hasFeatures() const { return feature_start.size() == places.size() + 1; }
  /// Number of features of place i (0 without features).
  int featureCount(size_t i) const {
    return hasFeatures() ? static_cast<int>(feature_start[i + 1] - feature_start[i]) : 0;
  }
  bool hasDepth() const { return geom.depth_dim() > 0 && !inv_depth.empty(); }
  const float* invDepthOf(size_t i) const { return inv_depth.data() + i * geom.depth_dim(); }
  const float* hogOf(size_t i) const { return hog.data() + i * geom.hog_dim; }
  const float* thumbOf(size_t i) const { return thumbs.data() + i * geom.thumb_dim(); }
};

/// How `recordRoute` picks places.
struct RouteRecordParams {
  double spacing_m = 1.0;  ///< keep a view each time this much path was travelled, m (> 0)
  int every_nth = 0;       ///< keep every Nth frame instead; 0: by distance when poses exist,
                           ///< else every frame
  RouteViewParams view;    ///< how views are described
  bool with_depth = true;  ///< RGB-D folders: store each view's inverse-depth grid
  /// RGB-D folders: ORB features (with depth) kept per place for the feature-based heading;
  /// 0: none (file as version 3 apart from the version number).
  int features = 500;
  /// The recorded image is resized by this before its ORB features are taken: a wide query
  /// camera sees a recorded view at a coarser angular resolution (the 120-degree query of the
  /// table at about a third of the recorded camera's pixels per degree), and ORB's pyramid then
  /// still overlaps in scale. In (0, 1].
  double feature_scale = 0.5;
  /// Upright ORB descriptors (no patch orientation): the walker's camera stays level.
  bool upright_features = true;
  /// Keep features without a depth reading too, as rays (Route::feature_xyz at kFarFeatureM);
  /// off: used at far_depth_m they made the headings worse on the rendered runs.
  bool far_features = false;
  /// Share of the features reserved for keypoints with depth (vision::OrbExtractorParams).
  double feature_depth_share = 0.5;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Records a route from a sequence. With every_nth == 0 and ground truth on any frame, keeps
/// a view every spacing_m of travel (frames without a pose are skipped), else every Nth frame.
/// A TUM / sim folder (RGB-D) also stores each view's inverse-depth grid.
/// `show_progress` draws progress on a terminal. Throws InputError / IoError.
Route recordRoute(const io::ImageFolder& sequence, const RouteRecordParams& params,
                  bool show_progress = false);

/// The ORB extractor recordRoute() uses for the places' features (params.features etc.).
vision::OrbExtractor routeFeatureExtractor(const RouteRecordParams& params);
/// Appends the features of the last place added to `route` (call once per place, in order,
/// after adding it): ORB features of `image` resized by params.feature_scale, with the
/// registered depth `depth_m` (CV_32FC1, metres, 0 = none) as 3D points in its camera
/// (route->geom's intrinsics). Features without depth are kept as rays only with
/// params.far_features.
void addPlaceFeatures(const vision::OrbExtractor& orb, const cv::Mat& image, const cv::Mat& depth_m,
                      const RouteRecordParams& params, Route* route);

/// Writes the .wfroute binary file (version 4: with the inverse-depth grids and the ORB
/// features). Throws IoError.
void writeRoute(const std::string& path, const Route& route);
/// Reads a .wfroute file. Throws IoError if unreadable, InputError if it is not a route file,
/// has another version, or is truncated or inconsistent.
Route readRoute(const std::string& path);

}  // namespace wayfinder::place
