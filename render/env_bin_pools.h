// The frame's shared map draws of render/env_sample_pool.h, one pool per normal bin of the
// per-normal tables (render/env_cosine_tables.h): a point takes a random aligned block of its
// bin's pool instead of drawing its own.
//
// Why: a point's own per-normal draws cost a search of its bin's CDF, its block's texel CDF and
// the texel's record, each a cache miss; on the sunlit sphere that made env 16 a frame 85%
// slower than the shared draws of the map's own tables (bench/render). A pool's block is 8
// adjacent lines.
// Why it stays unbiased and stratified: as for EnvSamplePool (an aligned block of a scrambled
// Sobol set is a (0, k, 2)-net, every point of it uniform), with each bin's pool drawn from that
// bin's tables, so a point's draws follow its own bin's density.
// Only the bins a frame's points need are drawn, each when a point first asks for it (a camera
// sees about half the normals; the ground one bin); the draws of bin k depend only on the seed
// and k, so the image is the same whichever thread draws them.
// Host code (std::call_once); a GPU back end would draw the bins its points name in a pass first.
#pragma once

#include <algorithm>
#include <bit>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "render/env_cosine_tables.h"
#include "render/env_sample_pool.h"
#include "render/random.h"
#include "render/sample_points.h"

namespace vbl::render {

class EnvBinPools {
 public:
  // Draws per bin: 2^11 (128 blocks of 16) for one estimate a pixel, up to 2^14 for more camera
  // samples (ForSamplesPerPixel), so that a pixel's samples rarely pick the same block.
  static constexpr int kMinLog2Size = 11, kMaxLog2Size = 14;
  static constexpr int kMaxBlock = 256;
  static int ForSamplesPerPixel(int samples) {
    return std::clamp(kMinLog2Size + int(std::bit_width(unsigned(std::max(samples, 1)) - 1)), kMinLog2Size, kMaxLog2Size);
  }

  EnvBinPools(const EnvCosineTables& tables, EnvSampling sampler, std::uint64_t seed, int log2_size = kMinLog2Size)
      : tables_(tables), sampler_(sampler), seed_(seed),
        size_(1 << std::clamp(log2_size, kMinLog2Size, kMaxLog2Size)), count_(tables.bins().count()),
        once_(std::make_unique<std::once_flag[]>(std::size_t(count_))),
        samples_(std::size_t(count_)) {}

  // Whether a point with n_light draws on stratified points takes them from its bin's pool.
  static bool Serves(SamplePoints points, int n_light) {
    return points == SamplePoints::kOwenSobol && n_light > 0 && EnvSamplePool::BlockFor(n_light) <= kMaxBlock;
  }
  // A random aligned block of `block` (a power of two <= kMaxBlock) draws of bin k, by one
  // uniform of rng; the bin's pool is drawn first if no point has asked for it yet.
  template <class Rng>
  const PooledEnvSample* RandomBlock(int k, int block, Rng& rng) const {
    std::call_once(once_[std::size_t(k)], [&] { Draw(k); });
    const std::uint32_t blocks = std::uint32_t(size_ / block);
    const std::uint32_t i = std::min(blocks - 1, std::uint32_t(rng() * float(blocks)));
    return samples_[std::size_t(k)].data() + std::size_t(i) * std::size_t(block);
  }
 private:
  void Draw(int k) const {
    std::vector<PooledEnvSample>& out = samples_[std::size_t(k)];
    out.resize(std::size_t(size_));
    Pcg32 seeder(seed_, std::uint64_t(k) + 1);
    const OwenSobol2D set = OwenSobol2D::FromRng(seeder);
    Point2 points[kEnvBatch];
    EnvSample drawn[kEnvBatch];
    for (int first = 0; first < size_; first += kEnvBatch) {
      set.Points(std::uint32_t(first), kEnvBatch, points);
      tables_.DrawPoints(k, sampler_, points, kEnvBatch, drawn);
      for (int i = 0; i < kEnvBatch; ++i) out[std::size_t(first + i)] = PooledFrom(drawn[i], sampler_);
    }
  }

  const EnvCosineTables& tables_;
  EnvSampling sampler_;  // the map's tables: each draw's radiance from its texel record
  std::uint64_t seed_;
  int size_, count_;
  std::unique_ptr<std::once_flag[]> once_;
  mutable std::vector<std::vector<PooledEnvSample>> samples_;  // bin k's draws, once drawn
};

}  // namespace vbl::render
