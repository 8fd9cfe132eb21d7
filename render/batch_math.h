// Sine, cosine, arc tangent, arc cosine and powers of a batch of floats, a vector at a time, and the
// lat-long -> direction conversion built on them (the other way, a direction's texel, is
// EnvTexelIndices in render/envmap_sampling.h).
//
// Why: the estimators draw their samples in batches of up to 16 (render/cdf_search.h), and each
// sample needs a direction from a texel position (two sincos) or a texel from a direction (acos
// and atan2). One libm call per value was ~20% of a MIS frame (perf, vbl-render 640x360 on
// Zen 2); four or eight lanes at a time with the range reductions and minimax polynomials of
// Cephes' single-precision sinf, atanf, asinf, logf and exp2f (Moshier, public domain) cost a
// fraction of that. A scalar, inline version of such polynomials was measured slower than libm
// (docs/findings.md): the gain is the lanes, not the polynomials.
//
// Accuracy (tests/render/batch_math_test.cc, against double-precision libm): sin and cos within
// 3e-7 absolute on [-4 pi, 4 pi] (the estimators' angles are in [-pi, 2 pi]), atan2 and acos
// within 4e-7 absolute, x^e within ~1e-7 (1 + |e log2 x|) relative. A direction's texel then
// differs from EnvTexelIndex's only within ~1e-5 of a texel's edge, and only by one texel
// (tested). Each lane computes what it would in any width, so the results are the same to the
// bit with four lanes or eight.
//
// GCC vector extensions (AVX where the build targets it, else SSE2 on every x86-64, NEON
// elsewhere); other compilers (nvcc) get the scalar loop, so this header stays shareable.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>

#include "core/envmap.h"
#include "core/math.h"

#if defined(__AVX__) && !defined(__CUDACC__)
#include <immintrin.h>
#elif defined(__SSE__) && !defined(__CUDACC__)
#include <xmmintrin.h>
#endif

namespace vbl::render {

#if defined(__GNUC__) && !defined(__CUDACC__)
#define VBL_BATCH_VECTORS 1
namespace lanes {

// Eight lanes where the build has AVX (x86-64-v3, the default where the build machine runs it:
// cmake/VblArch.cmake), else four (SSE2, NEON): a batch of 16 is then two steps, not four.
#if defined(__AVX__)
inline constexpr int kLanes = 8;
typedef float FV __attribute__((vector_size(32)));
typedef int IV __attribute__((vector_size(32)));
#else
inline constexpr int kLanes = 4;
typedef float FV __attribute__((vector_size(16)));
typedef int IV __attribute__((vector_size(16)));
#endif

inline FV Splat(float v) { return FV{} + v; }
inline FV Select(IV mask, FV a, FV b) {  // mask lanes are 0 or -1
  return reinterpret_cast<FV>((reinterpret_cast<IV>(a) & mask) | (reinterpret_cast<IV>(b) & ~mask));
}
inline FV Abs(FV v) { return reinterpret_cast<FV>(reinterpret_cast<IV>(v) & 0x7fffffff); }
inline FV FlipSign(FV v, IV mask) { return reinterpret_cast<FV>(reinterpret_cast<IV>(v) ^ (mask & int(0x80000000u))); }
inline FV Sqrt(FV v) {
#if defined(__AVX__)
  return FV(_mm256_sqrt_ps(__m256(v)));
#elif defined(__SSE__)
  return FV(_mm_sqrt_ps(__m128(v)));
#else
  for (int k = 0; k < kLanes; ++k) v[k] = std::sqrt(v[k]);
  return v;
#endif
}

// sin and cos of x (|x| up to ~8192: the reduction's y * DP1 stays exact).
inline void SinCos(FV x, FV* s, FV* c) {
  const FV ax = Abs(x);
  // The octant: j even, ax = j pi/4 + z with |z| <= pi/4 (pi/4 in three parts, Cody-Waite).
  IV j = __builtin_convertvector(ax * Splat(1.27323954473516f), IV);
  j = (j + 1) & ~1;
  const FV y = __builtin_convertvector(j, FV);
  const FV z = ((ax - y * Splat(0.78515625f)) - y * Splat(2.4187564849853515625e-4f)) - y * Splat(3.77489497744594108e-8f);
  const FV zz = z * z;
  const FV ps = z + z * zz * (Splat(-1.6666654611e-1f) + zz * (Splat(8.3321608736e-3f) + zz * Splat(-1.9515295891e-4f)));
  const FV pc = Splat(1.0f) - Splat(0.5f) * zz +
                zz * zz * (Splat(4.166664568298827e-2f) + zz * (Splat(-1.388731625493765e-3f) + zz * Splat(2.443315711809948e-5f)));
  // Quadrant q = j / 2: sin(q pi/2 + z) is sin z, cos z, -sin z, -cos z; cos is cos z, -sin z,
  // -cos z, sin z.
  const IV swap = (j & 2) != 0;
  const IV sin_negative = ((j & 4) != 0) ^ (reinterpret_cast<IV>(x) < 0);  // x's sign bit: sin(-0) = -0
  const IV cos_negative = ((j + 2) & 4) != 0;
  *s = FlipSign(Select(swap, pc, ps), sin_negative);
  *c = FlipSign(Select(swap, ps, pc), cos_negative);
}

// atan2(y, x), with atan2(+-0, +-0) = 0 (DirectionToLatLong's convention for the poles).
inline FV Atan2(FV y, FV x) {
  const FV ax = Abs(x), ay = Abs(y);
  const IV swap = ay > ax;  // atan(a) = pi/2 - atan(1/a): the ratio stays in [0, 1]
  const FV num = Select(swap, ax, ay), den = Select(swap, ay, ax);
  // Past tan(pi/8): atan(t) = pi/4 + atan((t - 1) / (t + 1)), the polynomial's range; with
  // t = num / den that is (num - den) / (num + den), so one division either way.
  const IV big = num > Splat(0.414213562373095f) * den;
  const FV top = Select(big, num - den, num), bottom = Select(big, num + den, den);
  const FV tt = Select(bottom > Splat(0.0f), top / bottom, Splat(0.0f));
  const FV z = tt * tt;
  const FV p = (((Splat(8.05374449538e-2f) * z - Splat(1.38776856032e-1f)) * z + Splat(1.99777106478e-1f)) * z -
                Splat(3.33329491539e-1f)) * z * tt + tt + Select(big, Splat(0.785398163397448f), Splat(0.0f));
  FV r = Select(swap, Splat(1.57079632679490f) - p, p);
  r = Select(x < Splat(0.0f), Splat(3.14159265358979f) - r, r);
  return FlipSign(r, reinterpret_cast<IV>(y) < 0);  // y's sign bit: atan2(-0, -1) = -pi, as libm's
}

// acos(x) for x in [-1, 1].
inline FV Acos(FV x) {
  const FV ax = Abs(x);
  // asin(s) by one polynomial for s <= 1/2; past it acos(a) = 2 asin(sqrt((1 - a) / 2)).
  const IV big = ax > Splat(0.5f);
  const FV z = Select(big, Splat(0.5f) * (Splat(1.0f) - ax), ax * ax);
  const FV s = Select(big, Sqrt(z), ax);
  const FV p = ((((Splat(4.2163199048e-2f) * z + Splat(2.4181311049e-2f)) * z + Splat(4.5470025998e-2f)) * z +
                 Splat(7.4953002686e-2f)) * z + Splat(1.6666752422e-1f)) * z * s + s;
  const FV r = Select(big, p + p, Splat(1.57079632679490f) - p);
  return Select(x < Splat(0.0f), Splat(3.14159265358979f) - r, r);
}

// log2(x) for finite x > 0 (Cephes' logf polynomial on the mantissa in [sqrt(1/2), sqrt(2))):
// its error is relative to log2(x), so it stays small near x = 1. Subnormal x are scaled by 2^24
// first.
inline FV Log2(FV x) {
  const IV subnormal = x < Splat(1.17549435e-38f);
  x = Select(subnormal, x * Splat(16777216.0f), x);
  const IV bits = reinterpret_cast<IV>(x);
  IV e = ((bits >> 23) & 0xff) - 127 + (subnormal & -24);
  FV m = reinterpret_cast<FV>((bits & 0x7fffff) | 0x3f800000);  // [1, 2)
  const IV high = m > Splat(1.41421356237f);
  m = Select(high, m * Splat(0.5f), m);
  e = e - high;  // high lanes are -1
  const FV t = m - Splat(1.0f), z = t * t;
  const FV p = ((((((((Splat(7.0376836292e-2f) * t - Splat(1.1514610310e-1f)) * t + Splat(1.1676998740e-1f)) * t -
                     Splat(1.2420140846e-1f)) * t + Splat(1.4249322787e-1f)) * t - Splat(1.6668057665e-1f)) * t +
                   Splat(2.0000714765e-1f)) * t - Splat(2.4999993993e-1f)) * t + Splat(3.3333331174e-1f)) * t * z;
  const FV ln = t + (p - Splat(0.5f) * z);
  return ln * Splat(1.44269504089f) + __builtin_convertvector(e, FV);
}

// 2^y for y <= 127; 0 below -125 (no subnormal results). Cephes' exp2f polynomial on
// y - round(y) in [-1/2, 1/2].
inline FV Exp2(FV y) {
  const IV tiny = y < Splat(-125.0f);
  y = Select(tiny, Splat(0.0f), y);
  const FV r = __builtin_convertvector(__builtin_convertvector(y + Select(y < Splat(0.0f), Splat(-0.5f), Splat(0.5f)), IV), FV);
  const FV f = y - r;
  const FV p = (((((Splat(1.535336188319500e-4f) * f + Splat(1.339887440266574e-3f)) * f + Splat(9.618437357674640e-3f)) * f +
                  Splat(5.550332471162809e-2f)) * f + Splat(2.402264791363012e-1f)) * f + Splat(6.931472028550421e-1f)) * f +
                Splat(1.0f);
  const IV scaled = reinterpret_cast<IV>(p) + (__builtin_convertvector(r, IV) << 23);
  return Select(tiny, Splat(0.0f), reinterpret_cast<FV>(scaled));
}

// x^e for x in [0, 1] and e > 0 (the Phong lobes' powers): 0 for x = 0.
inline FV PowUnit(FV x, FV e) {
  const IV zero = x <= Splat(0.0f);
  const FV r = Exp2(e * Log2(Select(zero, Splat(1.0f), x)));
  return Select(zero, Splat(0.0f), r);
}

inline FV Load(const float* p) {
  FV v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store(float* p, FV v) { std::memcpy(p, &v, sizeof v); }

}  // namespace lanes
#endif

// The most values one call below takes (a batch of draws, render/cdf_search.h's kCdfBatch).
inline constexpr int kBatchMathMax = 16;
#if defined(VBL_BATCH_VECTORS)
static_assert(kBatchMathMax % lanes::kLanes == 0, "a batch is whole vectors");
#endif

#if defined(VBL_BATCH_VECTORS)
namespace lanes {
// x[0 .. n) copied into a zero-padded batch, so that every group of lanes is whole.
struct Padded {
  float at[kBatchMathMax] = {};
  Padded(const float* x, int n) { std::copy(x, x + std::clamp(n, 0, kBatchMathMax), at); }
};
// The first n of a padded batch's results.
inline void StoreFirst(float* out, FV v, int i, int n) {
  for (int k = 0; k < kLanes && i + k < n; ++k) out[i + k] = v[k];
}
}  // namespace lanes
#endif

// s[i] = sin(x[i]), c[i] = cos(x[i]) for i < n <= kBatchMathMax.
inline void SinCosBatch(const float* x, int n, float* s, float* c) {
#if defined(VBL_BATCH_VECTORS)
  const lanes::Padded in(x, n);
  for (int i = 0; i < n; i += lanes::kLanes) {
    lanes::FV vs, vc;
    lanes::SinCos(lanes::Load(in.at + i), &vs, &vc);
    lanes::StoreFirst(s, vs, i, n);
    lanes::StoreFirst(c, vc, i, n);
  }
#else
  for (int i = 0; i < n; ++i) s[i] = std::sin(x[i]), c[i] = std::cos(x[i]);
#endif
}

// out[i] = atan2(y[i], x[i]) (0 where both are 0) for i < n <= kBatchMathMax.
inline void Atan2Batch(const float* y, const float* x, int n, float* out) {
#if defined(VBL_BATCH_VECTORS)
  const lanes::Padded py(y, n), px(x, n);
  for (int i = 0; i < n; i += lanes::kLanes) {
    const lanes::FV r = lanes::Atan2(lanes::Load(py.at + i), lanes::Load(px.at + i));
    lanes::StoreFirst(out, r, i, n);
  }
#else
  for (int i = 0; i < n; ++i) out[i] = (x[i] == 0.0f && y[i] == 0.0f) ? 0.0f : std::atan2(y[i], x[i]);
#endif
}

// out[i] = acos(x[i]), x in [-1, 1], for i < n <= kBatchMathMax.
inline void AcosBatch(const float* x, int n, float* out) {
#if defined(VBL_BATCH_VECTORS)
  const lanes::Padded in(x, n);
  for (int i = 0; i < n; i += lanes::kLanes) {
    const lanes::FV r = lanes::Acos(lanes::Load(in.at + i));
    lanes::StoreFirst(out, r, i, n);
  }
#else
  for (int i = 0; i < n; ++i) out[i] = std::acos(x[i]);
#endif
}

// out[i] = x[i]^e for x in [0, 1], e > 0, i < n <= kBatchMathMax (0 for x = 0; results below
// 2^-125 are 0). Relative error ~1e-7 (1 + |e log2 x|): tests/render/batch_math_test.cc.
inline void PowUnitBatch(const float* x, float e, int n, float* out) {
#if defined(VBL_BATCH_VECTORS)
  const lanes::Padded in(x, n);
  for (int i = 0; i < n; i += lanes::kLanes) {
    const lanes::FV r = lanes::PowUnit(lanes::Load(in.at + i), lanes::Splat(e));
    lanes::StoreFirst(out, r, i, n);
  }
#else
  for (int i = 0; i < n; ++i) out[i] = x[i] > 0 ? std::pow(x[i], e) : 0.0f;
#endif
}

// LatLongToDirection(u[i], v[i]) for i < n <= kBatchMathMax, a vector of lanes at a time.
inline void LatLongToDirections(const float* u, const float* v, int n, Vec3* out) {
#if defined(VBL_BATCH_VECTORS)
  using namespace lanes;
  const Padded pu(u, n), pv(v, n);
  for (int i = 0; i < n; i += kLanes) {
    FV sp, cp, st, ct;
    SinCos(Splat(kPiF) * (Splat(1.0f) - Splat(2.0f) * Load(pu.at + i)), &sp, &cp);
    SinCos(Splat(kPiF) * Load(pv.at + i), &st, &ct);
    const FV x = sp * st, z = cp * st;
    for (int k = 0; k < kLanes && i + k < n; ++k) out[i + k] = {x[k], ct[k], z[k]};
  }
#else
  for (int i = 0; i < n; ++i) out[i] = LatLongToDirection(u[i], v[i]);
#endif
}

}  // namespace vbl::render
