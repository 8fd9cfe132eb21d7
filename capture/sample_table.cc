#include "capture/sample_table.h"

#include <cmath>

#include "core/error.h"

namespace vbl::capture {

SampleTable::SampleTable(const SensorCalibration& s, int bits) {
  if (bits < 1 || bits > 24) Fail("rig: bits {} is outside 1..24", bits);
  if (!(s.gain_dn_per_e > 0) || !(s.exposure_ratio > 0)) {
    Fail("rig: sensor {}: gain_dn_per_e {} and exposure_ratio {} must be > 0", s.id, s.gain_dn_per_e,
         s.exposure_ratio);
  }
  const std::uint32_t levels = std::uint32_t(1) << bits;
  top_ = levels;  // one past the ADC's largest value: always clipped
  // Saturation is a mean: a full pixel still reads its read noise, so values just below it are
  // full wells too, and one taken as an estimate is the brightest sensor's, the most trusted:
  // a dark dot in the sun (at 4 sigma, ~100 per 2336x1752 frame with a bright sky). Clipped: at
  // or above saturation less 6 sigma of read noise and half a DN (a false estimate 1 in 1e9;
  // 0.25% of a 20000 e- well at 8 e- read noise).
  const double margin = 0.5 + 6 * s.read_noise_e * s.gain_dn_per_e;
  clip_dn_ = std::uint32_t(std::clamp(std::ceil(s.saturation_dn - margin), 0.0, double(levels)));
  table_.assign(std::size_t(levels) + 1, Sample{});
  const double r2 = s.read_noise_e * s.read_noise_e;
  for (std::uint32_t v = 0; v < clip_dn_; ++v) {
    const double e = (v - s.black_level_dn) / s.gain_dn_per_e;
    const double var = (std::max(e, 0.0) + r2) / (s.exposure_ratio * s.exposure_ratio);
    // A noiseless sensor model (read noise 0) still has the DN's quantisation: 1/12 DN^2.
    const double quant = 1.0 / 12.0 / (s.gain_dn_per_e * s.gain_dn_per_e * s.exposure_ratio * s.exposure_ratio);
    table_[v] = Sample{float(e / s.exposure_ratio), float(std::max(var, quant))};
  }
  max_estimate_ = (s.saturation_dn - s.black_level_dn) / s.gain_dn_per_e / s.exposure_ratio;
}

}  // namespace vbl::capture
