// Sequential Monte Carlo samplers for video environment maps (ALGORITHMS.md §6; Ghosh, Doucet,
// Heidrich 2006; the paper's §6). Each shading point keeps N weighted particles {w^i, W^i} and
// an estimate Z of the unoccluded luminance Z_t = integral of g_t, g_t(w) = L_Y,t f_Y cos (the
// BIS target), from frame to frame:
//  - (re)initialise by BIS: M candidates from the BSDF, N picked systematically, W = 1/N, Z = Z^;
//  - propagate from frame t-1 to t through K geometric bridges g_k = g_{t-1}^(1-k/K) g_t^(k/K):
//    incremental weights u^i = g_k / g_{k-1} = (g_t / g_{t-1})^(1/K) at the particles,
//    Z <- Z sum W u, W <- W u / sum W u; systematic resampling when ESS = 1 / sum W^2 < 2N/3;
//    one Metropolis-Hastings move per particle invariant to g_k, the proposal a mixture of a
//    uniform step inside a cap of `step_rad` x the lobe width (probability nu) and an
//    independent BSDF draw (1 - nu), accepted with min(1, g_k(y) q(y->x) / (g_k(x) q(x->y)))
//    using the mixture's full density;
//  - estimate L = Z sum_i W^i L_t f V cos / g_t at the particles (colour over luminance; one
//    shadow ray per particle of non-zero weight); the same particles without V give the
//    unoccluded value the shadow catcher needs.
// Z sum W h is an unbiased estimate of the unnormalised integral at every frame (Del Moral), as
// long as g_{t-1} > 0 wherever g_t > 0. Where that fails (a light appearing in a black region)
// the incremental weights never see the new light: the renderer checks each new frame for it
// (NewSupportFraction) and reinitialises, as it does when much of a frame's light lies in texels
// that got several times brighter (ChangedLightFraction: a bright light that moved), when the
// shading point moved (camera or geometry changed), and after a gap in the frames. Each of these
// decisions looks at the maps and the geometry only. The paper's fix for the growing variance of
// Z, reinitialising a point when its own Z_t / Z_{t-1} jumps (reinit_ratio), looks at the
// estimate itself: under a moving light the incremental weights are heavy-tailed, and throwing
// away their large values biased the estimate low by half in five frames of a sun rolled 3.2
// degrees a frame (tests/render/smc_test.cc); it is off by default. Candidates from the map or the mixture (`source`) keep a small
// sun in view where BSDF candidates, the paper's choice, miss it on diffuse surfaces.
// No virtual calls, exceptions or containers in the per-point code: a GPU back end shares it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "render/direct_light.h"
#include "render/scene.h"

namespace vbl::render {

inline constexpr int kMaxSmcParticles = 64;

struct SmcParams {
  int particles = 8;                 // N (the paper's setting)
  int intermediate = 3;              // K bridging targets per frame (the paper's 3)
  float ess_fraction = 2.0f / 3.0f;  // resample when ESS < fraction x N
  float local_probability = 0.8f;    // nu: local step vs independent BSDF draw (unverified; tuned)
  float step_rad = 0.05f;            // cap radius of a local step for a lobe 1 rad wide
  // Reinitialise a point when its own Z_t / Z_{t-1} leaves [1/r, r]; 0: never (the default). The
  // paper's variance fix, but a decision on the estimate's own value: it discards the rare large
  // incremental weights of a moving light and biases SMC low (a sun rolled 3.2 degrees a frame:
  // -50% in five frames), so vbl-render warns when it is on.
  float reinit_ratio = 0.0f;
  int init_candidates = 400;         // M of the BIS draw that (re)initialises
  CandidateSource source = CandidateSource::kBsdf;  // of the BIS draw and the independent moves
  SamplePoints points = SamplePoints::kOwenSobol;   // the BIS draw's candidates
  // Reinitialise every point when more of a frame's light than `new_light_fraction` lies in
  // texels over `light_change_ratio` times brighter than the frame before (ChangedLightFraction):
  // a decision on the maps alone, the same for every point and seed, so it costs no bias.
  float new_light_fraction = 1e-3f;  // 1: never
  float light_change_ratio = 4.0f;
};

// Counters over the points of a frame (summed by the caller).
struct SmcStats {
  std::int64_t initialised = 0;  // drawn fresh by BIS (first frame, reinit, moved point)
  std::int64_t reinit_ratio = 0; // of those: because Z_t / Z_{t-1} jumped or all weight was lost
  std::int64_t carried = 0;      // points whose surface point was found again in the previous frame
  std::int64_t lost = 0;         // points not found there (newly visible, or moved too far): drawn afresh
  std::int64_t resampled = 0;    // resampling steps (ESS below the threshold)
  std::int64_t moves = 0, accepted = 0;
  double min_ess_fraction = 1;   // lowest ESS / N seen
};

// One shading point's state, pointers into an SmcField.
struct SmcPoint {
  Vec3* dir;
  float* weight;
  float* z;
  Vec3* key;          // the surface point it tracks (world, at the field's frame)
  Vec3* normal;       // its shading normal and view direction there: the target g_{t-1}'s
  Vec3* wo;
  int* geometry;      // the mesh (or ground) it lies on
  std::uint8_t* valid;
};

// The state of every shading point of an image (pixel x camera sample), flat arrays, for this
// frame and the one before: a point's particles follow the surface point it saw (the renderer
// finds it again in the previous frame by projecting it with the previous camera, the paper's
// "back projecting shading points to the image plane in the next frame"), so the field keeps the
// previous frame's camera and the meshes' transforms too.
class SmcField {
 public:
  void Reset(std::size_t points, int particles) {
    particles_ = particles;
    for (Buffer* b : {&cur_, &prev_}) b->Reset(points, particles);
    last_frame = kNoFrame;
  }
  std::size_t size() const { return cur_.z.size(); }
  int particles() const { return particles_; }
  SmcPoint Point(std::size_t i) { return cur_.Point(i, particles_); }
  SmcPoint Previous(std::size_t i) { return prev_.Point(i, particles_); }
  // Starts a frame: the current state becomes the previous one (with its camera and transforms),
  // and every current point is invalid until shaded.
  void BeginFrame(const CameraCalibration& camera, std::vector<ObjectTransform> transforms) {
    std::swap(cur_, prev_);
    std::fill(cur_.valid.begin(), cur_.valid.end(), std::uint8_t(0));
    previous_camera = camera_;
    previous_transforms = std::move(transforms_);
    camera_ = camera.Resolved();
    transforms_ = std::move(transforms);
  }
  // Point i of this frame takes the particles of point j of the previous frame.
  void Carry(std::size_t j, std::size_t i) {
    const std::size_t n = std::size_t(particles_);
    std::copy_n(&prev_.dir[j * n], n, &cur_.dir[i * n]);
    std::copy_n(&prev_.weight[j * n], n, &cur_.weight[i * n]);
    cur_.z[i] = prev_.z[j];
    cur_.valid[i] = prev_.valid[j];
  }
  static constexpr int kNoFrame = -2147483647;
  int last_frame = kNoFrame;  // the frame the current state describes
  CameraCalibration previous_camera;
  std::vector<ObjectTransform> previous_transforms;  // per mesh

 private:
  struct Buffer {
    std::vector<Vec3> dir;
    std::vector<float> weight, z;
    std::vector<Vec3> key, normal, wo;
    std::vector<int> geometry;
    std::vector<std::uint8_t> valid;
    void Reset(std::size_t points, int particles) {
      dir.assign(points * std::size_t(particles), Vec3{});
      weight.assign(points * std::size_t(particles), 0.0f);
      z.assign(points, 0.0f);
      key.assign(points, Vec3{});
      normal.assign(points, Vec3{});
      wo.assign(points, Vec3{});
      geometry.assign(points, -1);
      valid.assign(points, 0);
    }
    SmcPoint Point(std::size_t i, int particles) {
      const std::size_t o = i * std::size_t(particles);
      return {&dir[o], &weight[o], &z[i], &key[i], &normal[i], &wo[i], &geometry[i], &valid[i]};
    }
  };
  int particles_ = 0;
  Buffer cur_, prev_;
  CameraCalibration camera_;
  std::vector<ObjectTransform> transforms_;
};

// The share of frame t's light (luminance x sin theta) in texels more than `ratio` times brighter
// than at t-1 (black at t-1 included); maps of different sizes give 1. Light there is light the
// particles of t-1 under-sample: their incremental weights are heavy-tailed (usually small,
// rarely huge), so a frame where this share is large is drawn afresh at every point.
inline double ChangedLightFraction(ImageView<const float> prev, ImageView<const float> cur, double ratio) {
  if (prev.width() != cur.width() || prev.height() != cur.height()) return 1.0;
  double fresh = 0, total = 0;
  for (int y = 0; y < cur.height(); ++y) {
    const double s = std::sin(kPi * (y + 0.5) / cur.height());
    for (int x = 0; x < cur.width(); ++x) {
      const float* c = cur.Pixel(x, y);
      const float* p = prev.Pixel(x, y);
      const double lc = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
      const double lp = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
      if (!(lc > 0)) continue;
      total += lc * s;
      if (!(lp > 0) || lc > ratio * lp) fresh += lc * s;
    }
  }
  return total > 0 ? fresh / total : 0.0;
}

// The share of frame t's light in texels that were black at t-1: where SMC's incremental
// weights cannot see light at all (g_{t-1} = 0), so no number of particles finds it.
inline double NewSupportFraction(ImageView<const float> prev, ImageView<const float> cur) {
  return ChangedLightFraction(prev, cur, INFINITY);
}

namespace smc_detail {

// log of the bridge g_prev^(1-a) g_cur^a; -inf where it is 0.
VBL_HD inline double LogBridge(float g_prev, float g_cur, double a) {
  if (a < 1 && !(g_prev > 0)) return -INFINITY;
  if (a > 0 && !(g_cur > 0)) return -INFINITY;
  return (a < 1 ? (1 - a) * std::log(double(g_prev)) : 0.0) + (a > 0 ? a * std::log(double(g_cur)) : 0.0);
}

// Density of the MH proposal from x to y: nu x uniform cap of radius delta + (1 - nu) x the
// independent proposal q, whose density at y is q_y.
VBL_HD inline double ProposalPdf(Vec3 x, Vec3 y, double nu, float cos_delta, float q_y) {
  const double cap = Dot(x, y) >= cos_delta ? 1.0 / (2 * kPi * (1.0 - cos_delta)) : 0.0;
  return nu * cap + (nu < 1 ? (1 - nu) * q_y : 0.0);
}

// Systematic resampling of n particles in place (weights then 1/n); g_prev, g_cur, the
// integrand's value and the proposal's density q follow.
template <class Rng>
void Resample(int n, Vec3* dir, float* weight, float* g_prev, float* g_cur, Vec3* value, float* q, Rng&& rng) {
  Vec3 d[kMaxSmcParticles], v[kMaxSmcParticles];
  float gp[kMaxSmcParticles], gc[kMaxSmcParticles], qq[kMaxSmcParticles];
  const double u0 = rng();
  double acc = weight[0];
  int j = 0;
  for (int k = 0; k < n; ++k) {
    const double u = (k + u0) / n;
    while (j + 1 < n && acc <= u) acc += weight[++j];
    d[k] = dir[j];
    v[k] = value[j];
    gp[k] = g_prev[j];
    gc[k] = g_cur[j];
    qq[k] = q[j];
  }
  for (int k = 0; k < n; ++k) {
    dir[k] = d[k];
    value[k] = v[k];
    g_prev[k] = gp[k];
    g_cur[k] = gc[k];
    q[k] = qq[k];
    weight[k] = 1.0f / n;
  }
}

// BIS draw of the particles, and each one's integrand L f cos at t in value[]; false when the
// point receives no light (nothing to track).
template <class Rng>
bool Initialise(const ShadingPoint& sp, ImageView<const float> map, const Proposal& q, SmcPoint s,
                const SmcParams& p, Rng&& rng, Vec3* value) {
  CandidateSet c;
  DrawCandidates(sp, map, q, p.init_candidates, rng, &c);
  const double sum = c.weight_sum();
  *s.valid = 0;
  *s.z = 0;
  for (int i = 0; i < p.particles; ++i) s.weight[i] = 0;
  if (!(sum > 0)) return false;
  *s.z = float(sum / c.count);
  c.Systematic(p.particles, rng(), [&](int k, int j) {
    s.dir[k] = c.dir[j];
    value[k] = c.value[j];
    s.weight[k] = 1.0f / p.particles;
  });
  *s.valid = 1;
  return true;
}

// The texels of n <= kMaxSmcParticles directions in a w x h map, sixteen at a time.
inline void TexelsOf(const Vec3* d, int n, int w, int h, std::size_t* out) {
  for (int i = 0; i < n; i += kBatchMathMax) EnvTexelIndices(d + i, std::min(kBatchMathMax, n - i), w, h, out + i);
}

// The target at t-1 (from `prev`, at the point's previous shading geometry `sp_prev`), q's
// density and the integrand at t (one read of map t's texel, or its record) at n directions. Every texel is computed and requested before any is
// read: they are random cache misses, and one direction at a time they followed each other
// (most of Propagate's time in perf).
inline void EvaluateParticles(const ShadingPoint& sp, const ShadingPoint& sp_prev, ImageView<const float> map,
                              ImageView<const float> prev, const Proposal& q, const Vec3* d, int n, float* g_prev,
                              float* density, Vec3* value) {
  std::size_t texel[kMaxSmcParticles], prev_texel[kMaxSmcParticles];
  TexelsOf(d, n, map.width(), map.height(), texel);
  const bool same_size = prev.width() == map.width() && prev.height() == map.height();
  if (!same_size) TexelsOf(d, n, prev.width(), prev.height(), prev_texel);
  const std::size_t* at_prev = same_size ? texel : prev_texel;
  for (int i = 0; i < n; ++i) {
    VBL_PREFETCH(q.TexelAddress(map, texel[i]));
    VBL_PREFETCH(MapTexel(prev, at_prev[i]));
  }
  for (int i = 0; i < n; ++i) {
    g_prev[i] = Luminance(Integrand(sp_prev, prev, d[i], at_prev[i]));
    density[i] = q.Evaluate(sp, map, d[i], texel[i], &value[i]);
  }
}

// Frame t-1 -> t, leaving each particle's integrand L f cos at t in value[] (the estimate's, so
// that it is not evaluated again); false when the state must be reinitialised.
template <class Rng>
bool Propagate(const ShadingPoint& sp, const ShadingPoint& sp_prev, ImageView<const float> map,
               ImageView<const float> prev, const Proposal& q, SmcPoint s, const SmcParams& p, Rng&& rng,
               SmcStats* stats, Vec3* v) {
  const int n = p.particles, k_steps = std::max(1, p.intermediate);
  // g at t-1 and t, and q's density, per particle; g_t and q from one read of the texel.
  float gp[kMaxSmcParticles], gc[kMaxSmcParticles], qx[kMaxSmcParticles];
  EvaluateParticles(sp, sp_prev, map, prev, q, s.dir, n, gp, qx, v);
  for (int i = 0; i < n; ++i) gc[i] = Luminance(v[i]);
  const double z_prev = *s.z;
  double z = z_prev;
  const double nu = p.local_probability;
  const float delta = std::fmin(kPiF, p.step_rad * LobeWidth(sp.material));
  const float cos_delta = std::cos(delta);
  for (int k = 1; k <= k_steps; ++k) {
    const double a = double(k) / k_steps;
    // Incremental weights: the ratio of consecutive bridges at a fixed point, exactly 1 for a
    // static map.
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      const double u = gp[i] > 0 && gc[i] > 0 ? std::pow(double(gc[i]) / gp[i], 1.0 / k_steps) : 0.0;
      s.weight[i] = float(s.weight[i] * u);
      sum += s.weight[i];
    }
    if (!(sum > 0) || !std::isfinite(sum)) return false;
    z *= sum;
    double sq = 0;
    for (int i = 0; i < n; ++i) {
      s.weight[i] = float(s.weight[i] / sum);
      sq += double(s.weight[i]) * s.weight[i];
    }
    const double ess = sq > 0 ? 1.0 / sq : 0.0;
    if (stats) stats->min_ess_fraction = std::min(stats->min_ess_fraction, ess / n);
    if (ess < p.ess_fraction * n) {
      Resample(n, s.dir, s.weight, gp, gc, v, qx, rng);
      if (stats) ++stats->resampled;
    }
    // One MH move per particle, invariant to the bridge g_k: every particle's proposal first
    // (a local step's angles a vector at a time), then all of them evaluated (EvaluateParticles),
    // then each accepted or not.
    Vec3 y[kMaxSmcParticles];
    bool local[kMaxSmcParticles];
    float cos_t[kMaxSmcParticles], phi[kMaxSmcParticles] = {}, sin_phi[kMaxSmcParticles], cos_phi[kMaxSmcParticles];
    for (int i = 0; i < n; ++i) {
      local[i] = rng() < nu;
      if (local[i]) {
        const float u1 = rng(), u2 = rng();
        cos_t[i] = 1.0f - u1 * (1.0f - cos_delta);
        phi[i] = 2.0f * kPiF * u2;
      } else {
        y[i] = q.Sample(sp, rng);
      }
    }
    for (int i = 0; i < n; i += kBatchMathMax)
      SinCosBatch(phi + i, std::min(kBatchMathMax, n - i), sin_phi + i, cos_phi + i);
    for (int i = 0; i < n; ++i) {
      if (!local[i]) continue;
      const float c = cos_t[i], sn = std::sqrt(AtLeastZero(1.0f - c * c));
      y[i] = Normalize(Frame(s.dir[i]).ToWorld({sn * cos_phi[i], sn * sin_phi[i], c}));
    }
    float gpy[kMaxSmcParticles], qy[kMaxSmcParticles];
    Vec3 vy[kMaxSmcParticles];
    EvaluateParticles(sp, sp_prev, map, prev, q, y, n, gpy, qy, vy);
    for (int i = 0; i < n; ++i) {
      const Vec3 x = s.dir[i];
      if (stats) ++stats->moves;
      const float gcy = Luminance(vy[i]);
      const double log_ty = LogBridge(gpy[i], gcy, a);
      if (!std::isfinite(log_ty)) continue;
      const double fwd = ProposalPdf(x, y[i], nu, cos_delta, qy[i]), back = ProposalPdf(y[i], x, nu, cos_delta, qx[i]);
      if (!(fwd > 0)) continue;
      const double log_tx = LogBridge(gp[i], gc[i], a);
      const double log_ratio = log_ty - log_tx + std::log(back) - std::log(fwd);
      if (std::isfinite(log_tx) && !(std::log(std::fmax(double(rng()), 1e-300)) < log_ratio)) continue;
      s.dir[i] = y[i];
      v[i] = vy[i];
      gp[i] = gpy[i];
      gc[i] = gcy;
      qx[i] = qy[i];
      if (stats) ++stats->accepted;
    }
  }
  if (p.reinit_ratio > 0 && z_prev > 0) {
    const double r = z / z_prev;
    if (!(r <= p.reinit_ratio && r >= 1.0 / p.reinit_ratio)) return false;
  }
  *s.z = float(z);
  return std::isfinite(z) && z > 0;
}

}  // namespace smc_detail

struct SmcResult {
  Vec3 visible, unoccluded;
};

// Frame t at one shading point. `prev` is map t-1 (empty, or `reinit`, draws afresh); `env`, the
// tables of map t, serves candidates from the map (SmcParams::source). `previous`: the point's
// shading geometry at t-1 where it moved (the particles' target then); null: the same as `sp`.
template <class Visible, class Rng>
SmcResult EstimateDirectSmc(const ShadingPoint& sp, ImageView<const float> map, ImageView<const float> prev,
                            SmcPoint s, const SmcParams& p, bool reinit, Visible&& visible, Rng&& rng,
                            SmcStats* stats = nullptr, int* shadow_rays = nullptr, EnvSampling env = {},
                            const ShadingPoint* previous = nullptr) {
  const Proposal q{p.source, env, p.points};
  Vec3 v[kMaxSmcParticles];  // each particle's L f cos at t, from Propagate or Initialise
  bool fresh = reinit || !*s.valid || prev.empty();
  if (!fresh && !smc_detail::Propagate(sp, previous ? *previous : sp, map, prev, q, s, p, rng, stats, v)) {
    fresh = true;
    if (stats) ++stats->reinit_ratio;
  }
  if (fresh) {
    if (stats) ++stats->initialised;
    if (!smc_detail::Initialise(sp, map, q, s, p, rng, v)) return {};
  }
  Vec3 vis{}, unocc{};
  {
    ShadowRayQueue shadows(visible, sp.position, &vis, shadow_rays);
    for (int i = 0; i < p.particles; ++i) {
      if (!(s.weight[i] > 0)) continue;
      const float g = Luminance(v[i]);
      if (!(g > 0)) continue;
      const Vec3 h = v[i] * (s.weight[i] / g);
      unocc = unocc + h;
      shadows.Add(s.dir[i], h);
    }
  }
  return {vis * *s.z, unocc * *s.z};
}

}  // namespace vbl::render
