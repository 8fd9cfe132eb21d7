#include "preprocess/latlong_error.h"

#include <algorithm>
#include <cmath>

#include "core/envmap.h"
#include "preprocess/hidden_region.h"

namespace vbl::preprocess {
namespace {

bool NearBrightLight(const ImageF& truth, int x, int y) {
  for (int j = std::max(0, y - 2); j <= std::min(truth.height() - 1, y + 2); ++j)
    for (int i = x - 2; i <= x + 2; ++i) {
      const int ii = (i + truth.width()) % truth.width();
      if (truth(ii, j, 1) > 10) return true;
    }
  return false;
}

double CapIntegral(const ImageF& map, Vec3 direction, double radius) {
  double e = 0;
  const double c = std::cos(radius);
  for (int y = 0; y < map.height(); ++y) {
    const double w = LatLongTexelSolidAngle(y, map.width(), map.height());
    for (int x = 0; x < map.width(); ++x) {
      if (Dot(LatLongPixelDirection(x, y, map.width(), map.height()), direction) < c) continue;
      e += w * map(x, y, 1);
    }
  }
  return e;
}

}  // namespace

ImageF DownsampleLatLong(const ImageF& src, int f) {
  if (f == 1) return src;
  ImageF dst(src.width() / f, src.height() / f, src.channels(), 0.0f);
  for (int y = 0; y < dst.height(); ++y)
    for (int x = 0; x < dst.width(); ++x)
      for (int c = 0; c < src.channels(); ++c) {
        double sum = 0, wsum = 0;
        for (int j = 0; j < f; ++j) {
          const double w = LatLongTexelSolidAngle(y * f + j, src.width(), src.height());
          for (int i = 0; i < f; ++i) sum += w * src(x * f + i, y * f + j, c);
          wsum += f * w;
        }
        dst(x, y, c) = float(sum / wsum);
      }
  return dst;
}

LatLongError CompareToTruth(const ImageF& map, const ImageF& truth, const ProbeCalibration& cal,
                            double exclude_rad) {
  const ImageF m = DownsampleLatLong(map, map.width() / truth.width());
  double num = 0, den = 0, wsum = 0;
  for (int y = 0; y < truth.height(); ++y) {
    const double w = LatLongTexelSolidAngle(y, truth.width(), truth.height());
    for (int x = 0; x < truth.width(); ++x) {
      const Vec3 d = LatLongPixelDirection(x, y, truth.width(), truth.height());
      if (std::fabs(d.y) > 0.985f) continue;
      if (AngleFromHiddenAxis(cal, d) < exclude_rad) continue;
      if (NearBrightLight(truth, x, y)) continue;
      for (int c = 0; c < 3; ++c) {
        const double t = truth(x, y, c), e = m(x, y, c) - t;
        num += w * e * e;
        den += w * t * t;
        wsum += w;
      }
    }
  }
  LatLongError err;
  if (wsum > 0) err.rmse = std::sqrt(num / wsum);
  if (den > 0) err.rel_err = std::sqrt(num / den);
  return err;
}

double SourceEnergyRatio(const ImageF& map, const ImageF& truth, Vec3 direction, double radius) {
  const double t = CapIntegral(truth, direction, radius);
  return t > 0 ? CapIntegral(map, direction, radius) / t : 0.0;
}

}  // namespace vbl::preprocess
