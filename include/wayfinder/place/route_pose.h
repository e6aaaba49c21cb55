#pragma once
/// @file Feature-based pose of a query frame relative to a recorded route place: the query's
/// ORB features matched to the place's recorded ORB features (3D points from the recorded
/// depth), then a PnP pose (RANSAC, refined on its inliers). Its yaw is the heading: unlike
/// the HOG scans it uses all of the wide query image the recorded features fall in, and it
/// resolves the lateral and forward offset that a rotation scan confuses with yaw.

#include <wayfinder/core/camera.h>
#include <wayfinder/place/route.h>
#include <wayfinder/vision/feature_matcher.h>
#include <wayfinder/vision/orb_extractor.h>
#include <Eigen/Core>
#include <string>

namespace wayfinder::place {

/// Parameters of featurePose().
struct FeaturePoseParams {
  /// Use the feature pose for the heading when the route has features and the query a camera
  /// model (the HOG scans remain the fallback when it fails).
  bool enabled = true;
  int query_features = 500;  ///< ORB features taken from each query frame
  int query_levels = 8;      ///< ... on this many pyramid levels (scale factor 1.2)
  /// ... in the band of rows within this times the recorded camera's vertical half field of
  /// view of the query's horizon (the recorded features cannot be elsewhere, bar parallax).
  double row_band = 1.3;
  /// Start from descriptor matches over the whole query and RANSAC (about 30 ms per place
  /// at 1000 x 1500 features) instead of guided matching around the rotation scan's pose.
  bool brute_force = false;
  /// Guided matching from a seed: first round's radius, query px (covers the seed's lateral
  /// and forward offset error), with RANSAC on those matches.
  double seed_radius_px = 40.0;
  /// That first round on the place's own features only (not its neighbours'), a third of
  /// the cost.
  bool seed_own_only = false;
  /// When every place tried fails: one more try seeded by the HOG scans' parallax-aware pose.
  bool hog_seed = false;
  /// From a seed: RANSAC (OpenCV's AP3P, about 30 M instructions per place) instead of
  /// robust Gauss-Newton from the seed.
  bool seed_ransac = false;
  /// Upright ORB descriptors on the query (must match how the route's were recorded:
  /// RouteRecordParams::upright_features).
  bool upright = true;
  int min_inliers = 12;       ///< fewer PnP inliers: no pose
  double threshold_px = 3.0;  ///< RANSAC reprojection threshold, query pixels
  int iterations = 300;       ///< RANSAC iterations
  /// Also match the features of this many places each side (their recorded poses known),
  /// expressed in the place's camera frame; 0: the place's own.
  int views = 1;
  vision::MatcherParams match{64, 0.85};  ///< descriptor matching (Hamming, ratio test)
  /// Then guided rounds: each recorded point matched among the query features within this
  /// radius (query px) of where the pose projects it, and the pose refined; one round per radius.
  std::vector<double> guided_radii_px = {20.0, 8.0};
  vision::MatcherParams guided_match{64, 0.9};  ///< matching within the guided radius
  /// Recorded features without depth (far walls) are used as points this far along their
  /// ray, m (their bearing fixes the rotation; the walker's offset moves them little); <= 0:
  /// not used.
  double far_depth_m = 0.0;
  double max_offset_m = 1.2;  ///< a pose further from the place is rejected, m
  /// The heading is re-expressed at the place nearest the fitted position within +- this many
  /// places of the matched one (the fitted pose knows where the walker is; a sequence match
  /// is often one place off); 0: at the matched place.
  int reanchor = 2;
  /// When the pose at the heading place fails, the places up to this many away are tried
  /// (the most inliers wins) before the HOG scans' pose seeds it; 0: the heading place only.
  int search = 1;
  /// ... also when its pose has fewer inliers than this.
  int strong_inliers = 40;
  /// Seeds of the guided matching per place: the rotation scan's heading and its next best
  /// minima more than 10 degrees away (at most this many in all).
  int seeds = 2;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Result of featurePose().
struct FeaturePose {
  bool valid = false;
  int matches = 0;         ///< descriptor matches
  int inliers = 0;         ///< PnP inliers
  Eigen::Matrix3d R_q_p;   ///< rotation: place camera frame -> query camera frame
  Eigen::Vector3d t_q_p;   ///< X_q = R_q_p X_p + t_q_p, m
  double yaw_deg = 0.0;    ///< heading: the place's optical axis seen from the query,
                           ///< right positive (as the route's heading)
  double lateral_m = 0.0;  ///< query camera centre in the place's frame: x (right), m
  double forward_m = 0.0;  ///< ... z (forward), m
};

/// Yaw (degrees, right positive) of the direction `dir_q` (query camera frame) seen from the
/// query: atan2(x, z).
double yawOfDirection(const Eigen::Vector3d& dir_q);

/// Pose of the query (its ORB features `query`, undistorted pixels of `query_camera`) relative
/// to route place `place`, from the route's recorded features: from `seed` when given (guided
/// matches around where it projects the recorded points, robust Gauss-Newton from it), else
/// from descriptor matches over the whole query and RANSAC; then the guided rounds. Invalid
/// when the route has no features, too few matches or inliers, or the pose is implausible.
FeaturePose featurePose(const Route& route, int place, const vision::Features& query,
                        const PinholeCamera& query_camera, const FeaturePoseParams& params,
                        const FeaturePose* seed = nullptr);
/// The pose of a heading (degrees, as FeaturePose::yaw_deg) and a lateral / forward offset
/// of the query camera in the place's frame (m), level with it.
FeaturePose poseFromHeading(double yaw_deg, double lateral_m, double forward_m);

}  // namespace wayfinder::place
