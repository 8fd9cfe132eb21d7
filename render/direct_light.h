// Direct lighting from an environment map at one shading point, by multiple importance sampling
// (ALGORITHMS.md §4, Veach & Guibas 1995): N_rho samples from the BSDF and N_L from the map,
// balance heuristic
//   L = sum_i L(w_i) f(w_i) V(w_i) cos(w_i) / (N_rho q_rho(w_i) + N_L q_L(w_i)).
// With N_L = 0 or N_rho = 0 it is plain BSDF or map sampling. Samples whose contribution is 0 (below
// the horizon, a black texel) trace no shadow ray: `visible` is only called for the others.
// Templates over the visibility test and the random source, so the CPU (Embree) and a GPU
// back end share the estimator.
#pragma once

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
    const LatLongUV uv = DirectionToLatLong(wi);
    const int x = std::min(int(uv.u * map.width()), map.width() - 1);
    const int y = std::min(int(uv.v * map.height()), map.height() - 1);
    const float* px = map.Pixel(x, y);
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
