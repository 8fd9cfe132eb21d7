// One frame of vbl-render on the CPU: camera rays through an n x n grid per pixel (box filter),
// Embree closest hits; objects shaded by the chosen estimator with Embree shadow rays; the ground
// (shadow catcher) shaded twice with the same samples, with and without the objects' shadows;
// pixels whose rays hit nothing are left to the plate (not shaded). Composited by differential
// rendering (ALGORITHMS.md §11):
//   C = a L_obj + (1 - a) B + (L_ground_with - L_ground_without),   clamped at 0,
// with a the pixel's object coverage and the ground terms averaged over the pixel's samples.
// Estimators: mis, brdf, env (MIS with one technique), bis, smc (particles kept per camera sample
// across frames in an SmcField), reference (MIS with `reference_samples` of each technique, for
// benchmarks). With target_error E > 0 a pixel is shaded in rounds (each one estimate per camera
// sample) until the standard error of its mean luminance is below E x the mean, at least
// kMinRounds and at most max_rounds rounds.
#pragma once

#include <cstdint>

#include "core/image.h"
#include "render/cpu/camera_hits_cache.h"
#include "render/cpu/embree_scene.h"
#include "render/direct_light.h"
#include "render/env_cosine_tables.h"
#include "render/envmap_sampling.h"
#include "render/smc.h"

namespace vbl::render {

enum class Estimator { kMis, kBsdf, kEnv, kBis, kSmc, kReference };
Estimator ParseEstimator(const std::string& name);
const char* EstimatorName(Estimator e);
CandidateSource ParseCandidateSource(const std::string& name);  // brdf, env, mix

struct RenderOptions {
  Estimator estimator = Estimator::kMis;
  MisCounts mis;                // N_rho, N_L (the paper's 15, 15)
  BisCounts bis;                // M, N (the paper's 400, 20)
  SmcParams smc;                // N particles, K bridges, ... (the paper's 8, 3)
  int reference_samples = 256;  // per technique, for `reference`
  float target_error = 0;       // relative standard error per pixel; 0: one round
  int max_rounds = 64;
  int samples_per_axis = 1;     // R = n^2 camera samples per pixel
  std::uint64_t seed = 1;
  // MIS pools its shadow rays across a tile's pixels into full packets (one round only); false
  // traces them per shading point. The images are the same to the bit (test
  // RenderFrame.PooledShadowRaysGiveTheSameImage): a switch for that test and for benchmarks.
  bool pool_shadow_rays = true;
  // MIS and env take their map draws from a pool drawn once a frame (render/env_sample_pool.h)
  // where the points are stratified and N_L <= EnvSamplePool::kMaxBlock; false: each point
  // draws its own (as the reference always does).
  bool share_map_draws = true;
  // Shadow rays that miss the sphere bounding every object and do not head for the ground (most
  // of a shadow catcher's rays) are visible without tracing (EmbreeScene::MayBlock: the same
  // answer); false traces every ray. FrameLayers::shadow_rays counts the traced ones.
  bool skip_unblockable_rays = true;
  // MIS and env draw from the map for the point's normal (EnvFrame::cosine: radiance x a bound
  // of the cosine) where the frame has those tables; false: the map's own tables (or the pool),
  // as the reference always does. With share_map_draws, one camera sample a pixel and one round,
  // they come from the bins' shared draws (render/env_bin_pools.h), else each point's own.
  bool cosine_map_draws = true;
  // SMC: a camera sample's particles follow the surface point it saw when the camera or the
  // object moves (render/cpu/smc_reprojection.h); false: only a point that stayed put in its
  // sample keeps them (every point of a moving camera is drawn afresh).
  bool smc_follow_points = true;
};

struct FrameLayers {
  ImageF object;      // RGBA: the objects' radiance and coverage
  ImageF shadow;      // RGB: L_ground_with - L_ground_without (<= 0 in shadows)
  ImageF composite;   // RGB over the plate (empty without a plate)
  std::int64_t shaded_pixels = 0, shadow_rays = 0, camera_rays = 0, rounds = 0;  // shadow rays traced
  SmcStats smc;
};

inline constexpr int kMinRounds = 16;

// The environment of one frame: the map, its sampling tables and, for SMC, the previous frame's
// map (empty when there is none: the particles are then drawn afresh).
struct EnvFrame {
  ImageView<const float> map;
  EnvSampling sampler;  // CDF or alias tables of `map`
  ImageView<const float> prev;
  // `map`'s draws per normal bin, where built: from the same map as `sampler` (their densities
  // combine the two; only the sizes are checked here).
  const EnvCosineTables* cosine = nullptr;
};

// `smc` carries the particles from frame to frame (needed for Estimator::kSmc; it is reset when
// its size does not match the image or `frame` does not follow its last frame). `camera_hits`,
// where given, keeps the camera samples' directions and first hits from frame to frame for a
// scene that does not move (the same image; render/cpu/camera_hits_cache.h).
FrameLayers RenderFrame(const Scene& scene, const EmbreeScene& rt, const EnvFrame& env,
                        ImageView<const float> plate, const RenderOptions& options, int frame,
                        SmcField* smc = nullptr, CameraHitsCache* camera_hits = nullptr);

}  // namespace vbl::render
