// How near a merge comes to the best combination of its sensors (ALGORITHMS.md §8): on a flat
// field (every pixel the same radiance, so spatial spread is noise alone), the variance of the
// merged estimate over the inverse-variance bound 1 / sum_k 1 / var_k, where var_k is the
// variance of the same method run on sensor k alone — the bound an ideal combination of those
// per-sensor estimates reaches. A ratio near 1 says the weights are right; above 1 the merge
// wastes light. Sensors clipped at this level (no estimate) leave the bound.
#pragma once

#include <array>
#include <vector>

#include "capture/hdr_merge.h"

namespace vbl::capture {

struct MergeEfficiency {
  std::array<double, 3> variance{};      // merged, per channel (reference electrons^2)
  std::array<double, 3> bound{};         // 1 / sum_k 1 / var_k
  std::array<double, 3> ratio{};         // variance / bound
  std::array<double, 3> relative_bias{};  // mean(merged) / truth - 1
  int sensors_used = 0;                  // sensors with an estimate at this level
};

// `flat[k]` is sensor k's raw frame of a flat field whose truth is `truth[c]` per channel in
// reference electrons; statistics over the pixels `border` px inside the frame.
MergeEfficiency MeasureMergeEfficiency(const RigCalibration& rig, MergeSettings settings,
                                       const std::vector<const ImageU32*>& flat, const std::array<double, 3>& truth,
                                       int border = 8);

}  // namespace vbl::capture
