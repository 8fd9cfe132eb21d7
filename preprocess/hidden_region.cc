#include "preprocess/hidden_region.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/envmap.h"

namespace vbl::preprocess {
namespace {

constexpr double kDeg = kPi / 180.0;

// 2x box downsampling of a lat-long map (odd sizes keep their last row/column).
ImageF Downsample(const ImageF& src) {
  const int w = std::max(1, src.width() / 2), h = std::max(1, src.height() / 2);
  ImageF dst(w, h, 3);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) {
        const int x0 = std::min(2 * x, src.width() - 1), x1 = std::min(2 * x + 1, src.width() - 1);
        const int y0 = std::min(2 * y, src.height() - 1), y1 = std::min(2 * y + 1, src.height() - 1);
        dst(x, y, c) = 0.25f * (src(x0, y0, c) + src(x1, y0, c) + src(x0, y1, c) + src(x1, y1, c));
      }
    }
  });
  return dst;
}

double Smoothstep(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

double DefaultHiddenConeDeg(const ProbeCalibration& cal) {
  return (HiddenConeHalfAngle(cal.ball.distance) + std::sqrt(8.0 / cal.ball.radius)) / kDeg;
}

double AngleFromHiddenAxis(const ProbeCalibration& cal, Vec3 d) {
  const Vec3 axis = cal.probe_to_world * Vec3{0, 0, -1};
  return std::acos(std::clamp(double(Dot(Normalize(d), axis)), -1.0, 1.0));
}

long BlurHiddenRegion(ImageView<float> env, const ProbeCalibration& cal,
                      const HiddenRegionOptions& o) {
  const double cone = (o.cone_deg >= 0 ? o.cone_deg : DefaultHiddenConeDeg(cal)) * kDeg;
  const double blend = (o.blend_deg >= 0 ? o.blend_deg * kDeg : cone);
  const double cam = o.camera_mask_deg * kDeg;
  const Vec3 back = cal.probe_to_world * Vec3{0, 0, -1};
  const Vec3 front = cal.probe_to_world * Vec3{0, 0, 1};
  const int w = env.width(), h = env.height();
  // Level 0 is a copy: blending must read the unblurred map.
  std::vector<ImageF> levels;
  ImageF base(w, h, 3);
  for (int y = 0; y < h; ++y) std::copy(env.Row(y), env.Row(y) + 3 * w, base.data() + std::size_t(y) * 3 * w);
  levels.push_back(std::move(base));
  for (int l = 1; l <= o.max_level && levels.back().height() > 1; ++l) levels.push_back(Downsample(levels.back()));
  const int top = int(levels.size()) - 1;
  auto level_for = [&](double angle, double radius) {
    if (radius <= 0) return 0.0;
    if (angle <= radius) return double(top);
    return top * Smoothstep(1.0 - (angle - radius) / blend);
  };
  std::vector<long> changed(std::size_t(h), 0);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const Vec3 d = LatLongPixelDirection(x, y, w, h);
      const double a_back = std::acos(std::clamp(double(Dot(d, back)), -1.0, 1.0));
      const double a_cam = std::acos(std::clamp(double(Dot(d, front)), -1.0, 1.0));
      const double level = std::max(level_for(a_back, cone), level_for(a_cam, cam));
      if (level <= 1e-3) continue;
      const int l0 = int(std::floor(level)), l1 = std::min(l0 + 1, top);
      const float t = float(level - l0);
      const float u = (x + 0.5f) / w, v = (y + 0.5f) / h;
      float a[3], b[3];
      LatLongBilinear(levels[std::size_t(l0)].view(), u, v, a);
      LatLongBilinear(levels[std::size_t(l1)].view(), u, v, b);
      float* px = env.Pixel(x, y);
      for (int c = 0; c < 3; ++c) px[c] = a[c] + t * (b[c] - a[c]);
      ++changed[std::size_t(y)];
    }
  });
  long total = 0;
  for (long c : changed) total += c;
  return total;
}

}  // namespace vbl::preprocess
