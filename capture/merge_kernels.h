// The merge's tile kernels (capture/hdr_merge.h says what they compute). Internal to the merge.
#pragma once

#include <cstdint>

#include "capture/hdr_merge.h"
#include "core/mat3.h"

namespace vbl::capture {

// Where the colours sit in the 2x2 CFA cell.
struct CfaLayout {
  int site[4];         // channel (0 R, 1 G, 2 B) of cell position (y & 1) * 2 + (x & 1)
  int red_x, red_y;    // the red site in the cell
  int blue_x, blue_y;  // the blue site
  int green_parity;    // green where (x + y) % 2 == green_parity
  static CfaLayout Parse(const std::string& cfa);
  int Channel(int x, int y) const { return site[(y & 1) * 2 + (x & 1)]; }
};

struct HdrMerger::Sensor {
  const std::uint32_t* raw = nullptr;
  int width = 0, height = 0;
  const SampleTable* table = nullptr;
  Mat3 to_sensor;         // reference pixel -> this sensor's pixel (pixel centres at +0.5)
  double jacobian[2][2];  // d(reference) / d(sensor) at the tile's centre (the LPA's offsets)
};

// One tile [x0, x1) x [y0, y1) of the output, with the sensors it uses.
struct MergeTile {
  int x0, y0, x1, y1;
  const HdrMerger::Sensor* sensors;
  int count;
};

// Both write every pixel of the tile and return the pixel-channels no sensor measured (those
// get `max_estimate`).
std::int64_t MergeTileMl(const CfaLayout& cfa, const MergeTile& tile, float max_estimate, ImageView<float> out);
std::int64_t MergeTileLpa(const CfaLayout& cfa, const MergeTile& tile, int order, float max_estimate,
                          ImageView<float> out);

}  // namespace vbl::capture
