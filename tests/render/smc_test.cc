// GGX (ALGORITHMS.md §3), the SMC sampler (§6, oracles 7 and 8 of §12) and the numerical
// stability checks of issue 7: extreme dynamic range, black maps, exponents 1 .. 1e4, 2000
// frames of abrupt light changes.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "render/smc.h"
#include "core/image_io.h"
#include "tests/render/oracle_util.h"
#include "tests/test_util.h"

namespace vbl::render {
namespace {

// A lat-long map with a soft sky and a sun of radius `sun_rad` toward `sun`.
ImageF SunSky(int w, int h, Vec3 sun, float sun_radiance, float sky, float sun_rad = 0.12f) {
  return MapOf(w, h, [&](Vec3 d) {
    const float v = sky * (0.3f + std::max(0.0f, d.y)) + (Dot(d, sun) > std::cos(sun_rad) ? sun_radiance : 0.0f);
    return Vec3{v, 0.9f * v, 0.7f * v};
  });
}

// The same map turned about +Y by whole texel columns (an exact rotation of the discrete map).
ImageF ShiftColumns(const ImageF& m, int shift) {
  ImageF out(m.width(), m.height(), 3);
  for (int y = 0; y < m.height(); ++y)
    for (int x = 0; x < m.width(); ++x)
      for (int c = 0; c < 3; ++c) out(x, y, c) = m(((x - shift) % m.width() + m.width()) % m.width(), y, c);
  return out;
}

ShadingPoint Point(MaterialKind kind, float exponent = 20) {
  ShadingPoint sp;
  sp.normal = Normalize(Vec3{0.2f, 1, 0.1f});
  sp.wo = Normalize(Vec3{-0.1f, 1, 0.3f});
  sp.material.kind = kind;
  sp.material.kd = {0.8f, 0.8f, 0.8f};
  sp.material.ks = {0.9f, 0.9f, 0.9f};
  sp.material.exponent = exponent;
  return sp;
}

// One shading point's particles, held the way an SmcField holds them.
struct OnePoint {
  SmcField field;
  explicit OnePoint(int n) { field.Reset(1, n); }
  SmcPoint get() { return field.Point(0); }
};

// ---- GGX ----

TEST(Ggx, NormalDistributionIntegratesToOne) {
  // integral of D(h) (N.H) over the hemisphere of h, as a 1-D integral over theta_h.
  for (float alpha : {0.02f, 0.1f, 0.3f, 1.0f}) {
    SCOPED_TRACE(alpha);
    const int steps = 200000;
    double sum = 0;
    for (int i = 0; i < steps; ++i) {
      const double t = (i + 0.5) * (kPi / 2) / steps;
      sum += GgxD(float(std::cos(t)), alpha) * std::cos(t) * std::sin(t) * 2 * kPi * (kPi / 2) / steps;
    }
    EXPECT_NEAR(sum, 1.0, 1e-3);
  }
}

TEST(Ggx, SampledDensityIntegratesToOneAndMatchesQuadrature) {
  Material m;
  m.kind = MaterialKind::kGgx;
  m.ks = {1, 1, 1};
  const Vec3 n{0, 1, 0};
  for (float alpha : {0.15f, 0.5f, 1.0f}) {
    for (Vec3 wo : {Vec3{0, 1, 0}, Normalize(Vec3{0.8f, 0.5f, 0.1f})}) {
      SCOPED_TRACE(alpha);
      m.roughness = alpha;
      // The density of SampleBsdf over the sphere, and the albedo integral f cos, by quadrature.
      double pdf_integral = 0, albedo = 0;
      const int w = 2048, h = 1024;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const Vec3 wi = LatLongPixelDirection(x, y, w, h);
          const double dw = LatLongTexelSolidAngle(y, w, h);
          pdf_integral += BsdfPdf(m, n, wo, wi) * dw;
          albedo += EvalBsdf(m, n, wo, wi).y * std::max(0.0f, Dot(n, wi)) * dw;
        }
      EXPECT_NEAR(pdf_integral, 1.0, 0.01);
      // The same albedo by sampling: f cos / p averaged, so the sampler draws what BsdfPdf says.
      Uniform u(3);
      double s = 0, s2 = 0;
      const int k = 20000;
      for (int i = 0; i < k; ++i) {
        const Vec3 wi = SampleBsdf(m, n, wo, u(), u());
        const float p = BsdfPdf(m, n, wo, wi);
        const double v = p > 0 && Dot(n, wi) > 0 ? EvalBsdf(m, n, wo, wi).y * Dot(n, wi) / p : 0.0;
        s += v;
        s2 += v * v;
      }
      const double mean = s / k, sd = std::sqrt(std::max(0.0, s2 / k - mean * mean) / (k - 1));
      EXPECT_NEAR(mean, albedo, 4 * sd + 0.005 * albedo);
      // Single-scattering GGX loses energy, more at high roughness; never gains.
      EXPECT_LE(albedo, 1.005);
      if (alpha <= 0.15f && wo.y == 1) {
        EXPECT_GT(albedo, 0.97);
      }
      if (alpha == 1.0f) {
        EXPECT_LT(albedo, 0.9);
      }
    }
  }
}

// ---- Candidate sources ----

// RIS stays unbiased for every candidate source (q > 0 wherever the target is), at any M, with
// independent and with stratified candidates (M = 7: the mixture's odd last candidate).
TEST(Bis, UnbiasedForEveryCandidateSource) {
  const ImageF map = SunSky(128, 64, Normalize(Vec3{0.5f, 0.6f, 0.2f}), 300, 1, 0.05f);
  const EnvCdfSampler sampler(map.view());
  for (MaterialKind kind : {MaterialKind::kLambert, MaterialKind::kBlinnPhong}) {
    const ShadingPoint sp = Point(kind);
    const double ref = Quadrature(map, sp, 4);
    for (CandidateSource src : {CandidateSource::kBsdf, CandidateSource::kEnv, CandidateSource::kMix}) {
      for (SamplePoints points : {SamplePoints::kOwenSobol, SamplePoints::kIndependent}) {
        for (int m : {1, 7, 8}) {
          SCOPED_TRACE(::testing::Message() << int(kind) << " " << CandidateSourceName(src) << " M=" << m << " "
                                            << SamplePointsName(points));
          Uniform u(40 + m);
          const Stats s = Repeat(2000, [&](int) {
            return EstimateDirectBis(sp, map.view(), &sampler, {m, 4, src, points}, kAlwaysVisible, u).y;
          });
          EXPECT_NEAR(s.mean, ref, 4 * s.sd_mean);
        }
      }
    }
  }
}

// ---- SMC ----

// Oracle 8: on a static sequence the incremental weights are all 1, ESS stays N, Z_t = Z_0.
TEST(Smc, StaticSequenceKeepsWeightsAndNormaliser) {
  const ImageF map = SunSky(64, 32, Normalize(Vec3{0.3f, 0.8f, 0.2f}), 200, 1);
  const ShadingPoint sp = Point(MaterialKind::kBlinnPhong);
  OnePoint state(8);
  SmcParams p;
  Uniform u(1);
  SmcStats stats;
  EstimateDirectSmc(sp, map.view(), {}, state.get(), p, false, kAlwaysVisible, u, &stats);
  const float z0 = *state.get().z;
  ASSERT_GT(z0, 0);
  for (int t = 1; t < 30; ++t) {
    const SmcResult r = EstimateDirectSmc(sp, map.view(), map.view(), state.get(), p, false, kAlwaysVisible, u, &stats);
    ASSERT_TRUE(std::isfinite(r.visible.y));
    for (int i = 0; i < 8; ++i) ASSERT_NEAR(state.get().weight[i], 1.0f / 8, 1e-6f);
  }
  EXPECT_NEAR(*state.get().z, z0, 1e-5 * z0);
  EXPECT_EQ(stats.initialised, 1);
  EXPECT_EQ(stats.resampled, 0);
  EXPECT_NEAR(stats.min_ess_fraction, 1.0, 1e-5);
  EXPECT_GT(stats.accepted, 0);  // the particles still move (MH, invariant to the target)
}

// Runs `frames` maps through a fresh state and returns the last frame's estimate (green).
template <class Maps>
double RunSequence(const ShadingPoint& sp, const Maps& maps, const SmcParams& p, unsigned seed, bool check_support,
                   SmcStats* stats = nullptr) {
  OnePoint state(p.particles);
  Uniform u(seed);
  SmcResult r;
  for (std::size_t t = 0; t < maps.size(); ++t) {
    const ImageView<const float> prev = t ? maps[t - 1].view() : ImageView<const float>();
    const bool reinit = check_support && t > 0 && NewSupportFraction(prev, maps[t].view()) > p.new_light_fraction;
    r = EstimateDirectSmc(sp, maps[t].view(), prev, state.get(), p, reinit, kAlwaysVisible, u, stats);
  }
  return r.visible.y;
}

// Oracle 7: unbiased over 300 seeds on a static and on a slowly rotating sequence.
// "Slowly": the map turns by one texel (3.75 deg) a frame under a broad light, so the incremental
// weights stay near 1. (A small, bright sun moving by a good part of its size each frame gives
// heavy-tailed incremental weights: still unbiased without reinitialisation, but the ratio test
// that bounds the variance then trades it for a bias — see render/smc.h.)
TEST(Smc, UnbiasedOnStaticAndRotatingSequences) {
  const Vec3 sun = Normalize(Vec3{0.4f, 0.8f, -0.1f});
  const ImageF base = MapOf(96, 48, [&](Vec3 d) {
    const float v = 0.3f + std::max(0.0f, d.y) + 20 * std::pow(std::max(0.0f, Dot(d, sun)), 8.0f);
    return Vec3{v, 0.9f * v, 0.7f * v};
  });
  for (int step : {0, 1}) {
    SCOPED_TRACE(step);
    std::vector<ImageF> maps;
    for (int t = 0; t < 8; ++t) maps.push_back(ShiftColumns(base, step * t));
    for (MaterialKind kind : {MaterialKind::kLambert, MaterialKind::kBlinnPhong}) {
      const ShadingPoint sp = Point(kind);
      const double ref = Quadrature(maps.back(), sp, 4);
      SmcParams p;
      SmcStats stats;
      const Stats s = Repeat(300, [&](int i) { return RunSequence(sp, maps, p, 1000 + i, true, &stats); });
      EXPECT_NEAR(s.mean, ref, 4 * s.sd_mean) << "kind " << int(kind);
      // Candidates and independent moves from the mixture of BSDF and map.
      const EnvCdfSampler last(maps.back().view());
      SmcParams pm;
      pm.source = CandidateSource::kMix;
      const Stats sm = Repeat(300, [&](int i) {
        OnePoint state(pm.particles);
        Uniform u(7000 + i);
        SmcResult r;
        for (std::size_t t = 0; t < maps.size(); ++t) {
          const EnvCdfSampler tables(maps[t].view());
          r = EstimateDirectSmc(sp, maps[t].view(), t ? maps[t - 1].view() : ImageView<const float>(), state.get(), pm,
                                false, kAlwaysVisible, u, nullptr, nullptr, &tables);
        }
        return double(r.visible.y);
      });
      EXPECT_NEAR(sm.mean, ref, 4 * sm.sd_mean) << "mix, kind " << int(kind);
      EXPECT_LT(s.sd_mean, 0.05 * ref);
      // The particles were carried, not redrawn every frame.
      EXPECT_LT(stats.initialised, 300 * 2);
    }
  }
}

// The known failure (ALGORITHMS.md §6): a light appearing where the previous frame was black is
// never found with nu = 1 (local moves only) and no reinitialisation — the estimate is biased.
// With the renderer's support check the particles are redrawn and the estimate is unbiased.
TEST(Smc, NewLightInABlackRegionNeedsReinit) {
  const Vec3 a = Normalize(Vec3{0.5f, 0.8f, 0}), b = Normalize(Vec3{-0.5f, 0.7f, 0.3f});
  auto lights = [&](bool with_b) {
    return MapOf(96, 48, [&](Vec3 d) {
      const float v = (Dot(d, a) > 0.97f ? 50.0f : 0.0f) + (with_b && Dot(d, b) > 0.97f ? 50.0f : 0.0f);
      return Vec3{v, v, v};
    });
  };
  std::vector<ImageF> maps;
  maps.push_back(lights(false));
  for (int t = 1; t < 5; ++t) maps.push_back(lights(true));
  const ShadingPoint sp = Point(MaterialKind::kLambert);
  const double ref = Quadrature(maps.back(), sp, 4);
  ASSERT_GT(NewSupportFraction(maps[0].view(), maps[1].view()), 0.3);
  SmcParams stuck;
  stuck.local_probability = 1;
  stuck.reinit_ratio = 0;
  const Stats biased = Repeat(300, [&](int i) { return RunSequence(sp, maps, stuck, 2000 + i, false); });
  EXPECT_GT(std::fabs(biased.mean - ref), 4 * biased.sd_mean) << "nu = 1 without reinit should miss the new light";
  EXPECT_LT(biased.mean, 0.75 * ref);
  const Stats fixed = Repeat(300, [&](int i) { return RunSequence(sp, maps, SmcParams{}, 3000 + i, true); });
  EXPECT_NEAR(fixed.mean, ref, 4 * fixed.sd_mean);
}

// The per-point ratio test (off by default, --smc-reinit) still does what it says; the map test
// the renderer uses sees the same jump in the maps alone.
// A real sunlit map (pedestrian_overpass) rolled by 9 texels (3.2 degrees) a frame, as a new user
// tried it: SMC with the mixture's candidates went from MIS's brightness to half of it in five
// frames. With the renderer's reinitialisation (the maps' changed light, never a point's own
// estimate) the mean over seeds matches quadrature at every frame within 4 standard errors; the
// paper's per-point ratio test, kept as an option, is the configuration that is biased low.
TEST(Smc, FollowsARealSunRolledThreeDegreesAFrame) {
  VBL_REQUIRE_SHARED(path, "envmaps/pedestrian_overpass_1k.hdr");
  const ImageF base = LoadImage(path).pixels;
  ASSERT_EQ(base.width(), 1024);
  constexpr int kFrames = 6, kSeeds = 200;
  for (const int roll : {9, 1}) {  // 3.2 and 0.35 degrees a frame
  SCOPED_TRACE(roll);
  std::vector<ImageF> maps;
  std::vector<std::unique_ptr<EnvCdfSampler>> tables;
  std::vector<double> ref;
  // A Lambert point half-way between the zenith and the sun (the brightest texel): the sun is
  // most of its light, as on the sunlit side of the object.
  int sx = 0, sy = 0;
  for (int y = 0; y < base.height(); ++y)
    for (int x = 0; x < base.width(); ++x)
      if (base(x, y, 1) > base(sx, sy, 1)) sx = x, sy = y;
  ShadingPoint sp = Point(MaterialKind::kLambert);
  sp.normal = Normalize(LatLongPixelDirection(sx + 27, sy, base.width(), base.height()) + Vec3{0, 1, 0});
  sp.wo = sp.normal;
  for (int t = 0; t < kFrames; ++t) {
    maps.push_back(ShiftColumns(base, roll * t));
    tables.push_back(std::make_unique<EnvCdfSampler>(maps.back().view()));
    ref.push_back(Quadrature(maps.back(), sp, 1));
  }
  auto run = [&](const SmcParams& p, bool renderer_rule, int seed0) {
    std::vector<std::vector<double>> per_frame(kFrames);
    for (int i = 0; i < kSeeds; ++i) {
      OnePoint state(p.particles);
      Uniform u(unsigned(seed0 + i));
      for (int t = 0; t < kFrames; ++t) {
        const ImageView<const float> prev = t ? maps[std::size_t(t - 1)].view() : ImageView<const float>();
        const double changed = t ? (renderer_rule ? ChangedLightFraction(prev, maps[std::size_t(t)].view(), p.light_change_ratio)
                                                  : NewSupportFraction(prev, maps[std::size_t(t)].view()))
                                 : 0.0;
        const SmcResult r = EstimateDirectSmc(sp, maps[std::size_t(t)].view(), prev, state.get(), p,
                                              changed > p.new_light_fraction, kAlwaysVisible, u, nullptr, nullptr,
                                              tables[std::size_t(t)].get());
        per_frame[std::size_t(t)].push_back(r.visible.y);
      }
    }
    std::vector<Stats> out;
    for (const auto& v : per_frame) {
      double s = 0, s2 = 0;
      for (double x : v) s += x, s2 += x * x;
      const double mean = s / kSeeds;
      out.push_back({mean, std::sqrt(std::max(0.0, s2 / kSeeds - mean * mean) / (kSeeds - 1))});
    }
    return out;
  };
  SmcParams mix;
  mix.source = CandidateSource::kMix;
  const std::vector<Stats> fixed = run(mix, true, 100);
  for (int t = 0; t < kFrames; ++t) {
    EXPECT_NEAR(fixed[std::size_t(t)].mean, ref[std::size_t(t)], 4 * fixed[std::size_t(t)].sd_mean) << "frame " << t;
    std::printf("frame %d: quadrature %.4f, SMC %.4f +- %.4f\n", t, ref[std::size_t(t)], fixed[std::size_t(t)].mean,
                fixed[std::size_t(t)].sd_mean);
  }
  SmcParams paper = mix;
  paper.reinit_ratio = 4;
  const std::vector<Stats> old = run(paper, false, 100);
  double bias = 0, var = 0;
  for (int t = 1; t < kFrames; ++t) {
    bias += old[std::size_t(t)].mean - ref[std::size_t(t)];
    var += old[std::size_t(t)].sd_mean * old[std::size_t(t)].sd_mean;
  }
  std::printf("roll %d: ratio test's summed bias over frames 1-5 %.4f (sd %.4f)\n", roll, bias, std::sqrt(var));
  EXPECT_LT(bias, -4 * std::sqrt(var)) << "the ratio test's bias this test exists to show";
  }
}

TEST(Smc, ReinitialisesWhenTheNormaliserJumps) {
  const Vec3 sun = Normalize(Vec3{0.3f, 0.9f, 0});
  const ImageF dim = SunSky(64, 32, sun, 10, 1), bright = SunSky(64, 32, sun, 5000, 1);
  const ShadingPoint sp = Point(MaterialKind::kLambert);
  OnePoint state(8);
  Uniform u(4);
  SmcStats stats;
  SmcParams ratio;
  ratio.reinit_ratio = 4;
  EstimateDirectSmc(sp, dim.view(), {}, state.get(), ratio, false, kAlwaysVisible, u, &stats);
  EstimateDirectSmc(sp, bright.view(), dim.view(), state.get(), ratio, false, kAlwaysVisible, u, &stats);
  EXPECT_EQ(stats.reinit_ratio, 1);
  EXPECT_EQ(stats.initialised, 2);
  EXPECT_GT(ChangedLightFraction(dim.view(), bright.view(), SmcParams{}.light_change_ratio), SmcParams{}.new_light_fraction);
  EXPECT_EQ(ChangedLightFraction(dim.view(), dim.view(), SmcParams{}.light_change_ratio), 0.0);
}

// ---- Numerical stability ----

// 2^24 dynamic range, an all-black map, exponents 1 .. 1e4: every estimator stays finite, the
// black map gives exactly 0, and the estimates agree with quadrature where it is resolvable.
TEST(Stability, ExtremeMapsAndExponents) {
  const Vec3 sun = Normalize(Vec3{0.2f, 0.9f, 0.1f});
  const ImageF hdr = MapOf(256, 128, [&](Vec3 d) {
    const float v = Dot(d, sun) > 0.9995f ? 16777216.0f : 1.0f;  // 2^24 : 1
    return Vec3{v, v, v};
  });
  const ImageF black(64, 32, 3, 0.0f);
  const EnvCdfSampler hdr_sampler(hdr.view()), black_sampler(black.view());
  const EnvCosineTables hdr_bins(hdr.view()), black_bins(black.view());  // MIS's per-normal draws
  MisCounts hdr_per_normal{4, 4}, black_per_normal{4, 4};
  hdr_per_normal.cosine = &hdr_bins;
  black_per_normal.cosine = &black_bins;
  for (MaterialKind kind : {MaterialKind::kLambert, MaterialKind::kModifiedPhong, MaterialKind::kBlinnPhong,
                            MaterialKind::kGgx}) {
    for (float e : {1.0f, 10.0f, 100.0f, 1000.0f, 1e4f}) {
      SCOPED_TRACE(::testing::Message() << int(kind) << " n=" << e);
      ShadingPoint sp = Point(kind, e);
      sp.material.roughness = std::max(1e-3f, 1.0f / std::sqrt(e));
      Uniform u(5);
      OnePoint state(8);
      for (int i = 0; i < 20; ++i) {
        const Vec3 m = EstimateDirectMis(sp, hdr.view(), hdr_sampler, {4, 4}, kAlwaysVisible, u);
        const Vec3 b = EstimateDirectBis(sp, hdr.view(), {64, 4}, kAlwaysVisible, u);
        const SmcResult s = EstimateDirectSmc(sp, hdr.view(), i ? hdr.view() : ImageView<const float>(), state.get(),
                                              SmcParams{}, false, kAlwaysVisible, u);
        const Vec3 mb = EstimateDirectMis(sp, hdr.view(), hdr_sampler, hdr_per_normal, kAlwaysVisible, u);
        ASSERT_TRUE(std::isfinite(m.x + m.y + m.z) && m.y >= 0);
        ASSERT_TRUE(std::isfinite(mb.x + mb.y + mb.z) && mb.y >= 0);
        EXPECT_EQ(EstimateDirectMis(sp, black.view(), black_sampler, black_per_normal, kAlwaysVisible, u).y, 0.0f);
        ASSERT_TRUE(std::isfinite(b.x + b.y + b.z) && b.y >= 0);
        ASSERT_TRUE(std::isfinite(s.visible.y) && s.visible.y >= 0 && std::isfinite(s.unoccluded.y));
        EXPECT_EQ(EstimateDirectMis(sp, black.view(), black_sampler, {4, 4}, kAlwaysVisible, u).y, 0.0f);
        EXPECT_EQ(EstimateDirectBis(sp, black.view(), {16, 4}, kAlwaysVisible, u).y, 0.0f);
      }
      OnePoint dark(8);
      for (int i = 0; i < 3; ++i) {
        const SmcResult s = EstimateDirectSmc(sp, black.view(), i ? black.view() : ImageView<const float>(), dark.get(),
                                              SmcParams{}, false, kAlwaysVisible, u);
        EXPECT_EQ(s.visible.y, 0.0f);
      }
    }
  }
  // The sun dominates by 2^24: MIS still matches the map's quadrature.
  const ShadingPoint sp = Point(MaterialKind::kLambert);
  const double ref = Quadrature(hdr, sp, 2);
  Uniform u(6);
  const Stats s = Repeat(300, [&](int) { return EstimateDirectMis(sp, hdr.view(), hdr_sampler, {4, 4}, kAlwaysVisible, u).y; });
  EXPECT_NEAR(s.mean, ref, 4 * s.sd_mean);
  const Stats b =
      Repeat(300, [&](int) { return EstimateDirectMis(sp, hdr.view(), hdr_sampler, hdr_per_normal, kAlwaysVisible, u).y; });
  EXPECT_NEAR(b.mean, ref, 4 * b.sd_mean);
}

// 2000 frames of SMC under abrupt light changes (a sun jumping, switching off and on, the sky
// stepping by 10^3): no NaN or Inf, reinitialisation fires, and the error stays bounded.
TEST(Stability, TwoThousandFramesOfAbruptChanges) {
  const ShadingPoint sp = Point(MaterialKind::kBlinnPhong, 30);
  OnePoint state(8);
  SmcParams p;
  SmcStats stats;
  Uniform u(7);
  ImageF prev;
  double sum_rel = 0, sum_rel_sq = 0;
  int frames = 0;
  for (int t = 0; t < 2000; ++t) {
    const int phase = t / 37;  // a new lighting state every 37 frames, drifting slowly between
    const float az = 0.7f * phase + 0.01f * (t % 37);
    const Vec3 sun = Normalize(Vec3{std::cos(az), 0.6f + 0.3f * std::sin(1.3f * phase), std::sin(az)});
    const float sun_l = phase % 3 == 2 ? 0.0f : 2000.0f * (1 + phase % 5);
    const float sky = phase % 4 == 1 ? 1e-3f : 1.0f;
    const ImageF map = SunSky(64, 32, sun, sun_l, sky, 0.15f);
    const bool reinit = t > 0 && ChangedLightFraction(prev.view(), map.view(), p.light_change_ratio) > p.new_light_fraction;
    const SmcResult r = EstimateDirectSmc(sp, map.view(), t ? prev.view() : ImageView<const float>(), state.get(), p,
                                          reinit, kAlwaysVisible, u, &stats);
    ASSERT_TRUE(std::isfinite(r.visible.x + r.visible.y + r.visible.z)) << "frame " << t;
    ASSERT_TRUE(std::isfinite(*state.get().z)) << "frame " << t;
    if (t % 10 == 0) {  // quadrature on every 10th frame keeps the test fast
      const double ref = Quadrature(map, sp, 1);
      ASSERT_GT(ref, 0);
      const double rel = (r.visible.y - ref) / ref;
      sum_rel += rel;
      sum_rel_sq += rel * rel;
      ++frames;
    }
    prev = map;
  }
  // The same frames by BIS alone (M = 400, N = 8 shadow rays, no state): SMC's error must stay of
  // that order over the whole run, never growing with the frame count.
  double bis_sq = 0;
  for (int t = 0; t < 2000; t += 10) {
    const int phase = t / 37;
    const float az = 0.7f * phase + 0.01f * (t % 37);
    const Vec3 sun = Normalize(Vec3{std::cos(az), 0.6f + 0.3f * std::sin(1.3f * phase), std::sin(az)});
    const ImageF map = SunSky(64, 32, sun, phase % 3 == 2 ? 0.0f : 2000.0f * (1 + phase % 5), phase % 4 == 1 ? 1e-3f : 1.0f, 0.15f);
    const double ref = Quadrature(map, sp, 1);
    const double rel = (EstimateDirectBis(sp, map.view(), {400, 8}, kAlwaysVisible, u).y - ref) / ref;
    bis_sq += rel * rel;
  }
  const double bis_rms = std::sqrt(bis_sq / frames);
  EXPECT_GT(stats.initialised, 20);  // reinitialisation fired at the jumps
  EXPECT_LT(stats.initialised, 1000);  // ... but the particles were carried between them
  const double rms = std::sqrt(sum_rel_sq / frames);
  std::printf("2000 frames: %lld initialisations, relative error mean %.4f rms %.4f (BIS alone: rms %.4f)\n",
              static_cast<long long>(stats.initialised), sum_rel / frames, rms, bis_rms);
  EXPECT_LT(rms, 2 * bis_rms);
  // Unbiased: the mean relative error is 0 within 4 standard errors of the sampled frames
  // (reinitialisation is decided on the maps alone; the per-point ratio test that biased this
  // run by -0.18 is off). A drifting normaliser or lost incremental weights leave the bound.
  EXPECT_NEAR(sum_rel / frames, 0.0, 4 * rms / std::sqrt(double(frames)));
}

}  // namespace
}  // namespace vbl::render
