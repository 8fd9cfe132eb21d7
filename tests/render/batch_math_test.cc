// The batched sin/cos, atan2, acos and powers (render/batch_math.h) against double-precision libm, and
// the lat-long conversions built on them against the scalar ones the rest of vbl uses.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "render/batch_math.h"
#include "render/bsdf.h"
#include "render/envmap_sampling.h"

namespace vbl::render {
namespace {

// Every batch length 1..16 runs the partial group's padded path as well as the full groups.
template <class F>
void ForBatches(const std::vector<float>& x, F&& f) {
  for (std::size_t i = 0; i < x.size();) {
    const int n = int(std::min<std::size_t>(1 + i % 16, x.size() - i));
    f(i, n);
    i += std::size_t(n);
  }
}

TEST(BatchMath, SinCosWithin3e7) {
  std::vector<float> x;
  for (int i = 0; i <= 200000; ++i) x.push_back(float(-4 * kPi + 8 * kPi * i / 200000.0));
  for (float v : {0.0f, -0.0f, 1e-30f, kPiF / 4, kPiF / 2, kPiF, 2 * kPiF, -kPiF}) x.push_back(v);
  std::vector<float> s(x.size()), c(x.size());
  ForBatches(x, [&](std::size_t i, int n) { SinCosBatch(&x[i], n, &s[i], &c[i]); });
  double worst_s = 0, worst_c = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    worst_s = std::max(worst_s, std::fabs(s[i] - std::sin(double(x[i]))));
    worst_c = std::max(worst_c, std::fabs(c[i] - std::cos(double(x[i]))));
  }
  EXPECT_LT(worst_s, 3e-7);
  EXPECT_LT(worst_c, 3e-7);
  EXPECT_EQ(std::signbit(s[x.size() - 7]), true);  // sin(-0) = -0
}

TEST(BatchMath, Atan2AndAcosWithin4e7) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> d(-1, 1);
  std::vector<float> y, x;
  for (int i = 0; i < 200000; ++i) {
    const float scale = std::pow(10.0f, float(i % 7) - 3.0f);
    y.push_back(d(rng) * scale);
    x.push_back(d(rng));
  }
  // Axes, signed zeros and the octants' edges.
  for (float a : {0.0f, -0.0f, 1.0f, -1.0f, 0.41421356f, 2.4142136f})
    for (float b : {0.0f, -0.0f, 1.0f, -1.0f, 0.41421356f}) y.push_back(a), x.push_back(b);
  std::vector<float> out(y.size());
  ForBatches(y, [&](std::size_t i, int n) { Atan2Batch(&y[i], &x[i], n, &out[i]); });
  double worst = 0;
  for (std::size_t i = 0; i < y.size(); ++i) {
    const double want = (x[i] == 0 && y[i] == 0) ? 0.0 : std::atan2(double(y[i]), double(x[i]));
    worst = std::max(worst, std::fabs(out[i] - want));
  }
  EXPECT_LT(worst, 4e-7);

  std::vector<float> c;
  for (int i = 0; i <= 200000; ++i) c.push_back(float(-1 + 2 * i / 200000.0));
  for (float v : {-1.0f, 1.0f, 0.5f, -0.5f, std::nextafter(0.5f, 1.0f), 0.0f}) c.push_back(v);
  std::vector<float> a(c.size());
  ForBatches(c, [&](std::size_t i, int n) { AcosBatch(&c[i], n, &a[i]); });
  worst = 0;
  for (std::size_t i = 0; i < c.size(); ++i) worst = std::max(worst, std::fabs(a[i] - std::acos(double(c[i]))));
  EXPECT_LT(worst, 4e-7);
}

// x^e for x in [0, 1] (the Phong lobes' powers, exponents 1 .. 10^4, and their sampling's
// 1 / (e + 1)) within 4e-7 (1 + |e log2 x|) relative of double-precision pow, 0 at x = 0, and
// 0 or below 2^-124 where the power is below 2^-125.
TEST(BatchMath, PowUnitWithinItsBound) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u01(0, 1);
  std::vector<float> x;
  for (int i = 0; i < 100000; ++i) x.push_back(u01(rng));
  for (int i = 0; i < 20000; ++i) x.push_back(std::pow(10.0f, -30 * u01(rng)));  // down to 1e-30
  for (int i = 0; i < 20000; ++i) x.push_back(1.0f - 1e-4f * u01(rng));         // near 1: tight lobes
  for (float v : {0.0f, 1.0f, 0.5f, 0.70710677f, 0.70710683f, 1e-38f}) x.push_back(v);
  for (float e : {1e-4f, 1.0f / 51, 0.5f, 1.0f, 2.0f, 50.0f, 1000.0f, 1e4f}) {
    std::vector<float> out(x.size());
    ForBatches(x, [&](std::size_t i, int n) { PowUnitBatch(&x[i], e, n, &out[i]); });
    double worst = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double want = x[i] > 0 ? std::pow(double(x[i]), double(e)) : 0.0;
      if (x[i] == 0) {
        ASSERT_EQ(out[i], 0.0f);
      } else if (want < std::ldexp(1.0, -125)) {
        ASSERT_LT(out[i], std::ldexp(1.0, -124)) << "x " << x[i] << " e " << e;
      } else {
        const double bound = 4e-7 * (1 + std::fabs(e * std::log2(double(x[i]))));
        worst = std::max(worst, std::fabs(out[i] - want) / want / bound);
      }
    }
    EXPECT_LT(worst, 1.0) << "e " << e;
  }
}

// The texel of a direction and the direction of a texel position agree with the scalar
// conversions, but for directions within float rounding of a texel's edge, which may land one
// texel over.
TEST(BatchMath, TexelsAndDirectionsMatchTheScalarConversions) {
  const int w = 1024, h = 512;
  std::mt19937 rng(11);
  std::normal_distribution<float> g;
  std::uniform_real_distribution<float> u01(0, 1);
  int differ = 0, total = 0;
  double worst_dir = 0;
  for (int round = 0; round < 20000; ++round) {
    const int n = 1 + round % 16;
    Vec3 d[16];
    float u[16], v[16];
    for (int i = 0; i < n; ++i) {
      d[i] = {g(rng), g(rng), g(rng)};
      if (round % 97 == 0 && i == 0) d[i] = {0, 0, 0};      // DirectionToLatLong's (0.5, 0.5)
      if (round % 89 == 0 && i == 1) d[i] = {0, -2.5f, 0};  // a pole
      if (round % 83 == 0 && i == 2) d[i] = {-1, 0, -0.0f}; // phi = -pi: the left edge
      u[i] = u01(rng);
      v[i] = u01(rng);
    }
    std::size_t texels[16];
    Vec3 dirs[16];
    EnvTexelIndices(d, n, w, h, texels);
    LatLongToDirections(u, v, n, dirs);
    for (int i = 0; i < n; ++i, ++total) {
      const std::size_t want = EnvTexelIndex(d[i], w, h);
      if (texels[i] != want) {
        ++differ;
        const long dx = std::labs(long(texels[i] % w) - long(want % w)), dy = std::labs(long(texels[i] / w) - long(want / w));
        EXPECT_TRUE(((dx == 1 || dx == w - 1) && dy == 0) || (dx == 0 && dy == 1)) << texels[i] << " vs " << want;
      }
      const Vec3 e = LatLongToDirection(u[i], v[i]) - dirs[i];
      worst_dir = std::max(worst_dir, double(Length(e)));
    }
  }
  EXPECT_LE(differ, total / 10000) << differ << " of " << total;
  EXPECT_LT(worst_dir, 1e-6);
}

// The batched BSDF sampling gives SampleBsdf's directions for every material (the cosine-power
// lobes through the batched sin/cos, GGX one by one), for normals and views all around.
TEST(BatchMath, SampleBsdfBatchMatchesSampleBsdf) {
  std::mt19937 rng(5);
  std::normal_distribution<float> g;
  std::uniform_real_distribution<float> u01(0, 1);
  for (MaterialKind kind : {MaterialKind::kLambert, MaterialKind::kModifiedPhong, MaterialKind::kBlinnPhong,
                            MaterialKind::kGgx}) {
    Material m;
    m.kind = kind;
    m.exponent = 50;
    m.roughness = 0.2f;
    double worst = 0;
    for (int round = 0; round < 2000; ++round) {
      const Vec3 n = Normalize(Vec3{g(rng), g(rng), g(rng)});
      Vec3 wo = Normalize(Vec3{g(rng), g(rng), g(rng)});
      if (Dot(wo, n) < 0) wo = -wo;
      const int count = 1 + round % kBatchMathMax;
      float u1[kBatchMathMax], u2[kBatchMathMax];
      for (int i = 0; i < count; ++i) u1[i] = u01(rng), u2[i] = u01(rng);
      Vec3 got[kBatchMathMax];
      SampleBsdfBatch(m, n, wo, u1, u2, count, got);
      for (int i = 0; i < count; ++i) {
        const Vec3 want = SampleBsdf(m, n, wo, u1[i], u2[i]);
        // The Phong forms' batch takes cos theta from a vector power (within ~3e-7 of libm's),
        // and sin theta = sqrt(1 - cos^2) moves by cos / sin times that near the axis; the
        // Blinn-Phong direction, a reflection about the sampled half vector, twice as much.
        double bound = 2e-6;
        if (kind == MaterialKind::kModifiedPhong || kind == MaterialKind::kBlinnPhong) {
          const bool blinn = kind == MaterialKind::kBlinnPhong;
          const Vec3 axis = blinn ? n : Reflect(wo, n);
          const double c = Dot(axis, blinn ? Normalize(wo + want) : want), sn = std::sqrt(std::max(1e-12, 1 - c * c));
          bound += (blinn ? 2 : 1) * 3e-7 * std::fabs(c) / sn;
        }
        worst = std::max(worst, double(Length(got[i] - want)) / bound);
      }
    }
    EXPECT_LT(worst, 1.0) << "material " << int(kind);
  }
}

}  // namespace
}  // namespace vbl::render
