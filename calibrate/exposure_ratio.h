// The exposure x ND ratio between a sensor and the reference, from a frame both recorded (the
// ball): in 8 x 8 blocks, every pixel of which the reference exposes well (20 read-noise sigmas above
// black, below 80% of saturation) and none of which the sensor clips, the ratio of the electron
// sums; the median over blocks. `reference` is the brighter sensor.
// Blocks make the few pixels of misregistration matter only at their borders, and the median
// drops blocks that straddle an edge.
#pragma once

#include "core/image.h"
#include "core/mat3.h"

namespace vbl::calibrate {

struct SensorLevels {
  double black = 0, gain = 1, read_noise_e = 0, saturation = 4095;
};

struct RatioEstimate {
  double ratio = 0;
  int blocks = 0;
  double spread = 0;  // robust relative spread of the block ratios
};

// `to_sensor` maps a reference pixel to the same scene point in `sensor` (identity when the
// sensors are not registered yet): each block's window is moved there, by its fractional offset,
// reading the sensor's block sum from a summed-area table — an 8 x 8 window holds every Bayer
// colour in the same proportion wherever it lies, so sums of raw values stay comparable.
RatioEstimate EstimateExposureRatio(const ImageU32& reference, const SensorLevels& ref_levels,
                                    const ImageU32& sensor, const SensorLevels& levels,
                                    const Mat3& to_sensor = Mat3::Identity());

}  // namespace vbl::calibrate
