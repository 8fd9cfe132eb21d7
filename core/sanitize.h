// NaN/Inf at the boundaries: every reader and writer replaces them and counts what it replaced,
// so a stage can report "12 values sanitised" instead of passing poison downstream.
//
// The input rule (readers, SanitizeToFiniteRange): a non-finite sample becomes a value the frame
// already holds, so nothing downstream meets a number larger than the input's own: NaN -> 0,
// +Inf -> the channel's largest finite value in that frame (0 if none is positive), -Inf -> its
// smallest (0 if none is negative). Replacing +Inf with the type's largest value (FLT_MAX) made a
// remap's weighted sums overflow and spread 3e38 across a map.
// The output rule (writers, SanitizeChannel with a limit): NaN -> 0, +-Inf -> +-limit (the largest
// finite value of the frame being written, at least 65504).
#pragma once

#include <cstdint>
#include <string>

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
// The input rule above, for channel c (c < 0: each channel by itself); returns the counts.
SanitizeCounts SanitizeToFiniteRange(ImageView<float> img, int c);
// Counts without changing anything (c < 0: all channels).
SanitizeCounts CountNonFinite(ImageView<const float> img, int c);

// Statistics of a float image in one pass: finite min/max/mean per channel and non-finite counts.
struct ChannelStats {
  double min = 0, max = 0, mean = 0;
  std::int64_t nan = 0, inf = 0;
};
ChannelStats ComputeChannelStats(ImageView<const float> img, int c);

// A stage's verdict on one input frame's non-finite samples (counted by the reader): more than
// half of them invalid is an error naming the file and frame (a black map from an all-NaN probe
// must not pass silently); any at all is one warning line with the count and the share.
void CheckInputFrame(const std::string& path, int frame, const SanitizeCounts& replaced, std::int64_t samples);

}  // namespace vbl
