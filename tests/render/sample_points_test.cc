// The estimators' stratified points (render/sample_points.h): the net property that makes them
// stratified, the uniformity of each point that keeps the estimators unbiased, and the variance
// they remove where it matters (a sun).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "render/direct_light.h"
#include "render/envmap_sampling.h"
#include "render/random.h"
#include "render/sample_points.h"
#include "tests/render/oracle_util.h"

namespace vbl::render {
namespace {

TEST(SamplePoints, SobolDimensionsAreTheKnownSequences) {
  // In index (not Gray-code) order: dimension 0 the radical inverse, dimension 1 the xor of the
  // direction numbers 1/2, 3/4, 5/8 (m = 1, 3, 5) selected by the index's bits.
  const double d0[] = {0, 0.5, 0.25, 0.75, 0.125, 0.625, 0.375, 0.875};
  const double d1[] = {0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875};
  for (std::uint32_t i = 0; i < 8; ++i) {
    EXPECT_EQ(SobolDimension0(i) / 4294967296.0, d0[i]) << i;
    EXPECT_EQ(SobolDimension1(i) / 4294967296.0, d1[i]) << i;
  }
  EXPECT_EQ(ReverseBits32(1u), 0x80000000u);
  EXPECT_EQ(ReverseBits32(0x12345678u), 0x1E6A2C48u);
  // A set's points are the nested scramble of these (the folded reversal changes nothing).
  const OwenSobol2D set(0x9e3779b9u, 0x7f4a7c15u);
  for (std::uint32_t i = 0; i < 1000; ++i) {
    ASSERT_EQ(set[i].bits1, NestedUniformScramble(SobolDimension0(i), 0x9e3779b9u)) << i;
    ASSERT_EQ(set[i].u2, FixedToUnit(NestedUniformScramble(SobolDimension1(i), 0x7f4a7c15u))) << i;
  }
}

// The batched points are operator[]'s to the bit: at the start of a set, across the eight-lane
// groups' edges, at large indices, and where the indices wrap past 2^32.
TEST(SamplePoints, BatchedPointsAreTheSameAsOneAtATime) {
  const OwenSobol2D set(0x9e3779b9u, 0x7f4a7c15u);
  for (std::uint32_t first : {0u, 1u, 7u, 13u, 1000u, 65535u, 1u << 20, 0x7ffffffbu, 0xfffffff0u, 0xfffffffcu})
    for (int count : {1, 5, 8, 9, 16, 21}) {
      Point2 batch[21];
      set.Points(first, count, batch);
      for (int k = 0; k < count; ++k) {
        const Point2 one = set[first + std::uint32_t(k)];
        ASSERT_EQ(batch[k].bits1, one.bits1) << first << " + " << k;
        ASSERT_EQ(batch[k].u1, one.u1) << first << " + " << k;
        ASSERT_EQ(batch[k].u2, one.u2) << first << " + " << k;
      }
    }
}

// The first 2^m points of every scrambled set hold exactly one point in each cell of every
// 2^a x 2^(m-a) grid (a (0, m, 2)-net): the scramble keeps Sobol's strata. A scramble whose
// digit permutation looked at lower digits, or unscrambled points shifted by a random offset
// (Cranley-Patterson), fail this.
TEST(SamplePoints, EveryScrambledSetIsANet) {
  Pcg32 rng(3, 1);
  auto u = [&] { return rng(); };
  for (int set = 0; set < 50; ++set) {
    const OwenSobol2D points = OwenSobol2D::FromRng(u);
    for (int m = 0; m <= 8; ++m) {
      const std::uint32_t n = 1u << m;
      for (int a = 0; a <= m; ++a) {
        std::vector<int> cells(n, 0);
        for (std::uint32_t i = 0; i < n; ++i) {
          const Point2 p = points[i];
          const auto x = std::uint32_t(double(p.u1) * (1u << a)), y = std::uint32_t(double(p.u2) * (1u << (m - a)));
          ++cells[(y << a) | x];
        }
        for (std::uint32_t c = 0; c < n; ++c) ASSERT_EQ(cells[c], 1) << "set " << set << " m " << m << " a " << a;
      }
    }
  }
}

// Each point on its own is uniform over the seeds (what keeps every estimator unbiased): the
// counts of 20000 sets' point i in an 8 x 8 grid, chi-squared below its 0.999 quantile (63 dof:
// 103.4); and the two coordinates of a point, and two points of a set, are uncorrelated.
TEST(SamplePoints, EachPointIsUniformOverSeeds) {
  Pcg32 rng(5, 2);
  auto u = [&] { return rng(); };
  const int sets = 20000;
  for (std::uint32_t i : {0u, 1u, 6u, 13u}) {
    SCOPED_TRACE(i);
    std::vector<int> cells(64, 0);
    double s12 = 0, s1 = 0, s2 = 0, sij = 0, sj = 0;
    for (int k = 0; k < sets; ++k) {
      const OwenSobol2D points = OwenSobol2D::FromRng(u);
      const Point2 p = points[i], q = points[i + 1];
      ++cells[std::size_t(int(p.u2 * 8) * 8 + int(p.u1 * 8))];
      s1 += p.u1;
      s2 += p.u2;
      s12 += (p.u1 - 0.5) * (p.u2 - 0.5);
      sij += (p.u1 - 0.5) * (q.u1 - 0.5);
      sj += q.u1;
    }
    double chi2 = 0;
    const double e = sets / 64.0;
    for (int c : cells) chi2 += (c - e) * (c - e) / e;
    EXPECT_LT(chi2, 103.4);
    // Means 1/2 and covariances 0, each with sigma sqrt(1/12 / n) and 1/12 / sqrt(n).
    const double sd_mean = std::sqrt(1.0 / 12 / sets), sd_cov = (1.0 / 12) / std::sqrt(double(sets));
    EXPECT_NEAR(s1 / sets, 0.5, 4 * sd_mean);
    EXPECT_NEAR(s2 / sets, 0.5, 4 * sd_mean);
    EXPECT_NEAR(sj / sets, 0.5, 4 * sd_mean);
    EXPECT_NEAR(s12 / sets, 0.0, 4 * sd_cov);
    // Two points of one set are negatively correlated in each coordinate (they avoid each
    // other's strata); the bound only says they are not the same point moved together.
    EXPECT_LT(sij / sets, 4 * sd_cov);
  }
}

// A 2° sun cap of 2000 over a dim sky, and a Lambert point that sees both.
struct SunCap {
  ImageF map;
  ShadingPoint sp;
  double ref;  // the quadrature of the integral
};

SunCap MakeSunCap() {
  const double delta = 2 * kPi / 180;
  const Vec3 sun = Normalize(Vec3{0.5f, 0.8f, 0.2f});
  SunCap c;
  c.map = MapOf(512, 256, [&](Vec3 d) {
    const float v = Dot(d, sun) >= std::cos(delta) ? 2000.0f : 0.3f + 0.5f * std::max(0.0f, d.y);
    return Vec3{v, v, v};
  });
  c.sp.normal = Normalize(Vec3{0.2f, 1, -0.1f});
  c.sp.wo = c.sp.normal;
  c.sp.material.kd = {0.8f, 0.8f, 0.8f};
  c.ref = Quadrature(c.map, c.sp, 4);
  return c;
}

// Where stratification pays: a sun cap over a dim sky on a Lambert surface, MIS 8 + 8. With
// independent points the number of map samples on the sun is binomial; stratified, it varies by
// one at most. Both unbiased (4 sigma of the quadrature); with the CDFs the stratified variance
// is at least 4x smaller (measured 0.16x; points that lost their strata give 1x). The alias
// table keeps only the slot order's strata (a slot is not where its texel is: measured 0.86x),
// so there only the mean is checked.
TEST(SamplePoints, StratifiedMisIsUnbiasedWithLessVarianceUnderASun) {
  const SunCap cap = MakeSunCap();
  const ImageF& map = cap.map;
  const ShadingPoint& sp = cap.sp;
  const double ref = cap.ref;
  for (EnvSamplerKind kind : kEnvSamplerKinds) {
    SCOPED_TRACE(EnvSamplerName(kind));
    const EnvTables tables = TablesOf(map, kind);
    Stats s[2];
    for (int p = 0; p < 2; ++p) {
      MisCounts counts{8, 8};
      counts.points = p == 0 ? SamplePoints::kOwenSobol : SamplePoints::kIndependent;
      Uniform u(17 + p);
      s[p] = Repeat(2000, [&](int) { return EstimateDirectMis(sp, map.view(), tables.sampling(), counts, kAlwaysVisible, u).y; });
      EXPECT_NEAR(s[p].mean, ref, 4 * s[p].sd_mean + 1e-4 * ref) << SamplePointsName(counts.points);
    }
    const double ratio = std::pow(s[0].sd_mean / s[1].sd_mean, 2);
    RecordProperty(std::string("variance_ratio_") + EnvSamplerName(kind), std::to_string(ratio));
    if (kind == EnvSamplerKind::kCdf) {
      EXPECT_LT(ratio, 0.25) << "variance ratio stratified / independent";
    }
  }
}

// The frame's shared map draws (render/env_sample_pool.h) under the same sun: each carries its
// tables' density and its texel's radiance, and MIS taking a random block of them is unbiased
// and as stratified as with its own points (a new pool every 100 estimates, as frames have).
// Variance ratio asserted < 0.25x with the CDFs, as for a point's own set. A pool whose
// densities were 1.3x its draws' failed this test and RenderFrame.SharedMapDrawsGive... (checked
// by hand).
TEST(SamplePoints, SharedMapDrawsAreUnbiasedAndStratified) {
  const SunCap cap = MakeSunCap();
  const ImageF& map = cap.map;
  for (EnvSamplerKind kind : kEnvSamplerKinds) {
    SCOPED_TRACE(EnvSamplerName(kind));
    const EnvTables tables = TablesOf(map, kind);
    EnvSamplePool pool;
    pool.Build(tables.sampling(), 3);
    for (std::size_t i = 0; i < std::size_t(EnvSamplePool::kSize); i += 7) {
      const PooledEnvSample& d = pool[i];
      ASSERT_NEAR(d.pdf, tables.sampling().PdfAtTexel(d.texel, d.direction), 1e-5f * d.pdf);
      const EnvTexel t = tables.sampling().Texel(d.texel);
      ASSERT_EQ(d.radiance.x, t.r);
      ASSERT_GT(d.pdf, 0.0f);
    }
    Stats s[2];
    for (int p = 0; p < 2; ++p) {
      MisCounts counts{8, 8};
      if (p == 1) counts.points = SamplePoints::kIndependent;
      Uniform u(23 + p);
      s[p] = Repeat(2000, [&](int i) {
        if (p == 0 && i % 100 == 0) pool.Build(tables.sampling(), 100 + std::uint64_t(i));
        counts.pool = p == 0 ? &pool : nullptr;
        return EstimateDirectMis(cap.sp, map.view(), tables.sampling(), counts, kAlwaysVisible, u).y;
      });
      EXPECT_NEAR(s[p].mean, cap.ref, 4 * s[p].sd_mean + 1e-4 * cap.ref) << SamplePointsName(counts.points);
    }
    const double ratio = std::pow(s[0].sd_mean / s[1].sd_mean, 2);
    RecordProperty(std::string("shared_variance_ratio_") + EnvSamplerName(kind), std::to_string(ratio));
    if (kind == EnvSamplerKind::kCdf) {
      EXPECT_LT(ratio, 0.25) << "variance ratio shared stratified / independent";
    }
  }
}

// The same for BIS with candidates from the mixture (half BSDF, half map, each a stratified
// set): unbiased both ways, and less variance stratified (the number of candidates on the sun,
// which sets Z, varies by at most one; independent draws leave even the split between the two
// techniques binomial). Measured 0.07x; asserted < 0.25x.
TEST(SamplePoints, StratifiedBisCandidatesAreUnbiasedWithLessVariance) {
  const SunCap cap = MakeSunCap();
  const ImageF& map = cap.map;
  const ShadingPoint& sp = cap.sp;
  const double ref = cap.ref;
  const EnvTables tables = TablesOf(map, EnvSamplerKind::kCdf);
  Stats s[2];
  for (int p = 0; p < 2; ++p) {
    const BisCounts counts{32, 4, CandidateSource::kMix, p == 0 ? SamplePoints::kOwenSobol : SamplePoints::kIndependent};
    Uniform u(23 + p);
    s[p] = Repeat(2000, [&](int) {
      return EstimateDirectBis(sp, map.view(), tables.sampling(), counts, kAlwaysVisible, u).y;
    });
    EXPECT_NEAR(s[p].mean, ref, 4 * s[p].sd_mean + 1e-4 * ref) << SamplePointsName(counts.points);
  }
  const double ratio = std::pow(s[0].sd_mean / s[1].sd_mean, 2);
  RecordProperty("variance_ratio", std::to_string(ratio));
  EXPECT_LT(ratio, 0.25) << "variance ratio stratified / independent";
}

}  // namespace
}  // namespace vbl::render
