// Direct lighting from an environment map at one shading point, by multiple importance sampling
// (ALGORITHMS.md §4, Veach & Guibas 1995): N_rho samples from the BSDF and N_L from the map,
// balance heuristic
//   L = sum_i L(w_i) f(w_i) V(w_i) cos(w_i) / (N_rho q_rho(w_i) + N_L q_L(w_i)).
// With N_L = 0 or N_rho = 0 it is plain BSDF or map sampling. Samples whose contribution is 0 (below
// the horizon, a black texel) trace no shadow ray: `visible` is only called for the others.
// Templates over the map's tables (EnvCdfSampler, EnvAliasSampler or the EnvSampling handle),
// the visibility test and the random source, so the CPU (Embree) and a GPU back end share the
// estimator.
#pragma once

#include <algorithm>
#include <vector>

#include "core/envmap.h"
#include "render/bsdf.h"
#include "render/env_bin_pools.h"
#include "render/env_cosine_tables.h"
#include "render/env_sample_pool.h"
#include "render/envmap_sampling.h"
#include "render/sample_points.h"

namespace vbl::render {

struct MisCounts {
  int bsdf = 15;  // N_rho (the paper's setting)
  int light = 15; // N_L
  // Each technique's N points: a scrambled Sobol set (stratified, render/sample_points.h) or
  // independent uniforms.
  SamplePoints points = SamplePoints::kOwenSobol;
  // The frame's shared map draws (render/env_sample_pool.h): with stratified points and N_L up to
  // EnvSamplePool::kMaxBlock each point takes a random block of them; null: each point draws
  // its own from the tables.
  const EnvSamplePool* pool = nullptr;
  // The map's draws for the point's normal (render/env_cosine_tables.h: radiance x a bound of
  // the cosine), in place of the tables' own and of the pool, for the materials they pay for
  // (DrawsPerNormal); null: the tables' (or the pool's).
  const EnvCosineTables* cosine = nullptr;
  // With `cosine`: the frame's shared draws of each normal bin (render/env_bin_pools.h), taken
  // like the pool's; null: each point draws its own from its bin's tables.
  const EnvBinPools* bin_pools = nullptr;
};

struct ShadingPoint {
  Vec3 position, normal, wo;
  Material material;
};

// Whether a material's map samples come from the per-normal tables where there are some. For a
// Lambert surface the cosine is the integrand's whole shape besides the light, and the bound
// spares the draws below the horizon: MIS 15 + 15's object relMSE fell 1.8-2.2x at the same
// budget for 3-16% more time (the whole frame's at equal time: +5% on the sun sphere to -20% on
// the bunny and the moving lights; the ground gains little). A Phong or GGX lobe is narrower
// than any bin: its map samples gained little and cost the extra rays, 7-10% more relMSE at
// equal time (bench/render, docs/findings.md).
VBL_HD inline bool DrawsPerNormal(const Material& m) { return m.kind == MaterialKind::kLambert; }

// Shadow rays of many shading points (a tile's pixels), traced kEnvBatch at a time: a full packet
// with an origin per ray (`visible.BatchFrom(origins, dirs, n, out)`, else one at a time). Each
// ray carries a value added to its own *target when nothing blocks it, each target's values in
// the order they were queued (so a target's sum is, to the bit, what tracing it alone gives).
// A shading point's 15 + 15 samples left ~12 rays over after its one full packet, traced one by
// one; pooled with the next points' they fill packets too. Targets must live until Flush.
// A ray that nothing can block (`visible.MayBlock(origin, direction)` false, where the test
// has it: most of a shadow catcher's) is not traced and Add returns false; its value waits in
// the queue all the same, so that every target's values are still added in their order.
template <class Visible>
class PooledShadowRays {
 public:
  VBL_HD explicit PooledShadowRays(Visible& visible) : visible_(visible) {}
  VBL_HD ~PooledShadowRays() { Flush(); }
  VBL_HD bool Add(Vec3 origin, Vec3 direction, Vec3 value, Vec3* target) {
    bool trace = true;
    if constexpr (requires { visible_.MayBlock(origin, direction); }) trace = visible_.MayBlock(origin, direction);
    values_[n_] = value;
    targets_[n_] = target;
    ray_of_[n_] = trace ? m_ : -1;
    if (trace) {
      origins_[m_] = origin;
      dirs_[m_] = direction;
      ++m_;
    }
    if (++n_ == kQueued || m_ == kEnvBatch) Flush();
    return trace;
  }
  VBL_HD void Flush() {
    if (n_ == 0) return;
    bool unblocked[kEnvBatch];
    if constexpr (requires { visible_.BatchFrom(origins_, dirs_, m_, unblocked); }) {
      if (m_ > 0) visible_.BatchFrom(origins_, dirs_, m_, unblocked);
    } else {
      for (int k = 0; k < m_; ++k) unblocked[k] = visible_(origins_[k], dirs_[k]);
    }
    for (int k = 0; k < n_; ++k)
      if (ray_of_[k] < 0 || unblocked[ray_of_[k]]) *targets_[k] = *targets_[k] + values_[k];
    n_ = m_ = 0;
  }

 private:
  // Values queued: enough that the rays of the points whose rays mostly go untraced (a shadow
  // catcher's) still fill a packet before the queue is full.
  static constexpr int kQueued = 16 * kEnvBatch;
  Visible& visible_;
  Vec3 origins_[kEnvBatch], dirs_[kEnvBatch];  // the rays to trace
  Vec3 values_[kQueued];
  Vec3* targets_[kQueued];
  int ray_of_[kQueued];  // the value's ray in origins_ / dirs_, or -1: nothing can block it
  int n_ = 0, m_ = 0;    // values queued, rays to trace
};

// Shadow rays from one point, traced like the pool's: each carries the value that is added to
// *sum when nothing blocks it, in the order they were queued.
template <class Visible>
class ShadowRayQueue {
 public:
  VBL_HD ShadowRayQueue(Visible& visible, Vec3 origin, Vec3* sum, int* traced)
      : pool_(visible), origin_(origin), sum_(sum), traced_(traced) {}
  VBL_HD void Add(Vec3 direction, Vec3 value) {
    if (pool_.Add(origin_, direction, value, sum_) && traced_) ++*traced_;
  }
  VBL_HD void Flush() { pool_.Flush(); }

 private:
  PooledShadowRays<Visible> pool_;  // flushed when the queue goes
  Vec3 origin_;
  Vec3* sum_;
  int* traced_;
};

// The balance-heuristic weight of a sample drawn by one technique (counts n_a, n_b).
VBL_HD inline float BalanceWeight(int n_a, float pdf_a, int n_b, float pdf_b) {
  const float a = n_a * pdf_a, b = n_b * pdf_b;
  return a + b > 0 ? a / (a + b) : 0.0f;
}

// The map's radiance toward d (piecewise constant over texels, as the samplers' densities are).
VBL_HD inline const float* MapTexel(ImageView<const float> map, std::size_t texel) {
  return map.Pixel(int(texel % std::size_t(map.width())), int(texel / std::size_t(map.width())));
}
VBL_HD inline Vec3 EnvRadiance(ImageView<const float> map, Vec3 d) {
  const float* px = MapTexel(map, EnvTexelIndex(d, map.width(), map.height()));
  return {px[0], px[1], px[2]};
}

VBL_HD inline Vec3 TexelRadiance(const EnvTexel& t) { return {t.r, t.g, t.b}; }

// The unoccluded integrand L(w) f(w) cos(w) toward wi (colour), 0 below the horizon.
// The same with wi's texel of `map` known (nothing read where the integrand is 0 anyway).
VBL_HD inline Vec3 Integrand(const ShadingPoint& sp, ImageView<const float> map, Vec3 wi, std::size_t texel) {
  const float cos = Dot(sp.normal, wi);
  if (cos <= 0) return {};
  const Vec3 f = EvalBsdf(sp.material, sp.normal, sp.wo, wi);
  if (f.x + f.y + f.z <= 0) return {};
  const float* px = MapTexel(map, texel);
  return Vec3{px[0], px[1], px[2]} * f * cos;
}
VBL_HD inline Vec3 Integrand(const ShadingPoint& sp, ImageView<const float> map, Vec3 wi) {
  if (!(Dot(sp.normal, wi) > 0)) return {};  // below the horizon: no texel lookup
  return Integrand(sp, map, wi, EnvTexelIndex(wi, map.width(), map.height()));
}

// With and without visibility, from the same samples: the shadow catcher needs both, and
// computing them in one pass costs one set of shading (the shadow rays are the same).
struct DirectPair {
  Vec3 visible, unoccluded;
};

// The MIS samples of one shading point: returns the unoccluded sum (when want_unoccluded) and
// hands each sample with a contribution to shadow_ray(wi, value), whose visible ones make the
// visible sum. The estimators below trace those rays per point (ShadowRayQueue) or pool them
// across points (PooledShadowRays).
template <class Sampler, class ShadowRay, class Rng>
Vec3 MisSamples(const ShadingPoint& sp, ImageView<const float> map, const Sampler& sampler, const MisCounts& counts,
                ShadowRay&& shadow_ray, Rng&& rng, bool want_unoccluded) {
  Vec3 unoccluded{};
  const float nb = float(counts.bsdf), nl = float(counts.light);
  const int w = map.width();
  // The map's draws and densities for this point's normal bin, where there are such tables.
  const EnvCosineTables* cosine = DrawsPerNormal(sp.material) ? counts.cosine : nullptr;
  const int bin = cosine ? cosine->Bin(sp.normal) : 0;
  // texel: the sample's texel (drawn by the map sampler, or looked up for a BSDF sample), whose
  // record holds both the radiance and the density; bsdf: the material's value and density at
  // wi; light_pdf < 0: a BSDF sample, its map density read from the record; shared: a pooled
  // draw, which carries its radiance and density (no record read).
  auto contribute = [&](Vec3 wi, std::size_t texel, const BsdfValue& bsdf, float light_pdf,
                        const PooledEnvSample* shared) {
    const float cos = Dot(sp.normal, wi);
    if (cos <= 0) return;
    const Vec3 f = bsdf.f;
    if (f.x + f.y + f.z <= 0) return;
    const bool bsdf_sample = light_pdf < 0;
    Vec3 radiance;
    if (shared) {
      radiance = shared->radiance;
    } else {
      const EnvTexel& t = sampler.Texel(texel);
      radiance = TexelRadiance(t);
      if (bsdf_sample) {
        light_pdf = !(nl > 0) ? 0.0f
                    : cosine  ? cosine->PdfAtTexel(bin, texel, t.probability, wi)
                              : EnvDirectionPdf(t.probability, w, map.height(), wi);
      }
    }
    if (!bsdf_sample && !(light_pdf > 0)) return;  // a map draw of density 0 (an empty normal bin's) is no draw
    if (radiance.x + radiance.y + radiance.z <= 0) return;
    const float denom = nb * bsdf.pdf + nl * light_pdf;
    if (!(denom > 0)) return;
    const Vec3 value = radiance * f * (cos / denom);
    if (want_unoccluded) unoccluded = unoccluded + value;
    shadow_ray(wi, value);
  };
  // Samples in batches: directions and texels first (each record prefetched), then each one
  // evaluated with its shadow ray. A record is a cache miss (random texels of a map of
  // megabytes); one sample at a time, a shadow ray between each, the misses came one after
  // another, in a batch they overlap. Each round prepares a batch of both techniques before
  // evaluating either: the map draws' CDF searches (their own misses) run while the BSDF
  // samples' records are on their way.
  constexpr int kBatch = kEnvBatch;
  // Each technique's points: one scrambled Sobol set each (seeded here, so shading points,
  // techniques and rounds stay independent), or independent uniforms.
  const bool sobol = counts.points == SamplePoints::kOwenSobol;
  const OwenSobol2D bsdf_set = sobol ? OwenSobol2D::FromRng(rng) : OwenSobol2D(0, 0);
  // The map's points: a block of the frame's shared draws, or the point's own set.
  const int block = EnvSamplePool::BlockFor(counts.light);
  const PooledEnvSample* shared = nullptr;
  if (cosine && counts.bin_pools && EnvBinPools::Serves(counts.points, counts.light)) {
    shared = counts.bin_pools->RandomBlock(bin, block, rng);
  } else if (!cosine && counts.pool && !counts.pool->empty() && EnvSamplePool::Serves(counts.points, counts.light)) {
    shared = counts.pool->RandomBlock(block, rng);
  }
  if (shared)
    for (int k = 0; k < counts.light; k += 2) VBL_PREFETCH(shared + k);  // two draws a line
  const OwenSobol2D light_set = sobol && !shared ? OwenSobol2D::FromRng(rng) : OwenSobol2D(0, 0);
  // The rounds interleave only where that leaves rng's stream as it was: with stratified points
  // the BSDF batches take nothing from rng (only the alias table's draws do, in the same order
  // either way); independent BSDF points take theirs first, as before.
  const bool interleave = sobol;
  Vec3 dirs[kBatch];
  std::size_t texels[kBatch];
  EnvSample drawn[kBatch];
  Point2 points[kBatch];
  auto prepare_bsdf = [&](int i0, int m) {
    float u1[kBatch] = {}, u2[kBatch] = {};  // zeroed: GCC cannot see that m >= 1 and warns
    if (sobol) {
      Point2 u[kBatch];
      bsdf_set.Points(std::uint32_t(i0), m, u);
      for (int k = 0; k < m; ++k) u1[k] = u[k].u1, u2[k] = u[k].u2;
    } else {
      for (int k = 0; k < m; ++k) u1[k] = rng(), u2[k] = rng();
    }
    // Directions and their texels a batch at a time (their trigonometry a vector at a time).
    SampleBsdfBatch(sp.material, sp.normal, sp.wo, u1, u2, m, dirs);
    EnvTexelIndices(dirs, m, w, map.height(), texels);
    for (int k = 0; k < m; ++k) {
      if (!(Dot(sp.normal, dirs[k]) > 0)) texels[k] = 0;  // below the horizon: contributes 0
      VBL_PREFETCH(&sampler.Texel(texels[k]));
      if (cosine) VBL_PREFETCH(cosine->BoundAddress(bin, texels[k]));
    }
  };
  auto draw_light = [&](int i0, int m) {
    if (shared) return;  // drawn already
    if (cosine) {
      if (sobol) {
        light_set.Points(std::uint32_t(i0), m, points);
      } else {
        for (int k = 0; k < m; ++k) points[k] = {rng(), rng(), 0};
      }
      cosine->DrawPoints(bin, sampler, points, m, drawn);  // reads the texels' records (their radiance next)
    } else if (sobol) {
      light_set.Points(std::uint32_t(i0), m, points);
      sampler.DrawPoints(points, m, drawn, rng);
    } else {
      sampler.DrawBatch(rng, m, drawn);  // the tables' own draws (the alias table's 48-bit slot and coin)
    }
  };
  // Each batch's material values and densities together (the Phong forms' powers in vectors).
  BsdfValue bsdf[kBatch];
  Vec3 light_dirs[kBatch];
  auto evaluate_bsdf = [&](int m) {
    EvalBsdfAndPdfBatch(sp.material, sp.normal, sp.wo, dirs, m, bsdf);
    for (int k = 0; k < m; ++k) contribute(dirs[k], texels[k], bsdf[k], -1.0f, nullptr);
  };
  auto evaluate_light = [&](int i0, int m) {
    for (int k = 0; k < m; ++k) light_dirs[k] = shared ? shared[i0 + k].direction : drawn[k].direction;
    EvalBsdfAndPdfBatch(sp.material, sp.normal, sp.wo, light_dirs, m, bsdf);
    for (int k = 0; k < m; ++k) {
      if (shared) {
        contribute(light_dirs[k], 0, bsdf[k], shared[i0 + k].pdf, &shared[i0 + k]);
      } else {
        const EnvSample& e = drawn[k];
        contribute(e.direction, std::size_t(e.y) * std::size_t(w) + std::size_t(e.x), bsdf[k], e.pdf, nullptr);
      }
    }
  };
  if (interleave) {
    for (int i0 = 0; i0 < std::max(counts.bsdf, counts.light); i0 += kBatch) {
      const int mb = std::clamp(counts.bsdf - i0, 0, kBatch), ml = std::clamp(counts.light - i0, 0, kBatch);
      prepare_bsdf(i0, mb);
      draw_light(i0, ml);
      evaluate_bsdf(mb);
      evaluate_light(i0, ml);
    }
  } else {
    for (int i0 = 0; i0 < counts.bsdf; i0 += kBatch) {
      const int m = std::min(kBatch, counts.bsdf - i0);
      prepare_bsdf(i0, m);
      evaluate_bsdf(m);
    }
    for (int i0 = 0; i0 < counts.light; i0 += kBatch) {
      const int m = std::min(kBatch, counts.light - i0);
      draw_light(i0, m);
      evaluate_light(i0, m);
    }
  }
  return unoccluded;
}

template <class Sampler, class Visible, class Rng>
DirectPair EstimateDirectMisPair(const ShadingPoint& sp, ImageView<const float> map, const Sampler& sampler,
                                 const MisCounts& counts, Visible&& visible, Rng&& rng, int* shadow_rays = nullptr,
                                 bool want_unoccluded = true) {
  DirectPair sum{};
  // The samples with a contribution wait for their shadow rays, traced together. The queue fills
  // its packets across both techniques (15 + 15 samples: two packets, not four part-empty ones)
  // and traces what is left at the end.
  ShadowRayQueue shadows(visible, sp.position, &sum.visible, shadow_rays);
  sum.unoccluded = MisSamples(sp, map, sampler, counts, [&](Vec3 wi, Vec3 value) { shadows.Add(wi, value); }, rng,
                              want_unoccluded);
  shadows.Flush();
  return sum;
}

// The same with the shadow rays pooled across shading points: the visible sum is added to
// *visible (zero it first; read it after pool.Flush()), the unoccluded sum returned.
template <class Sampler, class Visible, class Rng>
Vec3 EstimateDirectMisPooled(const ShadingPoint& sp, ImageView<const float> map, const Sampler& sampler,
                             const MisCounts& counts, PooledShadowRays<Visible>& pool, Vec3* visible, Rng&& rng,
                             int* shadow_rays, bool want_unoccluded) {
  int rays = 0;
  const Vec3 unoccluded = MisSamples(
      sp, map, sampler, counts,
      [&](Vec3 wi, Vec3 value) { rays += pool.Add(sp.position, wi, value, visible); },
      rng, want_unoccluded);
  if (shadow_rays) *shadow_rays += rays;
  return unoccluded;
}

template <class Sampler, class Visible, class Rng>
Vec3 EstimateDirectMis(const ShadingPoint& sp, ImageView<const float> map, const Sampler& sampler,
                       const MisCounts& counts, Visible&& visible, Rng&& rng, int* shadow_rays = nullptr) {
  return EstimateDirectMisPair(sp, map, sampler, counts, visible, rng, shadow_rays, false).visible;
}

}  // namespace vbl::render

namespace vbl::render {

// Bidirectional importance sampling = sampling importance resampling (ALGORITHMS.md §5; Burke,
// Ghosh, Heidrich 2005; Talbot et al. 2005). Target g(w) = L_Y(w) f_Y(w) cos(w) (luminance);
// M candidates from a proposal q (the BSDF by default), weights w_j = g(w_j) / q(w_j), Z = (1/M) sum w_j; N of them
// resampled in proportion to w_j (systematically: one uniform, N evenly spaced points on the
// weight CDF, so each pick still has probability w_j / sum w, with less variance than N
// independent picks); only those N trace shadow rays;
//   L = Z (1/N) sum_k L(w_k) f V cos / g(w_k)   (colour over luminance).
// Unbiased for any M >= 1. `self_normalised` drops Z (the resampled samples are then weighted
// as if the target were normalised): the biased variant ALGORITHMS.md names, kept for the
// negative test.
// Where candidates come from (and SMC's independent moves): the BSDF (the paper's choice, best
// for glossy lobes), the map's tables (best for small bright lights on diffuse surfaces), or the
// even mixture of both (defensive: q = (q_rho + q_L) / 2 covers both cases).
enum class CandidateSource { kBsdf, kEnv, kMix };

struct BisCounts {
  int candidates = 400;  // M (the paper's setting)
  int resampled = 20;    // N
  CandidateSource source = CandidateSource::kBsdf;
  SamplePoints points = SamplePoints::kOwenSobol;  // the candidates' (DrawCandidates)
};

// Where candidates come from: their draws, and their density and value (Evaluate); without map
// tables the density is the BSDF's whatever the source says.
struct Proposal {
  CandidateSource source = CandidateSource::kBsdf;
  EnvSampling env;
  SamplePoints points = SamplePoints::kOwenSobol;  // how DrawCandidates places a set (Sample: one draw)

  CandidateSource effective() const { return env ? source : CandidateSource::kBsdf; }
  template <class Rng>
  Vec3 Sample(const ShadingPoint& sp, Rng&& rng) const {
    const CandidateSource s = effective();
    if (s == CandidateSource::kEnv || (s == CandidateSource::kMix && rng() < 0.5f)) return env.Draw(rng).direction;
    const float u1 = rng(), u2 = rng();
    return SampleBsdf(sp.material, sp.normal, sp.wo, u1, u2);
  }
  // The density of candidate d, and the integrand L f cos there (colour) in *value, its texel
  // read once: the tables' record (radiance and density) where there are tables, else the map's
  // pixel; nothing read where the integrand is 0 and the density is the BSDF's.
  float Evaluate(const ShadingPoint& sp, ImageView<const float> map, Vec3 d, Vec3* value) const {
    return Evaluate(sp, map, d, EnvTexelIndex(d, map.width(), map.height()), value);
  }
  // The same with d's texel known.
  float Evaluate(const ShadingPoint& sp, ImageView<const float> map, Vec3 d, std::size_t texel, Vec3* value) const {
    const CandidateSource s = effective();
    const float cos = Dot(sp.normal, d);
    const BsdfValue bsdf = EvalBsdfAndPdf(sp.material, sp.normal, sp.wo, d);
    const Vec3 f = cos > 0 ? bsdf.f : Vec3{};
    const bool lit = cos > 0 && f.x + f.y + f.z > 0;
    const float bsdf_pdf = s == CandidateSource::kEnv ? 0.0f : bsdf.pdf;
    *value = {};
    if (s == CandidateSource::kBsdf) {
      if (lit) {
        const float* px = env ? nullptr : MapTexel(map, texel);
        *value = (env ? TexelRadiance(env.Texel(texel)) : Vec3{px[0], px[1], px[2]}) * f * cos;
      }
      return bsdf_pdf;
    }
    const EnvTexel& t = env.Texel(texel);
    const float env_pdf = EnvDirectionPdf(t.probability, map.width(), map.height(), Normalize(d));
    if (lit) *value = TexelRadiance(t) * f * cos;
    return s == CandidateSource::kEnv ? env_pdf : 0.5f * (bsdf_pdf + env_pdf);
  }
  // Where Evaluate will read texel (to prefetch it).
  const void* TexelAddress(ImageView<const float> map, std::size_t texel) const {
    if (env) return &env.Texel(texel);
    return MapTexel(map, texel);
  }
};

inline const char* CandidateSourceName(CandidateSource s) {
  return s == CandidateSource::kBsdf ? "brdf" : s == CandidateSource::kEnv ? "env" : "mix";
}

// The most candidates one shading point draws: they live in a fixed array on the stack (no
// allocation in the hot path; a GPU back end keeps the same layout in local memory).
inline constexpr int kMaxCandidates = 1024;

struct CandidateSet {
  int count = 0;
  Vec3 dir[kMaxCandidates];
  Vec3 value[kMaxCandidates];    // L f cos (colour)
  float target[kMaxCandidates];  // its luminance g
  double cdf[kMaxCandidates + 1];  // prefix sums of the weights g / q

  double weight_sum() const { return cdf[count]; }
  // The candidate whose CDF step holds u in [0, weight_sum()).
  int Find(double u) const {
    int lo = 0, hi = count;  // cdf[lo] <= u < cdf[hi]
    while (hi - lo > 1) {
      const int mid = (lo + hi) / 2;
      (cdf[mid] <= u ? lo : hi) = mid;
    }
    return lo;
  }
  // n picks by systematic resampling with one uniform u0: out(k, j) for the k-th pick, candidate j.
  template <class Out>
  void Systematic(int n, float u0, Out&& out) const {
    const double step = weight_sum() / n;
    int j = 0;
    for (int k = 0; k < n; ++k) {
      const double u = (k + double(u0)) * step;
      while (j + 1 < count && cdf[j + 1] <= u) ++j;
      out(k, j);
    }
  }
};

// M candidates from the proposal with their RIS weights.
// Stratified (proposal.points): each technique's candidates are one scrambled Sobol set, and the
// mixture's first half comes from the BSDF, the second from the map (an odd M's last one from
// either, by a coin). A candidate's density is then q_rho or q_L, not the mixture q, but the
// weights g / q keep their sum's expectation M * integral(g) (Veach's multi-sample balance
// heuristic), which is all RIS and its Z need to stay unbiased. Independent: each candidate a
// fresh draw of q.
template <class Rng>
void DrawCandidates(const ShadingPoint& sp, ImageView<const float> map, const Proposal& proposal, int m, Rng&& rng,
                    CandidateSet* c) {
  c->count = std::clamp(m, 1, kMaxCandidates);
  c->cdf[0] = 0;
  const CandidateSource source = proposal.effective();
  const bool sobol = proposal.points == SamplePoints::kOwenSobol;
  const int half = source == CandidateSource::kMix ? c->count / 2 : 0;
  const OwenSobol2D bsdf_set = sobol ? OwenSobol2D::FromRng(rng) : OwenSobol2D(0, 0);
  const OwenSobol2D env_set = sobol ? OwenSobol2D::FromRng(rng) : OwenSobol2D(0, 0);
  // In batches: directions and texels first, each texel prefetched, then evaluated (as in MIS,
  // so that the texels' cache misses overlap); a batch's map draws go to the tables together.
  constexpr int kBatch = kEnvBatch;
  std::size_t texels[kBatch];
  Point2 env_points[kBatch];
  constexpr std::size_t kNoTexel = ~std::size_t(0);
  int env_slots[kBatch], bsdf_slots[kBatch];
  float bsdf_u1[kBatch], bsdf_u2[kBatch];
  Vec3 bsdf_dirs[kBatch];
  EnvSample drawn[kBatch];
  for (int j0 = 0; j0 < c->count; j0 += kBatch) {
    const int n = std::min(kBatch, c->count - j0);
    int n_env = 0, n_bsdf = 0;
    if (sobol) {
      // Stratified candidates: j below `split` from the BSDF's set (point j), from there to
      // `end` from the map's (point j, or j - half for the mixture): a run of each set's points.
      const bool mix = source == CandidateSource::kMix;
      const int split = mix ? half : source == CandidateSource::kEnv ? 0 : c->count;
      const int end = std::min(j0 + n, mix ? 2 * half : c->count);
      const int b_end = std::clamp(split, j0, end);
      Point2 u[kBatch];
      n_bsdf = b_end - j0;
      bsdf_set.Points(std::uint32_t(j0), n_bsdf, u);
      for (int i = 0; i < n_bsdf; ++i) {
        bsdf_u1[i] = u[i].u1;
        bsdf_u2[i] = u[i].u2;
        bsdf_slots[i] = i;
      }
      n_env = end - b_end;
      env_set.Points(std::uint32_t(mix ? b_end - half : b_end), n_env, env_points);
      for (int i = 0; i < n_env; ++i) env_slots[i] = b_end - j0 + i;
    }
    // Independent, and an odd M's last mixture candidate: one draw of q each.
    for (int k = 0; k < n; ++k) {
      const int j = j0 + k;
      if (!sobol || (source == CandidateSource::kMix && j >= 2 * half)) c->dir[j] = proposal.Sample(sp, rng);
    }
    // Each candidate's texel: a map draw's is the drawn one, the BSDF's are looked up four at a
    // time, a single draw of q (independent points) on its own.
    for (int k = 0; k < n; ++k) texels[k] = kNoTexel;
    if (n_bsdf > 0) {
      std::size_t found[kBatch];
      SampleBsdfBatch(sp.material, sp.normal, sp.wo, bsdf_u1, bsdf_u2, n_bsdf, bsdf_dirs);
      EnvTexelIndices(bsdf_dirs, n_bsdf, map.width(), map.height(), found);
      for (int i = 0; i < n_bsdf; ++i) {
        c->dir[j0 + bsdf_slots[i]] = bsdf_dirs[i];
        texels[bsdf_slots[i]] = found[i];
      }
    }
    if (n_env > 0) {
      proposal.env.DrawPoints(env_points, n_env, drawn, rng);
      for (int i = 0; i < n_env; ++i) {
        c->dir[j0 + env_slots[i]] = drawn[i].direction;
        texels[env_slots[i]] = std::size_t(drawn[i].y) * std::size_t(map.width()) + std::size_t(drawn[i].x);
      }
    }
    for (int k = 0; k < n; ++k) {
      if (texels[k] == kNoTexel) texels[k] = EnvTexelIndex(c->dir[j0 + k], map.width(), map.height());
      // Below the horizon a BSDF candidate's value is 0 and its density needs no texel.
      const bool read = source != CandidateSource::kBsdf || Dot(sp.normal, c->dir[j0 + k]) > 0;
      if (!read) texels[k] = 0;
      if (read) VBL_PREFETCH(proposal.TexelAddress(map, texels[k]));
    }
    for (int k = 0; k < n; ++k) {
      const int j = j0 + k;
      Vec3 v;
      const float q = proposal.Evaluate(sp, map, c->dir[j], texels[k], &v);
      if (!(q > 0)) v = {};
      const float g = Luminance(v);
      c->value[j] = v;
      c->target[j] = g;
      c->cdf[j + 1] = c->cdf[j] + (g > 0 ? double(g) / q : 0.0);
    }
  }
}

// `env` (the map's tables) is needed for candidates from the map or the mixture.
template <class Visible, class Rng>
Vec3 EstimateDirectBis(const ShadingPoint& sp, ImageView<const float> map, EnvSampling env,
                       const BisCounts& counts, Visible&& visible, Rng&& rng, bool self_normalised = false,
                       int* shadow_rays = nullptr) {
  CandidateSet c;
  DrawCandidates(sp, map, Proposal{counts.source, env, counts.points}, counts.candidates, rng, &c);
  const double sum_w = c.weight_sum();
  if (!(sum_w > 0) || counts.resampled < 1) return {};
  const double z = sum_w / c.count;
  Vec3 acc{};
  {
    ShadowRayQueue shadows(visible, sp.position, &acc, shadow_rays);
    c.Systematic(counts.resampled, rng(), [&](int, int j) {
      if (c.target[j] > 0) shadows.Add(c.dir[j], c.value[j] / c.target[j]);
    });
  }
  const float scale = (self_normalised ? 1.0f : float(z)) / float(counts.resampled);
  return acc * scale;
}

// BIS with candidates from the BSDF.
template <class Visible, class Rng>
Vec3 EstimateDirectBis(const ShadingPoint& sp, ImageView<const float> map, const BisCounts& counts,
                       Visible&& visible, Rng&& rng, bool self_normalised = false, int* shadow_rays = nullptr) {
  return EstimateDirectBis(sp, map, EnvSampling(), counts, visible, rng, self_normalised, shadow_rays);
}

}  // namespace vbl::render
