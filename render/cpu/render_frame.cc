#include "render/cpu/render_frame.h"

#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <optional>
#include <vector>

#include "core/error.h"
#include "render/cpu/smc_reprojection.h"
#include "render/cpu/surface_at_hit.h"
#include "render/random.h"

namespace vbl::render {

Estimator ParseEstimator(const std::string& name) {
  if (name == "mis") return Estimator::kMis;
  if (name == "brdf" || name == "bsdf") return Estimator::kBsdf;
  if (name == "env") return Estimator::kEnv;
  if (name == "bis") return Estimator::kBis;
  if (name == "smc") return Estimator::kSmc;
  if (name == "reference") return Estimator::kReference;
  Fail("unknown estimator '{}' (allowed: mis, brdf, env, bis, smc, reference)", name);
}

const char* EstimatorName(Estimator e) {
  switch (e) {
    case Estimator::kMis: return "mis";
    case Estimator::kBsdf: return "brdf";
    case Estimator::kEnv: return "env";
    case Estimator::kBis: return "bis";
    case Estimator::kSmc: return "smc";
    case Estimator::kReference: return "reference";
  }
  return "?";
}

CandidateSource ParseCandidateSource(const std::string& name) {
  if (name == "brdf" || name == "bsdf") return CandidateSource::kBsdf;
  if (name == "env") return CandidateSource::kEnv;
  if (name == "mix") return CandidateSource::kMix;
  Fail("unknown candidate source '{}' (allowed: brdf, env, mix)", name);
}

namespace {

struct ShadedSample {
  Vec3 object, with, without;  // object radiance; ground with and without the objects' shadows
  bool covered = false, hit = false;
};

// The estimators' visibility test: one ray, or a batch (an origin per ray) as an Embree packet.
struct EmbreeShadowRays {
  const EmbreeScene& rt;
  bool skip_unblockable;  // rays that miss every object's bounds (and the ground) are not traced
  bool MayBlock(Vec3 p, Vec3 d) const { return !skip_unblockable || rt.MayBlock(p, d); }
  bool operator()(Vec3 p, Vec3 d) const { return rt.Visible(p, d); }
  void BatchFrom(const Vec3* p, const Vec3* d, int n, bool* out) const { rt.VisibleBatch(p, d, n, out); }
};

// A pixel of a tile whose samples wait for pooled shadow rays: its samples are slots
// [first, first + count) of the tile's buffer.
struct PendingPixel {
  int x, y, covered;
  std::size_t first, count;
  int rays;
};

void AddStats(SmcStats& a, const SmcStats& b) {
  a.carried += b.carried;
  a.lost += b.lost;
  a.initialised += b.initialised;
  a.reinit_ratio += b.reinit_ratio;
  a.resampled += b.resampled;
  a.moves += b.moves;
  a.accepted += b.accepted;
  a.min_ess_fraction = std::min(a.min_ess_fraction, b.min_ess_fraction);
}

// Refuses what RenderFrame cannot render, naming it: a plate or tables of the wrong size, a
// sample count or an estimator's parameters out of range.
void CheckFrameInputs(const Scene& scene, const EnvFrame& env, ImageView<const float> plate, const RenderOptions& o,
                      const SmcField* smc) {
  const int w = scene.camera.width, h = scene.camera.height, n = o.samples_per_axis;
  const bool use_smc = o.estimator == Estimator::kSmc;
  if (!plate.empty() && (plate.width() != w || plate.height() != h)) {
    Fail("the plate is {}x{} but the camera is {}x{}", plate.width(), plate.height(), w, h);
  }
  if (!env.sampler) Fail("RenderFrame: no sampling tables for the map");
  if (env.sampler.width() != env.map.width() || env.sampler.height() != env.map.height()) {
    Fail("RenderFrame: the sampling tables are {}x{} but the map is {}x{}", env.sampler.width(), env.sampler.height(),
         env.map.width(), env.map.height());
  }
  if (n < 1 || n > 16) Fail("camera samples per pixel {}: must be 1 .. 256 (n x n, n <= 16)", n * n);
  if (use_smc && smc == nullptr) Fail("RenderFrame: the smc estimator needs particle state");
  if (use_smc && (o.smc.particles < 1 || o.smc.particles > kMaxSmcParticles)) {
    Fail("smc particles {}: must be 1 .. {}", o.smc.particles, kMaxSmcParticles);
  }
  if (o.bis.candidates < 1 || o.bis.candidates > kMaxCandidates || o.smc.init_candidates < 1 ||
      o.smc.init_candidates > kMaxCandidates) {
    Fail("BIS candidates M must be 1 .. {}", kMaxCandidates);
  }
  if (env.cosine && (env.cosine->width() != env.map.width() || env.cosine->height() != env.map.height())) {
    Fail("RenderFrame: the per-normal tables are {}x{} but the map is {}x{}", env.cosine->width(),
         env.cosine->height(), env.map.width(), env.map.height());
  }
}

// SMC's state follows the frames: sized for this frame, the meshes' transforms at it, and true
// where every point starts over (a gap, a new size, light that moved or appeared).
bool BeginSmcFrame(const Scene& scene, const EnvFrame& env, const RenderOptions& o, int frame, SmcField& smc,
                   std::vector<ObjectTransform>* transforms) {
  const CameraCalibration& cam = scene.camera;
  const int n = o.samples_per_axis;
  const std::size_t points = std::size_t(cam.width) * cam.height * n * n;
  if (smc.size() != points || smc.particles() != o.smc.particles) smc.Reset(points, o.smc.particles);
  bool reinit_all = env.prev.empty() || smc.last_frame != frame - 1 ||
                    ChangedLightFraction(env.prev, env.map, o.smc.light_change_ratio) > o.smc.new_light_fraction;
  for (const Mesh& m : scene.meshes) transforms->push_back(m.TransformAt(frame));
  smc.BeginFrame(cam, *transforms);
  reinit_all = reinit_all || smc.previous_transforms.size() != scene.meshes.size();
  smc.last_frame = frame;
  return reinit_all;
}

// The estimator's sample counts: MIS's, one technique's alone, or the reference's; and the map's
// draws per normal bin where the frame has them.
MisCounts EstimatorCounts(const RenderOptions& o, const EnvFrame& env) {
  MisCounts mis = o.mis;
  if (o.estimator == Estimator::kBsdf) mis.light = 0;
  if (o.estimator == Estimator::kEnv) mis.bsdf = 0;
  if (o.estimator == Estimator::kReference) mis.bsdf = mis.light = o.reference_samples;
  const bool draws_map = o.estimator == Estimator::kMis || o.estimator == Estimator::kEnv;
  if (o.cosine_map_draws && env.cosine && draws_map && mis.light > 0) mis.cosine = env.cosine;
  return mis;
}

// The frame's shared map draws, a new scramble each frame: a pool per normal bin, shared by all
// the bin's points (2^11 draws for one camera sample a pixel, more for more, up to 2^14, so that
// a pixel's samples rarely pick the same block), and the map's own pool for the points that do
// not draw per normal. Rounds (--target-error) draw their own: up to 64 rounds of a pixel would
// pick the same blocks again, and their spread would no longer be the error.
void ShareMapDraws(const Scene& scene, const EnvFrame& env, const RenderOptions& o, int frame, int max_rounds,
                   MisCounts* mis, std::optional<EnvBinPools>* bin_draws, EnvSamplePool* map_draws) {
  const std::uint64_t draws_seed = o.seed * 0xD1B54A32D192ED03ull + std::uint64_t(std::int64_t(frame));
  const int n = o.samples_per_axis;
  if (mis->cosine && o.share_map_draws && max_rounds == 1 && EnvBinPools::Serves(mis->points, mis->light)) {
    bin_draws->emplace(*env.cosine, env.sampler, draws_seed, EnvBinPools::ForSamplesPerPixel(n * n));
    mis->bin_pools = &**bin_draws;
  }
  const bool draws_map = o.estimator == Estimator::kMis || o.estimator == Estimator::kEnv;
  const bool all_per_normal = mis->cosine && std::all_of(scene.meshes.begin(), scene.meshes.end(), [](const Mesh& m) {
                                return !m.textured() && DrawsPerNormal(m.material);  // an asset's are glTF's
                              });  // the ground is Lambert
  if (!all_per_normal && o.share_map_draws && draws_map && EnvSamplePool::Serves(mis->points, mis->light)) {
    map_draws->Build(env.sampler, draws_seed);
    mis->pool = map_draws;
  }
}

// The differential composite: the object over the plate where it covers it, plus the shadow.
void CompositeIntoPlate(ImageView<const float> plate, FrameLayers& out) {
  for (int y = 0; y < plate.height(); ++y)
    for (int x = 0; x < plate.width(); ++x) {
      const float* po = out.object.view().Pixel(x, y);
      const float* ps = out.shadow.view().Pixel(x, y);
      const float* b = plate.Pixel(x, y);
      float* c = out.composite.view().Pixel(x, y);
      for (int k = 0; k < 3; ++k) c[k] = std::max(0.0f, po[k] + (1 - po[3]) * b[k] + ps[k]);
    }
}

}  // namespace

FrameLayers RenderFrame(const Scene& scene, const EmbreeScene& rt, const EnvFrame& env,
                        ImageView<const float> plate, const RenderOptions& o, int frame, SmcField* smc,
                        CameraHitsCache* camera_hits) {
  const CameraCalibration& cam = scene.camera;
  const int w = cam.width, h = cam.height, n = o.samples_per_axis;
  CheckFrameInputs(scene, env, plate, o, smc);
  const bool use_smc = o.estimator == Estimator::kSmc;
  const Vec3 origin{float(cam.position_m[0]), float(cam.position_m[1]), float(cam.position_m[2])};
  // The angle a camera sample spans (its cone's spread, for the textures' level of detail).
  const float cone_spread = float(1.0 / (std::max(1e-9, cam.Resolved().fy) * n));
  FrameLayers out;
  out.object = ImageF(w, h, 4, 0.0f);
  out.shadow = ImageF(w, h, 3, 0.0f);
  if (!plate.empty()) out.composite = ImageF(w, h, 3, 0.0f);

  std::vector<ObjectTransform> transforms;  // the meshes' at this frame (SMC)
  const bool smc_reinit_all = use_smc && BeginSmcFrame(scene, env, o, frame, *smc, &transforms);
  // Where a camera sample's surface point was in the previous frame: moved back by its mesh's
  // motion, projected with the previous camera onto the sample grid; the sample there if it saw
  // the same surface (the same mesh, within 1.5 sample footprints, a normal within 25 degrees).
  const SmcReprojection reproject =
      use_smc && !smc_reinit_all ? SmcReprojection(scene, *smc, transforms, w, h, n, o.smc_follow_points) : SmcReprojection();
  const int max_rounds = o.target_error > 0 && !use_smc ? std::max(kMinRounds, o.max_rounds) : 1;
  MisCounts mis = EstimatorCounts(o, env);
  std::optional<EnvBinPools> bin_draws;
  EnvSamplePool map_draws;
  ShareMapDraws(scene, env, o, frame, max_rounds, &mis, &bin_draws, &map_draws);

  tbb::combinable<std::int64_t> shaded, shadow_rays, rounds_done;
  tbb::combinable<SmcStats> smc_stats;
  const EmbreeShadowRays visible{rt, o.skip_unblockable_rays};
  const ImageView<const float> map = env.map;
  const EnvSampling sampler = env.sampler;

  // MIS (and its one-technique forms, and the reference) pools its shadow rays across a tile's
  // pixels into full packets, where a pixel's estimate is not needed before the tile ends (one
  // round; --target-error decides after each round).
  const bool pool_rays = o.pool_shadow_rays && !use_smc && o.estimator != Estimator::kBis && max_rounds == 1;
  using Pool = PooledShadowRays<const EmbreeShadowRays>;

  // One estimate for the camera sample (i, j) of pixel (x, y), into s. With a pool, the visible
  // terms (s.object, s.with) are complete only after pool->Flush().
  auto shade = [&](const Hit& hit, Vec3 d, std::size_t point, Pcg32& rng, int& rays, SmcStats& stats, Pool* pool,
                   ShadedSample& s) {
    s = ShadedSample{};
    s.hit = true;
    ShadingPoint sp;
    sp.position = hit.position + hit.normal * 1e-4f;
    sp.normal = hit.normal;
    sp.wo = -d;
    const bool ground = hit.geometry == rt.ground_id();
    Vec3 emission{};
    if (ground) {
      sp.material.kind = MaterialKind::kLambert;
      sp.material.kd = scene.ground->albedo;
    } else {
      s.covered = true;
      const Mesh& mesh = scene.meshes[std::size_t(hit.geometry)];
      if (mesh.textured()) {
        const SurfaceSample surface = SurfaceAtHit(mesh, hit, d, cone_spread);
        sp.material = surface.material;
        sp.normal = surface.normal;
        emission = surface.emission;
        // Off the geometric normal: a bent shading normal must not move the shadow rays'
        // origin into the surface.
        sp.position = hit.position + hit.geometric * 1e-4f;
      } else {
        sp.material = mesh.material;
      }
    }
    s.object = emission;
    if (use_smc) {
      ShadingPoint before = sp;  // the surface point at t-1: the particles' target there
      bool carried = false;
      if (const std::optional<std::size_t> j = reproject.Find(hit, point, *smc, &before.normal, &before.wo)) {
        smc->Carry(*j, point);
        carried = true;
      }
      ++(carried ? stats.carried : stats.lost);
      SmcPoint state = smc->Point(point);
      *state.key = hit.position;
      *state.normal = sp.normal;
      *state.wo = sp.wo;
      *state.geometry = hit.geometry;
      const SmcResult r = EstimateDirectSmc(sp, map, env.prev, state, o.smc, !carried, visible, rng, &stats, &rays,
                                            sampler, carried ? &before : nullptr);
      (ground ? s.with : s.object) = (ground ? s.with : s.object) + r.visible;
      s.without = ground ? r.unoccluded : Vec3{};
      return;
    }
    // On the ground both terms come from the same samples: their difference (the shadow) is then
    // free of the shading noise they share.
    if (pool) {
      const Vec3 unoccluded =
          EstimateDirectMisPooled(sp, map, sampler, mis, *pool, ground ? &s.with : &s.object, rng, &rays, ground);
      if (ground) s.without = unoccluded;
    } else if (ground) {
      const DirectPair r = EstimateDirectMisPair(sp, map, sampler, mis, visible, rng, &rays);
      s.with = r.visible;
      s.without = r.unoccluded;
    } else {
      s.object = s.object + (o.estimator == Estimator::kBis ? EstimateDirectBis(sp, map, sampler, o.bis, visible, rng, false, &rays)
                                                 : EstimateDirectMis(sp, map, sampler, mis, visible, rng, &rays));
    }
  };

  // A pixel's result: the sums of its rounds' samples (obj, with, without over n * n * rounds).
  auto write_pixel = [&](int x, int y, int covered, Vec3 obj, Vec3 with, Vec3 without, int rounds) {
    const float inv = 1.0f / float(n * n * rounds);
    float* po = out.object.view().Pixel(x, y);
    po[0] = obj.x * inv;
    po[1] = obj.y * inv;
    po[2] = obj.z * inv;
    po[3] = float(covered) / float(n * n);
    float* ps = out.shadow.view().Pixel(x, y);
    ps[0] = (with.x - without.x) * inv;
    ps[1] = (with.y - without.y) * inv;
    ps[2] = (with.z - without.z) * inv;
  };

  // Camera rays are traced for `chunk` pixels of a row at a time: kCameraBatch samples, or one
  // pixel's n x n. Tiles span whole 16-pixel columns (the range is over column blocks): split
  // down to any width, TBB's tiles were often 10 or 20 pixels wide, and a fifth of the camera
  // rays were traced one by one, left over from a packet.
  const PixelDirections pixel_direction(cam);
  constexpr int kCameraBatch = 16 * 16, kColumns = 16;
  const std::size_t per_pixel = std::size_t(n * n);
  const int chunk = std::max(1, kCameraBatch / (n * n));
  const int column_blocks = (w + kColumns - 1) / kColumns;
  // The camera samples of a chunk of row y from x0 to x1 (at most `chunk` pixels).
  auto trace_camera = [&](int y, int x0, int x1, Vec3* dirs, Hit* hits) {
    int m = 0;
    for (int x = x0; x < x1; ++x)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) dirs[m++] = pixel_direction(x + (i + 0.5) / n, y + (j + 0.5) / n);
    rt.IntersectBatch(origin, dirs, m, hits);
  };
  // A still scene's camera samples, traced once where the caller keeps them across frames.
  const bool cached = camera_hits != nullptr && !scene.animated();
  if (cached && !camera_hits->Holds(rt, cam, n)) {
    camera_hits->Reset(rt, cam, n);
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y)
        for (int x0 = 0; x0 < w; x0 += chunk) {
          const std::size_t first = (std::size_t(y) * std::size_t(w) + std::size_t(x0)) * per_pixel;
          trace_camera(y, x0, std::min(x0 + chunk, w), camera_hits->directions() + first, camera_hits->hits() + first);
        }
    });
  }
  const tbb::blocked_range2d<int> tiles(0, h, 16, 0, column_blocks, 1);
  tbb::parallel_for(tiles, [&](const tbb::blocked_range2d<int>& tile) {
    const int tile_x0 = tile.cols().begin() * kColumns, tile_x1 = std::min(w, tile.cols().end() * kColumns);
    SmcStats& stats = smc_stats.local();
    std::int64_t tile_shaded = 0, tile_rays = 0, tile_rounds = 0;  // into the totals once a tile
    Hit hits[kCameraBatch];
    Vec3 dirs[kCameraBatch];
    // With pooled rays the samples of up to kPendingSlots / (n * n) pixels wait here until their
    // last packet is traced (TBB's ranges can be far larger than the 16 x 16 grain). Reserved
    // once, so the pool's targets never move.
    constexpr std::size_t kPendingSlots = 4096;
    const std::size_t capacity = std::max(kPendingSlots, per_pixel);
    std::vector<ShadedSample> slots;
    std::vector<PendingPixel> pending;
    Pool pool(visible);  // after the slots: destroyed (and flushed) before them
    if (pool_rays) {
      slots.reserve(capacity);
      pending.reserve(capacity);
    }
    // The pooled pixels: their last rays, then their sums in the order they were shaded.
    auto finish_pending = [&] {
      pool.Flush();
      for (const PendingPixel& p : pending) {
        Vec3 r_obj{}, r_with{}, r_without{};
        for (std::size_t i = p.first; i < p.first + p.count; ++i) {
          r_obj = r_obj + slots[i].object;
          r_with = r_with + slots[i].with;
          r_without = r_without + slots[i].without;
        }
        ++tile_shaded;
        tile_rays += p.rays;
        ++tile_rounds;
        write_pixel(p.x, p.y, p.covered, Vec3{} + r_obj, Vec3{} + r_with, Vec3{} + r_without, 1);
      }
      pending.clear();
      slots.clear();
    };
    for (int y = tile.rows().begin(); y < tile.rows().end(); ++y) {
      for (int x0 = tile_x0; x0 < tile_x1; x0 += chunk) {
        const int x1 = std::min(x0 + chunk, tile_x1);
        // Camera rays once per pixel (rounds reuse the hits), a run of pixels at a time: they
        // share the origin and nearly the direction, so Embree's packets trace them for less.
        const Vec3* chunk_dirs = dirs;
        const Hit* chunk_hits = hits;
        if (cached) {
          const std::size_t first = (std::size_t(y) * std::size_t(w) + std::size_t(x0)) * per_pixel;
          chunk_dirs = camera_hits->directions() + first;
          chunk_hits = camera_hits->hits() + first;
        } else {
          trace_camera(y, x0, x1, dirs, hits);
        }
        for (int x = x0; x < x1; ++x) {
          const Hit* pixel_hits = chunk_hits + std::size_t(x - x0) * per_pixel;
          const Vec3* pixel_dirs = chunk_dirs + std::size_t(x - x0) * per_pixel;
          Pcg32 rng(o.seed * 0x9E3779B97F4A7C15ull + std::uint64_t(std::int64_t(frame)),
                    std::uint64_t(y) * std::uint64_t(w) + std::uint64_t(x));
          int any = 0, covered = 0;
          for (std::size_t k = 0; k < per_pixel; ++k) {
            any += pixel_hits[k].hit;
            covered += pixel_hits[k].hit && pixel_hits[k].geometry != rt.ground_id();
          }
          if (any == 0) continue;  // plate only: nothing to shade
          const std::size_t first_point = (std::size_t(y) * std::size_t(w) + std::size_t(x)) * std::size_t(n * n);
          if (pool_rays) {
            if (slots.size() + per_pixel > capacity) finish_pending();
            PendingPixel& p = pending.emplace_back(PendingPixel{x, y, covered, slots.size(), 0, 0});
            for (int k = 0; k < n * n; ++k) {
              if (!pixel_hits[k].hit) continue;
              shade(pixel_hits[k], pixel_dirs[k], first_point + std::size_t(k), rng, p.rays, stats, &pool,
                    slots.emplace_back());
            }
            p.count = slots.size() - p.first;
            continue;
          }
          Vec3 obj{}, with{}, without{};
          double sum = 0, sum2 = 0;
          int rays = 0, round = 0;
          while (round < max_rounds) {
            Vec3 r_obj{}, r_with{}, r_without{};
            for (int k = 0; k < n * n; ++k) {
              if (!pixel_hits[k].hit) continue;
              ShadedSample s;
              shade(pixel_hits[k], pixel_dirs[k], first_point + std::size_t(k), rng, rays, stats, nullptr, s);
              r_obj = r_obj + s.object;
              r_with = r_with + s.with;
              r_without = r_without + s.without;
            }
            obj = obj + r_obj;
            with = with + r_with;
            without = without + r_without;
            ++round;
            if (max_rounds == 1) break;
            const double v = Luminance(r_obj + r_with);
            sum += v;
            sum2 += v * v;
            if (round >= kMinRounds) {
              const double mean = sum / round;
              const double var = std::max(0.0, (sum2 - sum * mean) / (round - 1));
              if (std::sqrt(var / round) <= o.target_error * std::fabs(mean)) break;
            }
          }
          ++tile_shaded;
          tile_rays += rays;
          tile_rounds += round;
          write_pixel(x, y, covered, obj, with, without, round);
        }
      }
    }
    finish_pending();
    shaded.local() += tile_shaded;
    shadow_rays.local() += tile_rays;
    rounds_done.local() += tile_rounds;
  });
  if (!plate.empty()) CompositeIntoPlate(plate, out);
  out.shaded_pixels = shaded.combine(std::plus<>());
  out.shadow_rays = shadow_rays.combine(std::plus<>());
  out.rounds = rounds_done.combine(std::plus<>());
  out.camera_rays = std::int64_t(w) * h * n * n;
  smc_stats.combine_each([&](const SmcStats& s) { AddStats(out.smc, s); });
  return out;
}

}  // namespace vbl::render
