// The exposure x ND ratio between two sensors, from a frame both recorded (the ball; a sum of
// still frames gives the dim sensor the photons it lacks).
//
// Over 8 x 8 blocks every pixel of which the brighter sensor (`reference`) exposes well (10
// read-noise sigmas above black, below 80% of saturation) and none of which the dimmer one clips,
// a weighted straight-line fit of the block sums: sensor = ratio * reference + offset. The
// offset absorbs both black levels' errors, which a ratio of sums (or a median of block ratios)
// takes in full: a few thousandths of a DN were 0.2-0.5% of the dimmest demo sensor's signal.
// Weights come from the noise model at the fit's prediction (shot, read and quantisation
// noise); blocks beyond 5 sigmas of it (misregistration across an edge) are left out and the fit
// repeated until the blocks kept stop changing. Blocks make a few pixels of misregistration
// matter only at their borders.
#pragma once

#include "core/image.h"
#include "core/mat3.h"

#include <vector>

namespace vbl::calibrate {

// One frame's levels, and how many frames the images given are sums of (a still capture).
struct SensorLevels {
  double black = 0, gain = 1, read_noise_e = 0, saturation = 4095;
  int frames = 1;
};

struct RatioEstimate {
  double ratio = 0;
  double std_error = 0;  // of `ratio`, from the fit's covariance
  double offset_e = 0;   // per pixel: what the black levels' errors come to, in electrons
  int blocks = 0;        // used
  int rejected = 0;      // outside 5 sigmas of the noise model
};

// `to_sensor` maps a reference pixel to the same scene point in `sensor` (identity when the
// sensors are not registered yet): each block's window is moved there, by its fractional offset,
// reading the sensor's block sum from a summed-area table — an 8 x 8 window holds every Bayer
// colour in the same proportion wherever it lies, so sums of raw values stay comparable.
// Fails (with the count) when fewer than 3 blocks qualify.
RatioEstimate EstimateExposureRatio(const ImageU32& reference, const SensorLevels& ref_levels,
                                    const ImageU32& sensor, const SensorLevels& levels,
                                    const Mat3& to_sensor = Mat3::Identity());

// One sensor's ratio to the rig's reference from its ratios to several brighter sensors whose own
// ratios are known: each gives ratio_j * rho_j with variance (ratio_j se_j)^2 + rho_j^2 var_j;
// inverse-variance weighted. (The estimates share the sensor's own noise, so the combined
// error is a lower bound; the combination is unbiased all the same.)
struct RatioLink {
  double base_ratio = 1, base_variance = 0;  // the brighter sensor's ratio to the reference
  RatioEstimate estimate;                    // this sensor against the brighter one
};
struct CombinedRatio {
  double ratio = 0, variance = 0;
};
CombinedRatio CombineRatioLinks(const std::vector<RatioLink>& links);

}  // namespace vbl::calibrate
