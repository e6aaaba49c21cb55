#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/place/markov.h>
#include <wayfinder/place/seqslam.h>
#include <cmath>
#include <random>

using namespace wayfinder::place;

TEST(SeqSlam, LocalNormalizationOverWindow) {
  std::vector<float> d = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  std::vector<float> out(d.size());
  localNormalize(d.data(), 10, 4, 1e-4f, out.data());
  // Place 5: window [3, 7] = {4..8}, mean 6, population std sqrt(2).
  EXPECT_NEAR(out[5], 0.0f, 1e-5f);
  EXPECT_NEAR(out[3], 0.0f, 1e-5f);  // window [1, 5] = {2..6}: mean 4
  EXPECT_NEAR(out[4] - out[3], 0.0f, 1e-5f);
  // Place 0: window [0, 2] = {1, 2, 3}: mean 2, std sqrt(2/3).
  EXPECT_NEAR(out[0], -1.0 / std::sqrt(2.0 / 3.0), 1e-5);
  // A flat vector stays finite (std floor).
  std::vector<float> flat(10, 3.0f);
  localNormalize(flat.data(), 10, 4, 1e-4f, flat.data());
  for (float v : flat) EXPECT_EQ(v, 0.0f);
  // Removes a slow trend: a dip on a slope stands out against its neighbours.
  std::vector<float> slope(50);
  for (int i = 0; i < 50; ++i) slope[i] = 0.01f * i;
  slope[30] -= 0.2f;
  std::vector<float> n(50);
  localNormalize(slope.data(), 50, 10, 1e-4f, n.data());
  EXPECT_EQ(std::min_element(n.begin(), n.end()) - n.begin(), 30);
}

namespace {
// Difference matrix (query frames x places) with a low valley along `path` and noise.
std::vector<std::vector<float>> valley(const std::vector<int>& path, int n, unsigned seed,
                                       float noise = 0.3f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<std::vector<float>> cols(path.size(), std::vector<float>(n));
  for (size_t k = 0; k < path.size(); ++k) {
    for (int i = 0; i < n; ++i) cols[k][i] = 1.0f + noise * u(rng);
    cols[k][path[k]] = 0.2f + noise * u(rng);
  }
  return cols;
}
}  // namespace

TEST(SeqSlam, DpRecoversAlignmentWithSpeedChanges) {
  // Walker stops, walks at the recording speed, then at 2x and 3x, then 1x again.
  const std::vector<int> steps = {0, 0, 1, 1, 2, 3, 2, 1, 0, 1, 3, 1};
  std::vector<int> path = {40};
  for (int s : steps) path.push_back(path.back() + s);
  const auto cols = valley(path, 200, 7);
  std::vector<const float*> ptrs;
  for (const auto& c : cols) ptrs.push_back(c.data());
  DpParams free_steps;
  free_steps.step_penalty = 0.05f;
  std::vector<int> got;
  const std::vector<float> costs = dpSequenceCosts(ptrs, 200, free_steps, &got);
  EXPECT_EQ(got, path);
  EXPECT_EQ(std::min_element(costs.begin(), costs.end()) - costs.begin(), path.back());

  // The constant-velocity line of plain SeqSLAM cannot follow it exactly: its best cost is higher.
  const std::vector<float> line = lineSequenceCosts(ptrs, 200, LineParams{});
  EXPECT_GT(*std::min_element(line.begin(), line.end()),
            *std::min_element(costs.begin(), costs.end()) + 0.1f);

  // A large step penalty holds the path to the recording speed (steps of 1).
  std::vector<int> stiff;
  dpSequenceCosts(ptrs, 200, DpParams{}, &stiff);
  for (size_t k = 1; k < stiff.size(); ++k) EXPECT_EQ(stiff[k] - stiff[k - 1], 1);

  // Steps above the speed bound are not followed.
  DpParams slow = free_steps;
  slow.max_step = 1;
  std::vector<int> got_slow;
  dpSequenceCosts(ptrs, 200, slow, &got_slow);
  EXPECT_NE(got_slow, path);
}

// A walker at half the recording speed (a stop every other frame) beside a decoy valley that
// advances one place per frame: with the speed assumed to be 1 the step penalty prefers the
// decoy; told the speed (0.5 places per frame) the DP follows the walker.
TEST(SeqSlam, DpSpeedModelFollowsSlowWalker) {
  const int n = 80, frames = 10;
  std::vector<std::vector<float>> cols(frames, std::vector<float>(n, 3.0f));
  std::vector<int> walker, decoy;
  for (int k = 0; k < frames; ++k) {
    walker.push_back(20 + k / 2);
    decoy.push_back(50 + k);
    cols[k][walker.back()] = 1.0f;
    cols[k][decoy.back()] = 2.0f;
  }
  std::vector<const float*> ptrs;
  for (const auto& c : cols) ptrs.push_back(c.data());
  DpParams one;  // speed 1, step penalty 3
  std::vector<int> got;
  std::vector<float> costs = dpSequenceCosts(ptrs, n, one, &got);
  EXPECT_EQ(got, decoy);
  DpParams half = one;
  half.speed = 0.5f;
  costs = dpSequenceCosts(ptrs, n, half, &got);
  EXPECT_EQ(got, walker);
  EXPECT_NEAR(costs[walker.back()], 1.0f, 1e-5f);  // steps 0 and 1 are both free at 0.5
  // At 0.7 a stop costs 0.4 of the penalty: 5 stops, 2.0 in all, over 10 frames.
  DpParams slow = one;
  slow.speed = 0.7f;
  costs = dpSequenceCosts(ptrs, n, slow, &got);
  EXPECT_EQ(got, walker);
  EXPECT_NEAR(costs[walker.back()], 1.0f + 5 * 0.4f * 3.0f / frames, 1e-4f);
  // The matcher takes the speed model per push; an invalid one is an input error.
  SeqSlamParams sp;
  SequenceMatcher m(n, sp);
  EXPECT_THROW(m.setSpeedModel(-1.0f, 3.0f), wayfinder::InputError);
  EXPECT_THROW(m.setSpeedModel(1.0f, -3.0f), wayfinder::InputError);
  m.setSpeedModel(0.5f, 3.0f);
  EXPECT_FLOAT_EQ(m.params().dp.speed, 0.5f);
}

// A walker a third faster than the recording (steps 1, 1, 2, ...) and a decoy valley that
// starts with it but advances one place per frame (3 places behind at the end): at speed 1 the step
// penalty (3 per extra place) holds the match on the decoy; with a 1.25 hypothesis (a step of 2
// costs half the penalty, plus the hypothesis's prior) the walker's path is cheaper.
TEST(SeqSlam, FasterSpeedHypothesisFollowsFastWalker) {
  const int n = 80, frames = 10;
  std::vector<std::vector<float>> cols(frames, std::vector<float>(n, 3.0f));
  std::vector<int> walker = {20}, decoy;
  for (int k = 1; k < frames; ++k) walker.push_back(walker.back() + (k % 3 == 0 ? 2 : 1));
  for (int k = 0; k < frames; ++k) {
    decoy.push_back(walker.back() - 3 - (frames - 1 - k));
    cols[k][decoy.back()] = 2.0f;
    cols[k][walker[k]] = 1.0f;  // the first three frames' cells are shared
  }
  std::vector<const float*> ptrs;
  for (const auto& c : cols) ptrs.push_back(c.data());
  DpParams one;
  one.speeds.clear();
  std::vector<float> c = dpCostsOverSpeeds(ptrs, n, one);
  EXPECT_EQ(std::min_element(c.begin(), c.end()) - c.begin(), decoy.back());
  EXPECT_NEAR(c[walker.back()], 1.0f + 3 * 3.0f / frames, 1e-4f);  // three steps of 2
  DpParams fast = one;
  fast.speeds = {1.25f};
  fast.speed_prior = 0.4f;
  c = dpCostsOverSpeeds(ptrs, n, fast);
  EXPECT_EQ(std::min_element(c.begin(), c.end()) - c.begin(), walker.back());
  EXPECT_NEAR(c[walker.back()], 1.0f + 3 * 1.5f / frames + 0.4f * 0.25f, 1e-4f);
  EXPECT_NEAR(c[decoy.back()], (3 * 1.0f + 7 * 2.0f) / frames, 1e-4f);  // speed 1, no prior
  // A prior large enough keeps the recording speed; invalid hypotheses are input errors.
  fast.speed_prior = 10.0f;
  c = dpCostsOverSpeeds(ptrs, n, fast);
  EXPECT_EQ(std::min_element(c.begin(), c.end()) - c.begin(), decoy.back());
  fast.speeds = {-1.0f};
  EXPECT_FALSE(fast.validate().empty());
  fast.speeds = {1.25f};
  fast.speed_prior = -1.0f;
  EXPECT_FALSE(fast.validate().empty());
  fast.speed_prior = 0.4f;
  fast.change_penalty = 1.0f;
  EXPECT_FALSE(fast.validate().empty());
}

TEST(SeqSlam, LineSearchFindsConstantVelocity) {
  std::vector<int> path;
  for (int k = 0; k < 10; ++k) path.push_back(100 + k);
  const auto cols = valley(path, 300, 3);
  std::vector<const float*> ptrs;
  for (const auto& c : cols) ptrs.push_back(c.data());
  const std::vector<float> line = lineSequenceCosts(ptrs, 300, LineParams{});
  const BestMatch m = bestMatch(line, 10);
  EXPECT_EQ(m.index, 109);
  EXPECT_LT(m.ratio, 0.5f);
  EXPECT_GT(m.ratio, 0.0f);
}

TEST(SeqSlam, MatcherOnlineWithShiftedCosts) {
  SeqSlamParams p;
  p.ds = 5;
  SequenceMatcher m(100, p);
  std::vector<float> diff(100);
  for (int k = 0; k < 8; ++k) {
    for (int i = 0; i < 100; ++i) diff[i] = 1.0f + 0.1f * std::sin(0.7f * i + k);
    diff[20 + k] = 0.2f;
    const auto& c = m.push(diff);
    for (float v : c) EXPECT_GT(v, 0.0f);
    EXPECT_EQ(std::min_element(c.begin(), c.end()) - c.begin(), 20 + k);
  }
  EXPECT_EQ(m.frames(), 5);
  SeqSlamParams bad;
  bad.ds = 0;
  EXPECT_THROW(SequenceMatcher(10, bad), wayfinder::InputError);
}

TEST(Markov, TransitionsToCurrentOrNextThree) {
  MarkovParams p;
  p.uniform = 0.0f;
  MarkovLocalizer m(10, p);
  m.update(std::vector<float>{1, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000});
  ASSERT_NEAR(m.belief()[0], 1.0, 1e-9);
  m.predict();
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(m.belief()[i], 0.25, 1e-12);
  for (int i = 4; i < 10; ++i) EXPECT_NEAR(m.belief()[i], 0.0, 1e-12);
  // Mass past the end leaves the route: the last place is no sink. Equal belief on the last
  // two places: place 1 keeps 1/4 of its own and gets 1/4 of place 0's -> 2/3 after renormalizing.
  MarkovLocalizer e(2, p);
  e.update({1, 1});
  e.predict();
  EXPECT_NEAR(e.belief()[0], 1.0 / 3.0, 1e-9);
  EXPECT_NEAR(e.belief()[1], 2.0 / 3.0, 1e-9);
  double total = 0;
  for (double b : m.belief()) total += b;
  EXPECT_NEAR(total, 1.0, 1e-12);
}

TEST(Markov, LikelihoodIsBestOverCostAndUniformMix) {
  MarkovParams p;
  p.power = 1.0f;
  p.uniform = 0.0f;
  MarkovLocalizer m(4, p);
  m.update({1.0f, 2.0f, 4.0f, 4.0f});
  // Uniform prior times (1, 1/2, 1/4, 1/4), normalized.
  EXPECT_NEAR(m.belief()[0], 1.0 / 2.0, 1e-9);
  EXPECT_NEAR(m.belief()[1], 1.0 / 4.0, 1e-9);
  EXPECT_EQ(m.best(), 0);
  EXPECT_NEAR(m.massNear(0, 1), 0.75, 1e-9);
  p.uniform = 0.1f;
  MarkovLocalizer u(4, p);
  u.update({1.0f, 1e6f, 1e6f, 1e6f});
  u.predict();
  // Far places keep the uniform share, so a kidnapped walker can be found again.
  EXPECT_GT(u.belief()[3], 0.02);
  MarkovParams bad;
  bad.power = 0;
  EXPECT_THROW(MarkovLocalizer(4, bad), wayfinder::InputError);
}

TEST(Markov, TracksAMovingWalkerThroughAmbiguity) {
  MarkovParams p;
  MarkovLocalizer m(50, p);
  std::vector<float> costs(50);
  for (int t = 0; t < 20; ++t) {
    const int truth = 5 + t;
    for (int i = 0; i < 50; ++i) costs[i] = 2.0f;
    costs[truth] = 1.0f;
    if (t >= 10) costs[45] = 0.95f;  // a look-alike far away, slightly better on its own
    m.step(costs);
    EXPECT_EQ(m.best(), truth) << "frame " << t;
  }
}
