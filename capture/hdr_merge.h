// Multi-sensor HDR merge (ALGORITHMS.md §8, Kronander et al. 2013). Every raw sample is an
// estimate of the scene in reference-sensor electrons with a variance from the noise model
// (capture/sample_model.h); clipped samples have none. Two reconstructions of the reference
// sensor's pixel grid, both in camera-native linear RGB (the colour filters' own primaries):
//
//  - kMl, the maximum-likelihood merge (the fast default): each sensor's colour planes are
//    interpolated at the pixel's position in that sensor (bilinear over the plane's own lattice:
//    a square one of spacing 2 for red and blue, the quincunx for green; one interpolation, so
//    demosaicing and registration blur once), each with its propagated variance; the sensors are
//    combined by inverse variance, f = sum f_k / var_k / sum 1 / var_k. An interpolation that
//    would lean on a clipped sample is left out (it would mix a too-low value in).
//  - kLpa0 / kLpa1, the unified reconstruction: one local polynomial (order 0 or 1) fitted to the
//    registered samples of all sensors within a window around the pixel, weighted by a tent
//    window times 1 / variance. The green window is 1.5 px, red/blue sqrt(2) times wider (their
//    samples are that much sparser); offsets are taken into the reference frame through each
//    sensor's local Jacobian. Order 1 reproduces any linear ramp exactly, so it shows none of the
//    order 0's pull toward the better-weighted side of a gradient. A sensor whose window holds a
//    clipped sample of a channel gives nothing for that channel.
//
// The frame is merged in tiles; a tile skips a sensor that is wholly clipped there, and one
// wholly below its noise floor: where a longer exposure measures every pixel of the tile (no
// clipped sample) and its brightest sample, scaled by the exposures, is under the shorter one's
// read noise (the skipped sensor then held < 1/32 of the weight at ND 8 and 8 e- read noise).
// A pixel-channel clipped in every sensor gets the largest estimate any sensor represents, and
// is counted.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "capture/sample_model.h"
#include "core/calibration_files.h"
#include "core/image.h"

namespace vbl::capture {

enum class MergeMethod { kMl, kLpa0, kLpa1 };
MergeMethod ParseMergeMethod(const std::string& name);  // "ml", "lpa0", "lpa1"
std::string MergeMethodName(MergeMethod method);

struct MergeSettings {
  MergeMethod method = MergeMethod::kMl;
  int tile = 64;              // tile side, px
  bool skip_sensors = true;   // false: every sensor everywhere (for comparisons)
  // ml's kernel: its vector width, 0 the widest this CPU runs (core/simd.h VectorWidths: 16
  // with AVX-512, 8 with AVX2 + FMA, 4 on any x86-64), 1 the scalar kernel alone; the same
  // numbers to float rounding (for tests and comparisons).
  int lanes = 0;
};

struct MergeStats {
  std::int64_t clipped_everywhere = 0;  // pixel-channels no sensor measured
  std::int64_t sensor_tiles = 0;        // (tile, sensor) pairs the sensor covers
  std::int64_t skipped_clipped = 0;     // ... skipped: wholly clipped
  std::int64_t skipped_below_floor = 0;  // ... skipped: wholly below the noise floor
  std::int64_t skipped_sensor_tiles() const { return skipped_clipped + skipped_below_floor; }
};

// The rig's tables, inverse homographies and CFA layout, prepared once per calibration.
class HdrMerger {
 public:
  HdrMerger(const RigCalibration& rig, MergeSettings settings = {});

  // raws[k] is sensor k's frame, all the same size (>= 4x4). `out` is reused when it has the
  // size already (no allocation in a steady stream of frames).
  void Merge(const std::vector<const ImageU32*>& raws, ImageF* out, MergeStats* stats) const;

  const MergeSettings& settings() const { return settings_; }
  int lanes() const { return lanes_; }  // ml's kernel width on this CPU
  // What a pixel-channel no sensor measured is written as: the largest estimate any sensor holds.
  float clipped_value() const { return float(max_estimate_); }

  struct Sensor;  // one sensor as the tile kernels see it (capture/merge_kernels.h)

 private:
  RigCalibration rig_;
  MergeSettings settings_;
  std::vector<SampleModel> models_;
  double max_estimate_ = 0;
  int lanes_ = 1;  // settings_.lanes resolved
};

// One frame, for callers that merge once.
ImageF MergeHdr(const RigCalibration& rig, const std::vector<const ImageU32*>& raws, MergeStats* stats,
                MergeSettings settings = {});

}  // namespace vbl::capture
