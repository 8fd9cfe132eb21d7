// The maximum-likelihood merge's tile kernel: per output pixel and sensor, each colour plane
// interpolated bilinearly over its own lattice at the pixel's position in that sensor, then
// inverse-variance weighted across sensors (capture/hdr_merge.h).
#include <cmath>

#include "capture/merge_kernels.h"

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

// Four output pixels of one column parity at once (x, x + 2, x + 4, x + 6; GCC vector
// extensions: SSE2 on the baseline target, no intrinsics). Their positions in a sensor step by
// ~2 px, so each one's taps are the next sites of the same colour plane: consecutive in the
// window's planes (HdrMerger::Sensor), four lanes loaded as one vector. Exact: the weights are
// each lane's own; where the four do not fall on consecutive sites (a registration's rotation
// or scale carries the step across a site, ~1% of groups), at the sensor's border, and for a
// row's tail, the scalar functions above do the work, identically.
typedef float F4 __attribute__((vector_size(16)));
typedef int I4 __attribute__((vector_size(16)));

inline I4 Floor4(F4 v) {
  const I4 i = __builtin_convertvector(v, I4);
  return i + (v < __builtin_convertvector(i, F4));  // a true compare is -1
}

inline F4 Load4(const float* p) {
  F4 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}

inline bool Consecutive(I4 i) { return i[1] == i[0] + 1 && i[2] == i[0] + 2 && i[3] == i[0] + 3; }
inline bool Same(I4 i) { return i[1] == i[0] && i[2] == i[0] && i[3] == i[0]; }

// Blend of four taps per lane, tap q's four lanes at value[q] / variance[q] (consecutive);
// adds value / var and 1 / var of the lanes whose taps with weight > 0 are all unclipped.
inline void Blend4(const float* const (&value)[4], const float* const (&variance)[4], const F4 (&w)[4], F4* num,
                   F4* den) {
  F4 v = {0, 0, 0, 0}, var = {0, 0, 0, 0};
  I4 bad = {0, 0, 0, 0};
  for (int q = 0; q < 4; ++q) {
    const F4 a = Load4(value[q]), s = Load4(variance[q]);
    bad |= (s < 0) & (w[q] > 0);
    v += w[q] * a;
    var += w[q] * w[q] * s;
  }
  const I4 ok = ~bad & (var > 0);
  const F4 inv = 1 / var;
  *num += (F4)((I4)(v * inv) & ok);
  *den += (F4)((I4)inv & ok);
}

// False (nothing added) where the lanes' sites are not consecutive.
inline bool SquarePlane4(const HdrMerger::Sensor& s, F4 X, F4 Y, int ox, int oy, F4* num, F4* den) {
  const F4 u = (X - float(ox)) * 0.5f, v = (Y - float(oy)) * 0.5f;
  const I4 iu = Floor4(u), iv = Floor4(v);
  if (!Consecutive(iu) || !Same(iv)) return false;
  const F4 tx = u - __builtin_convertvector(iu, F4), ty = v - __builtin_convertvector(iv, F4);
  const int x = 2 * iu[0] + ox, y = 2 * iv[0] + oy;
  const int p = HdrMerger::Sensor::Plane(x, y);
  const std::ptrdiff_t o = s.Offset(x, y), d = s.plane_stride;
  const float* const value[4] = {s.value[p] + o, s.value[p] + o + 1, s.value[p] + o + d, s.value[p] + o + d + 1};
  const float* const variance[4] = {s.variance[p] + o, s.variance[p] + o + 1, s.variance[p] + o + d,
                                    s.variance[p] + o + d + 1};
  const F4 w[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
  Blend4(value, variance, w, num, den);
  return true;
}

inline bool GreenPlane4(const HdrMerger::Sensor& s, F4 X, F4 Y, int parity, F4* num, F4* den) {
  const F4 a = (X + Y - float(parity)) * 0.5f, b = (X - Y + float(parity)) * 0.5f;
  const I4 ia = Floor4(a), ib = Floor4(b);
  if (!Consecutive(ia) || !Consecutive(ib)) return false;
  const F4 ta = a - __builtin_convertvector(ia, F4), tb = b - __builtin_convertvector(ib, F4);
  // Lane l's sites: (i + 2l, j), (i + 1 + 2l, j + 1), (i + 1 + 2l, j - 1), (i + 2 + 2l, j).
  const int i = ia[0] + ib[0], j = ia[0] - ib[0] + parity;
  const int p0 = HdrMerger::Sensor::Plane(i, j), p1 = HdrMerger::Sensor::Plane(i + 1, j + 1);
  const std::ptrdiff_t o0 = s.Offset(i, j), up = s.Offset(i + 1, j + 1), down = s.Offset(i + 1, j - 1);
  const float* const value[4] = {s.value[p0] + o0, s.value[p1] + up, s.value[p1] + down, s.value[p0] + o0 + 1};
  const float* const variance[4] = {s.variance[p0] + o0, s.variance[p1] + up, s.variance[p1] + down,
                                    s.variance[p0] + o0 + 1};
  const F4 w[4] = {(1 - ta) * (1 - tb), ta * (1 - tb), (1 - ta) * tb, ta * tb};
  Blend4(value, variance, w, num, den);
  return true;
}

// One sensor's three planes at one pixel, scalar (the border, the tail of a row).
inline void AddSensor(const CfaLayout& cfa, const HdrMerger::Sensor& s, float X, float Y, float* num, float* den) {
  if (X < -1 || Y < -1 || X > s.width || Y > s.height) return;  // off this sensor
  Estimate e;
  if (SquarePlane(s, X, Y, cfa.red_x, cfa.red_y, &e)) num[0] += e.value / e.variance, den[0] += 1 / e.variance;
  if (GreenPlane(s, X, Y, cfa.green_parity, &e)) num[1] += e.value / e.variance, den[1] += 1 / e.variance;
  if (SquarePlane(s, X, Y, cfa.blue_x, cfa.blue_y, &e)) num[2] += e.value / e.variance, den[2] += 1 / e.variance;
}

}  // namespace

std::int64_t MergeTileMl(const CfaLayout& cfa, const MergeTile& tile, float max_estimate, ImageView<float> out,
                         bool vectorised) {
  std::int64_t clipped = 0;
  RowMap maps[kMaxSensors];
  for (int y = tile.y0; y < tile.y1; ++y) {
    float* row = out.Row(y);
    for (int k = 0; k < tile.count; ++k) maps[k] = RowMap(tile.sensors[k].to_sensor, y);
    auto finish = [&](int x, const float* num, const float* den) {
      float* o = row + 3 * x;
      for (int c = 0; c < 3; ++c) {
        if (den[c] > 0) {
          o[c] = num[c] / den[c];
        } else {
          o[c] = max_estimate;
          ++clipped;
        }
      }
    };
    int x = tile.x0;
    for (; vectorised && x + 7 < tile.x1; x += 8) {
      for (int parity = 0; parity < 2; ++parity) {  // x, x + 2, ... then x + 1, x + 3, ...
        const int x0 = x + parity;
        F4 num[3] = {}, den[3] = {};
        for (int k = 0; k < tile.count; ++k) {
          const HdrMerger::Sensor& s = tile.sensors[k];
          F4 X, Y;  // index coordinates
          if (maps[k].affine()) {
            double sx, sy;
            maps[k].At(x0, &sx, &sy);
            const F4 step = {0, 2, 4, 6};
            X = float(sx) + float(maps[k].dx()) * step;
            Y = float(sy) + float(maps[k].dy()) * step;
          } else {
            for (int l = 0; l < 4; ++l) {
              double sx, sy;
              maps[k].At(x0 + 2 * l, &sx, &sy);
              X[l] = float(sx), Y[l] = float(sy);
            }
          }
          // Every tap inside the sensor: X, Y within [2, size - 3].
          const I4 inside = (X >= 2.0f) & (X <= float(s.width - 3)) & (Y >= 2.0f) & (Y <= float(s.height - 3));
          bool done[3] = {false, false, false};
          if (inside[0] & inside[1] & inside[2] & inside[3]) {
            done[0] = SquarePlane4(s, X, Y, cfa.red_x, cfa.red_y, &num[0], &den[0]);
            done[1] = GreenPlane4(s, X, Y, cfa.green_parity, &num[1], &den[1]);
            done[2] = SquarePlane4(s, X, Y, cfa.blue_x, cfa.blue_y, &num[2], &den[2]);
          }
          if (done[0] && done[1] && done[2]) continue;
          for (int l = 0; l < 4; ++l) {
            float n[3] = {0, 0, 0}, d[3] = {0, 0, 0};
            AddSensor(cfa, s, X[l], Y[l], n, d);
            for (int c = 0; c < 3; ++c) {
              if (!done[c]) num[c][l] += n[c], den[c][l] += d[c];
            }
          }
        }
        F4 value[3];
        for (int c = 0; c < 3; ++c) {
          const I4 measured = den[c] > 0;
          const F4 q = num[c] / den[c];
          value[c] = (F4)(((I4)q & measured) | ((I4)(F4{1, 1, 1, 1} * max_estimate) & ~measured));
          clipped += 4 + measured[0] + measured[1] + measured[2] + measured[3];  // a measured lane is -1
        }
        for (int l = 0; l < 4; ++l) {
          float* o = row + 3 * (x0 + 2 * l);
          o[0] = value[0][l], o[1] = value[1][l], o[2] = value[2][l];
        }
      }
    }
    for (; x < tile.x1; ++x) {
      float num[3] = {0, 0, 0}, den[3] = {0, 0, 0};
      for (int k = 0; k < tile.count; ++k) {
        double sx, sy;
        maps[k].At(x, &sx, &sy);
        AddSensor(cfa, tile.sensors[k], float(sx), float(sy), num, den);
      }
      finish(x, num, den);
    }
  }
  return clipped;
}

}  // namespace vbl::capture
