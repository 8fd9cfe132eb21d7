// PCG32 (O'Neill 2014): a small, fast generator with independent streams, one per pixel and
// frame, so images do not depend on the thread count. Header-only for CPU and GPU.
#pragma once

#include <cstdint>

#include "core/math.h"

namespace vbl::render {

class Pcg32 {
 public:
  VBL_HD Pcg32(std::uint64_t seed, std::uint64_t stream) : state_(0), inc_((stream << 1u) | 1u) {
    Next();
    state_ += seed;
    Next();
  }
  VBL_HD std::uint32_t Next() {
    const std::uint64_t old = state_;
    state_ = old * 6364136223846793005ull + inc_;
    const std::uint32_t xorshifted = std::uint32_t(((old >> 18u) ^ old) >> 27u);
    const std::uint32_t rot = std::uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }
  // Uniform in [0, 1).
  VBL_HD float operator()() { return float(Next() >> 8) * (1.0f / 16777216.0f); }

 private:
  std::uint64_t state_, inc_;
};

}  // namespace vbl::render
