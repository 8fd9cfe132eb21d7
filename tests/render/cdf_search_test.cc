// The indexed CDF search (render/cdf_search.h) returns what a binary search of the same table
// returns, for every size that pads differently, with zero-width steps, at the ends of [0, 1).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "render/cdf_search.h"

namespace vbl::render {
namespace {

// The step holding u by std::upper_bound (the last entry <= u), clamped to the n steps.
int BinarySearchStep(const float* cdf, int n, float u) {
  const int i = int(std::upper_bound(cdf, cdf + n + 1, u) - cdf) - 1;
  return std::clamp(i, 0, n - 1);
}

// `count` random CDFs of n steps; about a third of the steps have zero width (black texels), and
// one CDF is all in one step (a sun).
CdfTable RandomTable(int n, int count, std::mt19937& rng) {
  CdfTable t;
  t.Resize(n, count);
  std::uniform_real_distribution<double> w01(0.0, 1.0);
  for (int i = 0; i < count; ++i) {
    std::vector<double> w(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) w[std::size_t(k)] = w01(rng) < 0.33 ? 0.0 : w01(rng);
    if (i == 0) std::fill(w.begin(), w.end(), 0.0), w[std::size_t(n / 2)] = 1.0;
    double total = 0;
    for (double x : w) total += x;
    if (!(total > 0)) w[0] = total = 1.0;
    float* e = t.Entries(i);
    double acc = 0;
    e[0] = 0;
    for (int k = 0; k < n; ++k) e[k + 1] = float(acc += w[std::size_t(k)] / total);
    e[n] = 1.0f;
  }
  t.Index();
  return t;
}

TEST(CdfTable, FindsWhatABinarySearchFinds) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  for (int n : {1, 2, 15, 16, 17, 100, 512, 1000, 1024, 2048, 4096, 4097, 8192}) {
    const int count = 7;
    const CdfTable t = RandomTable(n, count, rng);
    for (int trial = 0; trial < 2000; ++trial) {
      int which[kCdfBatch], step[kCdfBatch];
      float u[kCdfBatch], rem[kCdfBatch];
      const int m = 1 + trial % kCdfBatch;
      for (int k = 0; k < m; ++k) {
        which[k] = int(rng() % count);
        // The ends of the range and the entries themselves, besides uniforms.
        const int kind = int(rng() % 4);
        const float* e = t.Entries(which[k]);
        u[k] = kind == 0 ? 0.0f : kind == 1 ? 0.99999994f : kind == 2 ? e[rng() % n] : u01(rng);
        u[k] = std::min(u[k], 0.99999994f);  // an entry may be 1 already (the contract is u < 1)
      }
      t.Find(which, u, m, step, rem);
      for (int k = 0; k < m; ++k) {
        const float* e = t.Entries(which[k]);
        ASSERT_EQ(step[k], BinarySearchStep(e, n, u[k])) << "n " << n << " u " << u[k];
        ASSERT_GT(e[step[k] + 1] - e[step[k]], 0.0f) << "a zero-width step was drawn, n " << n;
        ASSERT_GE(rem[k], 0.0f);
        ASSERT_LT(rem[k], 1.0f);
        // u's position inside the step reconstructs u.
        ASSERT_NEAR(e[step[k]] + rem[k] * (e[step[k] + 1] - e[step[k]]), u[k], 1e-6f);
      }
    }
  }
}

TEST(CdfTable, OneStepTakesEveryU) {
  std::mt19937 rng(2);
  const CdfTable t = RandomTable(1024, 1, rng);  // CDF 0: all weight on step 512
  int which[kCdfBatch] = {}, step[kCdfBatch];
  float u[kCdfBatch], rem[kCdfBatch];
  for (int k = 0; k < kCdfBatch; ++k) u[k] = (k + 0.5f) / kCdfBatch;
  t.Find(which, u, kCdfBatch, step, rem);
  for (int k = 0; k < kCdfBatch; ++k) {
    EXPECT_EQ(step[k], 512);
    EXPECT_NEAR(rem[k], u[k], 1e-6f);  // the step spans all of [0, 1)
  }
}

}  // namespace
}  // namespace vbl::render
