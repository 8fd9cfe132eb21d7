// One frame of vbl-render on the CPU: camera rays through an n x n grid per pixel (box filter),
// Embree closest hits; objects shaded by the chosen estimator with Embree shadow rays; the ground
// (shadow catcher) shaded twice with the same samples, with and without the objects' shadows;
// pixels whose rays hit nothing are left to the plate (not shaded). Composited by differential
// rendering (ALGORITHMS.md §11):
//   C = a L_obj + (1 - a) B + (L_ground_with - L_ground_without),   clamped at 0,
// with a the pixel's object coverage and the ground terms averaged over the pixel's samples.
#pragma once

#include <cstdint>

#include "core/image.h"
#include "render/cpu/embree_scene.h"
#include "render/direct_light.h"
#include "render/envmap_sampling.h"

namespace vbl::render {

enum class Estimator { kMis, kBsdf, kEnv, kBis };
Estimator ParseEstimator(const std::string& name);
const char* EstimatorName(Estimator e);

struct RenderOptions {
  Estimator estimator = Estimator::kMis;
  MisCounts mis;                // N_rho, N_L (the paper's 15, 15)
  BisCounts bis;                // M, N (the paper's 400, 20)
  int samples_per_axis = 1;     // R = n^2 camera samples per pixel
  std::uint64_t seed = 1;
};

struct FrameLayers {
  ImageF object;      // RGBA: the objects' radiance and coverage
  ImageF shadow;      // RGB: L_ground_with - L_ground_without (<= 0 in shadows)
  ImageF composite;   // RGB over the plate (empty without a plate)
  std::int64_t shaded_pixels = 0, shadow_rays = 0, camera_rays = 0;
};

FrameLayers RenderFrame(const Scene& scene, const EmbreeScene& rt, ImageView<const float> env,
                        const EnvCdfSampler& sampler, ImageView<const float> plate,
                        const RenderOptions& options, int frame);

}  // namespace vbl::render
