// The CPU renderer end to end: Embree hits, shading, shadows, compositing, scene files.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>

#include "core/calibration_files.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "render/cpu/embree_scene.h"
#include "render/cpu/render_frame.h"
#include "render/random.h"
#include "render/render_sequence.h"
#include "render/mesh_import.h"
#include "render/scene.h"
#include "tests/test_util.h"

namespace vbl::render {
namespace {

using test::ErrorOf;

CameraCalibration Camera(int w = 64, int h = 48) {
  CameraCalibration c;
  c.width = w;
  c.height = h;
  c.fov_y_deg = 40;
  c.position_m[1] = 1;  // 1 m above the ground, looking along -Z
  return c;
}

Scene SphereScene(bool ground) {
  Scene s;
  s.camera = Camera();
  Mesh m = MakeSphere({0, 1, -4}, 0.8f, 96);
  m.material.kd = {0.5f, 0.5f, 0.5f};
  s.meshes.push_back(m);
  if (ground) s.ground = Ground{0.0f, {0.4f, 0.4f, 0.4f}};
  return s;
}

// Constant map L, Lambert albedo a: every object pixel is a L — exactly with cosine sampling —
// except that near the silhouette a sample grazing the interpolated normal's horizon can dip
// below the tessellated surface and hit the next facet (a real occlusion of the mesh).
TEST(RenderFrame, ConstantMapLambertSphereIsFlat) {
  const Scene scene = SphereScene(false);
  const EmbreeScene rt(scene);
  const ImageF env(64, 32, 3, 2.0f);
  const EnvCdfSampler sampler(env.view());
  RenderOptions o;
  o.estimator = Estimator::kBsdf;
  o.mis.bsdf = 8;
  const FrameLayers f = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, o, 1);
  int covered = 0, exact = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      const float a = f.object(x, y, 3);
      if (a < 1) continue;
      ++covered;
      exact += std::fabs(f.object(x, y, 1) - 1.0f) < 1e-4f;
      ASSERT_GE(f.object(x, y, 1), 1.0f - 1.0f / 8 - 1e-4f) << x << "," << y;
      ASSERT_LE(f.object(x, y, 1), 1.0f + 1e-4f) << x << "," << y;
    }
  EXPECT_GT(covered, 100);
  EXPECT_GT(exact, 0.95 * covered);
  EXPECT_EQ(f.object(0, 0, 3), 0.0f);  // sky corner: not shaded
}

TEST(RenderFrame, CompositeIsThePlateWhereNothingIsRendered) {
  Scene scene = SphereScene(true);
  // Behind the camera and below the ground: no object in view, and no ground point sees it (at
  // 1 m above the ground it would shade the ground by ~1e-4 of the sky, which stratified samples
  // find).
  scene.meshes[0] = MakeSphere({0, -2, 40}, 0.5f);
  const EmbreeScene rt(scene);
  const ImageF env(64, 32, 3, 1.0f);
  const EnvCdfSampler sampler(env.view());
  ImageF plate(64, 48, 3, 0.25f);
  const FrameLayers f = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, plate.view(), {}, 1);
  for (std::size_t i = 0; i < plate.pixels().size(); ++i) ASSERT_NEAR(f.composite.pixels()[i], 0.25f, 1e-6f);
}

TEST(RenderFrame, TheSphereCastsAShadowOnTheGround) {
  Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  const ImageF env(64, 32, 3, 1.0f);
  const EnvCdfSampler sampler(env.view());
  RenderOptions o;
  o.samples_per_axis = 2;
  const FrameLayers f = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, o, 1);
  // Just below the sphere (the contact region) the ground loses light; the ground's corners do not.
  double near = 0, far = 0;
  int n_near = 0, n_far = 0;
  for (int y = 40; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      if (f.object(x, y, 3) > 0) continue;
      if (x > 24 && x < 40) {
        near += f.shadow(x, y, 1);
        ++n_near;
      } else if (x < 4 || x > 60) {
        far += f.shadow(x, y, 1);
        ++n_far;
      }
    }
  ASSERT_GT(n_near, 0);
  EXPECT_LT(near / n_near, -0.01);
  EXPECT_GT(far / std::max(n_far, 1), near / n_near);
  for (float v : f.shadow.pixels()) ASSERT_LE(v, 1e-6f) << "a shadow only removes light";
}

// The estimators' packets of shadow rays answer exactly what single rays answer, for every
// batch size (a partial packet, a full one, more than one packet), from points on the ground
// around the sphere, where some directions are blocked and some are not: rays from one point,
// and rays from a point each (the pooled shadow rays of neighbouring shading points).
TEST(EmbreeScene, PacketShadowRaysAgreeWithSingleRays) {
  const Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  Pcg32 rng(11, 3);
  for (const bool one_origin : {true, false}) {
    SCOPED_TRACE(one_origin ? "one origin" : "an origin per ray");
    int blocked = 0, open = 0;
    for (int n : {1, 5, 16, 40}) {
      for (int batch_index = 0; batch_index < 200; ++batch_index) {
        std::vector<Vec3> origins(static_cast<std::size_t>(n)), dirs(static_cast<std::size_t>(n));
        for (int k = 0; k < n; ++k) {
          origins[std::size_t(k)] = one_origin && k > 0 ? origins[0] : Vec3{4 * rng() - 2, 0, -6 + 4 * rng()};
          const float z = rng(), phi = 2 * float(kPi) * rng(), r = std::sqrt(std::max(0.0f, 1 - z * z));
          dirs[std::size_t(k)] = {r * std::cos(phi), z, r * std::sin(phi)};
        }
        std::vector<char> batch(static_cast<std::size_t>(n));
        rt.VisibleBatch(origins.data(), dirs.data(), n, reinterpret_cast<bool*>(batch.data()));
        for (int k = 0; k < n; ++k) {
          const bool single = rt.Visible(origins[std::size_t(k)], dirs[std::size_t(k)]);
          ASSERT_EQ(bool(batch[std::size_t(k)]), single) << "n " << n << " batch " << batch_index << " ray " << k;
          (single ? open : blocked) += 1;
        }
      }
    }
    EXPECT_GT(blocked, 100);
    EXPECT_GT(open, 100);
  }
}

// Camera rays traced as packets hit what single rays hit: the same object, the same distance
// and normal up to rounding (Embree's packet kernels round differently), for every batch size
// (part of a packet left over, one, several), over rays that hit the sphere, the ground and
// nothing, and from behind the sphere's shading normals near its silhouette.
TEST(EmbreeScene, PacketCameraRaysAgreeWithSingleRays) {
  const Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  const Vec3 origin{0, 1, 0};
  const PixelDirections pixel(scene.camera);
  int sphere = 0, ground = 0, missed = 0;
  for (int n : {1, 7, 16, 37, 256}) {
    std::vector<Vec3> dirs;
    for (int y = 0; y < scene.camera.height; y += 3)
      for (int x = 0; x < scene.camera.width; ++x) dirs.push_back(pixel(x + 0.5, y + 0.5));
    for (std::size_t k0 = 0; k0 + std::size_t(n) <= dirs.size(); k0 += std::size_t(n)) {
      std::vector<Hit> batch(static_cast<std::size_t>(n));
      rt.IntersectBatch(origin, dirs.data() + k0, n, batch.data());
      for (int k = 0; k < n; ++k) {
        const Hit one = rt.Intersect(origin, dirs[k0 + std::size_t(k)]);
        const Hit& b = batch[std::size_t(k)];
        ASSERT_EQ(b.hit, one.hit) << "n " << n << " ray " << k0 + std::size_t(k);
        if (!one.hit) {
          ++missed;
          continue;
        }
        ASSERT_EQ(b.geometry, one.geometry);
        (one.geometry == rt.ground_id() ? ground : sphere) += 1;
        ASSERT_NEAR(b.t, one.t, 1e-5f * one.t);
        ASSERT_GT(Dot(b.normal, one.normal), 1 - 1e-5f);
        ASSERT_LT(Length(b.position - one.position), 1e-5f * one.t);
      }
    }
  }
  EXPECT_GT(sphere, 100);
  EXPECT_GT(ground, 100);
  EXPECT_GT(missed, 100);
}

// A camera ray is the pinhole's: through the image centre along the camera's -Z, through the
// middle of the top edge at half the vertical field of view from it, through the middle of the
// left edge at atan(aspect tan(fov / 2)), and through pixel centres evenly spaced on the image
// plane — here for a tilted, turned camera, whose rotation each direction carries.
TEST(EmbreeScene, PixelDirectionsAreThePinholes) {
  CameraCalibration c = Camera(64, 48);
  c.fov_y_deg = 37.5;
  c.camera_to_world = RotationY(0.7) * RotationX(-0.3);
  const PixelDirections pixel(c);
  const Vec3 axis = Normalize(c.camera_to_world * Vec3{0, 0, -1});
  auto angle = [&](Vec3 d) { return std::acos(std::clamp(double(Dot(d, axis)), -1.0, 1.0)); };
  const double half = 37.5 * kPi / 360.0;
  EXPECT_NEAR(angle(pixel(32, 24)), 0.0, 1e-3);
  EXPECT_NEAR(angle(pixel(32, 0)), half, 2e-6);
  EXPECT_NEAR(angle(pixel(32, 48)), half, 2e-6);
  EXPECT_NEAR(angle(pixel(0, 24)), std::atan(64.0 / 48.0 * std::tan(half)), 2e-6);
  // The top edge is up: the camera's +Y in the world.
  EXPECT_GT(Dot(pixel(32, 0), c.camera_to_world * Vec3{0, 1, 0}), 0.0f);
  // Pixel centres along a row are equally spaced on the image plane (distance 1 along the axis).
  const Vec3 right = c.camera_to_world * Vec3{1, 0, 0};
  auto plane_x = [&](Vec3 d) { return double(Dot(d, right)) / Dot(d, axis); };
  const double step = plane_x(pixel(1.5, 10.5)) - plane_x(pixel(0.5, 10.5));
  EXPECT_NEAR(step, 2 * std::tan(half) * 64.0 / 48.0 / 64.0, 1e-6);
  for (int x = 1; x < 64; ++x) EXPECT_NEAR(plane_x(pixel(x + 0.5, 10.5)) - plane_x(pixel(x - 0.5, 10.5)), step, 1e-6);
  // One call and many agree.
  const Vec3 a = pixel(17.25, 31.125), b = c.PixelDirection(17.25, 31.125);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.z, b.z);
}

// Pooling the shadow rays of a tile's pixels into packets changes which rays share a packet,
// not which are blocked nor the order in which a sample's values are summed: every estimator
// that pools gives the image of the per-point queue to the bit, with the same ray count, with
// the CDFs and with the alias table (whose draws take from rng), with stratified and with
// independent points. A sun texel makes shadows on the ground and on the sphere's far side.
TEST(RenderFrame, PooledShadowRaysGiveTheSameImage) {
  const Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  ImageF env(64, 32, 3, 0.5f);
  for (int c = 0; c < 3; ++c) env(20, 6, c) = 4000.0f;
  const EnvCdfSampler sampler(env.view());
  const EnvAliasSampler alias(env.view());
  auto same = [](const FrameLayers& a, const FrameLayers& b) {
    EXPECT_EQ(a.shadow_rays, b.shadow_rays);
    EXPECT_EQ(a.object.pixels(), b.object.pixels());
    EXPECT_EQ(a.shadow.pixels(), b.shadow.pixels());
  };
  for (const Estimator e : {Estimator::kMis, Estimator::kBsdf, Estimator::kEnv, Estimator::kReference}) {
    for (const int n : {1, 2, 8}) {
      for (const int variant : {0, 1, 2}) {  // CDFs; the alias table; independent points
        // 64 camera samples a pixel: the pending samples fill their buffer (4096) every 64 pixels.
        if (n == 8 && e != Estimator::kMis) continue;
        if (variant > 0 && (e != Estimator::kMis || n == 8)) continue;
        SCOPED_TRACE(testing::Message() << EstimatorName(e) << ", " << n * n << " camera samples, variant " << variant);
        RenderOptions o;
        o.estimator = e;
        o.reference_samples = 20;
        o.samples_per_axis = n;
        if (variant == 2) o.mis.points = SamplePoints::kIndependent;
        const EnvFrame frame{env.view(), variant == 1 ? EnvSampling(&alias) : EnvSampling(&sampler), {}};
        const FrameLayers pooled = RenderFrame(scene, rt, frame, {}, o, 2);
        o.pool_shadow_rays = false;
        const FrameLayers single = RenderFrame(scene, rt, frame, {}, o, 2);
        EXPECT_GT(pooled.shadow_rays, 1000);
        same(pooled, single);
        double shadow = 0;
        for (float v : pooled.shadow.pixels()) shadow += v;
        EXPECT_LT(shadow, -1.0) << "the sun casts a shadow on the ground";
      }
    }
  }
}

// The mean over a frame's pixels of each pixel's objects + shadow layers (green), and the mean and
// variance of that mean over `frames` frames of `o` (frame f seeded by f).
struct FrameMeans {
  double mean = 0, var_mean = 0;
};
FrameMeans MeanOverFrames(const Scene& scene, const EmbreeScene& rt, const EnvFrame& frame, const RenderOptions& o,
                          int frames) {
  double sum = 0, sum2 = 0;
  for (int f = 0; f < frames; ++f) {
    const FrameLayers l = RenderFrame(scene, rt, frame, {}, o, f);
    double mean = 0;
    for (int y = 0; y < l.object.height(); ++y)
      for (int x = 0; x < l.object.width(); ++x) mean += l.object(x, y, 1) + l.shadow(x, y, 1);
    mean /= double(l.object.width()) * l.object.height();
    sum += mean;
    sum2 += mean * mean;
  }
  FrameMeans m;
  m.mean = sum / frames;
  m.var_mean = std::max(0.0, (sum2 - sum * m.mean) / (frames - 1)) / frames;
  return m;
}

// The ways a frame draws from the map against each point's own draws from the map's tables: the
// frame's shared draws, the per-normal tables' own draws and the bins' pools (EnvFrame::cosine)
// give the same image in expectation. Per frame, the sphere's and the ground's mean over pixels
// (each pixel the sum of its layers) from 24 frames each way agree within 4 sigma of the frames'
// spread, for mis and env; each variant's frames differ (they are other samples). And per-normal
// tables of another map's size are refused.
TEST(RenderFrame, MapDrawVariantsGiveTheSameImageInExpectation) {
  const Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  ImageF env(64, 32, 3, 0.5f);
  for (int c = 0; c < 3; ++c) env(20, 6, c) = env(21, 6, c) = 2000.0f;
  const EnvCdfSampler sampler(env.view());
  const EnvCosineTables cosine(env.view());
  const EnvFrame frame{env.view(), EnvSampling(&sampler), {}, &cosine};
  for (const Estimator e : {Estimator::kMis, Estimator::kEnv}) {
    SCOPED_TRACE(EstimatorName(e));
    FrameMeans m[4];
    for (int variant = 0; variant < 4; ++variant) {
      RenderOptions o;
      o.estimator = e;
      o.mis = {4, 4};
      o.cosine_map_draws = variant >= 2;              // 0, 1: the map's own tables
      o.share_map_draws = variant == 1 || variant == 3;  // 1: the frame's pool, 3: the bins' pools
      m[variant] = MeanOverFrames(scene, rt, frame, o, 24);
    }
    for (int variant = 1; variant < 4; ++variant) {
      SCOPED_TRACE(variant);
      EXPECT_GT(m[variant].var_mean, 0.0);
      EXPECT_NEAR(m[variant].mean, m[0].mean, 4 * std::sqrt(m[0].var_mean + m[variant].var_mean));
    }
  }
  const ImageF other(32, 16, 3, 1.0f);
  const EnvCosineTables small(other.view());
  EXPECT_NE(ErrorOf([&] { RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}, &small}, {}, {}, 1); })
                .find("per-normal tables are 32x16"),
            std::string::npos);
}

// EmbreeScene::MayBlock is conservative: a ray it calls unblockable is visible to Embree, for
// rays from the ground, from the sphere and from around it; and it does call most of a shadow
// catcher's upward rays unblockable (else it saves nothing). Skipping them gives the same image
// to the bit, with fewer rays traced.
TEST(RenderFrame, RaysNothingCanBlockAreVisibleAndSkipped) {
  const Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  Pcg32 rng(5, 9);
  int skipped = 0, ground_up = 0;
  for (int i = 0; i < 40000; ++i) {
    const int kind = i % 3;  // a ground point, a point on the sphere, a point in the air
    Vec3 o;
    if (kind == 0) o = {8 * rng() - 4, 1e-4f, -8 * rng()};
    if (kind == 1) o = Vec3{0, 1, -4} + Normalize(Vec3{rng() - 0.5f, rng() - 0.5f, rng() - 0.5f}) * 0.8001f;
    if (kind == 2) o = {6 * rng() - 3, 3 * rng(), -8 * rng()};
    Vec3 d = Normalize(Vec3{2 * rng() - 1, 2 * rng() - 1, 2 * rng() - 1});
    if (kind == 0) d.y = std::fabs(d.y), ++ground_up;
    if (!rt.MayBlock(o, d)) {
      ++skipped;
      ASSERT_TRUE(rt.Visible(o, d)) << "kind " << kind << " o " << o.x << " " << o.y << " " << o.z;
    }
  }
  EXPECT_GT(skipped, ground_up / 2) << "most upward rays from the ground miss the sphere";

  ImageF env(64, 32, 3, 0.5f);
  for (int c = 0; c < 3; ++c) env(20, 6, c) = 4000.0f;
  const EnvCdfSampler sampler(env.view());
  const EnvFrame frame{env.view(), EnvSampling(&sampler), {}};
  for (const Estimator e : {Estimator::kMis, Estimator::kBis, Estimator::kSmc}) {
    SCOPED_TRACE(EstimatorName(e));
    RenderOptions o;
    o.estimator = e;
    SmcField smc_a, smc_b;
    const FrameLayers with_skips = RenderFrame(scene, rt, frame, {}, o, 0, &smc_a);
    o.skip_unblockable_rays = false;
    const FrameLayers traced = RenderFrame(scene, rt, frame, {}, o, 0, &smc_b);
    EXPECT_EQ(with_skips.object.pixels(), traced.object.pixels());
    EXPECT_EQ(with_skips.shadow.pixels(), traced.shadow.pixels());
    EXPECT_LT(with_skips.shadow_rays, traced.shadow_rays * 3 / 4);
  }
}

TEST(RenderFrame, SameSeedSameImage) {
  const Scene scene = SphereScene(true);
  const EmbreeScene rt(scene);
  ImageF env(64, 32, 3, 1.0f);
  env(10, 8, 0) = env(10, 8, 1) = env(10, 8, 2) = 500.0f;
  const EnvCdfSampler sampler(env.view());
  const FrameLayers a = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, {}, 3);
  const FrameLayers b = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, {}, 3);
  EXPECT_EQ(a.object.pixels(), b.object.pixels());
  for (float v : a.object.pixels()) ASSERT_TRUE(std::isfinite(v));
}

// SMC through the renderer: the first frame draws every point's particles, a static map then
// carries them (no redraw), a gap in the frames or a change of size redraws them; on a constant
// map the Lambert sphere is a L everywhere (the colour/luminance ratio is exact).
TEST(RenderFrame, SmcCarriesParticlesAcrossFrames) {
  const Scene scene = SphereScene(false);
  const EmbreeScene rt(scene);
  const ImageF env(64, 32, 3, 2.0f);
  const EnvCdfSampler sampler(env.view());
  RenderOptions o;
  o.estimator = Estimator::kSmc;
  SmcField smc;
  const FrameLayers f0 = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, o, 10, &smc);
  EXPECT_EQ(f0.smc.initialised, f0.shaded_pixels);
  const FrameLayers f1 = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, env.view()}, {}, o, 11, &smc);
  EXPECT_EQ(f1.smc.initialised, 0);
  EXPECT_EQ(f1.smc.resampled, 0);
  const FrameLayers f3 = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, env.view()}, {}, o, 13, &smc);
  EXPECT_EQ(f3.smc.initialised, f3.shaded_pixels) << "a gap in the frames starts over";
  int covered = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      if (f1.object(x, y, 3) < 1) continue;
      ++covered;
      ASSERT_NEAR(f1.object(x, y, 1), 1.0f, 1e-4f) << x << "," << y;
    }
  EXPECT_GT(covered, 100);
  EXPECT_THROW(RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, o, 1), Error);
}

// The renderer's SMC under a real sun moving 3.2 degrees a frame (pedestrian_overpass rolled 9
// texels a frame): the object's mean over pixels and 8 seeds, frame by frame, against MIS's
// within 4 sigma of the seeds' spread. The per-point ratio test had SMC lose ~40% of the light a
// frame here; this checks the renderer's own reinitialisation decision (the maps' changed light).
TEST(RenderFrame, SmcFollowsARealMovingSunLikeMis) {
  const std::string path = test::SharedData("envmaps/pedestrian_overpass_1k.hdr");
  if (path.empty()) {
    if (test::UnderCi()) FAIL() << "../shared/data/envmaps/pedestrian_overpass_1k.hdr is absent under CI";
    GTEST_SKIP() << "no ../shared/data";
  }
  const ImageF base = LoadImage(path).pixels;
  const Scene scene = SphereScene(false);
  const EmbreeScene rt(scene);
  constexpr int kFrames = 4, kSeeds = 8;
  std::vector<ImageF> maps;
  std::vector<std::unique_ptr<EnvCdfSampler>> tables;
  for (int t = 0; t < kFrames; ++t) {
    ImageF m(base.width(), base.height(), 3);
    for (int y = 0; y < m.height(); ++y)
      for (int x = 0; x < m.width(); ++x)
        for (int c = 0; c < 3; ++c) m(x, y, c) = base(((x - 9 * t) % m.width() + m.width()) % m.width(), y, c);
    maps.push_back(std::move(m));
    tables.push_back(std::make_unique<EnvCdfSampler>(maps.back().view()));
  }
  auto object_mean = [](const FrameLayers& l) {
    double sum = 0;
    int n = 0;
    for (int y = 0; y < l.object.height(); ++y)
      for (int x = 0; x < l.object.width(); ++x)
        if (l.object(x, y, 3) >= 1) sum += l.object(x, y, 1), ++n;
    return n ? sum / n : 0.0;
  };
  std::vector<double> smc_sum(kFrames), smc_sq(kFrames), mis_sum(kFrames), mis_sq(kFrames);
  for (int seed = 0; seed < kSeeds; ++seed) {
    RenderOptions o;
    o.seed = std::uint64_t(40 + seed);
    o.estimator = Estimator::kSmc;
    o.smc.source = CandidateSource::kMix;
    RenderOptions mis = o;
    mis.estimator = Estimator::kMis;
    SmcField field;
    for (int t = 0; t < kFrames; ++t) {
      const EnvFrame frame{maps[std::size_t(t)].view(), tables[std::size_t(t)].get(),
                           t ? maps[std::size_t(t - 1)].view() : ImageView<const float>()};
      const double a = object_mean(RenderFrame(scene, rt, frame, {}, o, 20 + t, &field));
      const double b = object_mean(RenderFrame(scene, rt, frame, {}, mis, 20 + t));
      smc_sum[std::size_t(t)] += a, smc_sq[std::size_t(t)] += a * a;
      mis_sum[std::size_t(t)] += b, mis_sq[std::size_t(t)] += b * b;
    }
  }
  for (int t = 0; t < kFrames; ++t) {
    const double ms = smc_sum[std::size_t(t)] / kSeeds, mm = mis_sum[std::size_t(t)] / kSeeds;
    const double vs = std::max(0.0, smc_sq[std::size_t(t)] / kSeeds - ms * ms) / (kSeeds - 1);
    const double vm = std::max(0.0, mis_sq[std::size_t(t)] / kSeeds - mm * mm) / (kSeeds - 1);
    std::printf("frame %d: SMC %.4f, MIS %.4f (sd of the difference %.4f)\n", t, ms, mm, std::sqrt(vs + vm));
    EXPECT_NEAR(ms, mm, 4 * std::sqrt(vs + vm) + 1e-3 * mm) << "frame " << t;
  }
}

// The tables hold a copy of their map's radiance: tables of another map are refused, naming both sizes.
TEST(RenderFrame, TablesOfAnotherMapAreRefused) {
  const Scene scene = SphereScene(false);
  const EmbreeScene rt(scene);
  const ImageF env(64, 32, 3, 1.0f), other(128, 64, 3, 1.0f);
  const EnvCdfSampler tables(other.view());
  EXPECT_NE(test::ErrorOf([&] { RenderFrame(scene, rt, EnvFrame{env.view(), &tables, {}}, {}, {}, 1); })
                .find("the sampling tables are 128x64 but the map is 64x32"),
            std::string::npos);
  EXPECT_NE(test::ErrorOf([&] { RenderFrame(scene, rt, EnvFrame{env.view(), {}, {}}, {}, {}, 1); }).find("no sampling tables"),
            std::string::npos);
}

// --target-error: rounds until the pixel's relative standard error is below E. On a constant map
// (a L exactly) the error of each pixel falls to about E, and pixels stop early where they can.
TEST(RenderFrame, TargetErrorSamplesUntilThePixelIsGoodEnough) {
  const Scene scene = SphereScene(false);
  const EmbreeScene rt(scene);
  ImageF env(64, 32, 3, 1.0f);
  for (int x = 0; x < 64; ++x) env(x, 4, 0) = env(x, 4, 1) = env(x, 4, 2) = 30.0f;  // a bright band
  const EnvCdfSampler sampler(env.view());
  RenderOptions o;
  o.mis = {1, 1};
  o.seed = 5;
  auto rms_error = [&](const FrameLayers& f, const FrameLayers& ref) {
    double sq = 0;
    int n = 0;
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 64; ++x) {
        if (ref.object(x, y, 3) < 1) continue;
        const double r = (f.object(x, y, 1) - ref.object(x, y, 1)) / ref.object(x, y, 1);
        sq += r * r;
        ++n;
      }
    return std::sqrt(sq / n);
  };
  RenderOptions ref_o = o;
  ref_o.estimator = Estimator::kReference;
  ref_o.reference_samples = 2048;
  const FrameLayers ref = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, ref_o, 1);
  const FrameLayers plain = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, o, 1);
  o.target_error = 0.03f;
  o.max_rounds = 4096;
  const FrameLayers adaptive = RenderFrame(scene, rt, EnvFrame{env.view(), &sampler, {}}, {}, o, 1);
  const double e_plain = rms_error(plain, ref), e_adaptive = rms_error(adaptive, ref);
  const double mean_rounds = double(adaptive.rounds) / adaptive.shaded_pixels;
  std::printf("relative rms: one round %.4f, target 0.03: %.4f in %.1f rounds on average\n", e_plain, e_adaptive,
              mean_rounds);
  EXPECT_EQ(plain.rounds, plain.shaded_pixels);
  EXPECT_GT(mean_rounds, kMinRounds);
  EXPECT_LT(mean_rounds, 4096);
  // The stopping rule judges each pixel by its own variance estimate: about E, allowing for the
  // noise in that estimate (and the small bias of stopping on it).
  EXPECT_LT(e_adaptive, 1.5 * 0.03);
  EXPECT_LT(e_adaptive, 0.5 * e_plain);
}

TEST(SceneFile, LoadsAndRejectsBadInput) {
  test::ScratchDir dir;
  SaveCameraCalibration(dir / "camera.json", Camera());
  std::ofstream(dir / "scene.json") << R"({"schema": "vbl.scene/1", "camera": "camera.json",
    "objects": [{"mesh": "sphere", "radius": 0.5, "translate": [0, 1, -3],
                 "material": {"kind": "blinn-phong", "ks": [0.8, 0.8, 0.8], "exponent": 50}}],
    "ground": {"height_m": 0, "albedo": [0.3, 0.3, 0.3]}})";
  const Scene s = LoadScene(dir / "scene.json");
  ASSERT_EQ(s.meshes.size(), 1u);
  EXPECT_EQ(s.meshes[0].material.kind, MaterialKind::kBlinnPhong);
  EXPECT_TRUE(s.ground.has_value());
  std::ofstream(dir / "missing.json") << R"({"schema": "vbl.scene/1", "camera": "camera.json",
    "objects": [{"mesh": "nope.ply"}]})";
  EXPECT_NE(ErrorOf([&] { LoadScene(dir / "missing.json"); }).find("nope.ply: no such mesh file"), std::string::npos);
  std::ofstream(dir / "unknown.json") << R"({"schema": "vbl.scene/1", "camera": "camera.json",
    "objects": [{"mesh": "sphere", "colour": [1, 0, 0]}]})";
  EXPECT_NE(ErrorOf([&] { LoadScene(dir / "unknown.json"); }).find("/objects/0/colour: unknown field"), std::string::npos);
}

// A mesh file whose vertex is not a number: its triangles are dropped and counted with the
// degenerate ones; an EmbreeScene given such a vertex anyway (a mesh built in code) has no
// finite bound, so MayBlock says every ray may be blocked (with the box's NaN or infinite
// centre it had said none could).
TEST(SceneFile, NonFiniteVerticesAreDroppedAndBoundNothing) {
  test::ScratchDir dir;
  std::ofstream(dir / "bad.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 2 0\nv 3 inf 0\n"
                                    "f 1 2 3\nf 1 2 4\nf 1 3 5\n";
  const Mesh m = LoadMesh(dir / "bad.obj", {0, 0, 0}, 1.0f, 0.0f);
  EXPECT_EQ(m.indices.size(), 3u) << "only the finite triangle is kept";
  EXPECT_EQ(m.dropped_degenerate, 2);

  Scene s;
  s.camera = Camera();
  Mesh bad = MakeSphere({0, 1, -4}, 0.8f, 16);
  bad.positions[bad.indices[0]].x = INFINITY;
  s.meshes.push_back(bad);
  const EmbreeScene rt(s);
  EXPECT_TRUE(rt.MayBlock({50, 50, 50}, Normalize(Vec3{1, 1, 1})));
  EXPECT_TRUE(rt.MayBlock({0, 0.5f, 0}, Vec3{0, 1, 0}));
}

// Damaged meshes are one line, never the renderer's death: a PLY face index out of range (it
// crashed assimp's post-processing with SIGSEGV), a truncated PLY (assimp aborts inside its
// triangulation), an import past its time or memory; and an OBJ whose first triangle has a NaN
// vertex keeps its second (it was "no usable triangles").
TEST(SceneFile, DamagedMeshesAreOneLineAndTheImportIsIsolated) {
  test::ScratchDir dir;
  std::ofstream(dir / "index.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                      "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                      "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
  EXPECT_NE(ErrorOf([&] { LoadMesh(dir / "index.ply", {0, 0, 0}, 1, 0); }).find("index.ply: cannot read a mesh: Validation failed"),
            std::string::npos);
  std::ofstream(dir / "nan.obj") << "v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 0\nv 0 1 1\nf 1 2 3\nf 4 5 6\n";
  const Mesh m = LoadMesh(dir / "nan.obj", {0, 0, 0}, 1, 0);
  EXPECT_EQ(m.indices.size(), 3u);
  EXPECT_EQ(m.dropped_degenerate, 1);
  std::ofstream(dir / "empty.obj") << "# nothing\n";
  EXPECT_NE(ErrorOf([&] { LoadMesh(dir / "empty.obj", {0, 0, 0}, 1, 0); }).find("empty.obj: "), std::string::npos);
  // Found by fuzz/mesh_fuzz: assimp loops for ever on this header; stopped in its 5 s.
  std::ofstream(dir / "hang.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                     "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                                     "end_heade7\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_NE(ErrorOf([&] { LoadMesh(dir / "hang.ply", {0, 0, 0}, 1, 0); }).find("hang.ply: the mesh importer (assimp) took more than 5"),
            std::string::npos);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 8.0);

  const std::string bunny = test::SharedData("models/bun_zipper.ply");
  if (bunny.empty()) {
    if (test::UnderCi()) FAIL() << "../shared/data/models/bun_zipper.ply is absent under CI";
    return;
  }
  // Cut inside the vertex list: assimp 5.2 asserts (SIGABRT) in its triangulation.
  std::filesystem::copy_file(bunny, dir / "cut.ply");
  std::filesystem::resize_file(dir / "cut.ply", 20000);
  const std::string cut = ErrorOf([&] { LoadMesh(dir / "cut.ply", {0, 0, 0}, 1, 0); });
  EXPECT_NE(cut.find("cut.ply: "), std::string::npos) << cut;
  EXPECT_EQ(cut.find('\n'), std::string::npos) << cut;
  MeshImportLimits quick;
  quick.seconds = 0.001;
  EXPECT_NE(ErrorOf([&] { ImportMesh(bunny, quick); }).find("took more than"), std::string::npos);
  MeshImportLimits small;
  small.memory_bytes = 1 << 20;
  EXPECT_NE(ErrorOf([&] { ImportMesh(bunny, small); }).find("bun_zipper.ply: "), std::string::npos);
  EXPECT_EQ(ImportMesh(bunny).indices.size(), 3u * 69451u);
}

TEST(SceneFile, LoadsTheBunny) {
  VBL_REQUIRE_SHARED(path, "models/bun_zipper_res4.ply");
  const Mesh m = LoadMesh(path, {0, 0, 0}, 1.0f, 0.0f);
  EXPECT_EQ(m.indices.size() / 3 + std::size_t(m.dropped_degenerate), 948u);
  EXPECT_EQ(m.positions.size(), m.normals.size());
}

TEST(RenderSequence, WritesLayersAndSkipsUpToDateFrames) {
  test::ScratchDir dir;
  const ImageF env(64, 32, 3, 1.0f);
  Metadata m;
  m.envmap = "latlong";
  for (int f = 1; f <= 2; ++f) {
    WriteExr(dir / ("env/env.000" + std::to_string(f) + ".exr"), env.view(), m);
    WriteExr(dir / ("plate/plate.000" + std::to_string(f) + ".exr"), ImageF(64, 48, 3, 0.2f).view(), m);
  }
  RenderSequenceOptions o;
  o.scene = SphereScene(true);
  o.scene_hash = "test";
  o.env = dir / "env/env.####.exr";
  o.plate = dir / "plate/plate.####.exr";
  o.out = dir / "render";
  EXPECT_EQ(RenderSequence(o).written, 2);
  EXPECT_EQ(ReadExr(dir / "render/beauty.0001.exr").channels.size(), 4u);
  EXPECT_TRUE(std::filesystem::exists(dir / "render/comp.0002.exr"));
  EXPECT_TRUE(std::filesystem::exists(dir / "render/preview/comp.0001.png"));
  EXPECT_EQ(RenderSequence(o).skipped, 2);

  // The alias tables: another parameter, so the frames are rendered again; the same light.
  auto mean_object = [&](int frame) {
    const ImageF b = ReadExr(dir / ("render/beauty.000" + std::to_string(frame) + ".exr")).pixels;
    double sum = 0;
    int n = 0;
    for (int y = 0; y < b.height(); ++y)
      for (int x = 0; x < b.width(); ++x)
        if (b(x, y, 3) >= 1) {
          sum += b(x, y, 1);
          ++n;
        }
    return n ? sum / n : 0.0;
  };
  const double cdf_mean = mean_object(1);
  o.env_sampler = EnvSamplerKind::kAlias;
  EXPECT_EQ(RenderSequence(o).written, 2);
  EXPECT_GT(cdf_mean, 0.2);
  EXPECT_NEAR(mean_object(1), cdf_mean, 0.01 * cdf_mean);
  EXPECT_EQ(RenderSequence(o).skipped, 2);
}

// One map (any image the project reads: here a Radiance .hdr and a PNG) with a plate sequence
// lights every frame of the plate, exactly as the same pixels written as an EXR sequence do.
TEST(RenderSequence, OneMapOfAnyFormatLightsEveryPlateFrame) {
  VBL_REQUIRE_SHARED(hdr, "envmaps/pedestrian_overpass_1k.hdr");
  test::ScratchDir dir;
  const LoadedImage map = LoadImage(hdr);
  Metadata m;
  m.envmap = "latlong";
  ExrWriteOptions exact;
  exact.pixel_type = ExrPixelType::kFloat;  // the same pixels as the .hdr's
  for (int f = 1; f <= 3; ++f) {
    WriteExr(dir / ("env/env.000" + std::to_string(f) + ".exr"), map.pixels.view(), m, exact);
    WriteExr(dir / ("plate/plate.000" + std::to_string(f) + ".exr"), ImageF(64, 48, 3, 0.2f).view(), m);
  }
  RenderSequenceOptions o;
  o.scene = SphereScene(true);
  o.scene_hash = "test";
  o.plate = dir / "plate/plate.####.exr";
  o.previews = false;
  o.env = hdr;
  o.out = dir / "one";
  EXPECT_EQ(RenderSequence(o).written, 3);
  o.env = dir / "env/env.####.exr";
  o.out = dir / "sequence";
  EXPECT_EQ(RenderSequence(o).written, 3);
  for (int f = 1; f <= 3; ++f) {
    const std::string name = "/comp.000" + std::to_string(f) + ".exr";
    EXPECT_EQ(ReadExr(dir / ("one" + name)).pixels.pixels(), ReadExr(dir / ("sequence" + name)).pixels.pixels()) << f;
  }
  // A PNG map: 8-bit sRGB decoded to linear; a plate of the wrong size is named.
  WritePreview(dir / "map.png", map.pixels.view(), 0.5f);
  o.env = dir / "map.png";
  o.out = dir / "png";
  EXPECT_EQ(RenderSequence(o).written, 3);
  o.plate = dir / "map.png";
  EXPECT_NE(test::ErrorOf([&] { RenderSequence(o); }).find("map.png: frame "), std::string::npos);
  o.plate = dir / "plate/plate.####.exr";
  o.env = dir / "plate/plate.0001.exr";  // 64x48: not a lat-long map
  EXPECT_NE(test::ErrorOf([&] { RenderSequence(o); }).find("plate.0001.exr: frame 1: not an RGB lat-long map (64x48)"),
            std::string::npos);
}

// The plate's metadata a compositor needs comes through into the composite and the layers.
TEST(RenderSequence, ThePlatesTimecodeRateSerialAndPixelAspectReachTheComposite) {
  test::ScratchDir dir;
  Metadata em;
  em.envmap = "latlong";
  WriteExr(dir / "env.exr", ImageF(64, 32, 3, 1.0f).view(), em);
  Metadata pm;
  pm.frames_per_second = 24;
  pm.timecode = "01:00:10:05";
  pm.camera_serial_number = "ALEXA-4711";
  pm.capture_date = "2026:03:04 05:06:07";
  pm.pixel_aspect_ratio = 2.0f;  // anamorphic
  WriteExr(dir / "plate/plate.0007.exr", ImageF(64, 48, 3, 0.2f).view(), pm);
  RenderSequenceOptions o;
  o.scene = SphereScene(true);
  o.scene_hash = "test";
  o.env = dir / "env.exr";
  o.plate = dir / "plate/plate.####.exr";
  o.out = dir / "render";
  o.previews = false;
  EXPECT_EQ(RenderSequence(o).written, 1);
  for (const char* layer : {"comp", "beauty"}) {
    std::map<std::string, std::string> attrs;
    const auto info = ReadExrInfo(dir / (std::string("render/") + layer + ".0007.exr"));
    for (const AttributeText& a : info.parts[0].attributes) attrs[a.name] = a.value;
    EXPECT_EQ(attrs["framesPerSecond"], "24/1") << layer;
    EXPECT_EQ(attrs["timeCode"].substr(0, 11), "01:00:10:05") << layer;
    EXPECT_EQ(attrs["cameraSerialNumber"], "ALEXA-4711") << layer;
    EXPECT_EQ(attrs["capDate"], "2026:03:04 05:06:07") << layer;
    EXPECT_EQ(attrs["pixelAspectRatio"], "2") << layer;
  }
}

}  // namespace
}  // namespace vbl::render
