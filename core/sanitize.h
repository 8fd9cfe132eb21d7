// NaN/Inf at the boundaries: every reader and writer replaces them and counts what it replaced,
// so a stage can report "12 values sanitised" instead of passing poison downstream.
// NaN -> 0; +Inf -> +limit; -Inf -> -limit (limit: the largest finite value the target holds).
#pragma once

#include <cstdint>

#include "core/image.h"

namespace vbl {

struct SanitizeCounts {
  std::int64_t nan = 0;
  std::int64_t inf = 0;
  std::int64_t total() const { return nan + inf; }
  SanitizeCounts& operator+=(const SanitizeCounts& o) {
    nan += o.nan;
    inf += o.inf;
    return *this;
  }
};

// Replaces non-finite values of channel c (c < 0: all channels) in place; returns the counts.
SanitizeCounts SanitizeChannel(ImageView<float> img, int c, float limit);
// Counts without changing anything.
SanitizeCounts CountNonFinite(ImageView<const float> img, int c);

// Statistics of a float image in one pass: finite min/max/mean per channel and non-finite counts.
struct ChannelStats {
  double min = 0, max = 0, mean = 0;
  std::int64_t nan = 0, inf = 0;
};
ChannelStats ComputeChannelStats(ImageView<const float> img, int c);

}  // namespace vbl
