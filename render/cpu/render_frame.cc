#include "render/cpu/render_frame.h"

#include <tbb/blocked_range2d.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "core/error.h"
#include "render/random.h"

namespace vbl::render {

Estimator ParseEstimator(const std::string& name) {
  if (name == "mis") return Estimator::kMis;
  if (name == "brdf" || name == "bsdf") return Estimator::kBsdf;
  if (name == "env") return Estimator::kEnv;
  if (name == "bis") return Estimator::kBis;
  Fail("unknown estimator '{}' (allowed: mis, brdf, env, bis)", name);
}

const char* EstimatorName(Estimator e) {
  switch (e) {
    case Estimator::kMis: return "mis";
    case Estimator::kBsdf: return "brdf";
    case Estimator::kEnv: return "env";
    case Estimator::kBis: return "bis";
  }
  return "?";
}

FrameLayers RenderFrame(const Scene& scene, const EmbreeScene& rt, ImageView<const float> env,
                        const EnvCdfSampler& sampler, ImageView<const float> plate,
                        const RenderOptions& o, int frame) {
  const CameraCalibration& cam = scene.camera;
  const int w = cam.width, h = cam.height, n = o.samples_per_axis;
  if (!plate.empty() && (plate.width() != w || plate.height() != h)) {
    Fail("the plate is {}x{} but the camera is {}x{}", plate.width(), plate.height(), w, h);
  }
  const Vec3 origin{float(cam.position_m[0]), float(cam.position_m[1]), float(cam.position_m[2])};
  FrameLayers out;
  out.object = ImageF(w, h, 4, 0.0f);
  out.shadow = ImageF(w, h, 3, 0.0f);
  if (!plate.empty()) out.composite = ImageF(w, h, 3, 0.0f);
  MisCounts mis = o.mis;
  if (o.estimator == Estimator::kBsdf) mis.light = 0;
  if (o.estimator == Estimator::kEnv) mis.bsdf = 0;
  tbb::combinable<std::int64_t> shaded, shadow_rays;
  const auto visible = [&](Vec3 p, Vec3 d) { return rt.Visible(p, d); };
  const auto always = [](Vec3, Vec3) { return true; };
  tbb::parallel_for(tbb::blocked_range2d<int>(0, h, 16, 0, w, 16), [&](const tbb::blocked_range2d<int>& tile) {
    for (int y = tile.rows().begin(); y < tile.rows().end(); ++y) {
      for (int x = tile.cols().begin(); x < tile.cols().end(); ++x) {
        Pcg32 rng(o.seed * 0x9E3779B97F4A7C15ull + std::uint64_t(frame),
                  std::uint64_t(y) * std::uint64_t(w) + std::uint64_t(x));
        Vec3 obj{}, with{}, without{};
        int covered = 0, any = 0;
        int rays = 0;
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < n; ++i) {
            const Vec3 d = cam.PixelDirection(x + (i + 0.5) / n, y + (j + 0.5) / n);
            const Hit hit = rt.Intersect(origin, d);
            if (!hit.hit) continue;
            ++any;
            ShadingPoint sp;
            sp.position = hit.position + hit.normal * 1e-4f;
            sp.normal = hit.normal;
            sp.wo = -d;
            if (hit.geometry == rt.ground_id()) {
              sp.material.kind = MaterialKind::kLambert;
              sp.material.kd = scene.ground->albedo;
              // The same random numbers for both terms: their difference (the shadow) is then
              // free of the shading noise they share.
              Pcg32 twin = rng;
              with = with + EstimateDirectMis(sp, env, sampler, mis, visible, rng, &rays);
              without = without + EstimateDirectMis(sp, env, sampler, mis, always, twin);
            } else {
              ++covered;
              sp.material = scene.meshes[std::size_t(hit.geometry)].material;
              obj = obj + (o.estimator == Estimator::kBis
                               ? EstimateDirectBis(sp, env, o.bis, visible, rng, false, &rays)
                               : EstimateDirectMis(sp, env, sampler, mis, visible, rng, &rays));
            }
          }
        }
        if (any == 0) continue;  // plate only: nothing to shade
        shaded.local() += 1;
        shadow_rays.local() += rays;
        const float inv = 1.0f / float(n * n);
        float* po = out.object.view().Pixel(x, y);
        po[0] = obj.x * inv;
        po[1] = obj.y * inv;
        po[2] = obj.z * inv;
        po[3] = covered * inv;
        float* ps = out.shadow.view().Pixel(x, y);
        ps[0] = (with.x - without.x) * inv;
        ps[1] = (with.y - without.y) * inv;
        ps[2] = (with.z - without.z) * inv;
      }
    }
  });
  if (!plate.empty()) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const float* po = out.object.view().Pixel(x, y);
        const float* ps = out.shadow.view().Pixel(x, y);
        const float* b = plate.Pixel(x, y);
        float* c = out.composite.view().Pixel(x, y);
        for (int k = 0; k < 3; ++k) c[k] = std::max(0.0f, po[k] + (1 - po[3]) * b[k] + ps[k]);
      }
  }
  out.shaded_pixels = shaded.combine(std::plus<>());
  out.shadow_rays = shadow_rays.combine(std::plus<>());
  out.camera_rays = std::int64_t(w) * h * n * n;
  return out;
}

}  // namespace vbl::render
