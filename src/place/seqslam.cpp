#include <wayfinder/place/seqslam.h>

#include <wayfinder/core/error.h>
#include <algorithm>
#include <cmath>
#include <limits>

namespace wayfinder::place {

void localNormalize(const float* d, int n, int window, float min_std, float* out) {
  // Prefix sums in double: windows are short but routes can be long.
  std::vector<double> s(n + 1, 0.0), s2(n + 1, 0.0);
  for (int i = 0; i < n; ++i) {
    s[i + 1] = s[i] + d[i];
    s2[i + 1] = s2[i] + static_cast<double>(d[i]) * d[i];
  }
  const int half = window / 2;
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - half), b = std::min(n - 1, i + half);
    const double m = b - a + 1;
    const double mean = (s[b + 1] - s[a]) / m;
    const double var = std::max(0.0, (s2[b + 1] - s2[a]) / m - mean * mean);
    const double sd = std::max(std::sqrt(var), static_cast<double>(min_std));
    out[i] = static_cast<float>((d[i] - mean) / sd);
  }
}

std::string DpParams::validate() const {
  if (min_step < 0 || max_step < min_step || max_step > 50) {
    return "dp steps must satisfy 0 <= min_step <= max_step <= 50";
  }
  if (!(step_penalty >= 0.0f)) return "dp step_penalty must be >= 0";
  if (!(speed >= 0.0f && speed <= 50.0f)) return "dp speed must be in [0, 50] places per frame";
  if (!(change_penalty >= 0.0f)) return "dp change_penalty must be >= 0";
  if (no_double_stop && max_step < 1) return "dp no_double_stop needs max_step >= 1";
  for (float s : speeds) {
    if (!(s >= 0.0f && s <= 50.0f)) return "dp speeds must be in [0, 50] places per frame";
  }
  if (!(speed_prior >= 0.0f)) return "dp speed_prior must be >= 0";
  if (!speeds.empty() && (change_penalty > 0.0f || no_double_stop))
    return "dp speeds need the plain place dp (no change_penalty, no no_double_stop)";
  return "";
}

std::string LineParams::validate() const {
  if (!(v_min >= 0.0f) || !(v_max >= v_min) || !(v_step > 0.0f)) {
    return "line velocities must satisfy 0 <= v_min <= v_max and v_step > 0";
  }
  return "";
}

std::string SeqSlamParams::validate() const {
  if (ds < 1) return "ds must be >= 1";
  if (norm_window < 2) return "norm_window must be >= 2";
  if (!(min_std > 0.0f)) return "min_std must be > 0";
  if (!(floor > 0.0f)) return "floor must be > 0";
  if (std::string why = dp.validate(); !why.empty()) return why;
  return line.validate();
}

namespace {

// DP over (place, last step) states: C_k(i, s) = cols[k][i] + step_penalty |s - 1| +
// min_s' C_{k-1}(i - s, s') + change_penalty |s - s'| (s' = s = 0 forbidden with
// no_double_stop). Paths that would start before place 0 start at place 0.
std::vector<float> dpSpeedStateCosts(const std::vector<const float*>& cols, int n,
                                     const DpParams& p) {
  const int S = p.max_step - p.min_step + 1;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  std::vector<float> prev(static_cast<size_t>(n) * S), cur(prev.size());
  for (int i = 0; i < n; ++i) {
    for (int a = 0; a < S; ++a) prev[static_cast<size_t>(i) * S + a] = cols[0][i];
  }
  for (size_t k = 1; k < cols.size(); ++k) {
    const float* c = cols[k];
    for (int i = 0; i < n; ++i) {
      for (int a = 0; a < S; ++a) {
        const int s = p.min_step + a;
        const int j = std::max(0, i - s);
        const float* pj = &prev[static_cast<size_t>(j) * S];
        float best = kInf;
        for (int b = 0; b < S; ++b) {
          const int s2 = p.min_step + b;
          if (p.no_double_stop && s == 0 && s2 == 0) continue;
          best = std::min(best, pj[b] + p.change_penalty * static_cast<float>(std::abs(s - s2)));
        }
        cur[static_cast<size_t>(i) * S + a] =
            c[i] + best + p.step_penalty * static_cast<float>(std::abs(s - 1));
      }
    }
    std::swap(prev, cur);
  }
  std::vector<float> out(n);
  const float inv = 1.0f / static_cast<float>(cols.size());
  for (int i = 0; i < n; ++i) {
    const float* pi = &prev[static_cast<size_t>(i) * S];
    out[i] = *std::min_element(pi, pi + S) * inv;
  }
  return out;
}

}  // namespace

std::vector<float> dpSequenceCosts(const std::vector<const float*>& cols, int n, const DpParams& p,
                                   std::vector<int>* path) {
  WF_ASSERT(!cols.empty() && n > 0, "dp needs at least one column and one place");
  if (p.change_penalty > 0.0f || p.no_double_stop) {
    WF_ASSERT(path == nullptr, "the speed-state dp does not return paths");
    return dpSpeedStateCosts(cols, n, p);
  }
  const size_t k_count = cols.size();
  constexpr float kInf = std::numeric_limits<float>::infinity();
  // Penalty of each step relative to the cheapest (the whole step nearest the speed).
  auto dev = [&](int s) { return std::abs(static_cast<float>(s) - p.speed); };
  float dev_min = kInf;
  for (int s = p.min_step; s <= p.max_step; ++s) dev_min = std::min(dev_min, dev(s));
  std::vector<float> pen(p.max_step + 1, 0.0f);
  for (int s = p.min_step; s <= p.max_step; ++s) pen[s] = p.step_penalty * (dev(s) - dev_min);
  std::vector<float> prev(cols[0], cols[0] + n), cur(n);
  // Back-pointers only when a path is wanted (tests, diagnostics).
  std::vector<std::vector<int>> back;
  if (path) back.assign(k_count, std::vector<int>(n, -1));
  for (size_t k = 1; k < k_count; ++k) {
    const float* c = cols[k];
    for (int i = 0; i < n; ++i) {
      float best = kInf;
      int arg = -1;
      for (int s = p.min_step; s <= p.max_step; ++s) {
        const int j = i - s;
        if (j < 0) break;
        const float v = prev[j] + pen[s];
        if (v < best) {
          best = v;
          arg = j;
        }
      }
      if (arg < 0) {
        // Near the route start a path may begin before the first place: clamp to place 0.
        best = prev[0] + p.step_penalty * std::max(0.0f, dev(i) - dev_min);
        arg = 0;
      }
      cur[i] = c[i] + best;
      if (path) back[k][i] = arg;
    }
    std::swap(prev, cur);
  }
  const float inv = 1.0f / static_cast<float>(k_count);
  for (float& v : prev) v *= inv;
  if (path) {
    path->assign(k_count, 0);
    int i = static_cast<int>(std::min_element(prev.begin(), prev.end()) - prev.begin());
    for (size_t k = k_count; k-- > 0;) {
      (*path)[k] = i;
      if (k > 0) i = back[k][i];
    }
  }
  return prev;
}

std::vector<float> dpCostsOverSpeeds(const std::vector<const float*>& cols, int n,
                                     const DpParams& p) {
  std::vector<float> costs = dpSequenceCosts(cols, n, p);
  for (float s : p.speeds) {
    DpParams dp = p;
    dp.speed = s;
    const float prior = p.speed_prior * std::abs(s - p.speed);
    const std::vector<float> c = dpSequenceCosts(cols, n, dp);
    for (int i = 0; i < n; ++i) costs[i] = std::min(costs[i], c[i] + prior);
  }
  return costs;
}

std::vector<float> lineSequenceCosts(const std::vector<const float*>& cols, int n,
                                     const LineParams& p) {
  WF_ASSERT(!cols.empty() && n > 0, "line search needs at least one column and one place");
  const int k_count = static_cast<int>(cols.size());
  std::vector<float> best(n, std::numeric_limits<float>::infinity());
  const int steps = static_cast<int>(std::floor((p.v_max - p.v_min) / p.v_step + 1e-4f)) + 1;
  std::vector<int> offs(k_count);
  for (int vi = 0; vi < steps; ++vi) {
    const float v = p.v_min + p.v_step * static_cast<float>(vi);
    for (int k = 0; k < k_count; ++k) {
      offs[k] = static_cast<int>(std::lround(v * static_cast<float>(k_count - 1 - k)));
    }
    for (int i = 0; i < n; ++i) {
      float sum = 0.0f;
      for (int k = 0; k < k_count; ++k) sum += cols[k][std::max(0, i - offs[k])];
      best[i] = std::min(best[i], sum);
    }
  }
  const float inv = 1.0f / static_cast<float>(k_count);
  for (float& v : best) v *= inv;
  return best;
}

SequenceMatcher::SequenceMatcher(int n, const SeqSlamParams& params) : n_(n), params_(params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  if (n < 1) throw InputError("sequence matcher needs a route with at least one place");
}

void SequenceMatcher::setSpeedModel(float speed, float step_penalty) {
  DpParams dp = params_.dp;
  dp.speed = speed;
  dp.step_penalty = step_penalty;
  if (const std::string why = dp.validate(); !why.empty()) throw InputError(why);
  params_.dp = dp;
}

const std::vector<float>& SequenceMatcher::push(const std::vector<float>& differences) {
  WF_ASSERT(static_cast<int>(differences.size()) == n_, "difference vector has wrong length");
  std::vector<float> col(n_);
  localNormalize(differences.data(), n_, params_.norm_window, params_.min_std, col.data());
  for (float& v : col) v = std::max(v + params_.shift, params_.floor);
  window_.push_back(std::move(col));
  while (static_cast<int>(window_.size()) > params_.ds) window_.pop_front();
  std::vector<const float*> cols;
  cols.reserve(window_.size());
  for (const auto& c : window_) cols.push_back(c.data());
  costs_ = params_.use_dp ? dpCostsOverSpeeds(cols, n_, params_.dp)
                          : lineSequenceCosts(cols, n_, params_.line);
  return costs_;
}

BestMatch bestMatch(const std::vector<float>& costs, int exclude) {
  BestMatch m;
  if (costs.empty()) return m;
  m.index = static_cast<int>(std::min_element(costs.begin(), costs.end()) - costs.begin());
  m.cost = costs[m.index];
  float second = std::numeric_limits<float>::infinity();
  for (int i = 0; i < static_cast<int>(costs.size()); ++i) {
    if (std::abs(i - m.index) > exclude) second = std::min(second, costs[i]);
  }
  m.ratio = std::isfinite(second) && second > 0.0f ? m.cost / second : 0.0f;
  return m;
}

}  // namespace wayfinder::place
