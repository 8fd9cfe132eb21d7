// One sensor's raw values as estimates, looked up instead of computed: a raw value y (DN) is
// an estimate of the scene in reference-sensor electrons and its variance (ALGORITHMS.md §8),
//   f = (y - b) / (g r),  var f = (max(e, 0) + read^2) / r^2,  e = (y - b) / g,
// with g gain, b black level, r exposure x ND ratio to the reference. Values within 6 sigma of
// read noise below saturation and above are clipped: no estimate. A raw frame has at most 2^bits values, so the table is
// small (4096 entries for 12 bits) and the merge's inner loops do one load per sample.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/calibration_files.h"

namespace vbl::capture {

struct Sample {
  float value = 0;     // reference electrons
  float variance = -1;  // < 0: clipped, no estimate
  bool clipped() const { return variance < 0; }
};

class SampleTable {
 public:
  SampleTable(const SensorCalibration& sensor, int bits);

  // Any 32-bit raw value: values past the ADC's range read as clipped.
  const Sample& operator[](std::uint32_t dn) const { return table_[std::min<std::uint32_t>(dn, top_)]; }

  std::uint32_t clip_dn() const { return clip_dn_; }  // this and above: clipped
  double max_estimate() const { return max_estimate_; }  // the largest unclipped estimate

 private:
  std::vector<Sample> table_;
  std::uint32_t top_ = 0, clip_dn_ = 0;
  double max_estimate_ = 0;
};

}  // namespace vbl::capture
