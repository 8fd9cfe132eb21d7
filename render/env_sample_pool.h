// Map draws made once a frame and shared by the frame's shading points (cf. the presampled light
// tiles of Wyman and Panteleev 2021, "Rearchitecting spatiotemporal resampling for production").
//
// Why: a point's own map draws cost each a CDF search (three dependent cache lines) and the
// drawn texel's record (a fourth), at random places in ~10 MB of tables; on a soft map that was
// a third of a MIS frame's shading (perf, docs/findings.md). Here the frame draws 2^16 samples
// once, from one scrambled Sobol set, and keeps each with its direction, density and radiance
// in 32 bytes; a point takes an aligned block of them, picked at random: 16 draws are 8
// adjacent cache lines, and no table is read.
// Why it stays unbiased and stratified: an aligned block of 2^k points of a (scrambled) Sobol
// sequence is itself a (0, k, 2)-net — the first N_L points of one are as stratified as a
// point's own set's first N_L — and after the nested scramble every point is uniform, so a
// block's draws are, one by one, draws from the tables' density. Points that pick the same block
// share its draws (their errors are then correlated; each one's expectation and variance are
// what they were): with 2^16 draws there are 4096 blocks of 16 for a frame's ~10^5 points. A new
// scramble each frame keeps frames independent.
// Header-only (a GPU back end keeps the same layout); Build is host code.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <vector>

#include "core/math.h"
#include "render/envmap_sampling.h"
#include "render/random.h"
#include "render/sample_points.h"

namespace vbl::render {

// One shared draw: what a MIS sample of the map needs, in 32 bytes.
struct PooledEnvSample {
  Vec3 direction;
  float pdf = 0;  // solid angle
  Vec3 radiance;  // the drawn texel's
  std::uint32_t texel = 0;  // y * width + x (MIS needs only the above; it pads the record to 32 bytes)
};

// A draw with its texel's radiance from the map's tables' record (EnvSampling), for a pool.
inline PooledEnvSample PooledFrom(const EnvSample& drawn, EnvSampling sampler) {
  const std::size_t texel = std::size_t(drawn.y) * std::size_t(sampler.width()) + std::size_t(drawn.x);
  const EnvTexel& t = sampler.Texel(texel);
  return {drawn.direction, drawn.pdf, {t.r, t.g, t.b}, std::uint32_t(texel)};
}

class EnvSamplePool {
 public:
  static constexpr int kLog2Size = 16;
  static constexpr int kSize = 1 << kLog2Size;
  // The largest block a point may take (N_L up to it); larger counts draw their own.
  static constexpr int kMaxBlock = 256;

  // kSize draws from `sampler`'s tables (its map's radiance with them), points of one Owen-scrambled
  // Sobol set seeded by `seed`; the same for any thread count.
  void Build(EnvSampling sampler, std::uint64_t seed) {
    samples_.resize(std::size_t(kSize));
    Pcg32 seeder(seed, 0x5eed);
    const OwenSobol2D set = OwenSobol2D::FromRng(seeder);
    tbb::parallel_for(tbb::blocked_range<int>(0, kSize / kEnvBatch, 64), [&](const tbb::blocked_range<int>& r) {
      Point2 points[kEnvBatch];
      EnvSample drawn[kEnvBatch];
      for (int b = r.begin(); b < r.end(); ++b) {
        const int first = b * kEnvBatch;
        Pcg32 rng(seed, std::uint64_t(first) + 1);  // the alias table's extra bits, per batch
        set.Points(std::uint32_t(first), kEnvBatch, points);
        sampler.DrawPoints(points, kEnvBatch, drawn, rng);
        for (int k = 0; k < kEnvBatch; ++k) samples_[std::size_t(first + k)] = PooledFrom(drawn[k], sampler);
      }
    });
  }
  bool empty() const { return samples_.empty(); }

  // The block size for n >= 1 draws: the smallest power of two >= n.
  static int BlockFor(int n) { return int(std::bit_ceil(unsigned(std::max(n, 1)))); }
  // Whether a point with n_light map samples on stratified points takes them from a pool (its
  // own set's first n_light points are then a block's).
  static bool Serves(SamplePoints points, int n_light) {
    return points == SamplePoints::kOwenSobol && n_light > 0 && BlockFor(n_light) <= kMaxBlock;
  }
  // A random aligned block of `block` (a power of two <= kMaxBlock) draws, by one uniform of rng.
  template <class Rng>
  const PooledEnvSample* RandomBlock(int block, Rng& rng) const {
    const std::uint32_t blocks = std::uint32_t(kSize / block);
    const std::uint32_t i = std::min(blocks - 1, std::uint32_t(rng() * float(blocks)));
    return samples_.data() + std::size_t(i) * std::size_t(block);
  }
  const PooledEnvSample& operator[](std::size_t i) const { return samples_[i]; }

 private:
  std::vector<PooledEnvSample> samples_;
};

}  // namespace vbl::render
