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
  const SampleModel* model = nullptr;
  Mat3 to_sensor;         // reference pixel -> this sensor's pixel (pixel centres at +0.5)
  double jacobian[2][2];  // d(reference) / d(sensor) at the tile's centre (the LPA's offsets)
  // The part of the sensor a tile reads, already converted to estimates (once per sample
  // instead of once per tap, and a window that stays in cache), from an even corner
  // (window_x, window_y), split by the 2x2 CFA cell into four planes of one colour site each,
  // values and variances apart: the sites of one colour a row of output pixels reads are then
  // consecutive in memory, so four lanes load them as one vector. Sensor pixel (x, y) is plane
  // (y & 1) * 2 + (x & 1), column (x - window_x) >> 1, row (y - window_y) >> 1.
  const float* value[4] = {};
  const float* variance[4] = {};
  int window_x = 0, window_y = 0, plane_stride = 0;
  std::ptrdiff_t plane_size = 0;  // the planes lie in one buffer: value[p] = value[0] + p * plane_size,
                                  // variance[p] = value[0] + (4 + p) * plane_size
  static int Plane(int x, int y) { return (y & 1) * 2 + (x & 1); }
  std::ptrdiff_t Offset(int x, int y) const {
    return std::ptrdiff_t((y - window_y) >> 1) * plane_stride + ((x - window_x) >> 1);
  }
  Sample At(int x, int y) const {
    const int p = Plane(x, y);
    const std::ptrdiff_t o = Offset(x, y);
    return Sample{value[p][o], variance[p][o]};
  }
};

// A sensor's homography along one output row y: the sensor's index coordinates (pixel centres
// at integers) of output pixel x, without the division when the map is affine (a rig's usual
// registration: shift, rotation, scale).
class RowMap {
 public:
  RowMap() = default;
  RowMap(const Mat3& h, int y)
      : h_(h), affine_(h.m[2][0] == 0 && h.m[2][1] == 0 && h.m[2][2] == 1),
        bx_(h.m[0][1] * (y + 0.5) + h.m[0][2]), by_(h.m[1][1] * (y + 0.5) + h.m[1][2]),
        bw_(h.m[2][1] * (y + 0.5) + h.m[2][2]) {}
  void At(int x, double* sx, double* sy) const {
    const double px = x + 0.5;
    const double hx = h_.m[0][0] * px + bx_, hy = h_.m[1][0] * px + by_;
    if (affine_) {
      *sx = hx - 0.5, *sy = hy - 0.5;
      return;
    }
    const double w = h_.m[2][0] * px + bw_;
    const double iw = w != 0 ? 1 / w : 0;
    *sx = hx * iw - 0.5, *sy = hy * iw - 0.5;
  }
  bool affine() const { return affine_; }
  // d(sx)/dx and d(sy)/dx along the row (affine maps: constant).
  double dx() const { return h_.m[0][0]; }
  double dy() const { return h_.m[1][0]; }

 private:
  Mat3 h_;
  bool affine_ = true;
  double bx_ = 0, by_ = 0, bw_ = 1;
};

constexpr int kMaxSensors = 16;

// One tile [x0, x1) x [y0, y1) of the output, with the sensors it uses (at most kMaxSensors).
struct MergeTile {
  int x0, y0, x1, y1;
  const HdrMerger::Sensor* sensors;
  int count;
};

// Both write every pixel of the tile and return the pixel-channels no sensor measured (those
// get `max_estimate`). `lanes`: ml's kernel, one of VectorWidths() (core/simd.h; 1 the scalar kernel).
std::int64_t MergeTileMl(const CfaLayout& cfa, const MergeTile& tile, float max_estimate, ImageView<float> out,
                         int lanes);
std::int64_t MergeTileLpa(const CfaLayout& cfa, const MergeTile& tile, int order, float max_estimate,
                          ImageView<float> out);

}  // namespace vbl::capture
