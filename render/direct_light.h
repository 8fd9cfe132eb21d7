// Direct lighting from an environment map at one shading point, by multiple importance sampling
// (ALGORITHMS.md §4, Veach & Guibas 1995): N_rho samples from the BSDF and N_L from the map,
// balance heuristic
//   L = sum_i L(w_i) f(w_i) V(w_i) cos(w_i) / (N_rho q_rho(w_i) + N_L q_L(w_i)).
// With N_L = 0 or N_rho = 0 it is plain BSDF or map sampling. Samples whose contribution is 0 (below
// the horizon, a black texel) trace no shadow ray: `visible` is only called for the others.
// Templates over the visibility test and the random source, so the CPU (Embree) and a GPU
// back end share the estimator.
#pragma once

#include <algorithm>
#include <vector>

#include "core/envmap.h"
#include "render/bsdf.h"
#include "render/envmap_sampling.h"

namespace vbl::render {

struct MisCounts {
  int bsdf = 15;  // N_rho (the paper's setting)
  int light = 15; // N_L
};

struct ShadingPoint {
  Vec3 position, normal, wo;
  Material material;
};

// The balance-heuristic weight of a sample drawn by one technique (counts n_a, n_b).
VBL_HD inline float BalanceWeight(int n_a, float pdf_a, int n_b, float pdf_b) {
  const float a = n_a * pdf_a, b = n_b * pdf_b;
  return a + b > 0 ? a / (a + b) : 0.0f;
}

template <class Sampler, class Visible, class Rng>
Vec3 EstimateDirectMis(const ShadingPoint& sp, ImageView<const float> map, const Sampler& sampler,
                       const MisCounts& counts, Visible&& visible, Rng&& rng, int* shadow_rays = nullptr) {
  Vec3 sum{};
  const float nb = float(counts.bsdf), nl = float(counts.light);
  auto contribute = [&](Vec3 wi) {
    const float cos = Dot(sp.normal, wi);
    if (cos <= 0) return;
    const Vec3 f = EvalBsdf(sp.material, sp.normal, sp.wo, wi);
    if (f.x + f.y + f.z <= 0) return;
    // The map is piecewise constant over texels, as the sampler's density is.
    const std::size_t t = EnvTexelIndex(wi, map.width(), map.height());
    const float* px = map.Pixel(int(t % std::size_t(map.width())), int(t / std::size_t(map.width())));
    const Vec3 radiance{px[0], px[1], px[2]};
    if (radiance.x + radiance.y + radiance.z <= 0) return;
    const float denom = nb * BsdfPdf(sp.material, sp.normal, sp.wo, wi) + nl * sampler.Pdf(wi);
    if (!(denom > 0)) return;
    if (shadow_rays) ++*shadow_rays;
    if (!visible(sp.position, wi)) return;
    sum = sum + radiance * f * (cos / denom);
  };
  for (int i = 0; i < counts.bsdf; ++i) contribute(SampleBsdf(sp.material, sp.normal, sp.wo, rng(), rng()));
  for (int i = 0; i < counts.light; ++i) {
    const float u1 = rng(), u2 = rng();
    contribute(sampler.Sample(u1, u2).direction);
  }
  return sum;
}

}  // namespace vbl::render

namespace vbl::render {

// Bidirectional importance sampling = sampling importance resampling (ALGORITHMS.md §5; Burke,
// Ghosh, Heidrich 2005; Talbot et al. 2005). Target g(w) = L_Y(w) f_Y(w) cos(w) (luminance);
// M candidates from the BSDF, weights w_j = g(w_j) / q(w_j), Z = (1/M) sum w_j; N of them
// resampled in proportion to w_j; only those N trace shadow rays;
//   L = Z (1/N) sum_k L(w_k) f V cos / g(w_k)   (colour over luminance).
// Unbiased for any M >= 1. `self_normalised` drops Z (the resampled samples are then weighted
// as if the target were normalised): the biased variant ALGORITHMS.md names, kept for the
// negative test.
struct BisCounts {
  int candidates = 400;  // M (the paper's setting)
  int resampled = 20;    // N
};

template <class Visible, class Rng>
Vec3 EstimateDirectBis(const ShadingPoint& sp, ImageView<const float> map, const BisCounts& counts,
                       Visible&& visible, Rng&& rng, bool self_normalised = false,
                       int* shadow_rays = nullptr) {
  const int m = counts.candidates;
  // Candidates: direction, colour value, target; the running weight sum as a CDF for resampling.
  // (The CPU path; a GPU back end keeps these in per-thread arrays of a fixed M.)
  const std::size_t count = static_cast<std::size_t>(m);
  std::vector<Vec3> wi(count);
  std::vector<double> cdf(count + 1, 0.0);
  std::vector<Vec3> value(count);  // L f cos (colour)
  std::vector<float> target(count);
  auto radiance = [&](Vec3 d) {
    const std::size_t t = EnvTexelIndex(d, map.width(), map.height());
    const float* px = map.Pixel(int(t % std::size_t(map.width())), int(t / std::size_t(map.width())));
    return Vec3{px[0], px[1], px[2]};
  };
  for (int j = 0; j < m; ++j) {
    const Vec3 d = SampleBsdf(sp.material, sp.normal, sp.wo, rng(), rng());
    const float q = BsdfPdf(sp.material, sp.normal, sp.wo, d);
    const float cos = Dot(sp.normal, d);
    Vec3 v{};
    float g = 0;
    if (cos > 0 && q > 0) {
      v = radiance(d) * EvalBsdf(sp.material, sp.normal, sp.wo, d) * cos;
      g = Luminance(v);
    }
    wi[std::size_t(j)] = d;
    value[std::size_t(j)] = v;
    target[std::size_t(j)] = g;
    cdf[std::size_t(j) + 1] = cdf[std::size_t(j)] + (g > 0 ? double(g) / q : 0.0);
  }
  const double sum_w = cdf[std::size_t(m)];
  if (!(sum_w > 0)) return {};
  const double z = sum_w / m;
  Vec3 acc{};
  for (int k = 0; k < counts.resampled; ++k) {
    const double u = rng() * sum_w;
    const auto it = std::upper_bound(cdf.begin() + 1, cdf.end(), u);
    const std::size_t j = std::min(std::size_t(it - cdf.begin()) - 1, std::size_t(m - 1));
    if (!(target[j] > 0)) continue;
    if (shadow_rays) ++*shadow_rays;
    if (!visible(sp.position, wi[j])) continue;
    acc = acc + value[j] / target[j];
  }
  const float scale = (self_normalised ? 1.0f : float(z)) / float(counts.resampled);
  return acc * scale;
}

}  // namespace vbl::render
