// The unified reconstruction's tile kernel: per output pixel and channel, a weighted least-squares
// polynomial of order 0 or 1 over the registered samples of every sensor in a tent window
// (capture/hdr_merge.h). Sums in double: a window's weights span the sensors' 2^12.
#include <cmath>

#include "capture/merge_kernels.h"

namespace vbl::capture {
namespace {

// Window half-widths, reference px: green's, and red/blue's sqrt(2) wider.
constexpr double kGreenHalfWidth = 1.5;
constexpr double kHalfWidth[3] = {kGreenHalfWidth * 1.41421356237, kGreenHalfWidth, kGreenHalfWidth * 1.41421356237};
constexpr double kWidest = kGreenHalfWidth * 1.41421356237;

// Weighted moments of the samples about the pixel: sum w {1, dx, dy, dx^2, dx dy, dy^2} and
// sum w f {1, dx, dy}.
struct Moments {
  double w = 0, x = 0, y = 0, xx = 0, xy = 0, yy = 0, f = 0, xf = 0, yf = 0;
  void Add(double wt, double dx, double dy, double v) {
    w += wt, x += wt * dx, y += wt * dy;
    xx += wt * dx * dx, xy += wt * dx * dy, yy += wt * dy * dy;
    f += wt * v, xf += wt * dx * v, yf += wt * dy * v;
  }
  void Add(const Moments& o) {
    w += o.w, x += o.x, y += o.y, xx += o.xx, xy += o.xy, yy += o.yy, f += o.f, xf += o.xf, yf += o.yf;
  }
  // The fit's value at the pixel (offset 0). Order 1 in centred form: with means mx, my, mf and
  // covariances C, the plane is mf + g . (d - m), g = C^-1 c_xf; a degenerate spread (samples
  // on a line) falls back to the mean.
  double Value(int order) const {
    const double mf = f / w;
    if (order == 0) return mf;
    const double mx = x / w, my = y / w;
    const double cxx = xx / w - mx * mx, cxy = xy / w - mx * my, cyy = yy / w - my * my;
    const double cxf = xf / w - mx * mf, cyf = yf / w - my * mf;
    const double det = cxx * cyy - cxy * cxy;
    if (!(det > 1e-3)) return mf;  // px^4: spreads under ~0.2 px
    const double gx = (cyy * cxf - cxy * cyf) / det, gy = (cxx * cyf - cxy * cxf) / det;
    return mf - gx * mx - gy * my;
  }
};

inline double Tent(double d, double half) { return std::max(0.0, 1.0 - std::fabs(d) / half); }

}  // namespace

// Compiled for AVX2 + FMA and AVX-512 as well, chosen at load time: the double-precision
// moments gain ~40% from FMA and wider registers (bench: lpa0 1.00 -> 1.42 frames/s).
[[gnu::target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")]] std::int64_t MergeTileLpa(
    const CfaLayout& cfa, const MergeTile& tile, int order, float max_estimate, ImageView<float> out) {
  std::int64_t clipped = 0;
  RowMap maps[kMaxSensors];
  for (int y = tile.y0; y < tile.y1; ++y) {
    float* row = out.Row(y);
    for (int k = 0; k < tile.count; ++k) maps[k] = RowMap(tile.sensors[k].to_sensor, y);
    for (int x = tile.x0; x < tile.x1; ++x) {
      Moments total[3];
      for (int k = 0; k < tile.count; ++k) {
        const HdrMerger::Sensor& s = tile.sensors[k];
        double X, Y;  // index coordinates
        maps[k].At(x, &X, &Y);
        if (X < -1 || Y < -1 || X > s.width || Y > s.height) continue;
        // The sensor pixels that can fall in the widest window: its half-width in reference px,
        // widened by how far the Jacobian departs from a rotation-free unit map (~1e-3 for a
        // rig's registration), plus a margin; the tent gives anything further out weight 0.
        const double stretch = std::fabs(s.jacobian[0][0] - 1) + std::fabs(s.jacobian[0][1]) +
                               std::fabs(s.jacobian[1][0]) + std::fabs(s.jacobian[1][1] - 1);
        const double reach = kWidest * (1 + stretch) + 1e-6;
        const int i0 = std::max(0, int(std::ceil(X - reach))), i1 = std::min(s.width - 1, int(std::floor(X + reach)));
        const int j0 = std::max(0, int(std::ceil(Y - reach))), j1 = std::min(s.height - 1, int(std::floor(Y + reach)));
        Moments mine[3];
        bool has_clipped[3] = {false, false, false};
        for (int j = j0; j <= j1; ++j) {
          for (int i = i0; i <= i1; ++i) {
            const int c = cfa.Channel(i, j);
            const double sx = i - X, sy = j - Y;
            const double dx = s.jacobian[0][0] * sx + s.jacobian[0][1] * sy;
            const double dy = s.jacobian[1][0] * sx + s.jacobian[1][1] * sy;
            const double wt = Tent(dx, kHalfWidth[c]) * Tent(dy, kHalfWidth[c]);
            if (wt <= 0) continue;
            const Sample& a = s.At(i, j);
            if (a.clipped()) {
              has_clipped[c] = true;
              continue;
            }
            mine[c].Add(wt / a.variance, dx, dy, a.value);
          }
        }
        for (int c = 0; c < 3; ++c) {
          if (!has_clipped[c]) total[c].Add(mine[c]);
        }
      }
      float* o = row + 3 * x;
      for (int c = 0; c < 3; ++c) {
        if (total[c].w > 0) {
          o[c] = float(total[c].Value(order));
        } else {
          o[c] = max_estimate;
          ++clipped;
        }
      }
    }
  }
  return clipped;
}

}  // namespace vbl::capture
