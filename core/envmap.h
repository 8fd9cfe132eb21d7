// The lat-long convention of PIPELINE.md, in one place (nothing else re-derives it).
//
// Orientation is OpenEXR's envmap=latlong (ImfEnvmap.h): width = 2 x height, +Y at the top row,
// the image centre looks along +Z, the left edge is longitude +pi and moving right turns toward
// -X (a view from inside the sphere). With u, v in [0, 1) across the image:
//   longitude phi = pi (1 - 2u),  polar angle from +Y theta = pi v,
//   direction = (sin(phi) sin(theta), cos(theta), cos(phi) sin(theta)).
// Pixel (x, y) of a W x H map covers u in [x/W, (x+1)/W), v in [y/H, (y+1)/H); its centre is at
// ((x + 0.5)/W, (y + 0.5)/H). OpenEXR's own LatLongMap puts pixel centres on the edges instead
// (x = 0 is exactly phi = +pi); we keep texel areas exact, which sampling needs.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/image.h"
#include "core/math.h"

namespace vbl {

struct LatLongUV {
  float u = 0, v = 0;
};

// Unit direction -> (u, v). The poles map to u = 0.5; any input length is accepted (not zero).
VBL_HD inline LatLongUV DirectionToLatLong(Vec3 d) {
  const float len = Length(d);
  if (!(len > 0.0f)) return {0.5f, 0.5f};
  const float cos_theta = Clamp(d.y / len, -1.0f, 1.0f);
  const float theta = std::acos(cos_theta);
  const float phi = (d.x == 0.0f && d.z == 0.0f) ? 0.0f : std::atan2(d.x, d.z);
  float u = 0.5f * (1.0f - phi / kPiF);
  if (u >= 1.0f) u -= 1.0f;  // phi = -pi lands on the left edge, not past the right one
  if (u < 0.0f) u += 1.0f;
  return {u, Clamp(theta / kPiF, 0.0f, 1.0f)};
}

// (u, v) -> unit direction.
VBL_HD inline Vec3 LatLongToDirection(float u, float v) {
  const float phi = kPiF * (1.0f - 2.0f * u);
  const float theta = kPiF * v;
  const float sin_theta = std::sin(theta);
  return {std::sin(phi) * sin_theta, std::cos(theta), std::cos(phi) * sin_theta};
}

// The direction through the centre of pixel (x, y) of a width x height map.
VBL_HD inline Vec3 LatLongPixelDirection(int x, int y, int width, int height) {
  return LatLongToDirection((x + 0.5f) / width, (y + 0.5f) / height);
}

// Exact solid angle of any texel in row y of a width x height map:
// (2 pi / W) (cos theta_0 - cos theta_1). Computed in double: near the poles the difference of
// cosines cancels badly in float. The rows of one map sum to 4 pi.
VBL_HD inline double LatLongTexelSolidAngle(int y, int width, int height) {
  const double theta0 = kPi * y / height;
  const double theta1 = kPi * (y + 1) / height;
  return (2.0 * kPi / width) * (std::cos(theta0) - std::cos(theta1));
}

// Bilinear lookup at (u, v) between pixel centres, wrapping around in longitude and clamping at
// the poles. Writes img.channels() values to out.
inline void LatLongBilinear(ImageView<const float> img, float u, float v, float* out) {
  const int w = img.width();
  const int h = img.height();
  const float fx = u * w - 0.5f;
  const float fy = Clamp(v * h - 0.5f, 0.0f, float(h - 1));
  const float x0f = std::floor(fx);
  const float y0f = std::floor(fy);
  const float tx = fx - x0f;
  const float ty = fy - y0f;
  int x0 = int(x0f) % w;
  if (x0 < 0) x0 += w;
  const int x1 = (x0 + 1) % w;
  const int y0 = int(y0f);
  const int y1 = std::min(y0 + 1, h - 1);
  const float* p00 = img.Pixel(x0, y0);
  const float* p10 = img.Pixel(x1, y0);
  const float* p01 = img.Pixel(x0, y1);
  const float* p11 = img.Pixel(x1, y1);
  for (int c = 0; c < img.channels(); ++c) {
    const float top = p00[c] + tx * (p10[c] - p00[c]);
    const float bottom = p01[c] + tx * (p11[c] - p01[c]);
    out[c] = top + ty * (bottom - top);
  }
}

inline void LatLongBilinear(ImageView<const float> img, Vec3 direction, float* out) {
  const LatLongUV uv = DirectionToLatLong(direction);
  LatLongBilinear(img, uv.u, uv.v, out);
}

// Irradiance on an upward-facing plane from the upper hemisphere of a lat-long map (per channel,
// accumulated in double): what an unoccluded ground receives.
inline Vec3 UpperHemisphereIrradiance(ImageView<const float> env) {
  double e[3] = {0, 0, 0};
  const int w = env.width(), h = env.height();
  for (int y = 0; y < h / 2; ++y) {
    const double cos_theta = LatLongPixelDirection(0, y, w, h).y;
    const double weight = LatLongTexelSolidAngle(y, w, h) * cos_theta;
    double row[3] = {0, 0, 0};
    for (int x = 0; x < w; ++x) {
      const float* p = env.Pixel(x, y);
      for (int c = 0; c < 3; ++c) row[c] += p[c];
    }
    for (int c = 0; c < 3; ++c) e[c] += row[c] * weight;
  }
  return {float(e[0]), float(e[1]), float(e[2])};
}

}  // namespace vbl
