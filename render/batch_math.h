// Sine, cosine, arc tangent and arc cosine of a batch of floats, four at a time, and the
// lat-long -> direction conversion built on them (the other way, a direction's texel, is
// EnvTexelIndices in render/envmap_sampling.h).
//
// Why: the estimators draw their samples in batches of up to 16 (render/cdf_search.h), and each
// sample needs a direction from a texel position (two sincos) or a texel from a direction (acos
// and atan2). One libm call per value was ~20% of a MIS frame (perf, vbl-render 640x360 on
// Zen 2); four lanes at a time with the range reductions and minimax polynomials of Cephes'
// single-precision sinf, atanf and asinf (Moshier, public domain) cost a fraction of that. A
// scalar, inline version of such polynomials was measured slower than libm (docs/findings.md):
// the gain is the four lanes, not the polynomials.
//
// Accuracy (tests/render/batch_math_test.cc, against double-precision libm): sin and cos within
// 3e-7 absolute on [-4 pi, 4 pi] (the estimators' angles are in [-pi, 2 pi]), atan2 and acos
// within 4e-7 absolute. A direction's texel then differs from EnvTexelIndex's only within ~1e-5
// of a texel's edge, and only by one texel (tested).
//
// GCC vector extensions (SSE2 on every x86-64, NEON elsewhere); other compilers (nvcc) get the
// scalar loop, so this header stays shareable.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>

#include "core/envmap.h"
#include "core/math.h"

#if defined(__SSE__) && !defined(__CUDACC__)
#include <xmmintrin.h>
#endif

namespace vbl::render {

#if defined(__GNUC__) && !defined(__CUDACC__)
#define VBL_BATCH_VECTORS 1
namespace lanes {

typedef float F4 __attribute__((vector_size(16)));
typedef int I4 __attribute__((vector_size(16)));

inline F4 Splat(float v) { return F4{v, v, v, v}; }
inline F4 Select(I4 mask, F4 a, F4 b) {  // mask lanes are 0 or -1
  return reinterpret_cast<F4>((reinterpret_cast<I4>(a) & mask) | (reinterpret_cast<I4>(b) & ~mask));
}
inline F4 Abs(F4 v) { return reinterpret_cast<F4>(reinterpret_cast<I4>(v) & 0x7fffffff); }
inline F4 FlipSign(F4 v, I4 mask) { return reinterpret_cast<F4>(reinterpret_cast<I4>(v) ^ (mask & int(0x80000000u))); }
inline F4 Sqrt(F4 v) {
#if defined(__SSE__)
  return F4(_mm_sqrt_ps(__m128(v)));
#else
  return F4{std::sqrt(v[0]), std::sqrt(v[1]), std::sqrt(v[2]), std::sqrt(v[3])};
#endif
}

// sin and cos of x (|x| up to ~8192: the reduction's y * DP1 stays exact).
inline void SinCos(F4 x, F4* s, F4* c) {
  const F4 ax = Abs(x);
  // The octant: j even, ax = j pi/4 + z with |z| <= pi/4 (pi/4 in three parts, Cody-Waite).
  I4 j = __builtin_convertvector(ax * Splat(1.27323954473516f), I4);
  j = (j + 1) & ~1;
  const F4 y = __builtin_convertvector(j, F4);
  const F4 z = ((ax - y * Splat(0.78515625f)) - y * Splat(2.4187564849853515625e-4f)) - y * Splat(3.77489497744594108e-8f);
  const F4 zz = z * z;
  const F4 ps = z + z * zz * (Splat(-1.6666654611e-1f) + zz * (Splat(8.3321608736e-3f) + zz * Splat(-1.9515295891e-4f)));
  const F4 pc = Splat(1.0f) - Splat(0.5f) * zz +
                zz * zz * (Splat(4.166664568298827e-2f) + zz * (Splat(-1.388731625493765e-3f) + zz * Splat(2.443315711809948e-5f)));
  // Quadrant q = j / 2: sin(q pi/2 + z) is sin z, cos z, -sin z, -cos z; cos is cos z, -sin z,
  // -cos z, sin z.
  const I4 swap = (j & 2) != 0;
  const I4 sin_negative = ((j & 4) != 0) ^ (reinterpret_cast<I4>(x) < 0);  // x's sign bit: sin(-0) = -0
  const I4 cos_negative = ((j + 2) & 4) != 0;
  *s = FlipSign(Select(swap, pc, ps), sin_negative);
  *c = FlipSign(Select(swap, ps, pc), cos_negative);
}

// atan2(y, x), with atan2(+-0, +-0) = 0 (DirectionToLatLong's convention for the poles).
inline F4 Atan2(F4 y, F4 x) {
  const F4 ax = Abs(x), ay = Abs(y);
  const I4 swap = ay > ax;  // atan(a) = pi/2 - atan(1/a): the ratio stays in [0, 1]
  const F4 num = Select(swap, ax, ay), den = Select(swap, ay, ax);
  // Past tan(pi/8): atan(t) = pi/4 + atan((t - 1) / (t + 1)), the polynomial's range; with
  // t = num / den that is (num - den) / (num + den), so one division either way.
  const I4 big = num > Splat(0.414213562373095f) * den;
  const F4 top = Select(big, num - den, num), bottom = Select(big, num + den, den);
  const F4 tt = Select(bottom > Splat(0.0f), top / bottom, Splat(0.0f));
  const F4 z = tt * tt;
  const F4 p = (((Splat(8.05374449538e-2f) * z - Splat(1.38776856032e-1f)) * z + Splat(1.99777106478e-1f)) * z -
                Splat(3.33329491539e-1f)) * z * tt + tt + Select(big, Splat(0.785398163397448f), Splat(0.0f));
  F4 r = Select(swap, Splat(1.57079632679490f) - p, p);
  r = Select(x < Splat(0.0f), Splat(3.14159265358979f) - r, r);
  return FlipSign(r, reinterpret_cast<I4>(y) < 0);  // y's sign bit: atan2(-0, -1) = -pi, as libm's
}

// acos(x) for x in [-1, 1].
inline F4 Acos(F4 x) {
  const F4 ax = Abs(x);
  // asin(s) by one polynomial for s <= 1/2; past it acos(a) = 2 asin(sqrt((1 - a) / 2)).
  const I4 big = ax > Splat(0.5f);
  const F4 z = Select(big, Splat(0.5f) * (Splat(1.0f) - ax), ax * ax);
  const F4 s = Select(big, Sqrt(z), ax);
  const F4 p = ((((Splat(4.2163199048e-2f) * z + Splat(2.4181311049e-2f)) * z + Splat(4.5470025998e-2f)) * z +
                 Splat(7.4953002686e-2f)) * z + Splat(1.6666752422e-1f)) * z * s + s;
  const F4 r = Select(big, p + p, Splat(1.57079632679490f) - p);
  return Select(x < Splat(0.0f), Splat(3.14159265358979f) - r, r);
}

inline F4 Load(const float* p) {
  F4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store(float* p, F4 v) { std::memcpy(p, &v, sizeof v); }

}  // namespace lanes
#endif

// The most values one call below takes (a batch of draws, render/cdf_search.h's kCdfBatch).
inline constexpr int kBatchMathMax = 16;

#if defined(VBL_BATCH_VECTORS)
namespace lanes {
// x[0 .. n) copied into a zero-padded batch, so that every group of four is whole.
struct Padded {
  float at[kBatchMathMax] = {};
  Padded(const float* x, int n) { std::copy(x, x + n, at); }
};
// The first n of a padded batch's results.
inline void StoreFirst(float* out, F4 v, int i, int n) {
  for (int k = 0; k < 4 && i + k < n; ++k) out[i + k] = v[k];
}
}  // namespace lanes
#endif

// s[i] = sin(x[i]), c[i] = cos(x[i]) for i < n <= kBatchMathMax.
inline void SinCosBatch(const float* x, int n, float* s, float* c) {
#if defined(VBL_BATCH_VECTORS)
  const lanes::Padded in(x, n);
  for (int i = 0; i < n; i += 4) {
    lanes::F4 vs, vc;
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
  for (int i = 0; i < n; i += 4) {
    const lanes::F4 r = lanes::Atan2(lanes::Load(py.at + i), lanes::Load(px.at + i));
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
  for (int i = 0; i < n; i += 4) {
    const lanes::F4 r = lanes::Acos(lanes::Load(in.at + i));
    lanes::StoreFirst(out, r, i, n);
  }
#else
  for (int i = 0; i < n; ++i) out[i] = std::acos(x[i]);
#endif
}

// LatLongToDirection(u[i], v[i]) for i < n <= kBatchMathMax, four at a time.
inline void LatLongToDirections(const float* u, const float* v, int n, Vec3* out) {
#if defined(VBL_BATCH_VECTORS)
  using namespace lanes;
  const Padded pu(u, n), pv(v, n);
  for (int i = 0; i < n; i += 4) {
    F4 sp, cp, st, ct;
    SinCos(Splat(kPiF) * (Splat(1.0f) - Splat(2.0f) * Load(pu.at + i)), &sp, &cp);
    SinCos(Splat(kPiF) * Load(pv.at + i), &st, &ct);
    const F4 x = sp * st, z = cp * st;
    for (int k = 0; k < 4 && i + k < n; ++k) out[i + k] = {x[k], ct[k], z[k]};
  }
#else
  for (int i = 0; i < n; ++i) out[i] = LatLongToDirection(u[i], v[i]);
#endif
}

}  // namespace vbl::render
