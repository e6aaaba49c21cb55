#pragma once
/// @file Sequence matching against a recorded route (SeqSLAM and its improved form):
/// local normalization of difference vectors, DP matching with a bounded speed ratio,
/// and SeqSLAM's constant-velocity line search. The latest query frame represents the
/// sequence, so matching runs online.

#include <deque>
#include <string>
#include <vector>

namespace wayfinder::place {

/// Local normalization (SeqSLAM's local contrast enhancement) of a difference vector over
/// route places: out[i] = (d[i] - mean) / std over places [i - window/2, i + window/2]
/// (clamped to the route). std is floored at min_std. `out` may alias `d`.
void localNormalize(const float* d, int n, int window, float min_std, float* out);

/// DP sequence matching parameters.
struct DpParams {
  int min_step = 0;           ///< fewest places advanced per query frame (speed ratio bound)
  int max_step = 3;           ///< most places advanced per query frame (speed ratio bound)
  float step_penalty = 3.0f;  ///< cost added per place of |step - speed|, normalized units
  /// Expected places per query frame (the recording / query speed ratio): a step s costs
  /// step_penalty * (|s - speed| - min over steps of |s' - speed|), so the nearest whole
  /// step is free. 1: the recording speed.
  float speed = 1.0f;
  /// Cost per place of change between consecutive steps (the DP then runs over (place, last
  /// step) states, so a steady speed other than 1 place per frame is cheap when step_penalty
  /// is small), normalized units; 0 with no_double_stop false: the plain place DP.
  float change_penalty = 0.0f;
  bool no_double_stop = false;  ///< forbid two zero steps in a row (speed ratio >= 1/2)
  /// More speed hypotheses (places per query frame) for the plain place DP: the DP is run
  /// once per hypothesis as well as at `speed`, and each place keeps its cheapest, a
  /// hypothesis paying speed_prior per frame and per place per frame of |s - speed| (a walker
  /// steadily faster than the recording is then not held behind by the step penalty).
  /// Empty: `speed` only. Default: one faster hypothesis, 1.25 (a walker 25% faster than
  /// the surveyor lagged 2-3 places behind; see docs/route_localization.md, round 7).
  std::vector<float> speeds = {1.25f};
  float speed_prior = 0.4f;  ///< see speeds, normalized units per frame
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Best path cost per end place through `cols` (oldest first; each column holds one cost per
/// route place, lower is better): C_k(i) = cols[k][i] + min_s C_{k-1}(i - s) + penalty, s in
/// [min_step, max_step]. Returns the mean cost per frame of the best path ending at each place
/// in the last column; `path` (if given) receives the best path's places, oldest first
/// (plain place DP only). With change_penalty > 0 or no_double_stop the state is (place,
/// last step) and a step change costs change_penalty per place.
std::vector<float> dpSequenceCosts(const std::vector<const float*>& cols, int n,
                                   const DpParams& params, std::vector<int>* path = nullptr);

/// dpSequenceCosts() at params.speed and at each of params.speeds (that hypothesis's cost
/// plus params.speed_prior * |s - params.speed|), the cheapest per end place: the online
/// matcher's costs.
std::vector<float> dpCostsOverSpeeds(const std::vector<const float*>& cols, int n,
                                     const DpParams& params);

/// Constant-velocity line search parameters (plain SeqSLAM).
struct LineParams {
  float v_min = 0.8f;   ///< slowest place advance per query frame
  float v_max = 1.2f;   ///< fastest place advance per query frame
  float v_step = 0.1f;  ///< velocity step
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Mean cost along the best straight line ending at each place of the last column:
/// the path visits place round(i - v * (K - 1 - k)) at column k (clamped to >= 0).
std::vector<float> lineSequenceCosts(const std::vector<const float*>& cols, int n,
                                     const LineParams& params);

/// What to compare, how to search, and whether Markov filtering follows.
struct SeqSlamParams {
  bool use_hog = true;    ///< HOG + SAD (improved) instead of patch-normalized intensity
  bool use_dp = true;     ///< DP with bounded speed ratio instead of the constant-velocity line
  int ds = 10;            ///< sequence length, query frames (>= 1)
  int norm_window = 10;   ///< local normalization window, route places (>= 2)
  float min_std = 1e-4f;  ///< floor of the local standard deviation, difference units
  float shift = 4.0f;     ///< added to normalized differences so that costs stay > 0
  float floor = 0.05f;    ///< smallest shifted cost, so that ratios stay finite
  DpParams dp;            ///< DP search
  LineParams line;        ///< line search
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Online sequence matcher: keeps the last ds normalized difference vectors and scores each
/// route place as the end of the query sequence. Not thread-safe; one per query stream.
class SequenceMatcher {
 public:
  /// `n` route places. Throws InputError if params are invalid or n < 1.
  SequenceMatcher(int n, const SeqSlamParams& params);

  /// Adds the raw difference vector (n values, lower = more similar) of the newest query frame
  /// and returns the sequence cost of each place (mean shifted normalized cost, > 0).
  const std::vector<float>& push(const std::vector<float>& differences);
  /// Costs from the last push().
  const std::vector<float>& costs() const { return costs_; }
  /// Frames currently in the window.
  int frames() const { return static_cast<int>(window_.size()); }
  const SeqSlamParams& params() const { return params_; }
  /// Sets the DP's expected places per query frame and step penalty for the next push()
  /// (online speed estimate, start-up phase). Throws InputError if invalid.
  void setSpeedModel(float speed, float step_penalty);

 private:
  int n_;
  SeqSlamParams params_;
  std::deque<std::vector<float>> window_;
  std::vector<float> costs_;
};

/// Index of the smallest cost and the ratio of it to the smallest cost outside
/// [best - exclude, best + exclude] (SeqSLAM's uniqueness test; lower = more distinctive).
struct BestMatch {
  int index = -1;
  float cost = 0.0f;
  float ratio = 1.0f;
};
/// See BestMatch.
BestMatch bestMatch(const std::vector<float>& costs, int exclude);

}  // namespace wayfinder::place
