// Helpers of the render oracle tests (ALGORITHMS.md §12): a seeded uniform source, maps from
// a radiance function, the exact integral over a piecewise-constant map, mean and its standard
// error over repeats.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include "core/envmap.h"
#include "core/image.h"
#include "render/bsdf.h"
#include "render/direct_light.h"

namespace vbl::render {

struct Uniform {
  std::mt19937 rng;
  std::uniform_real_distribution<float> u{0.0f, 1.0f};
  explicit Uniform(unsigned seed) : rng(seed) {}
  float operator()() { return std::min(u(rng), 0.99999994f); }
};

inline ImageF MapOf(int w, int h, const std::function<Vec3(Vec3)>& radiance) {
  ImageF m(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Vec3 l = radiance(LatLongPixelDirection(x, y, w, h));
      m(x, y, 0) = l.x;
      m(x, y, 1) = l.y;
      m(x, y, 2) = l.z;
    }
  return m;
}

// Exact integral of L f cos over the piecewise-constant map, by quadrature over sub-texels.
inline double Quadrature(const ImageF& map, const ShadingPoint& sp, int sub = 4) {
  double sum = 0;
  for (int y = 0; y < map.height(); ++y)
    for (int j = 0; j < sub; ++j) {
      const double c0 = std::cos(kPi * (y + double(j) / sub) / map.height());
      const double c1 = std::cos(kPi * (y + double(j + 1) / sub) / map.height());
      const double d_omega = (2 * kPi / (map.width() * sub)) * (c0 - c1);
      for (int x = 0; x < map.width(); ++x)
        for (int i = 0; i < sub; ++i) {
          const Vec3 d = LatLongToDirection(float((x + (i + 0.5) / sub) / map.width()),
                                            float((y + (j + 0.5) / sub) / map.height()));
          const double cos = Dot(sp.normal, d);
          if (cos <= 0) continue;
          sum += map(x, y, 1) * EvalBsdf(sp.material, sp.normal, sp.wo, d).y * cos * d_omega;
        }
    }
  return sum;
}

struct Stats {
  double mean = 0, sd_mean = 0;
};

template <class F>
Stats Repeat(int k, F&& estimate) {
  double s = 0, s2 = 0;
  for (int i = 0; i < k; ++i) {
    const double v = estimate(i);
    s += v;
    s2 += v * v;
  }
  Stats st;
  st.mean = s / k;
  st.sd_mean = std::sqrt(std::max(0.0, s2 / k - st.mean * st.mean) / (k - 1));
  return st;
}

// Pearson's chi-squared of observed against expected counts, the cells expected below 5 pooled
// into one; `passes` when it is below the 0.999 quantile of chi^2(dof) (Wilson-Hilferty).
struct ChiSquared {
  double chi2 = 0;
  int dof = -1;
  bool passes() const {
    const double z = 3.09, k = dof;
    return dof > 0 && chi2 < k * std::pow(1 - 2 / (9 * k) + z * std::sqrt(2 / (9 * k)), 3);
  }
};
template <class Expected, class Observed>
ChiSquared PearsonChiSquared(int cells, Expected&& expected, Observed&& observed) {
  ChiSquared c;
  double pooled_e = 0, pooled_o = 0;
  for (int i = 0; i < cells; ++i) {
    const double e = expected(i), o = observed(i);
    if (e < 5) {
      pooled_e += e;
      pooled_o += o;
      continue;
    }
    c.chi2 += (o - e) * (o - e) / e;
    ++c.dof;
  }
  if (pooled_e > 0) {
    c.chi2 += (pooled_o - pooled_e) * (pooled_o - pooled_e) / pooled_e;
    ++c.dof;
  }
  return c;
}

inline const auto kAlwaysVisible = [](Vec3, Vec3) { return true; };

// The oracles hold for either sampling table.
inline constexpr EnvSamplerKind kEnvSamplerKinds[] = {EnvSamplerKind::kCdf, EnvSamplerKind::kAlias};

inline EnvTables TablesOf(const ImageF& map, EnvSamplerKind kind) {
  EnvTables t(kind);
  t.Build(map.view());
  return t;
}

}  // namespace vbl::render
