#include "preprocess/latlong_remap.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/envmap.h"

namespace vbl::preprocess {
namespace {

// Bilinear RGB lookup at continuous position (x, y) (pixel centres at +0.5), clamped at borders.
inline void Bilinear3(ImageView<const float> img, float x, float y, float* out) {
  const float fx = std::clamp(x - 0.5f, 0.0f, float(img.width() - 1));
  const float fy = std::clamp(y - 0.5f, 0.0f, float(img.height() - 1));
  const int x0 = std::min(int(fx), img.width() - 2 < 0 ? 0 : img.width() - 2);
  const int y0 = std::min(int(fy), img.height() - 2 < 0 ? 0 : img.height() - 2);
  const float tx = fx - x0, ty = fy - y0;
  const float* p00 = img.Pixel(x0, y0);
  const float* p10 = p00 + img.channels();
  const float* p01 = p00 + img.row_stride();
  const float* p11 = p01 + img.channels();
  for (int c = 0; c < 3; ++c) {
    const float top = p00[c] + tx * (p10[c] - p00[c]);
    const float bottom = p01[c] + tx * (p11[c] - p01[c]);
    out[c] = top + ty * (bottom - top);
  }
}

// The same without clamping, for taps known to be inside the image (the common case: the
// ball and its taps lie well inside the frame).
inline void Bilinear3Inside(const float* data, std::ptrdiff_t stride, float x, float y, float* out) {
  const float fx = x - 0.5f, fy = y - 0.5f;
  const int x0 = int(fx), y0 = int(fy);  // fx, fy > 0 here
  const float tx = fx - float(x0), ty = fy - float(y0);
  const float* p00 = data + std::ptrdiff_t(y0) * stride + 3 * x0;
  const float* p01 = p00 + stride;
  const float w00 = (1 - tx) * (1 - ty), w10 = tx * (1 - ty), w01 = (1 - tx) * ty, w11 = tx * ty;
  for (int c = 0; c < 3; ++c) out[c] = w00 * p00[c] + w10 * p00[3 + c] + w01 * p01[c] + w11 * p01[3 + c];
}

}  // namespace

LatLongRemap::LatLongRemap(const ProbeCalibration& cal, int width, int height,
                           int max_taps_per_axis)
    : width_(width), height_(height), inv_reflectance_(float(1.0 / cal.reflectance)) {
  const auto t0 = std::chrono::steady_clock::now();
  const Mat3 world_to_probe = Transpose(cal.probe_to_world);
  MirrorBall ball = cal.ball;
  const double cx = ball.cx, cy = ball.cy;
  // Taps stay this far inside the silhouette: outside it the image shows the background.
  // (a bilinear tap reads pixel centres up to sqrt(2) away, and a pixel reaches sqrt(2)/2 beyond
  // its centre, so a tap nearer than ~2.2 px to the silhouette mixes in background).
  const double inner = std::max(0.0, ball.radius - 2.2);
  auto offset = [&](double u, double v) {
    const Vec3 d = LatLongToDirection(float(u), float(std::clamp(v, 0.0, 1.0)));
    const Point2 p = BallPixel(ball, world_to_probe * d);
    return Point2{p.x - cx, p.y - cy};
  };
  auto clamp_inside = [&](Point2 p) {
    const double r = std::hypot(p.x, p.y);
    if (r > inner && r > 0) {
      p.x *= inner / r;
      p.y *= inner / r;
    }
    return p;
  };
  std::vector<std::vector<Tap>> rows(static_cast<std::size_t>(height));
  std::vector<std::vector<std::uint16_t>> counts(static_cast<std::size_t>(height));
  centre_dx_.resize(std::size_t(width) * height);
  centre_dy_.resize(std::size_t(width) * height);
  tbb::parallel_for(0, height, [&](int y) {
    std::vector<Tap>& row = rows[std::size_t(y)];
    row.reserve(std::size_t(width) * 2);
    for (int x = 0; x < width; ++x) {
      const double u = (x + 0.5) / width, v = (y + 0.5) / height;
      const Point2 c = clamp_inside(offset(u, v));
      centre_dx_[std::size_t(y) * width + x] = float(c.x);
      centre_dy_[std::size_t(y) * width + x] = float(c.y);
      // The texel's footprint in the probe image: the mapping across the texel in u and in v.
      const Point2 ua = offset(u - 0.5 / width, v), ub = offset(u + 0.5 / width, v);
      const Point2 va = offset(u, v - 0.5 / height), vb = offset(u, v + 0.5 / height);
      const double jx[2] = {ub.x - ua.x, ub.y - ua.y};
      const double jy[2] = {vb.x - va.x, vb.y - va.y};
      // A bilinear tap already averages about a pixel: more taps only where the footprint is
      // wider than 1.5 px, one more per further pixel.
      const int nx = std::clamp(int(std::ceil(std::hypot(jx[0], jx[1]) - 0.5)), 1, max_taps_per_axis);
      const int ny = std::clamp(int(std::ceil(std::hypot(jy[0], jy[1]) - 0.5)), 1, max_taps_per_axis);
      const float w = 1.0f / float(nx * ny);
      // Each tap is itself a tent of one pixel's half-width: spread the taps over the footprint
      // less that, so the filter's support matches the texel instead of overhanging it.
      const double lx = std::hypot(jx[0], jx[1]), ly = std::hypot(jy[0], jy[1]);
      const double sx = lx > 1 ? (lx - 1) / lx : 0.0, sy = ly > 1 ? (ly - 1) / ly : 0.0;
      counts[std::size_t(y)].push_back(std::uint16_t(nx * ny));
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) {
          const double a = sx * ((i + 0.5) / nx - 0.5), b = sy * ((j + 0.5) / ny - 0.5);
          const Point2 p = (nx == 1 && ny == 1)
                               ? c
                               : clamp_inside({c.x + a * jx[0] + b * jy[0], c.y + a * jx[1] + b * jy[1]});
          row.push_back({float(p.x), float(p.y), w});
        }
      }
    }
  });
  first_.resize(std::size_t(width) * height + 1);
  std::size_t total = 0;
  for (const auto& r : rows) total += r.size();
  taps_.reserve(total);
  std::size_t texel = 0;
  for (int y = 0; y < height; ++y) {
    const auto& r = rows[std::size_t(y)];
    std::size_t k = 0;
    for (int x = 0; x < width; ++x) {
      first_[texel++] = std::uint32_t(taps_.size());
      const int n = counts[std::size_t(y)][std::size_t(x)];
      for (int i = 0; i < n; ++i) taps_.push_back(r[k++]);
      stats_.max_taps = std::max(stats_.max_taps, n);
    }
  }
  first_[texel] = std::uint32_t(taps_.size());
  stats_.mean_taps = double(taps_.size()) / (double(width) * height);
  for (const Tap& t : taps_) reach_ = std::max(reach_, double(std::hypot(t.dx, t.dy)));
  stats_.build_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LatLongRemap::Apply(ImageView<const float> probe, double cx, double cy,
                         ImageView<float> out) const {
  const float fcx = float(cx), fcy = float(cy);
  // Every tap lies within reach_ of the centre: if that disc (plus the bilinear footprint) is
  // inside the image, no tap needs clamping.
  const bool inside = probe.channels() == 3 && cx - reach_ > 2 && cy - reach_ > 2 &&
                      cx + reach_ < probe.width() - 2 && cy + reach_ < probe.height() - 2;
  const float* data = probe.data();
  const std::ptrdiff_t stride = probe.row_stride();
  tbb::parallel_for(tbb::blocked_range<int>(0, height_, 8), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      float* dst = out.Row(y);
      std::size_t texel = std::size_t(y) * width_;
      for (int x = 0; x < width_; ++x, ++texel) {
        const std::uint32_t t0 = first_[texel], t1 = first_[texel + 1];
        float acc[3] = {0, 0, 0};
        if (inside && t1 == t0 + 1) {  // magnified texel: one bilinear tap, weight 1
          Bilinear3Inside(data, stride, fcx + taps_[t0].dx, fcy + taps_[t0].dy, acc);
        } else {
          for (std::uint32_t t = t0; t < t1; ++t) {
            const Tap& tap = taps_[t];
            float rgb[3];
            if (inside) {
              Bilinear3Inside(data, stride, fcx + tap.dx, fcy + tap.dy, rgb);
            } else {
              Bilinear3(probe, fcx + tap.dx, fcy + tap.dy, rgb);
            }
            acc[0] += tap.weight * rgb[0];
            acc[1] += tap.weight * rgb[1];
            acc[2] += tap.weight * rgb[2];
          }
        }
        dst[3 * x] = acc[0] * inv_reflectance_;
        dst[3 * x + 1] = acc[1] * inv_reflectance_;
        dst[3 * x + 2] = acc[2] * inv_reflectance_;
      }
    }
  });
}

void LatLongRemap::CentreCoordinates(double cx, double cy, std::vector<float>& map_x,
                                     std::vector<float>& map_y) const {
  map_x.resize(centre_dx_.size());
  map_y.resize(centre_dy_.size());
  for (std::size_t i = 0; i < centre_dx_.size(); ++i) {
    map_x[i] = float(cx + centre_dx_[i] - 0.5);
    map_y[i] = float(cy + centre_dy_[i] - 0.5);
  }
}

}  // namespace vbl::preprocess
