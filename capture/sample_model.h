// One sensor's raw values as estimates (ALGORITHMS.md §8): a raw value y (DN) is an estimate of
// the scene in reference-sensor electrons with a variance,
//   f = (y - b) / (g r),  var f = (max(e, 0) + read^2) / r^2,  e = (y - b) / g,
// with g gain, b black level, r exposure x ND ratio to the reference (and at least the DN's
// quantisation, 1/12 DN^2). Values within 6 sigma of read noise below saturation and above are
// clipped: no estimate. Computed, not looked up: a per-DN table cost a dependent load per
// sample in a scalar loop, where the arithmetic vectorises (16 samples in a few instructions).
#pragma once

#include <cstdint>

#include "core/calibration_files.h"

namespace vbl::capture {

struct Sample {
  float value = 0;     // reference electrons
  float variance = -1;  // < 0: clipped, no estimate
  bool clipped() const { return variance < 0; }
};

class SampleModel {
 public:
  SampleModel(const SensorCalibration& sensor, int bits);

  // Any 32-bit raw value: values past the ADC's range read as clipped.
  Sample operator()(std::uint32_t dn) const;
  // raw[0 .. 2 pairs) split by column parity: even columns' estimates to (even_value,
  // even_variance)[0 .. pairs), odd columns' to the odd ones (the merge's CFA-split windows).
  void ConvertPairs(const std::uint32_t* raw, int pairs, float* even_value, float* even_variance, float* odd_value,
                    float* odd_variance) const;

  std::uint32_t clip_dn() const { return clip_dn_; }  // this and above: clipped
  double max_estimate() const { return max_estimate_; }  // the largest unclipped estimate

  struct Coefficients {  // float, as the vector code computes
    float black, inv_gain, inv_ratio, read2, inv_ratio2, quant;
    std::uint32_t clip_dn;
  };

 private:
  Coefficients k_{};
  std::uint32_t clip_dn_ = 0;
  double max_estimate_ = 0;
};

}  // namespace vbl::capture
