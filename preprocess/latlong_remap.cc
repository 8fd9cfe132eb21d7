#include "preprocess/latlong_remap.h"

#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#if defined(__SSE__)
#include <xmmintrin.h>
#endif

#include "core/envmap.h"
#include "core/error.h"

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

// Four floats in one SSE register (GCC vector extension: portable, no intrinsics).
typedef float Float4 __attribute__((vector_size(16)));

inline Float4 Load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// The same without clamping, for taps known to be inside the image (the common case: the
// ball and its taps lie well inside the frame), at a fixed-point position (qx, qy) in units of
// 2^-shift px with the half-pixel offset already taken out: the integer part and the fraction
// are a shift and a mask, no float-to-int conversion. RGB of the four neighbours is read as
// four 4-wide loads (the fourth lane is the next pixel's red, weighted but never stored): one
// vector blend instead of twelve scalar ones. The caller guarantees a pixel of margin, so the
// extra lane stays inside the image.
inline Float4 Bilinear3Inside(const float* data, std::ptrdiff_t stride, int qx, int qy, int shift,
                              float unit) {
  const int mask = (1 << shift) - 1;
  const int x0 = qx >> shift, y0 = qy >> shift;  // qx, qy > 0 here
  const float tx = float(qx & mask) * unit, ty = float(qy & mask) * unit;
  const float* p00 = data + std::ptrdiff_t(y0) * stride + 3 * x0;
  const float* p01 = p00 + stride;
  const Float4 top = Load4(p00) + tx * (Load4(p00 + 3) - Load4(p00));
  const Float4 bottom = Load4(p01) + tx * (Load4(p01 + 3) - Load4(p01));
  return top + ty * (bottom - top);
}

// A texel's footprint in the probe image: the parallelogram spanned by the mapping across the
// texel in u and in v. Near the rim it is long and thin, and its sides are nearly parallel: a
// grid along the sides would put many taps on top of each other. The principal axes of the
// Jacobian (its singular vectors, scaled by the singular values) span a rectangle of the same
// area aligned with the footprint's long and short extents, so taps follow the long axis only
// where the short one is under a pixel.
struct Footprint {
  double major[2], minor[2];  // the axes, as vectors in the probe image
  double major_px, minor_px;  // their lengths
};

Footprint PrincipalAxes(const double (&ju)[2], const double (&jv)[2]) {
  // J = [ju jv]; J Jt = [[p, q], [q, r]]; its eigenvectors are the axes, its eigenvalues their
  // squared lengths.
  const double p = ju[0] * ju[0] + jv[0] * jv[0];
  const double q = ju[0] * ju[1] + jv[0] * jv[1];
  const double r = ju[1] * ju[1] + jv[1] * jv[1];
  const double mean = 0.5 * (p + r), spread = std::hypot(0.5 * (p - r), q);
  const double l1 = std::sqrt(mean + spread), l2 = std::sqrt(std::max(0.0, mean - spread));
  const double phi = 0.5 * std::atan2(2 * q, p - r);
  const double c = std::cos(phi), s = std::sin(phi);
  return {{l1 * c, l1 * s}, {-l2 * s, l2 * c}, l1, l2};
}

// Output texels [x0, x1) of one map row, every tap inside the image. A free function of plain
// arguments: in a lambda reading members through `this`, the compiler must reload the tables'
// pointers after every store to the output (a float store may alias them), which cost half the
// time here. `taps` points at texel x0's first tap and moves on with the texels.
struct FixedCentre {
  int qx, qy;   // the ball's centre less half a pixel, in units of 2^-shift px
  int shift;
  float unit;   // 2^-shift
};

inline Float4 Texel(const float* data, std::ptrdiff_t stride, FixedCentre c, int n,
                    const RemapTap*& taps) {
  const RemapTap* t = taps;
  taps += n;
  if (n == 1) {  // magnified texel: one bilinear tap of weight 1 (most texels)
    return Bilinear3Inside(data, stride, c.qx + t->dx, c.qy + t->dy, c.shift, c.unit);
  }
  Float4 acc = Float4{0, 0, 0, 0};
  for (int i = 0; i < n; ++i) acc += Bilinear3Inside(data, stride, c.qx + t[i].dx, c.qy + t[i].dy, c.shift, c.unit);
  return acc * (1.0f / float(n));
}

typedef int Int4 __attribute__((vector_size(16)));

// kSingle: every texel of the span has one tap (most blocks away from the rim and the hidden
// direction), so the counts are not read and no texel branches on its count.
template <bool kSingle>
[[gnu::always_inline]] inline void SpanBody(const float* data, std::ptrdiff_t stride, FixedCentre c,
                                            const std::uint16_t* count, const RemapTap* taps, int x0,
                                            int x1, float scale, float* __restrict dst) {
  auto n = [&](int x) { return kSingle ? 1 : int(count[x]); };
  int x = x0;
#if defined(__SSE__)
  // Four texels are twelve floats, three aligned vectors: written with streaming stores, which
  // skip reading the output's cache lines before overwriting them (the map is 25 MB, far
  // beyond the cache; that read was a quarter of the remap's memory traffic).
  if ((reinterpret_cast<std::uintptr_t>(dst + 3 * x) & 15) == 0) {
    for (; x + 4 <= x1; x += 4) {
      const Float4 a0 = Texel(data, stride, c, n(x), taps) * scale;
      const Float4 a1 = Texel(data, stride, c, n(x + 1), taps) * scale;
      const Float4 a2 = Texel(data, stride, c, n(x + 2), taps) * scale;
      const Float4 a3 = Texel(data, stride, c, n(x + 3), taps) * scale;
      float* d = dst + 3 * x;
      _mm_stream_ps(d, __m128(__builtin_shuffle(a0, a1, Int4{0, 1, 2, 4})));
      _mm_stream_ps(d + 4, __m128(__builtin_shuffle(a1, a2, Int4{1, 2, 4, 5})));
      _mm_stream_ps(d + 8, __m128(__builtin_shuffle(a2, a3, Int4{2, 4, 5, 6})));
    }
  }
#endif
  for (; x < x1; ++x) {
    const Float4 acc = Texel(data, stride, c, n(x), taps);
    dst[3 * x] = acc[0] * scale;
    dst[3 * x + 1] = acc[1] * scale;
    dst[3 * x + 2] = acc[2] * scale;
  }
}

// Compiled for AVX2 + FMA and AVX-512 as well, chosen at load time (the same 4-wide code: the
// VEX encoding and FMA, ~14% here; wider vectors did not pay, docs/findings.md).
[[gnu::target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")]] void ResampleSpanInside(
    const float* data, std::ptrdiff_t stride, FixedCentre c, const std::uint16_t* count,
    const RemapTap* taps, int x0, int x1, bool single, float scale, float* __restrict dst) {
  if (single) {
    SpanBody<true>(data, stride, c, count, taps, x0, x1, scale, dst);
  } else {
    SpanBody<false>(data, stride, c, count, taps, x0, x1, scale, dst);
  }
}

// The same with every tap clamped to the image (a ball near the frame's edge).
void ResampleSpanClamped(ImageView<const float> probe, float cx, float cy, float unit,
                         const std::uint16_t* count, const RemapTap* taps, int x0, int x1,
                         float scale, float* dst) {
  for (int x = x0; x < x1; ++x) {
    float acc[3] = {0, 0, 0};
    const int n = count[x];
    for (int i = 0; i < n; ++i, ++taps) {
      float rgb[3];
      Bilinear3(probe, cx + float(taps->dx) * unit, cy + float(taps->dy) * unit, rgb);
      for (int c = 0; c < 3; ++c) acc[c] += rgb[c];
    }
    const float w = scale / float(std::max(1, n));
    for (int c = 0; c < 3; ++c) dst[3 * x + c] = acc[c] * w;
  }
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
  // Taps are stored in fixed point: the finest unit (at most 1/256 px) whose 16 bits still
  // reach the silhouette.
  shift_ = 8;
  while (shift_ > 0 && (inner + 1) * double(1 << shift_) > 32767) --shift_;
  if ((inner + 1) > 32767) Fail("probe calibration: ball radius {} px is beyond the remap's 32767 px", ball.radius);
  const double unit = std::ldexp(1.0, shift_);
  auto fixed = [&](Point2 p) {
    return RemapTap{std::int16_t(std::lround(p.x * unit)), std::int16_t(std::lround(p.y * unit))};
  };
  std::vector<std::vector<RemapTap>> rows(static_cast<std::size_t>(height));
  std::vector<std::vector<std::uint16_t>> counts(static_cast<std::size_t>(height));
  centre_dx_.resize(std::size_t(width) * height);
  centre_dy_.resize(std::size_t(width) * height);
  tbb::parallel_for(0, height, [&](int y) {
    std::vector<RemapTap>& row = rows[std::size_t(y)];
    row.reserve(std::size_t(width) * 2);
    for (int x = 0; x < width; ++x) {
      const double u = (x + 0.5) / width, v = (y + 0.5) / height;
      const Point2 c = clamp_inside(offset(u, v));
      centre_dx_[std::size_t(y) * width + x] = float(c.x);
      centre_dy_[std::size_t(y) * width + x] = float(c.y);
      // The texel's footprint in the probe image: the mapping across the texel in u and in v.
      const Point2 ua = offset(u - 0.5 / width, v), ub = offset(u + 0.5 / width, v);
      const Point2 va = offset(u, v - 0.5 / height), vb = offset(u, v + 0.5 / height);
      const Footprint f = PrincipalAxes({ub.x - ua.x, ub.y - ua.y}, {vb.x - va.x, vb.y - va.y});
      // A bilinear tap already averages about a pixel: more taps only along an axis longer
      // than 1.5 px, one more per further pixel.
      const double l1 = f.major_px, l2 = f.minor_px;
      const int n1 = std::clamp(int(std::ceil(l1 - 0.5)), 1, max_taps_per_axis);
      const int n2 = std::clamp(int(std::ceil(l2 - 0.5)), 1, max_taps_per_axis);
      // Each tap is itself a tent of one pixel's half-width: spread the taps over the footprint
      // less that, so the filter's support matches the texel instead of overhanging it.
      const double s1 = l1 > 1 ? (l1 - 1) / l1 : 0.0, s2 = l2 > 1 ? (l2 - 1) / l2 : 0.0;
      counts[std::size_t(y)].push_back(std::uint16_t(n1 * n2));
      for (int j = 0; j < n2; ++j) {
        for (int i = 0; i < n1; ++i) {
          const double a = s1 * ((i + 0.5) / n1 - 0.5), b = s2 * ((j + 0.5) / n2 - 0.5);
          const Point2 p =
              (n1 == 1 && n2 == 1)
                  ? c
                  : clamp_inside({c.x + a * f.major[0] + b * f.minor[0], c.y + a * f.major[1] + b * f.minor[1]});
          row.push_back(fixed(p));
        }
      }
    }
  });
  blocks_per_row_ = (width + kBlockW - 1) / kBlockW;
  count_.resize(std::size_t(width) * height);
  block_first_.resize(std::size_t(blocks_per_row_) * height);
  std::size_t total = 0;
  for (const auto& r : rows) total += r.size();
  if (total > std::numeric_limits<std::uint32_t>::max()) {
    Fail("lat-long remap: {} taps for a {}x{} map are beyond the table's 2^32", total, width, height);
  }
  taps_.reserve(total);
  std::size_t texel = 0;
  for (int y = 0; y < height; ++y) {
    const auto& r = rows[std::size_t(y)];
    std::size_t k = taps_.size();  // texel x's first tap
    taps_.insert(taps_.end(), r.begin(), r.end());
    for (int x = 0; x < width; ++x, ++texel) {
      if (x % kBlockW == 0) block_first_[std::size_t(y) * blocks_per_row_ + x / kBlockW] = std::uint32_t(k);
      const int n = counts[std::size_t(y)][std::size_t(x)];
      count_[texel] = std::uint16_t(n);
      k += std::size_t(n);
      stats_.max_taps = std::max(stats_.max_taps, n);
    }
  }
  stats_.mean_taps = double(taps_.size()) / (double(width) * height);
  for (const RemapTap& t : taps_) reach_ = std::max(reach_, std::hypot(double(t.dx), double(t.dy)) / unit);
  stats_.build_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LatLongRemap::Apply(ImageView<const float> probe, double cx, double cy,
                         ImageView<float> out) const {
  // Every tap lies within reach_ of the centre: if that disc (plus the bilinear footprint) is
  // inside the image, no tap needs clamping.
  const bool inside = probe.channels() == 3 && cx - reach_ > 2 && cy - reach_ > 2 &&
                      cx + reach_ < probe.width() - 2 && cy + reach_ < probe.height() - 2;
  // Tiles of the map are compact regions of the probe: walking the map tile by tile keeps the
  // probe pixels a tile reads in cache (a whole row of the map sweeps the ball's full width).
  // A tile is kTileH rows of one kBlockW-wide block: its taps start at block_first_.
  constexpr int kTileH = 16;
  const double unit = std::ldexp(1.0, shift_);
  const FixedCentre centre{int(std::lround((cx - 0.5) * unit)), int(std::lround((cy - 0.5) * unit)), shift_,
                           float(1.0 / unit)};
  tbb::parallel_for(tbb::blocked_range2d<int>(0, height_, kTileH, 0, blocks_per_row_, 1),
                    [&](const tbb::blocked_range2d<int>& tile) {
    for (int y = tile.rows().begin(); y < tile.rows().end(); ++y) {
      const std::size_t row = std::size_t(y) * width_;
      for (int b = tile.cols().begin(); b < tile.cols().end(); ++b) {
        const int x0 = b * kBlockW, x1 = std::min(width_, x0 + kBlockW);
        const std::size_t block = std::size_t(y) * blocks_per_row_ + b;
        const RemapTap* taps = taps_.data() + block_first_[block];
        if (inside) {
          // Every texel has a tap at least: as many taps as texels means one each.
          const std::size_t end = block + 1 < block_first_.size() ? block_first_[block + 1] : taps_.size();
          const bool single = end - block_first_[block] == std::size_t(x1 - x0);
          ResampleSpanInside(probe.data(), probe.row_stride(), centre, count_.data() + row, taps, x0, x1, single,
                             inv_reflectance_, out.Row(y));
        } else {
          ResampleSpanClamped(probe, float(cx), float(cy), centre.unit, count_.data() + row, taps, x0, x1,
                              inv_reflectance_, out.Row(y));
        }
      }
#if defined(__SSE__)
      if (inside) _mm_sfence();  // the streaming stores are visible before the task ends
#endif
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
