// The ml merge's vector kernel, written once for every vector width: capture/merge_ml.cc
// includes it in one namespace per width after core/simd_lanes.inc (kLanes, F, I, Load,
// Gather, AllTrue, InterleaveLow/High, StoreInterleaved3), each under its own `#pragma GCC target`, so the same source compiles to
// SSE2, AVX2 + FMA and AVX-512 code and the merge picks the widest the CPU runs. The enclosing
// anonymous namespace has the scalar kernel (ScalarPixel, AddSensor).
//
// kLanes output pixels of one column parity at once (x, x + 2, ...): their positions in a
// sensor step by ~2 px, so each one's taps are usually the next sites of the same colour plane,
// consecutive in the window's planes (HdrMerger::Sensor), and a tap's lanes load as one vector.
// Where they are not (a registration's rotation or scale carries the step across a site or a
// row), the taps are gathered lane by lane, still in vectors; only the lanes whose taps leave
// the sensor (its border) take the scalar kernel. Every lane's weights are its own, so the result
// is the scalar kernel's to float rounding (test HdrMerge.VectorAndScalarPathsAgree).

inline I FloorV(F v) {  // positions are > -3: truncation and a compare (a true compare is -1)
  const I i = __builtin_convertvector(v, I);
  return i + (I)(v < __builtin_convertvector(i, F));
}

inline F ClampV(F v, float lo, float hi) {
  v = v < lo ? F{} + lo : v;
  return v > hi ? F{} + hi : v;
}

// Bilinear blend of four taps per lane (tap q of lane l at window index tap[q][l], relative to
// the sensor's first value plane; variances `variance_at` further on); adds value / var and
// 1 / var of the lanes whose taps with weight > 0 are all unclipped.
inline void BlendV(const float* values, std::ptrdiff_t variance_at, const I (&tap)[4], bool consecutive,
                   const F (&w)[4], F* num, F* den) {
  F v = {}, var = {};
  I bad = {};
  for (int q = 0; q < 4; ++q) {
    F a, s;
    if (consecutive) {
      a = Load(values + tap[q][0]);
      s = Load(values + variance_at + tap[q][0]);
    } else {
      a = Gather(values, tap[q]);
      s = Gather(values + variance_at, tap[q]);
    }
    bad |= (s < 0) & (w[q] > 0);
    v += w[q] * a;
    var += w[q] * w[q] * s;
  }
  const I ok = ~bad & (var > 0);
  const F inv = 1 / var;
  *num += (F)((I)(v * inv) & ok);
  *den += (F)((I)inv & ok);
}

// Red or blue: the square lattice of spacing 2 through (ox, oy), at index positions (X, Y).
inline void SquarePlaneV(const HdrMerger::Sensor& s, F X, F Y, int ox, int oy, I iota, F* num, F* den) {
  const F u = (X - float(ox)) * 0.5f, v = (Y - float(oy)) * 0.5f;
  const I iu = FloorV(u), iv = FloorV(v);
  const F tx = u - __builtin_convertvector(iu, F), ty = v - __builtin_convertvector(iv, F);
  // Site (2 iu + ox, 2 iv + oy) of plane (ox, oy): window row iv - window_y / 2, column iu - window_x / 2.
  const int stride = s.plane_stride;
  const I t = int(HdrMerger::Sensor::Plane(ox, oy) * s.plane_size) + (iv - (s.window_y >> 1)) * stride +
              (iu - (s.window_x >> 1));
  const I tap[4] = {t, t + 1, t + stride, t + stride + 1};
  const F w[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
  BlendV(s.value[0], 4 * s.plane_size, tap, AllTrue(t == t[0] + iota), w, num, den);
}

// Green: the quincunx, bilinear in its own axes (GreenPlane in merge_ml.cc); lane l's taps are
// the sites (i, j), (i + 1, j + 1), (i + 1, j - 1), (i + 2, j), whose planes can differ by lane.
inline void GreenPlaneV(const HdrMerger::Sensor& s, F X, F Y, int parity, I iota, F* num, F* den) {
  const F a = (X + Y - float(parity)) * 0.5f, b = (X - Y + float(parity)) * 0.5f;
  const I ia = FloorV(a), ib = FloorV(b);
  const F ta = a - __builtin_convertvector(ia, F), tb = b - __builtin_convertvector(ib, F);
  const I i = ia + ib, j = ia - ib + parity;
  const int stride = s.plane_stride, plane = int(s.plane_size);
  auto index = [&](I x, I y) {
    return ((y & 1) * 2 + (x & 1)) * plane + ((y - s.window_y) >> 1) * stride + ((x - s.window_x) >> 1);
  };
  const I t0 = index(i, j), t1 = index(i + 1, j + 1);
  // (i + 2, j) is the next column of (i, j)'s plane; (i + 1, j - 1) the row above (i + 1, j + 1).
  const I tap[4] = {t0, t1, t1 - stride, t0 + 1};
  const F w[4] = {(1 - ta) * (1 - tb), ta * (1 - tb), (1 - ta) * tb, ta * tb};
  // Consecutive t0 means one plane and row, i stepping by 2: then t1 is consecutive too.
  BlendV(s.value[0], 4 * s.plane_size, tap, AllTrue(t0 == t0[0] + iota), w, num, den);
}

std::int64_t TileKernel(const CfaLayout& cfa, const MergeTile& tile, float max_estimate, ImageView<float> out) {
  const I iota = Iota();
  const F step = 2 * __builtin_convertvector(iota, F);  // lane l is output pixel x + 2 l
  std::int64_t clipped = 0;
  I measured_lanes = {};  // minus the measured pixel-channels of the vector groups
  std::int64_t group_channels = 0;
  RowMap maps[kMaxSensors];
  for (int y = tile.y0; y < tile.y1; ++y) {
    float* row = out.Row(y);
    for (int k = 0; k < tile.count; ++k) maps[k] = RowMap(tile.sensors[k].to_sensor, y);
    int x = tile.x0;
    for (; x + 2 * kLanes - 1 < tile.x1; x += 2 * kLanes) {
      F value[2][3];  // [parity][channel]: pixel x + 2 l + parity in lane l
      for (int parity = 0; parity < 2; ++parity) {  // x, x + 2, ... then x + 1, x + 3, ...
        const int x0 = x + parity;
        F num[3] = {}, den[3] = {};
        for (int k = 0; k < tile.count; ++k) {
          const HdrMerger::Sensor& s = tile.sensors[k];
          F X, Y;  // index coordinates
          if (maps[k].affine()) {
            double sx, sy;
            maps[k].At(x0, &sx, &sy);
            X = float(sx) + float(maps[k].dx()) * step;
            Y = float(sy) + float(maps[k].dy()) * step;
          } else {
            for (int l = 0; l < kLanes; ++l) {
              double sx, sy;
              maps[k].At(x0 + 2 * l, &sx, &sy);
              X[l] = float(sx), Y[l] = float(sy);
            }
          }
          // Lanes whose taps are all inside the sensor: X, Y within [2, size - 3].
          const I inside = (X >= 2.0f) & (X <= float(s.width - 3)) & (Y >= 2.0f) & (Y <= float(s.height - 3));
          if (AllTrue(inside)) {
            SquarePlaneV(s, X, Y, cfa.red_x, cfa.red_y, iota, &num[0], &den[0]);
            GreenPlaneV(s, X, Y, cfa.green_parity, iota, &num[1], &den[1]);
            SquarePlaneV(s, X, Y, cfa.blue_x, cfa.blue_y, iota, &num[2], &den[2]);
            continue;
          }
          // The sensor's border: the inside lanes in vectors (the others clamped into the
          // sensor, which keeps their taps in the tile's window, and their sums dropped), the
          // others by the scalar kernel.
          if (!AllTrue(~inside)) {
            const F Xi = ClampV(X, 2.0f, float(s.width - 3)), Yi = ClampV(Y, 2.0f, float(s.height - 3));
            F n[3] = {}, d[3] = {};
            SquarePlaneV(s, Xi, Yi, cfa.red_x, cfa.red_y, iota, &n[0], &d[0]);
            GreenPlaneV(s, Xi, Yi, cfa.green_parity, iota, &n[1], &d[1]);
            SquarePlaneV(s, Xi, Yi, cfa.blue_x, cfa.blue_y, iota, &n[2], &d[2]);
            for (int c = 0; c < 3; ++c) num[c] += (F)((I)n[c] & inside), den[c] += (F)((I)d[c] & inside);
          }
          for (int l = 0; l < kLanes; ++l) {
            if (inside[l]) continue;
            float n[3] = {0, 0, 0}, d[3] = {0, 0, 0};
            AddSensor(cfa, s, X[l], Y[l], n, d);
            for (int c = 0; c < 3; ++c) num[c][l] += n[c], den[c][l] += d[c];
          }
        }
        for (int c = 0; c < 3; ++c) {
          const I measured = den[c] > 0;
          const F q = num[c] / den[c];
          value[parity][c] = (F)(((I)q & measured) | ((I)(F{} + max_estimate) & ~measured));
          measured_lanes += measured;
        }
        group_channels += 3 * kLanes;
      }
      // The parities interleaved back into pixel order, then into RGB triples: shuffles and
      // whole-vector stores instead of 6 kLanes lane extractions.
      F low[3], high[3];
      for (int c = 0; c < 3; ++c) {
        low[c] = InterleaveLow(value[0][c], value[1][c]);
        high[c] = InterleaveHigh(value[0][c], value[1][c]);
      }
      StoreInterleaved3(row + 3 * x, low[0], low[1], low[2]);
      StoreInterleaved3(row + 3 * (x + kLanes), high[0], high[1], high[2]);
    }
    for (; x < tile.x1; ++x) clipped += ScalarPixel(cfa, tile, maps, x, max_estimate, row);
  }
  clipped += group_channels;
  for (int l = 0; l < kLanes; ++l) clipped += measured_lanes[l];
  return clipped;
}
