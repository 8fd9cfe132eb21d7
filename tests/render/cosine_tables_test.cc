// The map's draws per normal bin (render/env_cosine_tables.h, render/env_bin_pools.h): the bins
// and bounds hold for every normal, the densities are the draws', and the estimators built on
// them stay unbiased, with less variance where the plain draws go below the horizon.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/envmap.h"
#include "render/direct_light.h"
#include "render/env_bin_pools.h"
#include "render/env_cosine_tables.h"
#include "render/random.h"
#include "tests/render/oracle_util.h"

namespace vbl::render {
namespace {

Vec3 RandomUnit(Uniform& u) {
  const float z = 1 - 2 * u(), phi = 2 * float(kPi) * u(), r = std::sqrt(std::max(0.0f, 1 - z * z));
  return {r * std::cos(phi), z, r * std::sin(phi)};
}

// A sky with a small sun: most of the light in a few texels, as on set.
ImageF SunAndSky(int w, int h, Vec3 sun, float sun_radiance = 3000) {
  return MapOf(w, h, [&](Vec3 d) {
    const float sky = 0.3f + 0.7f * std::max(0.0f, d.y);
    const float v = Dot(d, sun) > 0.9990f ? sun_radiance : sky;
    return Vec3{v, 0.9f * v, 0.8f * v};
  });
}

TEST(NormalBins, EveryNormalIsWithinItsBinsRadius) {
  const NormalBins bins(EnvCosineTables::kBinsPerFace);
  for (int k = 0; k < bins.count(); ++k) {
    ASSERT_EQ(bins.Bin(bins.Axis(k)), k);
    EXPECT_LT(bins.Radius(k), 0.35);  // about 16-20 degrees for 5 cells a face
  }
  Uniform u(1);
  for (int i = 0; i < 200000; ++i) {
    const Vec3 n = RandomUnit(u);
    const int k = bins.Bin(n);
    ASSERT_GE(k, 0);
    ASSERT_LT(k, bins.count());
    ASSERT_LE(std::acos(std::clamp(double(Dot(n, bins.Axis(k))), -1.0, 1.0)), bins.Radius(k) + 1e-6);
  }
  // The face centres (the ground's normal among them) are cells' axes, and bad normals get a bin.
  EXPECT_NEAR(Dot(bins.Axis(bins.Bin({0, 1, 0})), Vec3{0, 1, 0}), 1.0f, 1e-6f);
  EXPECT_EQ(bins.Bin({0, 0, 0}), 0);
  // A non-finite component anywhere: still a bin whose tables exist (an index past them was a
  // read out of bounds). Comparing Bin(NaN) with itself, as this once did, could not fail.
  for (const float bad : {NAN, INFINITY, -INFINITY})
    for (int axis = 0; axis < 3; ++axis)
      for (const Vec3 base : {Vec3{0, 1, 0}, Vec3{0.3f, -0.2f, 0.9f}, Vec3{0, 0, 0}}) {
        Vec3 n = base;
        (axis == 0 ? n.x : axis == 1 ? n.y : n.z) = bad;
        const int k = bins.Bin(n);
        EXPECT_GE(k, 0) << bad << " on axis " << axis;
        EXPECT_LT(k, bins.count()) << bad << " on axis " << axis;
      }
}

// U_k(B) >= n . w for every normal n of bin k and direction w of block B (random pairs, on a map
// whose size is no multiple of the block, so edge blocks are partial).
TEST(EnvCosineTables, BoundHoldsForEveryNormalAndDirectionOfTheBlock) {
  const ImageF map = SunAndSky(60, 30, Normalize(Vec3{0.3f, 0.5f, 0.8f}));
  const EnvCosineTables tables(map.view());
  Uniform u(2);
  int tight = 0;
  for (int i = 0; i < 400000; ++i) {
    const Vec3 n = RandomUnit(u);
    const float fu = u(), fv = u();
    const Vec3 d = LatLongToDirection(fu, fv);
    const int x = std::min(int(fu * 60), 59), y = std::min(int(fv * 30), 29);
    const float bound = tables.Bound(tables.Bin(n), tables.BlockOf(x, y));
    ASSERT_GE(bound + 1e-6f, Dot(n, d)) << "normal " << n.x << " " << n.y << " " << n.z;
    tight += bound < 1 && bound > 0 && bound - Dot(n, d) < 0.5f;
  }
  EXPECT_GT(tight, 1000) << "the bound should be more than 'everything is lit'";
}

// Each bin's density integrates to 1 over the sphere, every draw's density is the one Pdf gives
// for its direction, and a draw never lands where the bin's density is 0.
TEST(EnvCosineTables, PdfIntegratesToOneAndMatchesTheDraws) {
  const ImageF map = SunAndSky(64, 32, Normalize(Vec3{-0.6f, 0.3f, 0.5f}));
  const EnvCdfSampler cdf(map.view());
  const EnvCosineTables tables(map.view());
  for (int k : {0, 17, 62, 75, 149}) {
    SCOPED_TRACE(k);
    ASSERT_TRUE(tables.HasDraws(k));
    double integral = 0;
    const int sub = 4;
    for (int y = 0; y < 32 * sub; ++y)
      for (int x = 0; x < 64 * sub; ++x)
        integral += tables.Pdf(k, cdf, LatLongPixelDirection(x, y, 64 * sub, 32 * sub)) *
                    LatLongTexelSolidAngle(y, 64 * sub, 32 * sub);
    EXPECT_NEAR(integral, 1.0, 3e-3);
    Uniform u(3 + k);
    int on_edge = 0;
    for (int i = 0; i < 200; ++i) {
      Point2 p[kEnvBatch];
      EnvSample s[kEnvBatch];
      for (Point2& q : p) q = {u(), u(), 0};
      tables.DrawPoints(k, cdf, p, kEnvBatch, s);
      for (const EnvSample& e : s) {
        ASSERT_GT(e.pdf, 0.0f);
        const std::size_t texel = std::size_t(e.y) * 64 + std::size_t(e.x);
        const float at_texel = tables.PdfAtTexel(k, texel, float(cdf.TexelProbability(e.x, e.y)), e.direction);
        ASSERT_NEAR(e.pdf, at_texel, 1e-3f * e.pdf);  // sin(theta) of a float direction, fused or not
        // Looked up from the direction alone: the same texel (or, on its very edge, a neighbour).
        // Next to a pole sin(theta) from a float direction is a difference of nearly equal
        // numbers (the samplers' densities there differ by more than the 1e-3 asked here).
        if (EnvTexelIndex(e.direction, 64, 32) == texel) {
          if (std::fabs(e.direction.y) < 0.99f) {
            ASSERT_NEAR(e.pdf, tables.Pdf(k, cdf, e.direction), 1e-3f * e.pdf);
          }
        } else {
          ++on_edge;
        }
      }
    }
    EXPECT_LT(on_edge, 10);
  }
}

// Pearson's chi-squared of a bin's texel counts against its texel probabilities (cells expected
// below 5 pooled): below the 0.999 quantile, for a bin facing the sun and one facing away.
TEST(EnvCosineTables, ChiSquaredOfTexelCounts) {
  const Vec3 sun = Normalize(Vec3{0.2f, 0.4f, 0.9f});
  const ImageF map = SunAndSky(32, 16, sun, 30);
  const EnvCdfSampler cdf(map.view());
  const EnvCosineTables tables(map.view());
  for (const Vec3 n : {sun, -sun, Vec3{0, -1, 0}}) {
    const int k = tables.Bin(n);
    const int draws = 200000;
    std::vector<int> counts(32 * 16, 0);
    Uniform u(9);
    for (int i = 0; i < draws; i += kEnvBatch) {
      Point2 p[kEnvBatch];
      EnvSample s[kEnvBatch];
      for (Point2& q : p) q = {u(), u(), 0};
      tables.DrawPoints(k, cdf, p, kEnvBatch, s);
      for (const EnvSample& e : s) ++counts[std::size_t(e.y) * 32 + e.x];
    }
    auto probability = [&](int t) {
      return tables.TexelProbability(k, std::size_t(t), float(cdf.TexelProbability(t % 32, t / 32)));
    };
    double total = 0;
    for (int t = 0; t < 32 * 16; ++t) total += probability(t);
    EXPECT_NEAR(total, 1.0, 1e-5);
    const ChiSquared c = PearsonChiSquared(
        32 * 16, [&](int t) { return draws * probability(t); }, [&](int t) { return counts[std::size_t(t)]; });
    EXPECT_TRUE(c.passes()) << "bin " << k << " chi2 " << c.chi2 << " dof " << c.dof;
  }
}

// A map wider than 1024 texels gets larger blocks (16 x 16 here, the last column of blocks
// partial: 1100 = 68 x 16 + 12): each bin's density still integrates to 1, and the draws that
// land in a block follow its texels' weights (conditional chi-squared over the texels of the
// blocks holding the sun, the most drawn of them the partial one).
TEST(EnvCosineTables, WideMapsTakeLargerBlocks) {
  const int w = 1100, h = 550;
  const Vec3 sun = LatLongToDirection(0.995f, 0.42f);
  const ImageF map = MapOf(w, h, [&](Vec3 d) {
    const float v = 0.2f + std::max(0.0f, d.y) + (Dot(d, sun) > 0.9995f ? 2e5f * (1.5f + std::sin(300 * d.y)) : 0.0f);
    return Vec3{v, v, v};
  });
  const EnvCdfSampler cdf(map.view());
  const EnvCosineTables tables(map.view(), &cdf.texel_weights());
  ASSERT_EQ(tables.block_side(), 16);
  const int k = tables.Bin(sun);
  double integral = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) integral += tables.Pdf(k, cdf, LatLongPixelDirection(x, y, w, h)) * LatLongTexelSolidAngle(y, w, h);
  EXPECT_NEAR(integral, 1.0, 3e-3);
  std::vector<int> counts(std::size_t(w) * h, 0), per_block(std::size_t(tables.blocks()), 0);
  Uniform u(13);
  const int draws = 400000;
  for (int i = 0; i < draws; i += kEnvBatch) {
    Point2 p[kEnvBatch];
    EnvSample s[kEnvBatch];
    for (Point2& q : p) q = {u(), u(), 0};
    tables.DrawPoints(k, cdf, p, kEnvBatch, s);
    for (const EnvSample& e : s) {
      ASSERT_LT(e.x, w);
      ASSERT_LT(e.y, h);
      ++counts[std::size_t(e.y) * w + e.x];
      ++per_block[std::size_t(tables.BlockOf(e.x, e.y))];
    }
  }
  std::vector<int> order(per_block.size());
  for (std::size_t b = 0; b < order.size(); ++b) order[b] = int(b);
  std::partial_sort(order.begin(), order.begin() + 3, order.end(), [&](int a, int b) { return per_block[a] > per_block[b]; });
  const int bw = (w + 15) / 16;
  EXPECT_EQ(order[0] % bw, bw - 1) << "the sun's block is the partial last column";
  for (int r = 0; r < 3; ++r) {
    const int b = order[r], x0 = (b % bw) * 16, y0 = (b / bw) * 16;
    if (r > 0 && per_block[b] < 2000) break;  // the sun covers one or two blocks
    double block_weight = 0;
    for (int y = y0; y < std::min(h, y0 + 16); ++y)
      for (int x = x0; x < std::min(w, x0 + 16); ++x) block_weight += cdf.TexelProbability(x, y);
    // The block's texels, row by row (a partial block's missing ones left out).
    const int nx = std::min(w, x0 + 16) - x0, ny = std::min(h, y0 + 16) - y0;
    const ChiSquared c = PearsonChiSquared(
        nx * ny,
        [&](int i) { return per_block[b] * cdf.TexelProbability(x0 + i % nx, y0 + i / nx) / block_weight; },
        [&](int i) { return counts[std::size_t(y0 + i / nx) * w + std::size_t(x0 + i % nx)]; });
    ASSERT_GT(c.dof, 10) << "block " << b;
    EXPECT_TRUE(c.passes()) << "block " << b << " chi2 " << c.chi2 << " dof " << c.dof;
  }
}

// Env and MIS with the per-normal draws (the point's own and the bins' pools) are unbiased over
// seeds for Lambert normals toward the sun, across the terminator and away from it; a Phong lobe
// keeps the map's own draws; and for a normal facing away from the sun, env's variance is far below the plain
// tables' (whose draws mostly fall below its horizon).
TEST(EnvCosineTables, EstimatesAreUnbiasedAndFacingAwayFromTheSunLessNoisy) {
  const Vec3 sun = Normalize(Vec3{0.4f, 0.6f, -0.5f});
  // Blocks of 5.6 degrees (the bins' radius ~16): a bound that forgot the bins' radius would now
  // call the sun below the horizon of a bin whose edge normals still see it.
  const ImageF map = SunAndSky(512, 256, sun, 2000);
  const EnvCdfSampler cdf(map.view());
  const EnvCosineTables tables(map.view());
  const EnvBinPools pools(tables, &cdf, 77);
  const Vec3 across = Normalize(Cross(sun, Vec3{0, 0, 1}));
  std::vector<Vec3> normals = {sun, across, Normalize(across - sun * 0.2f), -sun};
  // And normals with the sun just above their horizon, wherever they fall in their bins: a bound
  // that forgot part of a bin would miss the sun for some of them.
  Uniform pick(12);
  while (normals.size() < 10) {
    const Vec3 n = RandomUnit(pick);
    if (Dot(n, sun) > 0.03f && Dot(n, sun) < 0.25f) normals.push_back(n);
  }
  for (const Vec3 n : normals) {
    {  // a Lambert surface (the materials that draw per normal)
      ShadingPoint sp;
      sp.normal = n;
      sp.wo = Normalize(n + Vec3{0.1f, 0.2f, 0});
      sp.material.kind = MaterialKind::kLambert;
      sp.material.exponent = 50;
      const double ref = Quadrature(map, sp, 2);
      for (const int pooled : {0, 1}) {
        for (const MisCounts counts : {MisCounts{0, 8}, MisCounts{4, 4}}) {
          SCOPED_TRACE(::testing::Message() << "n " << n.x << " " << n.y << " " << n.z
                                            << " pooled " << pooled << " counts " << counts.bsdf << "+" << counts.light);
          MisCounts c = counts;
          c.cosine = &tables;
          c.bin_pools = pooled ? &pools : nullptr;
          Uniform u(31);
          const Stats s =
              Repeat(400, [&](int) { return EstimateDirectMis(sp, map.view(), cdf, c, kAlwaysVisible, u).y; });
          EXPECT_NEAR(s.mean, ref, 4 * s.sd_mean + 1e-4 * ref);
        }
      }
    }
  }
  // A Phong lobe draws from the map's own tables (DrawsPerNormal): the same estimate to the bit.
  ShadingPoint glossy;
  glossy.normal = across;
  glossy.wo = Normalize(across + sun);
  glossy.material.kind = MaterialKind::kBlinnPhong;
  for (int i = 0; i < 20; ++i) {
    MisCounts c{4, 4};
    Pcg32 a(3, std::uint64_t(i)), b(3, std::uint64_t(i));
    const Vec3 plain = EstimateDirectMis(glossy, map.view(), cdf, c, kAlwaysVisible, a);
    c.cosine = &tables;
    const Vec3 with_tables = EstimateDirectMis(glossy, map.view(), cdf, c, kAlwaysVisible, b);
    ASSERT_EQ(plain.y, with_tables.y);
  }
  ShadingPoint away;
  away.normal = Normalize(-sun + Vec3{0, 0.3f, 0});
  away.wo = away.normal;
  MisCounts c{0, 8};
  Uniform u(5);
  const Stats plain = Repeat(400, [&](int) { return EstimateDirectMis(away, map.view(), cdf, c, kAlwaysVisible, u).y; });
  c.cosine = &tables;
  const Stats binned = Repeat(400, [&](int) { return EstimateDirectMis(away, map.view(), cdf, c, kAlwaysVisible, u).y; });
  EXPECT_LT(binned.sd_mean, 0.3 * plain.sd_mean);
}

// A bin whose normals can see no light has no draws: its estimates are 0 and finite, and MIS's
// BSDF samples carry it alone. An all-black map gives zeros everywhere.
TEST(EnvCosineTables, BinsThatSeeNoLightAndBlackMaps) {
  const ImageF map = MapOf(64, 32, [](Vec3 d) { return d.y > 0.95f ? Vec3{5, 5, 5} : Vec3{}; });
  const EnvCdfSampler cdf(map.view());
  const EnvCosineTables tables(map.view());
  const int down = tables.Bin({0, -1, 0}), up = tables.Bin({0, 1, 0});
  EXPECT_FALSE(tables.HasDraws(down));
  EXPECT_TRUE(tables.HasDraws(up));
  ShadingPoint sp;
  sp.normal = {0, -1, 0};
  sp.wo = sp.normal;
  MisCounts c{4, 4};
  c.cosine = &tables;
  Uniform u(4);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(EstimateDirectMis(sp, map.view(), cdf, c, kAlwaysVisible, u).y, 0.0f);
  const ImageF black(64, 32, 3, 0.0f);
  const EnvCdfSampler black_cdf(black.view());
  const EnvCosineTables black_tables(black.view());
  sp.normal = Normalize(Vec3{0.3f, 0.8f, 0.1f});
  c.cosine = &black_tables;
  for (int i = 0; i < 50; ++i) EXPECT_EQ(EstimateDirectMis(sp, black.view(), black_cdf, c, kAlwaysVisible, u).y, 0.0f);
  for (int k = 0; k < black_tables.bins().count(); ++k) EXPECT_TRUE(black_tables.HasDraws(k));
}

}  // namespace
}  // namespace vbl::render
