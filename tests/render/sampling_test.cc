// The oracles of ALGORITHMS.md §12 that need no occlusion: samplers, materials, MIS.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/envmap.h"
#include "core/image_io.h"
#include "render/bsdf.h"
#include "render/direct_light.h"
#include "render/envmap_sampling.h"
#include "render/random.h"
#include "tests/render/oracle_util.h"
#include "tests/test_util.h"

namespace vbl::render {
namespace {

TEST(EnvSampling, PdfIntegratesToOneAndMatchesTheSample) {
  const ImageF map = MapOf(64, 32, [](Vec3 d) {
    const float v = 0.1f + std::max(0.0f, d.y) * 3 + (d.x > 0.8f ? 50.0f : 0.0f);
    return Vec3{v, v, v};
  });
  const EnvCdfSampler cdf(map.view());
  const EnvAliasSampler alias(map.view());
  double integral_cdf = 0, integral_alias = 0;
  const int sub = 8;
  for (int y = 0; y < 32 * sub; ++y)
    for (int x = 0; x < 64 * sub; ++x) {
      const Vec3 d = LatLongPixelDirection(x, y, 64 * sub, 32 * sub);
      const double w = LatLongTexelSolidAngle(y, 64 * sub, 32 * sub);
      integral_cdf += cdf.Pdf(d) * w;
      integral_alias += alias.Pdf(d) * w;
    }
  EXPECT_NEAR(integral_cdf, 1.0, 2e-3);
  EXPECT_NEAR(integral_alias, 1.0, 2e-3);
  Uniform u(1);
  for (int i = 0; i < 1000; ++i) {
    const EnvSample s = cdf.Sample(u(), u());
    EXPECT_NEAR(s.pdf, cdf.Pdf(s.direction), 1e-3f * s.pdf + 1e-6f);
    const EnvSample a = alias.Sample(u(), u(), u());
    EXPECT_NEAR(a.pdf, alias.Pdf(a.direction), 1e-3f * a.pdf + 1e-6f);
  }
}

// Pearson's chi-squared of texel counts against the texel probabilities (pooling cells expected
// below 5), for both samplers: below the 0.999 quantile.
TEST(EnvSampling, ChiSquaredOfTexelCounts) {
  const ImageF map = MapOf(32, 16, [](Vec3 d) {
    const float v = 0.2f + 2 * std::max(0.0f, d.y) + std::max(0.0f, d.z) * 5;
    return Vec3{v, v * 0.5f, v};
  });
  const EnvCdfSampler cdf(map.view());
  const EnvAliasSampler alias(map.view());
  const int n = 200000;
  for (int which = 0; which < 2; ++which) {
    std::vector<int> counts(32 * 16, 0);
    Uniform u(7 + which);
    for (int i = 0; i < n; ++i) {
      const EnvSample s = which == 0 ? cdf.Sample(u(), u()) : alias.Sample(u(), u(), u());
      ++counts[std::size_t(s.y) * 32 + s.x];
    }
    const ChiSquared c = PearsonChiSquared(
        32 * 16, [&](int t) { return n * cdf.TexelProbability(t % 32, t / 32); }, [&](int t) { return counts[std::size_t(t)]; });
    EXPECT_TRUE(c.passes()) << (which == 0 ? "cdf" : "alias") << " chi2 " << c.chi2 << " dof " << c.dof;
  }
}

// A 2048x1024 map (2^21 texels) whose columns alternate luminance 1 and 3, so 3/4 of the draws
// land in odd columns, whatever the rows' sin(theta). The alias draw, with its 48-bit
// slot-and-coin uniform, holds that within 4 sigma; fed one of the generator's 24-bit floats it
// has 3 bits of coin, every threshold is rounded up to 1/8 and the small (even) slots keep their
// own texel too often: many sigma off (the negative test shows the check can fail).
TEST(EnvSampling, AliasDrawsUnbiasedOnLargeMaps) {
  const int w = 2048, h = 1024;
  ImageF map(w, h, 3, 0.0f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) map(x, y, c) = x % 2 ? 3.0f : 1.0f;
  const EnvAliasSampler alias(map.view());
  const int n = 400000;
  const double sd = std::sqrt(0.75 * 0.25 / n);
  Pcg32 u(21, 1);
  int odd = 0, odd_float = 0;
  for (int i = 0; i < n; ++i) odd += alias.Draw(u).x % 2;
  for (int i = 0; i < n; ++i) {
    const float u1 = u(), u2 = u(), u3 = u();
    odd_float += alias.Sample(double(u1), u2, u3).x % 2;
  }
  EXPECT_NEAR(double(odd) / n, 0.75, 4 * sd);
  EXPECT_GT(std::fabs(double(odd_float) / n - 0.75), 10 * sd) << "a 24-bit slot-and-coin uniform should be biased";
}

// DrawBatch's lockstep searches pick exactly what one Draw at a time picks, zero-width steps
// (black texels, a black row) and batch sizes that do not fill 16 included.
TEST(EnvSampling, BatchDrawsAreTheSingleDraws) {
  ImageF map = MapOf(37, 19, [](Vec3 d) {
    const float v = d.x > 0.3f ? 0.0f : 0.5f + std::max(0.0f, d.y) * 9;
    return Vec3{v, v, v};
  });
  for (int x = 0; x < 37; ++x)
    for (int c = 0; c < 3; ++c) map(x, 7, c) = 0.0f;  // a black row
  const EnvCdfSampler cdf(map.view());
  const EnvAliasSampler alias(map.view());
  for (int n : {1, 5, 16}) {
    Pcg32 one(3, std::uint64_t(n)), batch(3, std::uint64_t(n));
    for (int round = 0; round < 500; ++round) {
      EnvSample b[kEnvBatch], a[kEnvBatch];
      cdf.DrawBatch(batch, n, b);
      alias.DrawBatch(batch, n, a);
      for (int k = 0; k < n; ++k) {
        const EnvSample s = cdf.Draw(one);
        ASSERT_EQ(s.x, b[k].x);
        ASSERT_EQ(s.y, b[k].y);
        ASSERT_EQ(s.pdf, b[k].pdf);
        ASSERT_EQ(s.direction.x, b[k].direction.x);
        ASSERT_EQ(s.direction.z, b[k].direction.z);
        ASSERT_GT(s.pdf, 0.0f);
      }
      for (int k = 0; k < n; ++k) {
        const EnvSample s = alias.Draw(one);
        ASSERT_EQ(s.x, a[k].x);
        ASSERT_EQ(s.y, a[k].y);
      }
    }
  }
}

TEST(EnvSampling, AllBlackMapFallsBackToUniform) {
  const ImageF black(64, 32, 3, 0.0f);
  const EnvCdfSampler cdf(black.view());
  EXPECT_TRUE(cdf.uniform());
  Uniform u(3);
  for (int i = 0; i < 100; ++i) {
    const EnvSample s = cdf.Sample(u(), u());
    ASSERT_TRUE(std::isfinite(s.pdf));
    // Uniform over the sphere, up to the in-texel sin(theta) variation of a 64x32 map.
    if (std::fabs(s.direction.y) < 0.9f) {
      EXPECT_NEAR(s.pdf, 1.0 / (4 * kPi), 0.1 / (4 * kPi));
    }
  }
}

// Oracle 1: constant map L, Lambert albedo a: L_r = a L, with zero variance for cosine sampling.
TEST(Oracles, ConstantMapLambert) {
  const ImageF map(64, 32, 3, 2.0f);
  const EnvCdfSampler sampler(map.view());
  ShadingPoint sp;
  sp.normal = Normalize(Vec3{0.3f, 0.8f, 0.2f});
  sp.wo = sp.normal;
  sp.material.kd = {0.5f, 0.5f, 0.5f};
  Uniform u(1);
  for (int i = 0; i < 50; ++i) {
    const Vec3 l = EstimateDirectMis(sp, map.view(), sampler, {16, 0}, kAlwaysVisible, u);
    ASSERT_NEAR(l.y, 1.0f, 1e-5f);
  }
  // With MIS the estimate stays unbiased (not zero-variance): 4 sigma.
  const Stats s = Repeat(400, [&](int) { return EstimateDirectMis(sp, map.view(), sampler, {4, 4}, kAlwaysVisible, u).y; });
  EXPECT_NEAR(s.mean, 1.0, 4 * s.sd_mean + 1e-6);
}

// A furnace: a constant white map, the surface seen at normal incidence; the MIS estimate's mean.
Stats Furnace(MaterialKind kind, float exponent, float ks, unsigned seed) {
  const ImageF map(64, 32, 3, 1.0f);
  const EnvCdfSampler sampler(map.view());
  ShadingPoint sp;
  sp.normal = {0, 1, 0};
  sp.wo = {0, 1, 0};
  sp.material.kind = kind;
  sp.material.ks = {ks, ks, ks};
  sp.material.exponent = exponent;
  Uniform u(seed);
  return Repeat(400, [&](int) { return EstimateDirectMis(sp, map.view(), sampler, {15, 15}, kAlwaysVisible, u).y; });
}

// Oracle 2: modified Phong at normal incidence under constant L: L_r = ks L exactly.
TEST(Oracles, FurnaceModifiedPhong) {
  for (float n : {1.0f, 10.0f, 100.0f, 1e4f}) {
    SCOPED_TRACE(n);
    const Stats s = Furnace(MaterialKind::kModifiedPhong, n, 0.8f, 2);
    EXPECT_NEAR(s.mean, 0.8, 4 * s.sd_mean + 1e-4);
    EXPECT_TRUE(std::isfinite(s.mean));
  }
}

// Microfacet Blinn-Phong: albedo at normal incidence 1 - 2^{-(n+2)/2} (F = G = 1).
TEST(Oracles, FurnaceMicrofacetBlinnPhong) {
  for (float n : {1.0f, 10.0f, 100.0f}) {
    SCOPED_TRACE(n);
    const Stats s = Furnace(MaterialKind::kBlinnPhong, n, 1.0f, 3);
    EXPECT_NEAR(s.mean, 1.0 - std::pow(2.0, -(n + 2) / 2), 4 * s.sd_mean + 1e-4);
  }
}

// Oracle 3: sky L0 max(0, cos theta), Lambert surface tilted by gamma:
// E = (2/3) L0 [(pi - gamma) cos gamma + sin gamma], L_r = a E / pi. The map discretises the sky,
// so the estimate is checked against the map's own quadrature (4 sigma) and that against the
// analytic value (discretisation, 1%). With either table, and with the per-normal draws.
TEST(Oracles, CosineSkyTiltedSurface) {
  const ImageF map = MapOf(512, 256, [](Vec3 d) {
    const float v = std::max(0.0f, d.y);
    return Vec3{v, v, v};
  });
  const EnvCosineTables per_normal(map.view());
  for (EnvSamplerKind kind : kEnvSamplerKinds)
  for (const EnvCosineTables* cosine : {static_cast<const EnvCosineTables*>(nullptr), &per_normal})
  for (double gamma : {0.0, 0.5, 1.2}) {
    SCOPED_TRACE(fmt::format("{} per normal {} gamma {}", EnvSamplerName(kind), cosine != nullptr, gamma));
    const EnvTables tables = TablesOf(map, kind);
    const EnvSampling sampler = tables.sampling();
    ShadingPoint sp;
    sp.normal = {float(std::sin(gamma)), float(std::cos(gamma)), 0};
    sp.wo = sp.normal;
    sp.material.kd = {1, 1, 1};
    const double analytic = (2.0 / 3.0) * ((kPi - gamma) * std::cos(gamma) + std::sin(gamma)) / kPi;
    const double quad = Quadrature(map, sp, 2);
    EXPECT_NEAR(quad, analytic, 0.01 * analytic);
    Uniform u(4);
    MisCounts counts{8, 8};
    counts.cosine = cosine;
    const Stats s = Repeat(300, [&](int) { return EstimateDirectMis(sp, map.view(), sampler, counts, kAlwaysVisible, u).y; });
    EXPECT_NEAR(s.mean, quad, 4 * s.sd_mean);
  }
}

// Oracle 4: a sun as a uniform cap of radius delta at zenith angle theta_s: E = pi sin^2 delta Ls cos theta_s.
TEST(Oracles, SunCap) {
  const double delta = 3 * kPi / 180, theta_s = 0.6;
  const Vec3 sun{float(std::sin(theta_s)), float(std::cos(theta_s)), 0};
  const ImageF map = MapOf(1024, 512, [&](Vec3 d) {
    const float v = Dot(d, sun) >= std::cos(delta) ? 1000.0f : 0.0f;
    return Vec3{v, v, v};
  });
  ShadingPoint sp;
  sp.normal = {0, 1, 0};
  sp.wo = sp.normal;
  sp.material.kd = {1, 1, 1};
  const double analytic = kPi * std::pow(std::sin(delta), 2) * 1000 * std::cos(theta_s) / kPi;
  const EnvCosineTables per_normal(map.view());
  for (EnvSamplerKind kind : kEnvSamplerKinds)
  for (const EnvCosineTables* cosine : {static_cast<const EnvCosineTables*>(nullptr), &per_normal}) {
    SCOPED_TRACE(fmt::format("{} per normal {}", EnvSamplerName(kind), cosine != nullptr));
    const EnvTables tables = TablesOf(map, kind);
    Uniform u(5);
    MisCounts counts{1, 8};
    counts.cosine = cosine;
    const Stats s =
        Repeat(200, [&](int) { return EstimateDirectMis(sp, map.view(), tables.sampling(), counts, kAlwaysVisible, u).y; });
    // The map's cap is made of whole texels: 3% discretisation at this resolution.
    EXPECT_NEAR(s.mean, analytic, 0.03 * analytic + 4 * s.sd_mean);
  }
}

// Oracle 5: the single-texel map: map sampling has (almost) no variance, BSDF sampling a large
// one, MIS matches both.
TEST(Oracles, SingleTexelMap) {
  VBL_REQUIRE_SHARED(path, "envmaps/spot1Lux.hdr");
  const LoadedImage img = LoadImage(path);
  const ImageF& map = img.pixels;
  const EnvCdfSampler sampler(map.view());
  const Vec3 light = LatLongPixelDirection(597, 213, map.width(), map.height());
  ShadingPoint sp;
  sp.normal = Normalize(light + Vec3{0.2f, 0.3f, 0.1f});
  sp.wo = sp.normal;
  sp.material.kd = {0.7f, 0.7f, 0.7f};
  const double quad = Quadrature(map, sp, 4);
  ASSERT_GT(quad, 0);
  Uniform u(6);
  const Stats env = Repeat(200, [&](int) { return EstimateDirectMis(sp, map.view(), sampler, {0, 4}, kAlwaysVisible, u).y; });
  const EnvCosineTables per_normal(map.view());
  MisCounts env_per_normal{0, 4};
  env_per_normal.cosine = &per_normal;
  const Stats env_binned =
      Repeat(200, [&](int) { return EstimateDirectMis(sp, map.view(), sampler, env_per_normal, kAlwaysVisible, u).y; });
  EXPECT_NEAR(env_binned.mean, quad, 0.02 * quad);
  EXPECT_LT(env_binned.sd_mean, 0.01 * quad);
  const EnvAliasSampler alias(map.view());
  const Stats env_alias =
      Repeat(200, [&](int) { return EstimateDirectMis(sp, map.view(), alias, {0, 4}, kAlwaysVisible, u).y; });
  // BSDF sampling rarely finds a texel of 4e-5 sr: a million samples, judged by the variance a
  // hit-or-miss estimator of that hit probability has.
  const int n_bsdf = 1000000;
  const double bsdf_mean = EstimateDirectMis(sp, map.view(), sampler, {n_bsdf, 0}, kAlwaysVisible, u).y;
  const double texel = LatLongTexelSolidAngle(213, map.width(), map.height());
  const double p_hit = texel * std::max(0.0f, Dot(sp.normal, light)) / kPi;
  const double sd_bsdf = quad * std::sqrt((1 - p_hit) / (p_hit * n_bsdf));
  const Stats mis = Repeat(400, [&](int) { return EstimateDirectMis(sp, map.view(), sampler, {2, 2}, kAlwaysVisible, u).y; });
  EXPECT_NEAR(env.mean, quad, 0.02 * quad);  // the texel's sub-pixel cosine variation only
  EXPECT_LT(env.sd_mean, 0.01 * quad);
  EXPECT_NEAR(env_alias.mean, quad, 0.02 * quad);
  EXPECT_LT(env_alias.sd_mean, 0.01 * quad);
  EXPECT_NEAR(bsdf_mean, quad, 5 * sd_bsdf);
  // Per sample, BSDF sampling is far noisier than map sampling.
  EXPECT_GT(sd_bsdf * std::sqrt(double(n_bsdf)), 100 * env.sd_mean * std::sqrt(200.0 * 4));
  EXPECT_NEAR(mis.mean, quad, 4 * mis.sd_mean + 1e-3 * quad);
}

TEST(Mis, BalanceWeightsSumToOne) {
  Uniform u(8);
  for (int i = 0; i < 1000; ++i) {
    const float pa = u() * 10, pb = u() * 10;
    const int na = 1 + int(u() * 20), nb = 1 + int(u() * 20);
    EXPECT_NEAR(BalanceWeight(na, pa, nb, pb) + BalanceWeight(nb, pb, na, pa), 1.0f, 1e-5f);
  }
  EXPECT_EQ(BalanceWeight(3, 0, 4, 0), 0.0f);
}

TEST(Bsdf, SampledDirectionsHaveTheirPdf) {
  // The density of SampleBsdf integrates to 1 over the sphere for every material.
  for (MaterialKind kind : {MaterialKind::kLambert, MaterialKind::kModifiedPhong, MaterialKind::kBlinnPhong}) {
    Material m;
    m.kind = kind;
    m.exponent = 20;
    const Vec3 n{0, 1, 0}, wo = Normalize(Vec3{0.3f, 0.9f, 0.1f});
    double integral = 0;
    const int w = 1024, h = 512;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        integral += BsdfPdf(m, n, wo, LatLongPixelDirection(x, y, w, h)) * LatLongTexelSolidAngle(y, w, h);
    EXPECT_NEAR(integral, 1.0, 0.01) << int(kind);
  }
}

}  // namespace
}  // namespace vbl::render

namespace vbl::render {
namespace {

// Oracle 7: unbiasedness over K >= 200 seeds, |mean - ref| < 4 sd / sqrt(K), for RIS with
// M in {1, 2, 8, 64}; and the negative test: self-normalised RIS at M = 1 is biased.
TEST(Bis, UnbiasedForEveryCandidateCountSelfNormalisedIsNot) {
  const ImageF map = MapOf(128, 64, [](Vec3 d) {
    const float v = 0.2f + 4 * std::max(0.0f, d.y) + (Dot(d, Normalize(Vec3{0.5f, 0.6f, 0.2f})) > 0.97f ? 80.0f : 0.0f);
    return Vec3{v, 0.8f * v, 0.6f * v};
  });
  ShadingPoint sp;
  sp.normal = {0, 1, 0};
  sp.wo = Normalize(Vec3{0.2f, 1, 0.1f});
  sp.material.kind = MaterialKind::kBlinnPhong;
  sp.material.ks = {0.9f, 0.9f, 0.9f};
  sp.material.exponent = 20;
  const double ref = Quadrature(map, sp, 4);
  for (int m : {1, 2, 8, 64}) {
    SCOPED_TRACE(m);
    Uniform u(100 + m);
    const Stats s = Repeat(2000, [&](int) { return EstimateDirectBis(sp, map.view(), {m, 4}, kAlwaysVisible, u).y; });
    EXPECT_NEAR(s.mean, ref, 4 * s.sd_mean);
  }
  Uniform u(9);
  const Stats biased = Repeat(4000, [&](int) { return EstimateDirectBis(sp, map.view(), {1, 1}, kAlwaysVisible, u, true).y; });
  EXPECT_GT(std::fabs(biased.mean - ref), 4 * biased.sd_mean) << "self-normalised RIS at M = 1 should be biased";
}

// Oracle 7 for MIS: unbiased over 200 seeds on the same scene.
TEST(Mis, UnbiasedOverSeeds) {
  const ImageF map = MapOf(128, 64, [](Vec3 d) {
    const float v = 0.2f + 4 * std::max(0.0f, d.y);
    return Vec3{v, v, v};
  });
  ShadingPoint sp;
  sp.normal = Normalize(Vec3{0.3f, 1, 0});
  sp.wo = sp.normal;
  sp.material.kind = MaterialKind::kBlinnPhong;
  sp.material.exponent = 50;
  const double ref = Quadrature(map, sp, 4);
  for (EnvSamplerKind kind : kEnvSamplerKinds) {
    SCOPED_TRACE(EnvSamplerName(kind));
    const EnvTables tables = TablesOf(map, kind);
    Uniform u(11);
    const Stats s = Repeat(
        200, [&](int) { return EstimateDirectMis(sp, map.view(), tables.sampling(), {15, 15}, kAlwaysVisible, u).y; });
    EXPECT_NEAR(s.mean, ref, 4 * s.sd_mean);
  }
}

}  // namespace
}  // namespace vbl::render
