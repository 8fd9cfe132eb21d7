// Mirror ball -> lat-long resampling with tables built once per calibration.
//
// For each output texel the table holds the taps to read from the probe image, as offsets from
// the ball's centre: one bilinear tap where the mapping magnifies, and an n_1 x n_2 grid spread
// over the texel's footprint where it minifies (the rim is compressed radially: the footprint is
// the mapping's Jacobian, measured across the texel, so neither aliasing nor blur dominates).
// The grid follows the footprint's principal axes, so a long thin footprint near the rim gets
// taps along its length only (a grid along the texel's u and v sides, nearly parallel there,
// stacked taps: 1.48 taps per texel instead of 1.26 for the same filter area).
// Taps never leave the ball. Because taps are relative to the centre, a stabilised frame (the
// ball moved by a few pixels) is resampled with the same table at its own centre (rounded to
// the taps' fixed-point unit, 1/64 px for a 512-px ball).
#pragma once

#include <cstdint>
#include <vector>

#include "core/calibration_files.h"
#include "core/image.h"

namespace vbl::preprocess {

struct RemapStats {
  double mean_taps = 0;
  int max_taps = 0;
  double build_ms = 0;
};

// One tap: an offset from the ball's centre in fixed point, 1/2^shift of a pixel (shift is
// chosen per table, 6 for a 512-px ball: 1/64 px, finer than cv::remap's 1/32). A texel's taps
// weigh alike (1/n): no weight is stored. The table is read once per frame, so its size is
// time: 4 bytes a tap and 2 a texel, where float offsets and a 32-bit index took 8 and 4.
struct RemapTap {
  std::int16_t dx, dy;
};

class LatLongRemap {
 public:
  // max_taps_per_axis bounds the filter near the hidden direction (where footprints explode).
  LatLongRemap(const ProbeCalibration& calibration, int width, int height,
               int max_taps_per_axis = 8);

  int width() const { return width_; }
  int height() const { return height_; }
  const RemapStats& stats() const { return stats_; }

  // Resamples the RGB probe image with the ball centred at (cx, cy) into `out` (width x height,
  // 3 channels), dividing by the ball's reflectance.
  void Apply(ImageView<const float> probe, double cx, double cy, ImageView<float> out) const;

  // The exact input position (OpenCV's convention: pixel centres at integers) of each output
  // texel's centre, for the cv::remap peer.
  void CentreCoordinates(double cx, double cy, std::vector<float>& map_x,
                         std::vector<float>& map_y) const;

 private:
  int width_, height_;
  float inv_reflectance_;
  // Texel i has count_[i] taps, stored in texel order. The map is walked in blocks of
  // kBlockW texels of a row; block_first_ holds the index of each block's first tap.
  static constexpr int kBlockW = 64;
  int blocks_per_row_ = 0;
  std::vector<std::uint16_t> count_;
  std::vector<std::uint32_t> block_first_;
  std::vector<RemapTap> taps_;
  int shift_ = 0;  // taps are in units of 2^-shift_ px
  std::vector<float> centre_dx_, centre_dy_;
  double reach_ = 0;  // the farthest tap from the centre
  RemapStats stats_;
};

}  // namespace vbl::preprocess
