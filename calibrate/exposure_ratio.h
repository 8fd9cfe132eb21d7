// The exposure x ND ratio between a sensor and the reference, from a frame both recorded (the
// ball): in 16 x 16 blocks, over the pixels the reference exposes well (20 read-noise sigmas above
// black, below 80% of saturation) and the sensor does not clip (at least half the block), the
// ratio of the electron sums; the median over blocks. `reference` is the brighter sensor.
// Blocks make the few pixels of misregistration matter only at their borders, and the median
// drops blocks that straddle an edge.
#pragma once

#include "core/image.h"

namespace vbl::calibrate {

struct SensorLevels {
  double black = 0, gain = 1, read_noise_e = 0, saturation = 4095;
};

struct RatioEstimate {
  double ratio = 0;
  int blocks = 0;
  double spread = 0;  // robust relative spread of the block ratios
};

RatioEstimate EstimateExposureRatio(const ImageU32& reference, const SensorLevels& ref_levels,
                                    const ImageU32& sensor, const SensorLevels& levels);

}  // namespace vbl::calibrate
