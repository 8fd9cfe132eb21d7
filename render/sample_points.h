// Stratified sample points for the estimators: the first two dimensions of the Sobol sequence
// with Owen scrambling, seeded per shading point. Header-only (CPU and GPU).
//
// Why: N independent uniforms leave the number of samples that land on a small bright light (the
// sun) binomial, and that count's spread is most of a sunlit pixel's variance. The first 2^m
// Sobol points hold one point in every elementary interval of area 2^-m (every 2^a x 2^(m-a)
// grid), so each 1D projection — the row CDF's u1, the column's u2 — is stratified into N equal
// strata and the count of samples on the sun varies by at most one.
// Why it stays unbiased: the nested ("Owen") scramble is a random permutation of each binary
// digit that depends only on the digits above it, which keeps the strata (a point stays in its
// elementary interval's image) and makes every single point uniform on [0, 1)^2. It is done by a
// hash (Burley 2020, "Practical Hash-based Owen Scrambling", after Laine and Karras 2011) on the
// bit-reversed value: bit k of x * c and x ^ (x * c) depends only on bits <= k, so after the
// reversal each digit's permutation depends only on the more significant ones; and adding a
// uniform 32-bit seed first makes each point exactly uniform on the 2^-32 grid. A fresh pair of
// seeds per shading point (and per round) keeps points, pixels and rounds independent, so the
// sample variance of rounds and of repeated estimates stays a valid error estimate.
#pragma once

#include <cstdint>

#include "core/math.h"

namespace vbl::render {

// Templates over the word: a std::uint32_t, or a vector of them (OwenSobol2D::Points), whose
// operators act lane by lane.
template <class U>
VBL_HD inline U ReverseBits32(U x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
  x = ((x >> 8) & 0x00FF00FFu) | ((x & 0x00FF00FFu) << 8);
  return (x >> 16) | (x << 16);
}

// A bijection of 32-bit words in which bit k of the result depends only on bits 0..k of x (and
// on the seed): each step is an addition or x ^ (x * even constant).
template <class U>
VBL_HD inline U LaineKarrasPermutation(U x, std::uint32_t seed) {
  x += seed;
  x ^= x * 0x6c50b47cu;
  x ^= x * 0xb82f1e52u;
  x ^= x * 0xc7afe638u;
  x ^= x * 0x8d22f6e6u;
  return x;
}

// Owen's nested uniform scramble of a 32-bit fixed-point value in [0, 1).
VBL_HD inline std::uint32_t NestedUniformScramble(std::uint32_t x, std::uint32_t seed) {
  return ReverseBits32(LaineKarrasPermutation(ReverseBits32(x), seed));
}

// Sobol's dimensions 0 (the van der Corput sequence) and 1 (primitive polynomial x + 1: the
// direction numbers v_0 = 1/2, v_k = v_{k-1} xor v_{k-1} / 2) with their digits reversed (bit k
// holds the coordinate's digit k + 1): the form the scramble works on, so a point costs two bit
// reversals, not four. Dimension 0 reversed is the index itself. Branch-free: the index's bits
// select direction numbers by masks (a branch per bit mispredicted about half the time).
VBL_HD inline std::uint32_t SobolDimension1Reversed(std::uint32_t i) {
  std::uint32_t x = 0, r = 1u;
  for (; i != 0; i >>= 1, r ^= r << 1) x ^= r & (0u - (i & 1u));
  return x;
}
// The same as 32-bit fixed point.
VBL_HD inline std::uint32_t SobolDimension0(std::uint32_t i) { return ReverseBits32(i); }
VBL_HD inline std::uint32_t SobolDimension1(std::uint32_t i) { return ReverseBits32(SobolDimension1Reversed(i)); }

// A 32-bit fixed-point uniform as a float in [0, 1) on the same 2^-24 grid as Pcg32's.
VBL_HD inline float FixedToUnit(std::uint32_t x) { return float(x >> 8) * (1.0f / 16777216.0f); }

struct Point2 {
  float u1, u2;
  std::uint32_t bits1;  // u1 with all 32 bits (the alias table's slot and coin need more than 24)
};

// How the estimators place their samples.
enum class SamplePoints { kOwenSobol, kIndependent };

inline const char* SamplePointsName(SamplePoints p) { return p == SamplePoints::kOwenSobol ? "owen-sobol" : "random"; }

class OwenSobol2D {
 public:
  VBL_HD OwenSobol2D(std::uint32_t seed1, std::uint32_t seed2) : seed1_(seed1), seed2_(seed2) {}
  // Seeds from an estimator's random source (floats of 24 bits): two draws make each 32-bit seed
  // uniform (the top 24 bits from one, xor-ed with the other's, whose low 8 bits fill the rest).
  template <class Rng>
  VBL_HD static OwenSobol2D FromRng(Rng& rng) {
    const std::uint32_t a = Seed32(rng), b = Seed32(rng);
    return OwenSobol2D(a, b);
  }
  // NestedUniformScramble(SobolDimension<d>(i), seed), the reversal before the hash folded away.
  VBL_HD Point2 operator[](std::uint32_t i) const {
    const std::uint32_t x = ReverseBits32(LaineKarrasPermutation(i, seed1_));
    const std::uint32_t y = ReverseBits32(LaineKarrasPermutation(SobolDimension1Reversed(i), seed2_));
    return {FixedToUnit(x), FixedToUnit(y), x};
  }
  // Points first .. first + count - 1 into out, each the same to the bit as operator[]'s.
  // Eight at a time where the compiler has vectors: a point is ~50 dependent integer operations
  // (two hashes of four multiplies, two bit reversals, a digit loop), and one at a time they were
  // 6% of a MIS frame (perf, bench_render sun sphere, 15 + 15 samples); the estimators take
  // their points a batch at a time anyway.
  VBL_HD void Points(std::uint32_t first, int count, Point2* out) const {
#if defined(__GNUC__) && !defined(__CUDACC__)
    typedef std::uint32_t U8 __attribute__((vector_size(32)));
    typedef std::int32_t I8 __attribute__((vector_size(32)));
    typedef float F8 __attribute__((vector_size(32)));
    auto to_unit = [](U8 x) { return __builtin_convertvector(I8(x >> 8), F8) * (1.0f / 16777216.0f); };
    for (int k0 = 0; k0 < count; k0 += 8) {
      const std::uint32_t base = first + std::uint32_t(k0);
      const U8 i = U8{0, 1, 2, 3, 4, 5, 6, 7} + base;
      // SobolDimension1Reversed in every lane, for as many digits as the largest index has:
      // lane 7's, or, where the indices wrap past 2^32, lane 0's (then 32). Lanes past the
      // last point are computed and dropped.
      U8 d1 = {}, bits = i;
      std::uint32_t r = 1u;
      while ((bits[0] | bits[7]) != 0) {
        d1 ^= r & (U8{} - (bits & 1u));
        bits >>= 1;
        r ^= r << 1;
      }
      const U8 x = ReverseBits32(LaineKarrasPermutation(i, seed1_));
      const U8 y = ReverseBits32(LaineKarrasPermutation(d1, seed2_));
      const F8 fx = to_unit(x), fy = to_unit(y);
      for (int l = 0; l < 8 && k0 + l < count; ++l) out[k0 + l] = {fx[l], fy[l], x[l]};
    }
#else
    for (int k = 0; k < count; ++k) out[k] = (*this)[first + std::uint32_t(k)];
#endif
  }

 private:
  template <class Rng>
  VBL_HD static std::uint32_t Seed32(Rng& rng) {
    const std::uint32_t hi = std::uint32_t(rng() * 16777216.0f), lo = std::uint32_t(rng() * 16777216.0f);
    return (hi << 8) ^ lo;
  }
  std::uint32_t seed1_, seed2_;
};

}  // namespace vbl::render
