#pragma once
/// @file View-based localization along a recorded route: per query frame, difference vector
/// to all route places (HOG + SAD, or SeqSLAM's patch-normalized intensities), sequence
/// matching over the last ds frames, optional Markov filtering, and the horizontal heading
/// scan of the matched place's view across the (wider) query image.

#include <wayfinder/io/image_folder.h>
#include <wayfinder/place/markov.h>
#include <wayfinder/place/route.h>
#include <wayfinder/place/route_pose.h>
#include <wayfinder/place/seqslam.h>
#include <opencv2/core/mat.hpp>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace wayfinder::place {

/// Parameters of RouteLocalizer.
struct RouteLocalizerParams {
  SeqSlamParams seq;             ///< descriptors and sequence search
  bool use_markov = true;        ///< Markov filtering over places (the improved method)
  MarkovParams markov;           ///< its parameters
  double scan_range_deg = 40.0;  ///< heading scan covers +-this, degrees
  double scan_step_deg = 5.0;    ///< heading scan step, degrees
  bool scan_in_matching = true;  ///< difference = min over scan offsets (turn-tolerant)
  /// RGB-D routes with a query camera: refine the heading by the parallax-aware scan
  /// (yaw with lateral / forward offset, through the place's depth).
  bool parallax_heading = true;
  /// Local normalization over at least this much route (when the places have travelled
  /// distances): places recorded every metre indoors are nearly alike over seq.norm_window
  /// of them, and their spread is then noise. 0: seq.norm_window places only.
  double norm_window_m = 30.0;
  ParallaxScanParams parallax;  ///< its offsets
  /// After the parallax scan: photometric refinement of its heading against the place's
  /// grey thumbnail (RGB-D routes with a query camera; see photometricHeading()).
  PhotometricRefineParams photometric;
  /// Feature-based heading (routes with ORB features and a query camera model): the PnP pose
  /// of the query relative to the heading place from matched ORB features gives the heading;
  /// the HOG scans are the fallback when it fails (see featurePose()).
  FeaturePoseParams features;
  /// Parallax searches around this many local minima of the rotation-only scan (best first,
  /// more than the search's yaw range apart); the lowest cost wins.
  int parallax_seeds = 1;
  int match_offset_stride = 2;  ///< use every Nth scan offset in matching (>= 1)
  /// With a query camera the heading scan is coarse to fine: the offsets used in matching
  /// (every match_offset_stride-th), then the neighbours of this many of their best local
  /// minima (1: the best only, which misses a minimum between two coarse offsets).
  int heading_fill_minima = 2;
  /// ... or every scan offset (scan_step_deg apart) at once.
  bool full_heading_scan = false;
  int exclude = 10;  ///< places excluded around the best for the ratio test
  /// The heading is taken to the view, among the matched place +- this many, that the query
  /// frame resembles most (smallest difference; neighbours of a sequence match are often
  /// nearer the walker); 0: the matched place's.
  int heading_neighbours = 0;
  /// The heading is fitted (rotation scan, then the parallax scan) to the views of the
  /// heading place and of this many places each side of it; the best fit (lowest HOG cost)
  /// gives the heading and the place it refers to (a sequence match is often one place off,
  /// and a view 1 m away fits worse). 0: the heading place's view only.
  int heading_fit_neighbours = 0;
  /// A neighbour's fit replaces the heading place's only when its cost is lower by this
  /// fraction.
  float heading_fit_margin = 0.0f;
  /// The parallax scan fits one pose to the heading place's view and to this many
  /// neighbours' each side (their recorded camera poses known), the mean cost of the views
  /// (with parallax.multi_forward_m / multi_top); 0: the heading place's view only (the
  /// default up to round 6).
  int parallax_views = 1;
  int prob_radius = 2;          ///< belief summed over +-this many places for "probability"
  bool start_at_first = false;  ///< prior: the walker starts at the first place (route start)
  int start_spread = 3;         ///< with start_at_first: prior uniform over this many places
  /// Online speed ratio (places per query frame) for the DP's speed: the matched place's
  /// advance over the last speed_frames fixes whose probability is >= speed_min_prob,
  /// clamped to [speed_min, speed_max]; 0: the fixed seq.dp.speed.
  int speed_frames = 0;
  double speed_min_prob = 0.5;              ///< fixes used for the estimate, probability
  double speed_min = 0.5, speed_max = 1.5;  ///< clamp of the estimate, places per frame
  /// While the sequence window is not full (the first seq.ds - 1 frames): the DP's step
  /// penalty times this (the walker's speed is not known yet; a start is often slow).
  double startup_penalty_scale = 0.4;
  /// seq with norm_window widened to norm_window_m of `route` (mean place spacing).
  SeqSlamParams seqFor(const Route& route) const;
  /// Plain SeqSLAM: patch-normalized intensities, constant-velocity lines, no Markov.
  static RouteLocalizerParams plainSeqSlam();
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Result for one query frame.
struct RouteFix {
  int query_index = 0;                ///< index of the query frame in its sequence
  int place = -1;                     ///< matched route place
  double probability = 0.0;           ///< Markov belief near the place (1 - ratio without Markov)
  double confidence = 0.0;            ///< score for precision-recall: higher = more certain
  double ratio = 1.0;                 ///< best / second-best sequence cost outside +-exclude
  double heading_deg = 0.0;           ///< turn this much (right positive) to face the recorded view
  int heading_place = -1;             ///< the place whose recorded view heading_deg refers to
  bool heading_valid = false;         ///< false when the query is no wider than the recorded view
  double heading_range_deg = 0.0;     ///< largest scan offset that fitted in the query, degrees
  double rotation_heading_deg = 0.0;  ///< the rotation-only scan's heading (before parallax)
  bool parallax = false;              ///< heading_deg came from the parallax-aware scan
  bool photometric = false;           ///< ... refined photometrically
  double parallax_heading_deg = 0.0;  ///< the parallax scan's heading (before refinement)
  double lateral_m = 0.0;             ///< with parallax: estimated offset right of the route
  double forward_m = 0.0;             ///< with parallax: estimated offset ahead of the place
  float heading_cost = 0.0f;          ///< HOG difference of the heading's best fit
  bool feature_pose = false;          ///< heading_deg came from the feature-based pose
  int feature_inliers = 0;            ///< its PnP inliers (0: none)
  double process_ms = 0.0;            ///< wall time of process() for this frame, ms
};

/// Localizes query frames along one route. Not thread-safe; one per query stream.
class RouteLocalizer {
 public:
  /// Keeps a reference to `route`, which must outlive the localizer. Throws InputError.
  RouteLocalizer(const Route& route, const RouteLocalizerParams& params);

  /// Query frames come from this camera (e.g. wider than the recorded one): views are then
  /// resampled through both camera models instead of cut as pixel windows.
  void setQueryCamera(const PinholeCamera& camera) { query_camera_ = camera; }

  /// Processes the next query frame (BGR or grey). Without a query camera it must have the
  /// route camera's focal length and height. Throws InputError if the image cannot hold the
  /// recorded view.
  RouteFix process(const cv::Mat& image, int query_index = 0);

  /// Difference of one query descriptor set to every place (exposed for benchmarks).
  std::vector<float> differences(const std::vector<std::vector<float>>& query_descs) const;
  /// Query descriptors at the scan offsets; offsets that leave the image are empty.
  std::vector<std::vector<float>> describe(const cv::Mat& image) const;
  /// The same from prepared levels (query camera set, its warp made for this image size).
  std::vector<std::vector<float>> describe(const cv::Mat& image, QueryLevels* levels) const;
  /// Heading scan of `place`'s recorded view over query descriptors from describe(): the
  /// best offset (degrees, right positive, parabolic sub-step); *valid false when fewer than
  /// two offsets fit in the query.
  double headingTo(const std::vector<std::vector<float>>& query_descs, int place,
                   bool* valid) const;
  /// The heading (rotation-only scan, then the parallax-aware one when the route has depth)
  /// of `image` fitted to `place`'s view only (no neighbours), as process() fits it to the
  /// heading place; for diagnostics (e.g. at the true place). Does not change the
  /// localizer's state.
  RouteFix headingAt(const cv::Mat& image, int place);
  /// Largest scan offset (degrees) for which a view fits in `query_descs`.
  double headingRange(const std::vector<std::vector<float>>& query_descs) const;
  /// The scan offsets, degrees.
  const std::vector<double>& offsetsDeg() const { return offsets_deg_; }

 private:
  const Route& route_;
  RouteLocalizerParams params_;
  std::vector<double> offsets_deg_;
  std::optional<PinholeCamera> query_camera_;
  ViewWarp warp_;                // for query_camera_ at the last image size
  std::vector<uint8_t> hog_q8_;  // the route's HOG as bytes (fast difference vectors)
  SequenceMatcher matcher_;
  MarkovLocalizer markov_;
  int frames_ = 0;
  std::vector<std::pair<int, double>> track_;  // (place, probability) of each fix so far
  void updateSpeedModel();
  const float* placeDesc(int i) const;
  void prepare(const cv::Mat& image);
  std::vector<uint8_t> matchingOffsets() const;
  // The heading fitted to one place's view: rotation scan, then the parallax-aware scan.
  struct HeadingFit {
    bool valid = false;
    double heading_deg = 0.0, rotation_heading_deg = 0.0, lateral_m = 0.0, forward_m = 0.0;
    double parallax_heading_deg = 0.0;
    bool parallax = false, photometric = false;
    float cost = std::numeric_limits<float>::infinity();  // HOG difference of the best fit
    int place = -1;                                       // the place the fit refers to
    bool feature_pose = false;                            // from featurePose(): pose below
    int inliers = 0;
    Eigen::Matrix3d R_q_p = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t_q_p = Eigen::Vector3d::Zero();
  };
  // ORB features of the current query frame (feature-based heading), when used.
  std::shared_ptr<vision::OrbExtractor> orb_;
  vision::Features query_features_;
  PinholeCamera query_features_camera_;  // of query_features_ (the band of rows they are from)
  bool have_query_features_ = false;
  void extractQueryFeatures(const cv::Mat& image);
  // Re-expresses a feature-pose heading at the place nearest its fitted position.
  void reanchorHeading(const HeadingFit& fit, RouteFix& fix) const;
  // `search`: with the feature pose, the places up to this far from `place` tried when its
  // own pose fails (HeadingFit::place says which was used).
  HeadingFit fitHeading(std::vector<std::vector<float>>& q, QueryLevels* levels, int place,
                        int search) const;
  // The HOG fit: rotation scan, then (unless rotation_only) the parallax-aware scan.
  HeadingFit fitHeadingHog(std::vector<std::vector<float>>& q, QueryLevels* levels, int place,
                           bool rotation_only) const;
  void heading(std::vector<std::vector<float>>& q, QueryLevels* levels, RouteFix& fix) const;
  int dim() const;
};

/// Runs a localizer over every `every`-th frame of `query` (with its camera model when the
/// folder has one). Throws InputError / IoError.
std::vector<RouteFix> followRoute(const Route& route, const io::ImageFolder& query,
                                  const RouteLocalizerParams& params, int every = 1,
                                  bool show_progress = false);

}  // namespace wayfinder::place
