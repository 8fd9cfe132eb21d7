// Multi-sensor HDR merge (ALGORITHMS.md §8, Kronander et al. 2013), order 0: every sensor's raw
// value becomes an estimate of the scene in reference-sensor electrons,
//   f = (y - b) / (g r),  var f = (e + read^2) / r^2,  e = (y - b) / g,
// (g gain, b black, r exposure x ND ratio to the reference), samples at or above saturation get
// weight 0; each sensor is demosaiced on its own grid (bilinear over same-colour neighbours,
// inverse-variance weighted, a clipped neighbour contributing nothing), carried into the
// reference geometry through its homography, and the sensors are combined per channel by inverse
// variance: f = sum f_k / var_k / sum 1 / var_k. A pixel clipped in every sensor gets the largest
// estimate any sensor can represent (its saturation) and is counted.
// Output: camera-native linear RGB (the colour filters' own primaries) in reference electrons.
#pragma once

#include <cstdint>
#include <vector>

#include "core/calibration_files.h"
#include "core/image.h"

namespace vbl::capture {

struct MergeStats {
  std::int64_t clipped_everywhere = 0;  // pixel-channels no sensor measured
  std::int64_t skipped_sensor_tiles = 0;
};

// raws[k] is sensor k's frame; all of the rig's sensors, same size.
ImageF MergeHdr(const RigCalibration& rig, const std::vector<const ImageU32*>& raws, MergeStats* stats);

}  // namespace vbl::capture
