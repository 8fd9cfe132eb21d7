// The maximum-likelihood merge's tile kernel: per output pixel and sensor, each colour plane
// interpolated bilinearly over its own lattice at the pixel's position in that sensor, then
// inverse-variance weighted across sensors (capture/hdr_merge.h). The scalar kernel here is
// the reference (and does a group's border lanes); the vector kernel (merge_ml_lanes.inc) is
// compiled for three widths below and picked per CPU (core/simd.h).
#include <immintrin.h>

#include <cmath>
#include <vector>

#include "capture/merge_kernels.h"
#include "core/error.h"
#include "core/simd.h"

namespace vbl::capture {
namespace {

struct Estimate {
  float value = 0, variance = 0;
};

// floor() for the lattice positions (> -3): truncation and a compare, where the baseline x86-64
// target has no rounding instruction and std::floor is a call.
inline int Floor(float v) {
  const int i = int(v);
  return i - (v < float(i));
}

// A lattice site moved back into the frame by whole periods (2 px keeps its colour).
inline int Reflect(int i, int n) {
  if (i < 0) i += 2 * ((1 - i) / 2);
  if (i >= n) i -= 2 * ((i - n) / 2 + 1);
  return i;
}

// Bilinear over four sites with weights w[q]: false when a site with weight > 0 is clipped.
inline bool Blend(const HdrMerger::Sensor& s, const int (&x)[4], const int (&y)[4], const float (&w)[4], Estimate* e) {
  float v = 0, var = 0;
  for (int q = 0; q < 4; ++q) {
    const Sample& a = s.At(x[q], y[q]);
    if (a.clipped()) {
      if (w[q] > 0) return false;
      continue;
    }
    v += w[q] * a.value;
    var += w[q] * w[q] * a.variance;
  }
  *e = {v, var};
  return var > 0;
}

// Red or blue: the square lattice of spacing 2 through (ox, oy), at index position (X, Y).
inline bool SquarePlane(const HdrMerger::Sensor& s, float X, float Y, int ox, int oy, Estimate* e) {
  const float u = (X - ox) * 0.5f, v = (Y - oy) * 0.5f;
  const int iu = Floor(u), iv = Floor(v);
  const float tx = u - float(iu), ty = v - float(iv);
  const int x0 = 2 * iu + ox, y0 = 2 * iv + oy;
  const int xa = Reflect(x0, s.width), xb = Reflect(x0 + 2, s.width);
  const int ya = Reflect(y0, s.height), yb = Reflect(y0 + 2, s.height);
  return Blend(s, {xa, xb, xa, xb}, {ya, ya, yb, yb},
               {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty}, e);
}

// Green: the quincunx, bilinear in its own axes a = (X + Y - p) / 2, b = (X - Y + p) / 2 (p the
// green parity), whose integer points are the green sites (X, Y) = (a + b, a - b + p).
inline bool GreenPlane(const HdrMerger::Sensor& s, float X, float Y, int parity, Estimate* e) {
  const float a = (X + Y - parity) * 0.5f, b = (X - Y + parity) * 0.5f;
  const int ia = Floor(a), ib = Floor(b);
  const float ta = a - float(ia), tb = b - float(ib);
  const int i = ia + ib, j = ia - ib + parity;
  const int w = s.width, h = s.height;
  return Blend(s, {Reflect(i, w), Reflect(i + 1, w), Reflect(i + 1, w), Reflect(i + 2, w)},
               {Reflect(j, h), Reflect(j + 1, h), Reflect(j - 1, h), Reflect(j, h)},
               {(1 - ta) * (1 - tb), ta * (1 - tb), (1 - ta) * tb, ta * tb}, e);
}

// One sensor's three planes at one pixel, scalar (the border, the tail of a row).
inline void AddSensor(const CfaLayout& cfa, const HdrMerger::Sensor& s, float X, float Y, float* num, float* den) {
  if (X < -1 || Y < -1 || X > s.width || Y > s.height) return;  // off this sensor
  Estimate e;
  if (SquarePlane(s, X, Y, cfa.red_x, cfa.red_y, &e)) num[0] += e.value / e.variance, den[0] += 1 / e.variance;
  if (GreenPlane(s, X, Y, cfa.green_parity, &e)) num[1] += e.value / e.variance, den[1] += 1 / e.variance;
  if (SquarePlane(s, X, Y, cfa.blue_x, cfa.blue_y, &e)) num[2] += e.value / e.variance, den[2] += 1 / e.variance;
}

// The scalar kernel at output pixel x of a row (maps: the sensors' RowMaps for that row);
// returns the pixel-channels no sensor measured.
inline int ScalarPixel(const CfaLayout& cfa, const MergeTile& tile, const RowMap* maps, int x, float max_estimate,
                       float* row) {
  float num[3] = {0, 0, 0}, den[3] = {0, 0, 0};
  for (int k = 0; k < tile.count; ++k) {
    double sx, sy;
    maps[k].At(x, &sx, &sy);
    AddSensor(cfa, tile.sensors[k], float(sx), float(sy), num, den);
  }
  int clipped = 0;
  float* o = row + 3 * x;
  for (int c = 0; c < 3; ++c) {
    if (den[c] > 0) {
      o[c] = num[c] / den[c];
    } else {
      o[c] = max_estimate;
      ++clipped;
    }
  }
  return clipped;
}

std::int64_t ScalarTile(const CfaLayout& cfa, const MergeTile& tile, float max_estimate, ImageView<float> out) {
  std::int64_t clipped = 0;
  RowMap maps[kMaxSensors];
  for (int y = tile.y0; y < tile.y1; ++y) {
    for (int k = 0; k < tile.count; ++k) maps[k] = RowMap(tile.sensors[k].to_sensor, y);
    for (int x = tile.x0; x < tile.x1; ++x) clipped += ScalarPixel(cfa, tile, maps, x, max_estimate, out.Row(y));
  }
  return clipped;
}

// The vector kernel (merge_ml_lanes.inc) at three widths (core/simd_lanes.inc).
namespace sse2 {
#define VBL_LANES 4
#include "core/simd_lanes.inc"
#include "capture/merge_ml_lanes.inc"
#undef VBL_LANES
}  // namespace sse2

#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
#define VBL_LANES 8
#include "core/simd_lanes.inc"
#include "capture/merge_ml_lanes.inc"
#undef VBL_LANES
}  // namespace avx2
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")
namespace avx512 {
#define VBL_LANES 16
#include "core/simd_lanes.inc"
#include "capture/merge_ml_lanes.inc"
#undef VBL_LANES
}  // namespace avx512
#pragma GCC pop_options

}  // namespace

std::int64_t MergeTileMl(const CfaLayout& cfa, const MergeTile& tile, float max_estimate, ImageView<float> out,
                         int lanes) {
  switch (lanes) {
    case 1: return ScalarTile(cfa, tile, max_estimate, out);
    case 4: return sse2::TileKernel(cfa, tile, max_estimate, out);
    case 8: return avx2::TileKernel(cfa, tile, max_estimate, out);
    case 16: return avx512::TileKernel(cfa, tile, max_estimate, out);
  }
  Fail("merge: {} lanes is not one of 1, 4, 8, 16", lanes);
}

}  // namespace vbl::capture
