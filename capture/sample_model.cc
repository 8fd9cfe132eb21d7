#include "capture/sample_model.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vbl::capture {
namespace {

using Coefficients = SampleModel::Coefficients;

// One raw value's estimate; the same expression in the scalar and the vector loop.
[[gnu::always_inline]] inline void Estimate(const Coefficients& k, std::uint32_t dn, float* value, float* variance) {
  const bool clipped = dn >= k.clip_dn;
  // clip_dn <= 2^24: the signed conversion (vectorised everywhere) is exact below it.
  const float e = (float(std::int32_t(std::min(dn, k.clip_dn))) - k.black) * k.inv_gain;
  const float var = std::max((std::max(e, 0.0f) + k.read2) * k.inv_ratio2, k.quant);
  *value = clipped ? 0.0f : e * k.inv_ratio;
  *variance = clipped ? -1.0f : var;
}

// Compiled for AVX-512 and AVX2 too (chosen at load time): GCC vectorises the loop, the
// column split included.
[[gnu::target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")]] void ConvertPairsLoop(
    const Coefficients& k, const std::uint32_t* raw, int pairs, float* ev, float* es, float* ov, float* os) {
  for (int c = 0; c < pairs; ++c) {
    Estimate(k, raw[2 * c], ev + c, es + c);
    Estimate(k, raw[2 * c + 1], ov + c, os + c);
  }
}

}  // namespace

SampleModel::SampleModel(const SensorCalibration& s, int bits) {
  if (bits < 1 || bits > 24) Fail("rig: bits {} is outside 1..24", bits);
  if (!(s.gain_dn_per_e > 0) || !(s.exposure_ratio > 0)) {
    Fail("rig: sensor {}: gain_dn_per_e {} and exposure_ratio {} must be > 0", s.id, s.gain_dn_per_e,
         s.exposure_ratio);
  }
  const std::uint32_t levels = std::uint32_t(1) << bits;  // the ADC's largest value + 1: clipped
  // Saturation is a mean: a full pixel still reads its read noise, so values just below it are
  // full wells too, and one taken as an estimate is the brightest sensor's, the most trusted:
  // a dark dot in the sun (at 4 sigma, ~100 per 2336x1752 frame with a bright sky). Clipped: at
  // or above saturation less 6 sigma of read noise and half a DN (a false estimate 1 in 1e9;
  // 0.25% of a 20000 e- well at 8 e- read noise).
  const double margin = 0.5 + 6 * s.read_noise_e * s.gain_dn_per_e;
  clip_dn_ = std::uint32_t(std::clamp(std::ceil(s.saturation_dn - margin), 0.0, double(levels)));
  const double r = s.exposure_ratio;
  // A noiseless sensor model (read noise 0) still has the DN's quantisation: 1/12 DN^2.
  k_ = Coefficients{float(s.black_level_dn),
                    float(1 / s.gain_dn_per_e),
                    float(1 / r),
                    float(s.read_noise_e * s.read_noise_e),
                    float(1 / (r * r)),
                    float(1.0 / 12.0 / (s.gain_dn_per_e * s.gain_dn_per_e * r * r)),
                    clip_dn_};
  max_estimate_ = (s.saturation_dn - s.black_level_dn) / s.gain_dn_per_e / r;
}

Sample SampleModel::operator()(std::uint32_t dn) const {
  Sample s;
  Estimate(k_, dn, &s.value, &s.variance);
  return s;
}

void SampleModel::ConvertPairs(const std::uint32_t* raw, int pairs, float* ev, float* es, float* ov,
                               float* os) const {
  ConvertPairsLoop(k_, raw, pairs, ev, es, ov, os);
}

}  // namespace vbl::capture
