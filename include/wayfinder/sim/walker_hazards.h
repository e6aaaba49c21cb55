#pragma once
/// @file How the simulated walker (sim/walker.h) reacts to obstacle and step cues it hears
/// (issue 9): "Stop" stops it until the next route cue (or "Go ahead" / a veer cue); "Veer
/// left/right" turns it a little (with human imprecision); an obstacle warning slows it for
/// a few metres; a step warning makes it step carefully (slowly, feeling for the edge) over
/// the next metres. Acts only on the words heard, after the walker's reaction delay.

#include <Eigen/Core>
#include <optional>
#include <random>
#include <string>
#include <wayfinder/nav/instructions.h>

namespace wayfinder::sim {

/// What a heard hazard message asks for.
enum class HazardCue {
  kNone,
  kStop,
  kGoAhead,
  kVeerLeft,
  kVeerRight,
  kKeepLeft,
  kKeepRight,
  kObstacle,
  kStep
};
/// The cue a message names, from its words only ("Veer left", "Veer slightly right",
/// "Keep left", "Stop",
/// "Step down ahead, 2 metres", "Obstacle ahead, 1.5 metres", "Person ahead, ..."). kNone
/// for other messages. `slight` (if given) is set for "veer slightly ...".
HazardCue parseHazardCue(const std::string& text, bool* slight = nullptr);

/// Reaction settings (defaults: a cautious cane user).
struct HazardReactionParams {
  double veer_deg = 25.0;          ///< "veer left/right" turns the body this much, deg ...
  double veer_sd_deg = 6.0;        ///< ... +- this (1 sigma), deg
  double slight_deg = 12.0;        ///< "veer slightly left/right": this much, deg ...
  double slight_sd_deg = 4.0;      ///< ... +- this (1 sigma), deg
  double warned_speed_mps = 0.7;   ///< after an obstacle/person warning: at most this, m/s ...
  double warned_for_m = 2.5;       ///< ... for this far, m
  double careful_speed_mps = 0.4;  ///< after a step warning: stepping carefully, m/s ...
  double careful_for_m = 5.0;      ///< ... for this far (the step is found with the feet), m
  /// "Keep left/right": the walker edges sideways at keep_angle_deg (+- keep_angle_sd_deg)
  /// to where it was going until it has moved keep_shift_m (+- keep_shift_sd_m, judged by
  /// the walker, at least 0.15 m) sideways, then turns back to that direction by its own
  /// sense of it (+- keep_return_sd_deg); its usual veer goes on throughout.
  double keep_shift_m = 0.5;        ///< m
  double keep_shift_sd_m = 0.15;    ///< m (1 sigma)
  double keep_angle_deg = 30.0;     ///< deg
  double keep_angle_sd_deg = 8.0;   ///< deg (1 sigma)
  double keep_return_sd_deg = 6.0;  ///< deg (1 sigma)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// The walker's hazard state. Distances are the walker's walked path length, m.
class HazardReaction {
 public:
  explicit HazardReaction(const HazardReactionParams& params = {}) : p_(params) {}

  /// Acts on a heard hazard message (its kind is kHazard). `yaw` is where the body faces,
  /// rad; `walked_m` the path walked so far. Returns the new desired heading for a veer cue,
  /// else nullopt.
  std::optional<double> act(const nav::GuidanceEvent& event, double yaw, double walked_m,
                            std::mt19937_64& rng);
  /// The same, for "Keep left/right" too: `p` is where the walker is, `intended_yaw` the
  /// direction it means to walk (it returns to it once it has edged sideways).
  std::optional<double> act(const nav::GuidanceEvent& event, double yaw, double walked_m,
                            std::mt19937_64& rng, const Eigen::Vector2d& p, double intended_yaw);
  /// While keeping left/right: at `p`, the sideways shift done (or the walker went 3 m on
  /// without making it)? Then the heading to walk on again (once), else nullopt.
  std::optional<double> keepDone(const Eigen::Vector2d& p, std::mt19937_64& rng);
  /// A turn or another cue replaces a sideways shift under way.
  void cancelKeep() { keep_.reset(); }
  bool keeping() const { return keep_.has_value(); }
  /// A route cue was acted on: a stop is over.
  void resume() { holding_ = false; }
  int keeps() const { return keeps_; }
  /// Standing still after "Stop" until told to go on.
  bool holding() const { return holding_; }
  /// Speed limit now, m/s (infinity when none).
  double speedCap(double walked_m) const;
  /// Stepping carefully: a step warning was acted on within careful_for_m.
  bool careful(double walked_m) const;
  /// Messages acted on: stops, veers, warnings.
  int stops() const { return stops_; }
  int veers() const { return veers_; }
  int warnings() const { return warnings_; }

 private:
  HazardReactionParams p_;
  bool holding_ = false;
  std::optional<double> warned_at_m_, careful_at_m_;
  struct Keep {
    Eigen::Vector2d origin, side;  ///< where it started; unit vector to the shift's side
    double base_yaw = 0, target_m = 0;
  };
  std::optional<Keep> keep_;
  int stops_ = 0, veers_ = 0, warnings_ = 0, keeps_ = 0;
};

}  // namespace wayfinder::sim
