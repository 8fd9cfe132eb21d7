// bench/render: every estimator at several budgets — time per frame beside its error (RMSE and
// relative MSE against `reference`, a converged MIS) — on fixed scenes: a sphere and the bunny on
// a ground plane, Lambert and Blinn-Phong n = 50, under a sun map and a soft map (../shared/data,
// or the fixtures' procedural maps without it) and the fixtures' moving-light sequence. Also the
// map tables' build time, raw Embree occlusion throughput (single rays and 16-ray packets) on the
// same shading points, and — where Blender is installed — Cycles on the same sphere scene, all in
// one run so the ratios hold on a noisy machine; and the DamagedHelmet glTF textured
// (bench/render_helmet.h). Writes out/bench/render.json and error-against-
// time plots out/bench/render-<config>.png (the paper's Fig. 3 comparison).
#include <embree3/rtcore.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "bench/common/bench_report.h"
#include "bench/common/cycles_script.h"
#include "bench/common/plot.h"
#include "bench/render_helmet.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "core/atomic_file.h"
#include "fixtures/fixture.h"
#include "fixtures/track_files.h"
#include "render/cpu/embree_scene.h"
#include "render/cpu/render_frame.h"
#include "render/random.h"
#include "render/scene.h"

namespace fs = std::filesystem;
using namespace vbl;
using namespace vbl::render;

namespace {

constexpr Vec3 kSphereCentre{0, 0.5f, -1.7f};
constexpr float kSphereRadius = 0.5f;

Scene MakeScene(const std::string& kind, const std::string& material, int w, int h, const std::string& data) {
  Scene s;
  s.camera.width = w;
  s.camera.height = h;
  s.camera.fov_y_deg = 40;
  s.camera.position_m[1] = 0.5;  // looking along -Z, level: the lower half of the image is ground
  Mesh m;
  if (kind == "sphere") {
    m = MakeSphere(kSphereCentre, kSphereRadius, 128);
  } else {
    m = LoadMesh(data + "/models/bun_zipper_res2.ply", {0, 0, 0}, 6.0f, 20.0f);
    Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
    for (const Vec3& p : m.positions) {
      lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
      hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
    }
    const Vec3 shift = Vec3{0, 0, -1.9f} - Vec3{(lo.x + hi.x) / 2, lo.y, (lo.z + hi.z) / 2};
    for (Vec3& p : m.positions) p = p + shift;
  }
  if (material == "lambert") {
    m.material.kind = MaterialKind::kLambert;
    m.material.kd = {0.7f, 0.7f, 0.7f};
  } else {
    m.material.kind = MaterialKind::kBlinnPhong;
    m.material.ks = {0.8f, 0.8f, 0.8f};
    m.material.exponent = 50;
  }
  s.meshes.push_back(std::move(m));
  s.ground = Ground{0.0f, {0.5f, 0.5f, 0.5f}};
  return s;
}

// The maps: real ones from ../shared/data when present, else the fixtures' procedural ones.
ImageF LoadMap(const std::string& name, const std::string& data) {
  if (!data.empty()) {
    const std::string file = name == "sun" ? "pedestrian_overpass_1k.hdr" : "royal_esplanade_1k.hdr";
    return LoadImage(data + "/envmaps/" + file).pixels;
  }
  nlohmann::json j = fixtures::PresetJson("demo");
  j["env"]["width"] = 1024;
  j["env"]["height"] = 512;
  if (name == "soft") j["env"]["sun_radiance"] = 0;
  return fixtures::Fixture(fixtures::FromJson(j, "bench")).TruthEnv(0);
}

struct Error {
  double rmse = 0, relmse = 0;
  double object_relmse = 0;  // the objects' layer alone where the reference covers the pixel (Cycles' measure)
};

// The relative squared error of one pixel's luminance a against the reference's r (the floor keeps
// black pixels from dominating); Cycles' images are judged by the same.
double RelSquaredError(double a, double r) { return (a - r) * (a - r) / (r * r + 1e-2); }

// relMSE of the objects' layer over the pixels the reference's objects cover fully.
double ObjectRelMse(const ImageF& object, const FrameLayers& ref) {
  double rel = 0;
  int n = 0;
  for (int y = 0; y < ref.object.height(); ++y)
    for (int x = 0; x < ref.object.width(); ++x) {
      if (ref.object(x, y, 3) < 1) continue;
      const float* r = ref.object.view().Pixel(x, y);
      const float* q = object.view().Pixel(x, y);
      rel += RelSquaredError(Luminance({q[0], q[1], q[2]}), Luminance({r[0], r[1], r[2]}));
      ++n;
    }
  return rel / std::max(n, 1);
}

// Over the pixels that were shaded (object or ground): luminance of object + shadow layer.
Error Compare(const FrameLayers& f, const FrameLayers& ref, const std::vector<std::uint8_t>& mask) {
  double sq = 0, rel = 0;
  int n = 0;
  const int w = ref.object.width();
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    const int x = int(i % std::size_t(w)), y = int(i / std::size_t(w));
    auto value = [&](const FrameLayers& l) {
      const float* o = l.object.view().Pixel(x, y);
      const float* s = l.shadow.view().Pixel(x, y);
      return double(Luminance({o[0] + s[0], o[1] + s[1], o[2] + s[2]}));
    };
    const double a = value(f), r = value(ref);
    sq += (a - r) * (a - r);
    rel += RelSquaredError(a, r);
    ++n;
  }
  return {std::sqrt(sq / std::max(n, 1)), rel / std::max(n, 1), ObjectRelMse(f.object, ref)};
}

std::vector<std::uint8_t> HitMask(const Scene& scene, const EmbreeScene& rt) {
  const CameraCalibration& c = scene.camera;
  std::vector<std::uint8_t> mask(std::size_t(c.width) * c.height);
  const Vec3 o{float(c.position_m[0]), float(c.position_m[1]), float(c.position_m[2])};
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) mask[std::size_t(y) * c.width + x] = rt.Intersect(o, c.PixelDirection(x + 0.5, y + 0.5)).hit;
  return mask;
}

struct Budget {
  Estimator estimator;
  std::string label;
  RenderOptions options;
  EnvSamplerKind sampler = EnvSamplerKind::kCdf;
};

std::string MethodName(const Budget& b);
std::string SeriesName(const Budget& b);

// Every budget of the comparison; with `methods` non-empty only those whose series is named
// ("mis" the CDF tables' budgets, "mis-alias" the alias tables').
std::vector<Budget> Budgets(const RenderOptions& base, const std::vector<std::string>& methods = {}) {
  std::vector<Budget> b;
  auto add = [&](Estimator e, const std::string& label, auto&& set) {
    RenderOptions o = base;
    o.estimator = e;
    set(o);
    b.push_back({e, label, o});
  };
  for (int n : {4, 16, 64}) add(Estimator::kBsdf, fmt::format("N_rho={}", n), [&](RenderOptions& o) { o.mis = {n, 0}; });
  for (int n : {4, 8, 16, 64}) add(Estimator::kEnv, fmt::format("N_L={}", n), [&](RenderOptions& o) { o.mis = {0, n}; });
  for (int n : {1, 4, 8, 15, 32}) add(Estimator::kMis, fmt::format("N_rho=N_L={}", n), [&](RenderOptions& o) { o.mis = {n, n}; });
  // The same with independent points instead of the stratified sets (what stratification buys;
  // and for BIS's mixture candidates below).
  for (int n : {4, 15, 32})
    add(Estimator::kMis, fmt::format("N_rho=N_L={} random", n), [&](RenderOptions& o) {
      o.mis = {n, n};
      o.mis.points = SamplePoints::kIndependent;
    });
  for (auto [m, n] : {std::pair{100, 4}, {400, 8}, {400, 20}})
    add(Estimator::kBis, fmt::format("M={} N={}", m, n), [&](RenderOptions& o) { o.bis = {m, n}; });
  for (auto [m, n] : {std::pair{16, 4}, {32, 4}, {100, 8}, {400, 20}})
    add(Estimator::kBis, fmt::format("M={} N={} mix", m, n),
        [&](RenderOptions& o) { o.bis = {m, n, CandidateSource::kMix}; });
  for (auto [m, n] : {std::pair{32, 4}, {100, 8}})
    add(Estimator::kBis, fmt::format("M={} N={} mix random", m, n), [&](RenderOptions& o) {
      o.bis = {m, n, CandidateSource::kMix, SamplePoints::kIndependent};
    });
  for (int n : {4, 8, 16})
    add(Estimator::kSmc, fmt::format("N={} K=3", n), [&](RenderOptions& o) { o.smc.particles = n; });
  for (int n : {4, 8, 16})
    add(Estimator::kSmc, fmt::format("N={} K=3 mix", n), [&](RenderOptions& o) {
      o.smc.particles = n;
      o.smc.source = CandidateSource::kMix;
    });
  // The map's own tables (radiance alone) beside the draws per normal bin, for MIS and env:
  // what the cosine's bound buys.
  const std::size_t cdf_budgets = b.size();
  for (std::size_t i = 0; i < cdf_budgets; ++i) {
    const std::string& l = b[i].label;
    if (l == "N_L=8" || l == "N_L=16" || l == "N_L=64" || l == "N_rho=N_L=4" || l == "N_rho=N_L=15") {
      Budget p = b[i];
      p.label += " plain";
      p.options.cosine_map_draws = false;
      b.push_back(p);
    }
  }
  // The alias tables beside the CDFs where map draws dominate: the same estimates, other draws
  // (the map's own tables for MIS and env too: the draws per normal bin are the same either way).
  for (std::size_t i = 0; i < cdf_budgets; ++i) {
    const std::string& l = b[i].label;
    if (l == "N_L=16" || l == "N_rho=N_L=4" || l == "N_rho=N_L=15" || l == "M=100 N=8 mix" || l == "N=8 K=3 mix") {
      Budget a = b[i];
      a.sampler = EnvSamplerKind::kAlias;
      a.options.cosine_map_draws = false;
      b.push_back(a);
    }
  }
  if (!methods.empty())
    std::erase_if(b, [&](const Budget& x) { return std::find(methods.begin(), methods.end(), SeriesName(x)) == methods.end(); });
  return b;
}

// The report's method of a budget: the estimator, "-mix" for mixture candidates, "-random" for
// independent points.
std::string MethodName(const Budget& b) {
  std::string m = EstimatorName(b.estimator);
  if (b.label.find("mix") != std::string::npos) m += "-mix";
  if (b.label.find("random") != std::string::npos) m += "-random";
  if (b.label.find("plain") != std::string::npos) m += "-plain";
  return m;
}

// A budget's curve in the plots and the equal-time table: its method, and -alias for alias tables.
std::string SeriesName(const Budget& b) {
  return MethodName(b) + (b.sampler == EnvSamplerKind::kAlias ? "-alias" : "");
}

struct Measured {
  double seconds = 0;
  FrameLayers layers;
};

// One estimator on a static map. SMC is timed on the frames after the first (its steady state:
// propagation, not initialisation), averaged over `smc_frames`.
Measured Run(const Scene& scene, const EmbreeScene& rt, const ImageF& map, EnvSampling sampler,
             const EnvCosineTables* cosine, const RenderOptions& o, int repeats, int smc_frames) {
  Measured m;
  const EnvFrame env{map.view(), sampler, {}, cosine};
  if (o.estimator == Estimator::kSmc) {
    SmcField smc;
    RenderFrame(scene, rt, env, {}, o, 0, &smc);
    const EnvFrame next{map.view(), sampler, map.view()};
    const auto t0 = std::chrono::steady_clock::now();
    for (int t = 1; t <= smc_frames; ++t) m.layers = RenderFrame(scene, rt, next, {}, o, t, &smc);
    m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / smc_frames;
    return m;
  }
  m.seconds = bench::BestSeconds(repeats, [&] { m.layers = RenderFrame(scene, rt, env, {}, o, 0); });
  return m;
}

// Raw Embree: occlusion rays from the scene's shading points in cosine-distributed directions,
// one at a time and as 16-ray packets — the ceiling for the estimators' ray rate.
std::pair<double, double> RawEmbreeMrays(const Scene& scene, const EmbreeScene& rt, int rays_per_point) {
  const CameraCalibration& c = scene.camera;
  const Vec3 o{float(c.position_m[0]), float(c.position_m[1]), float(c.position_m[2])};
  std::vector<Hit> points;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const Hit h = rt.Intersect(o, c.PixelDirection(x + 0.5, y + 0.5));
      if (h.hit) points.push_back(h);
    }
  const std::int64_t total = std::int64_t(points.size()) * rays_per_point;
  std::atomic<std::int64_t> blocked{0};
  const double single = bench::BestSeconds(2, [&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 256), [&](const auto& r) {
      std::int64_t b = 0;
      for (std::size_t i = r.begin(); i < r.end(); ++i) {
        Pcg32 rng(7, i);
        const Hit& h = points[i];
        for (int k = 0; k < rays_per_point; ++k) {
          const Vec3 d = SampleCosine(h.normal, rng(), rng());
          RTCIntersectContext ctx;
          rtcInitIntersectContext(&ctx);
          RTCRay ray{};
          const Vec3 p = h.position + h.normal * 1e-4f;
          ray.org_x = p.x, ray.org_y = p.y, ray.org_z = p.z;
          ray.dir_x = d.x, ray.dir_y = d.y, ray.dir_z = d.z;
          ray.tnear = 1e-4f, ray.tfar = INFINITY, ray.mask = 0xFFFFFFFF;
          rtcOccluded1(rt.handle(), &ctx, &ray);
          b += ray.tfar < 0;
        }
      }
      blocked += b;
    });
  });
  const double packets = bench::BestSeconds(2, [&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 256), [&](const auto& r) {
      for (std::size_t i = r.begin(); i < r.end(); ++i) {
        Pcg32 rng(7, i);
        const Hit& h = points[i];
        const Vec3 p = h.position + h.normal * 1e-4f;
        for (int k0 = 0; k0 < rays_per_point; k0 += 16) {
          alignas(64) RTCRay16 ray;
          alignas(64) int valid[16];
          for (int l = 0; l < 16; ++l) {
            const Vec3 d = SampleCosine(h.normal, rng(), rng());
            valid[l] = k0 + l < rays_per_point ? -1 : 0;
            ray.org_x[l] = p.x, ray.org_y[l] = p.y, ray.org_z[l] = p.z;
            ray.dir_x[l] = d.x, ray.dir_y[l] = d.y, ray.dir_z[l] = d.z;
            ray.tnear[l] = 1e-4f, ray.tfar[l] = INFINITY, ray.mask[l] = 0xFFFFFFFF, ray.time[l] = 0;
            ray.flags[l] = 0;
          }
          RTCIntersectContext ctx;
          rtcInitIntersectContext(&ctx);
          rtcOccluded16(valid, rt.handle(), &ctx, &ray);
        }
      }
    });
  });
  return {total / single * 1e-6, total / packets * 1e-6};
}

// log-log interpolation of `to` where `from` takes the value v, between the first pair of
// neighbouring points that brackets v (nullopt outside their range or where a value is not > 0).
std::optional<double> LogLogAt(const std::vector<double>& from, const std::vector<double>& to, double v) {
  for (std::size_t i = 1; i < from.size() && i < to.size(); ++i) {
    const double a = std::min(from[i - 1], from[i]), b = std::max(from[i - 1], from[i]);
    if (v < a || v > b || !(a > 0) || !(to[i - 1] > 0) || !(to[i] > 0)) continue;
    const double f = b > a ? (std::log(v) - std::log(from[i - 1])) / (std::log(from[i]) - std::log(from[i - 1])) : 0;
    return std::exp(std::log(to[i - 1]) + f * (std::log(to[i]) - std::log(to[i - 1])));
  }
  return std::nullopt;
}

// The time at which a series (time, error) reaches error e; its error at time t.
std::optional<double> TimeAtError(const bench::Series& s, double e) { return LogLogAt(s.y, s.x, e); }
std::optional<double> ErrorAt(const bench::Series& s, double t) { return LogLogAt(s.x, s.y, t); }

// A series' error at time t for the equal-time table: interpolated where its budgets bracket t;
// where even its fastest budget is slower, that budget's error if it takes at most 1.25 t (the
// table's slack for estimators whose smallest budget is near t); else nullopt.
std::optional<double> EqualTimeError(const bench::Series& s, double t) {
  if (const auto e = ErrorAt(s, t)) return e;
  if (s.x.empty()) return std::nullopt;
  const std::size_t fastest = std::size_t(std::min_element(s.x.begin(), s.x.end()) - s.x.begin());
  if (s.x[fastest] > t && s.x[fastest] <= 1.25 * t) return s.y[fastest];
  return std::nullopt;
}

// The paper's equal-time comparison: every estimator's error at the time MIS takes with its
// 15 + 15.
void PrintEqualTime(const std::map<std::string, bench::Series>& series, double mis_paper_s) {
  fmt::print("equal time ({:.3f} s, MIS 15+15) relMSE:", mis_paper_s);
  for (const auto& [name, s] : series) {
    const auto e = EqualTimeError(s, mis_paper_s);
    fmt::print("  {} {}", name, e ? fmt::format("{:.3g}", *e) : std::string("-"));
  }
  fmt::print("\n");
}

// True for the budget whose time the equal-time comparison is taken at.
// Whether a budget's map draws are the per-normal ones (EnvCosineTables).
bool UsesCosineTables(const Budget& b) {
  return b.options.cosine_map_draws && (b.estimator == Estimator::kMis || b.estimator == Estimator::kEnv);
}

// The paper's MIS with vbl-render's defaults (not the plain, alias or random variants).
bool IsPaperMis(const Budget& b) {
  return b.estimator == Estimator::kMis && b.options.mis.bsdf == 15 && b.sampler == EnvSamplerKind::kCdf &&
         b.options.mis.points == MisCounts{}.points && b.options.cosine_map_draws == RenderOptions{}.cosine_map_draws;
}

// ---- Cycles (Blender) on the sphere scene ----

// Our frame (Y up, lat-long u = 0.5 - atan2(x, z) / 2 pi) in Blender's (Z up, equirectangular
// u = 0.5 - atan2(y, x) / 2 pi): (X, Y, Z)_blender = (z, x, y), a cyclic permutation (handedness
// kept). The script checks the mapping on the sky pixels before anything is compared.
std::string CyclesScript(const Scene& s, const std::string& map_path, const std::string& out_prefix,
                         const std::vector<int>& spp, int threads) {
  const Mesh& m = s.meshes[0];
  (void)m;
  return fmt::format(R"PY(
import bpy, math, time, mathutils
scene = bpy.context.scene
for o in list(bpy.data.objects): bpy.data.objects.remove(o, do_unlink=True)
def to_b(x, y, z): return (z, x, y)
bpy.ops.mesh.primitive_uv_sphere_add(segments=128, ring_count=64, radius={r}, location=to_b({cx}, {cy}, {cz}))
sphere = bpy.context.active_object
bpy.ops.object.shade_smooth()
mat = bpy.data.materials.new("grey"); mat.use_nodes = True
bsdf = mat.node_tree.nodes["Principled BSDF"]; mat.node_tree.nodes.remove(bsdf)
diff = mat.node_tree.nodes.new("ShaderNodeBsdfDiffuse"); diff.inputs["Color"].default_value = ({kd}, {kd}, {kd}, 1)
diff.inputs["Roughness"].default_value = 0.0
mat.node_tree.links.new(diff.outputs[0], mat.node_tree.nodes["Material Output"].inputs["Surface"])
sphere.data.materials.append(mat)
bpy.ops.mesh.primitive_plane_add(size=2e4, location=(0, 0, 0))
ground = bpy.context.active_object
gm = bpy.data.materials.new("ground"); gm.use_nodes = True
gm.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.5, 0.5, 0.5, 1)
ground.data.materials.append(gm)
cam_data = bpy.data.cameras.new("cam"); cam_data.sensor_fit = "VERTICAL"; cam_data.angle = math.radians({fov})
cam = bpy.data.objects.new("cam", cam_data); scene.collection.objects.link(cam)
# ours: camera at (0, {py}, 0) looking along -Z with +Y up; in Blender axes: looking along -X, +Z up.
cam.matrix_world = mathutils.Matrix(((0, 0, 1, 0), (1, 0, 0, 0), (0, 1, 0, {py}), (0, 0, 0, 1)))
scene.camera = cam
)PY",
                     fmt::arg("r", kSphereRadius), fmt::arg("cx", kSphereCentre.x), fmt::arg("cy", kSphereCentre.y),
                     fmt::arg("cz", kSphereCentre.z), fmt::arg("kd", 0.7), fmt::arg("fov", s.camera.fov_y_deg),
                     fmt::arg("py", s.camera.position_m[1])) +
         bench::CyclesWorldAndRenders(map_path, threads, s.camera.width, s.camera.height, spp,
                                      out_prefix, false);
}


// The moving take: demo-moving's rig (dolly 1 m, pan 15 degrees) at the bench's resolution, a
// sphere rolling on the ground, the sun map; every frame posed (camera on the track, the
// sphere's BVH refitted or rebuilt) and rendered, against the same frames with the camera and
// the sphere held at the last frame's pose. Rows carry "camera": "moving" / "static"; the
// error is the last frame's against a reference at its pose. SMC runs with its particles
// following the surface points and without (every point drawn afresh when the camera moves).
void MovingCameraRows(bench::Report& report, const RenderOptions& base, const std::vector<std::string>& methods,
                      int w, int h, const ImageF& map, int reference_samples, int frames, const std::string& scratch) {
  nlohmann::json j = fixtures::PresetJson("demo-moving");
  j["frames"] = frames;
  j["plate"]["width"] = w;
  j["plate"]["height"] = h;
  j["plate"]["principal_offset_px"] = {0.0, 0.0};
  const fixtures::Fixture fx(fixtures::FromJson(j, "bench"));
  const fs::path dir = fs::path(scratch) / "moving";
  fs::create_directories(dir / "calib");
  SaveCameraCalibration((dir / "calib/plate_camera.json").string(), fx.plate_camera().camera());
  GroundCalibration ground;
  ground.albedo[0] = 0.35, ground.albedo[1] = 0.33, ground.albedo[2] = 0.30;
  SaveGroundCalibration((dir / "calib/ground.json").string(), ground);
  WriteTextAtomically((dir / "scene.json").string(), fixtures::RollingSphereScene(fx).dump(2));
  Scene moving = LoadScene((dir / "scene.json").string());
  moving.track = fixtures::TruePlateTrack(fx);
  const int first = fx.params().frame_number(0), last = fx.params().frame_number(frames - 1);
  const Scene still = StillSceneAt(moving, last);
  EnvCdfSampler sampler(map.view());
  EnvCosineTables cosine(map.view(), &sampler.texel_weights());
  RenderOptions ref_o = base;
  ref_o.estimator = Estimator::kReference;
  ref_o.reference_samples = reference_samples;
  ref_o.seed = 99;
  const EmbreeScene still_rt(still);
  const FrameLayers ref = RenderFrame(still, still_rt, EnvFrame{map.view(), &sampler, {}}, {}, ref_o, last);
  const std::vector<std::uint8_t> mask = HitMask(still, still_rt);
  const nlohmann::json params = {{"scene", "rolling-sphere"}, {"material", "lambert"}, {"map", "sun"},
                                 {"resolution", fmt::format("{}x{}", w, h)}, {"frames", frames},
                                 {"move", "dolly 1 m, pan 15 deg"}};
  // Each posed frame: the camera, the sphere moved and its BVH updated, then the render.
  auto run = [&](const Scene& scene, const RenderOptions& o, BvhUpdate update, double* update_ms) {
    Scene posed = scene;
    posed.camera = scene.CameraAt(first);
    posed.PoseMeshes(first);
    EmbreeScene rt(posed, update);
    SmcField smc;
    FrameLayers out;
    double seconds = 0, updates = 0;
    for (int f = first; f <= last; ++f) {
      const auto t0 = std::chrono::steady_clock::now();
      posed.camera = scene.CameraAt(f);
      if (posed.PoseMeshes(f)) updates += rt.Update();
      out = RenderFrame(posed, rt, EnvFrame{map.view(), &sampler, f > first ? map.view() : ImageView<const float>(), &cosine},
                        {}, o, f, &smc);
      if (f > first) seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    if (update_ms) *update_ms = 1e3 * updates / frames;
    return std::pair{seconds / (frames - 1), out};
  };
  std::vector<Budget> budgets;
  for (const Budget& b : Budgets(base, methods)) {
    if (b.label == "N_rho=N_L=15" || b.label == "N_rho=N_L=4" || b.label == "M=100 N=8 mix" || b.label == "N=8 K=3 mix")
      budgets.push_back(b);
  }
  fmt::print("=== rolling-sphere-lambert-sun-{}x{}, camera moving against still ({} frames)\n", w, h, frames);
  for (const Budget& b : budgets) {
    for (const bool follow : {true, false}) {
      if (!follow && b.estimator != Estimator::kSmc) continue;
      RenderOptions o = b.options;
      o.smc_follow_points = follow;
      double refit_ms = 0, rebuild_ms = 0;
      // Best of three runs each, interleaved, so that a busy moment of the machine does not land
      // on one side of the ratio.
      double moving_s = INFINITY, rebuild_s = INFINITY, still_s = INFINITY;
      FrameLayers moving_last, still_last;
      for (int rep = 0; rep < 3; ++rep) {
        double ms = 0;
        auto [m_s, m_last] = run(moving, o, BvhUpdate::kRefit, &ms);
        if (m_s < moving_s) moving_s = m_s, moving_last = std::move(m_last), refit_ms = ms;
        auto [r_s, r_last] = run(moving, o, BvhUpdate::kRebuild, &ms);
        if (r_s < rebuild_s) rebuild_s = r_s, rebuild_ms = ms;
        auto [s_s, s_last] = run(still, o, BvhUpdate::kRefit, nullptr);
        if (s_s < still_s) still_s = s_s, still_last = std::move(s_last);
      }
      const Error em = Compare(moving_last, ref, mask), es = Compare(still_last, ref, mask);
      nlohmann::json pm = params, ps = params;
      pm["budget"] = ps["budget"] = b.label + (b.estimator == Estimator::kSmc ? (follow ? " follow" : " afresh") : "");
      pm["camera"] = "moving";
      ps["camera"] = "static";
      pm["bvh"] = "refit";
      report.Add(MethodName(b), false, pm, moving_s,
                 {{"seconds_per_frame", moving_s}, {"rmse", em.rmse}, {"relmse", em.relmse},
                  {"bvh_update_ms", refit_ms}, {"bvh_rebuild_seconds_per_frame", rebuild_s},
                  {"bvh_rebuild_ms", rebuild_ms}, {"smc_carried_last_frame", moving_last.smc.carried},
                  {"smc_initialised_last_frame", moving_last.smc.initialised},
                  {"time_ratio_moving_to_static", moving_s / still_s}});
      report.Add(MethodName(b), false, ps, still_s,
                 {{"seconds_per_frame", still_s}, {"rmse", es.rmse}, {"relmse", es.relmse},
                  {"smc_carried_last_frame", still_last.smc.carried}});
      fmt::print("{:<16} {:<22} moving {:7.1f} ms/frame (refit {:.2f} ms; rebuilt {:7.1f} ms/frame, {:.2f} ms) relMSE {:.4g}"
                 " | static {:7.1f} ms/frame relMSE {:.4g} | ratio {:.3f}\n",
                 MethodName(b), pm["budget"].get<std::string>(), 1e3 * moving_s, refit_ms, 1e3 * rebuild_s, rebuild_ms,
                 em.relmse, 1e3 * still_s, es.relmse, moving_s / still_s);
    }
  }
}


// What every part of the comparison runs with (the command line's).
struct Settings {
  int threads = 2, repeats = 1, smc_frames = 3, reference_samples = 256, seq_frames = 6;
  bool quick = false, no_cycles = false;
  std::string data, scratch, out_name;
  std::vector<std::string> methods;
  RenderOptions base;
};

// A still configuration: scene, material, map and resolution.
struct Config {
  std::string scene, material, map;
  int w, h;
};

// Cycles on the Lambert sphere under the sun map, at equal time and equal error beside vbl's
// series (skipped where Blender is not installed).
void CyclesRows(bench::Report& report, const Settings& opt, const Config& c, const Scene& scene, const ImageF& map,
                const std::vector<std::uint8_t>& mask, const Measured& ref, const nlohmann::json& params,
                std::map<std::string, bench::Series>& object_series, double mis_paper_s) {
if (c.scene == "sphere" && c.material == "lambert" && c.map == "sun" && !opt.no_cycles &&
    std::system("command -v blender >/dev/null 2>&1") == 0) {
  const std::string map_path = fs::absolute(opt.scratch + "/map.exr").string();
  ExrWriteOptions fo;
  fo.pixel_type = ExrPixelType::kFloat;
  WriteExr(map_path, map.view(), {}, fo);
  const std::vector<int> spp = opt.quick ? std::vector<int>{1, 4} : std::vector<int>{1, 16, 64};
  const std::string prefix = fs::absolute(opt.scratch + "/cycles_").string();
  std::map<int, double> seconds =
      bench::RunCyclesScript(opt.scratch, "cycles", CyclesScript(scene, map_path, prefix, spp, opt.threads), spp);
  if (!seconds.empty()) {
    // Sky pixels first: they check that the map is oriented as ours before comparing shading.
    const ImageF sky_check = ReadExr(prefix + std::to_string(spp.back()) + ".exr").pixels;
    double sky_err = 0, sky_ref = 0;
    for (int y = 0; y < c.h; y += 3)
      for (int x = 0; x < c.w; x += 3) {
        if (mask[std::size_t(y) * c.w + x]) continue;
        const double ours = Luminance(EnvRadiance(map.view(), scene.camera.PixelDirection(x + 0.5, y + 0.5)));
        const float* cy = sky_check.view().Pixel(x, y);
        sky_err += std::fabs(Luminance({cy[0], cy[1], cy[2]}) - ours);
        sky_ref += ours;
      }
    const double sky_rel = sky_ref > 0 ? sky_err / sky_ref : 1;
    fmt::print("cycles: sky pixels differ from our map lookup by {:.2f}% (orientation check)\n", 100 * sky_rel);
    if (sky_rel > 0.02) fmt::print("cycles: WARNING the map is not oriented as ours; its errors below mean nothing\n");
    // The sphere's pixels: fully covered in our reference, compared as luminance.
    bench::Series cs{"cycles", {}, {}};
    for (int s : spp) {
      const ImageF img = ReadExr(prefix + std::to_string(s) + ".exr").pixels;
      double sq = 0, rel = 0;
      int n = 0;
      for (int y = 0; y < c.h; ++y)
        for (int x = 0; x < c.w; ++x) {
          if (ref.layers.object(x, y, 3) < 1) continue;
          const float* r = ref.layers.object.view().Pixel(x, y);
          const float* q = img.view().Pixel(x, y);
          const double a = Luminance({q[0], q[1], q[2]}), b = Luminance({r[0], r[1], r[2]});
          sq += (a - b) * (a - b);
          rel += RelSquaredError(a, b);
          ++n;
        }
      const double sampling = seconds[s] - seconds[spp.front()] * (s == spp.front() ? 0 : 1);
      nlohmann::json cp = params;
      cp["budget"] = fmt::format("{} spp", s);
      // vbl's MIS at the same error on the same pixels (the sphere's), interpolated between
      // its budgets: the equal-error speed-up.
      const double cycles_rel = rel / std::max(n, 1);
      const std::optional<double> vbl_s = TimeAtError(object_series["mis"], cycles_rel);
      nlohmann::json metrics = {{"seconds_per_frame", seconds[s]}, {"sampling_seconds_over_1spp", sampling},
                                {"rmse", std::sqrt(sq / std::max(n, 1))}, {"relmse", cycles_rel},
                                {"sky_orientation_rel_err", sky_rel}, {"object_pixels", n}};
      if (vbl_s) {
        metrics["vbl_mis_seconds_at_equal_error"] = *vbl_s;
        metrics["speedup_equal_error"] = seconds[s] / *vbl_s;
        metrics["speedup_equal_error_sampling"] = sampling / *vbl_s;
        fmt::print("cycles {} spp: relMSE {:.3g} in {:.2f} s ({:.2f} s sampling); vbl MIS at that error {:.3f} s: "
                   "{:.1f}x ({:.1f}x sampling only)\n",
                   s, cycles_rel, seconds[s], sampling, *vbl_s, seconds[s] / *vbl_s, sampling / *vbl_s);
      }
      // Every vbl series at that error: the fastest one's frames a second (the goal of 10 at
      // Cycles' 16 spp error, here on the CPU).
      std::string fastest;
      double fastest_s = 0;
      for (const auto& [name, os] : object_series)
        if (const auto t = TimeAtError(os, cycles_rel); t && (fastest.empty() || *t < fastest_s)) {
          fastest = name;
          fastest_s = *t;
        }
      if (!fastest.empty()) {
        metrics["vbl_fastest_series_at_equal_error"] = fastest;
        metrics["vbl_fastest_frames_per_s_at_equal_error"] = 1 / fastest_s;
        fmt::print("cycles {} spp: the fastest vbl estimator at that error: {}, {:.3f} s a frame ({:.1f} frames/s)\n", s,
                   fastest, fastest_s, 1 / fastest_s);
      }
      report.Add("cycles", true, cp, seconds[s], metrics);
      cs.x.push_back(seconds[s]);
      cs.y.push_back(rel / std::max(n, 1));
    }
    fmt::print("cycles relMSE at MIS 15+15's time: {}\n",
               ErrorAt(cs, mis_paper_s) ? fmt::format("{:.3g}", *ErrorAt(cs, mis_paper_s)) : "- (outside its range)");
  }
}
}

// One still configuration: the reference, every budget of every estimator against it, raw
// Embree, the plot, and Cycles.
void StillRows(bench::Report& report, const Settings& opt, const Config& c, const ImageF& map) {
  const std::string tag = fmt::format("{}-{}-{}-{}x{}", c.scene, c.material, c.map, c.w, c.h);
  const Scene scene = MakeScene(c.scene, c.material, c.w, c.h, opt.data);
  const EmbreeScene rt(scene);
  const std::vector<std::uint8_t> mask = HitMask(scene, rt);
  EnvCdfSampler sampler;
  const double table_s = bench::BestSeconds(5, [&] { sampler.Build(map.view()); });
  EnvAliasSampler alias;
  const double alias_s = bench::BestSeconds(5, [&] { alias.Build(map.view()); });
  EnvCosineTables cosine;  // the first build also computes the bounds (once per map size)
  const double cosine_s = bench::BestSeconds(5, [&] { cosine.Build(map.view(), &sampler.texel_weights()); });
  fmt::print("tables: CDFs {:.2f} ms, alias {:.2f} ms, per normal bin {:.2f} ms\n", 1e3 * table_s, 1e3 * alias_s,
             1e3 * cosine_s);
  const nlohmann::json params = {{"scene", c.scene}, {"material", c.material}, {"map", c.map},
                                 {"resolution", fmt::format("{}x{}", c.w, c.h)}};
  RenderOptions ref_o = opt.base;
  ref_o.estimator = Estimator::kReference;
  ref_o.reference_samples = opt.reference_samples;
  ref_o.seed = 99;
  const Measured ref = Run(scene, rt, map, &sampler, nullptr, ref_o, 1, 1);
  nlohmann::json p = params;
  p["budget"] = fmt::format("N_rho=N_L={}", opt.reference_samples);
  report.Add("reference", false, p, ref.seconds,
             {{"seconds_per_frame", ref.seconds}, {"mrays_per_s", (ref.layers.shadow_rays + ref.layers.camera_rays) / ref.seconds * 1e-6},
              {"table_build_ms", 1e3 * table_s}, {"alias_build_ms", 1e3 * alias_s},
              {"cosine_table_build_ms", 1e3 * cosine_s}});
  std::map<std::string, bench::Series> series, object_series;
  double mis_paper_s = 0, every_ray_mrays = 0;
  for (const Budget& b : Budgets(opt.base, opt.methods)) {
    const bool alias_tables = b.sampler == EnvSamplerKind::kAlias;
    const bool per_normal = UsesCosineTables(b);
    const Measured m = Run(scene, rt, map, alias_tables ? EnvSampling(&alias) : EnvSampling(&sampler), &cosine,
                           b.options, opt.repeats, opt.smc_frames);
    const Error e = Compare(m.layers, ref.layers, mask);
    const double mrays = (m.layers.shadow_rays + m.layers.camera_rays) / m.seconds * 1e-6;
    nlohmann::json bp = params;
    bp["budget"] = b.label;
    bp["env_sampler"] = EnvSamplerName(b.sampler);
    nlohmann::json metrics = {{"seconds_per_frame", m.seconds}, {"rmse", e.rmse}, {"relmse", e.relmse},
                              {"relmse_object", e.object_relmse}, {"mrays_per_s", mrays},
                              {"shadow_rays_per_pixel", double(m.layers.shadow_rays) / std::max<std::int64_t>(1, m.layers.shaded_pixels)},
                              {"table_build_ms", 1e3 * ((alias_tables ? alias_s : table_s) + (per_normal ? cosine_s : 0))}};
    // The estimator loop's rays against raw Embree's (issue 7's goal): the paper's MIS once more
    // with every shadow ray traced, none answered by the objects' bounds (the same image).
    if (IsPaperMis(b) && !alias_tables) {
      RenderOptions every = b.options;
      every.skip_unblockable_rays = false;
      const Measured t = Run(scene, rt, map, EnvSampling(&sampler), &cosine, every, opt.repeats, opt.smc_frames);
      metrics["seconds_per_frame_every_ray_traced"] = t.seconds;
      metrics["mrays_per_s_every_ray_traced"] = (t.layers.shadow_rays + t.layers.camera_rays) / t.seconds * 1e-6;
      metrics["shadow_rays_skipped_per_pixel"] =
          double(t.layers.shadow_rays - m.layers.shadow_rays) / std::max<std::int64_t>(1, m.layers.shaded_pixels);
      every_ray_mrays = metrics["mrays_per_s_every_ray_traced"].get<double>();
    }
    report.Add(MethodName(b), false, bp, m.seconds, metrics);
    const std::string key = SeriesName(b);
    bench::Series& s = series[key];
    s.name = key;
    s.x.push_back(m.seconds);
    s.y.push_back(e.relmse);
    bench::Series& so = object_series[key];
    so.name = key;
    so.x.push_back(m.seconds);
    so.y.push_back(e.object_relmse);
    if (IsPaperMis(b)) mis_paper_s = m.seconds;
  }
  const auto [raw1, raw16] = RawEmbreeMrays(scene, rt, 32);
  report.Add("embree-raw", true, params, 0, {{"mrays_per_s", raw1}, {"mrays_per_s_packets16", raw16}});
  if (every_ray_mrays > 0)
    fmt::print("rays: MIS 15+15 with every shadow ray traced {:.1f} Mrays/s, {:.0f}% of raw Embree's single rays ({:.1f})\n",
               every_ray_mrays, 100 * every_ray_mrays / raw1, raw1);
  PrintEqualTime(series, mis_paper_s);
  std::vector<bench::Series> plot;
  for (auto& [name, s] : series) plot.push_back(s);
  bench::WriteLogLogPlot(fmt::format("out/bench/{}-{}.png", opt.out_name, tag), tag + ": relMSE against time per frame",
                         "seconds per frame", "relMSE", plot);
  CyclesRows(report, opt, c, scene, map, mask, ref, params, object_series, mis_paper_s);
}

// The moving-light sequence (fixtures): a new map every frame — table builds, SMC carrying its
// particles through light changes — errors on the last frame against its reference.
void MovingLightsRows(bench::Report& report, const Settings& opt, int w, int h) {
  nlohmann::json j = fixtures::PresetJson("demo");
  j["env"]["width"] = opt.quick ? 256 : 1024;
  j["env"]["height"] = opt.quick ? 128 : 512;
  j["frames"] = opt.seq_frames;
  const fixtures::Fixture fx(fixtures::FromJson(j, "bench"));
  const Scene scene = MakeScene("sphere", "lambert", w, h, opt.data);
  const EmbreeScene rt(scene);
  const std::vector<std::uint8_t> mask = HitMask(scene, rt);
  std::vector<ImageF> frames;
  for (int t = 0; t < opt.seq_frames; ++t) frames.push_back(fx.TruthEnv(t));
  // Table builds timed as vbl-render does them: one set of tables, rebuilt for each new frame
  // (its memory reused; the first frame's allocation is not timed).
  std::vector<EnvCdfSampler> samplers(frames.size());
  std::vector<EnvAliasSampler> aliases(frames.size());
  std::vector<EnvCosineTables> cosines(frames.size());
  double build = 0, alias_build = 0, cosine_build = 0;
  {
    EnvCdfSampler cdf_tables(frames.back().view());
    EnvAliasSampler alias_tables(frames.back().view());
    EnvCosineTables cosine_tables(frames.back().view());
    for (std::size_t t = 0; t < frames.size(); ++t) {
      build += bench::BestSeconds(1, [&] { cdf_tables.Build(frames[t].view()); });
      alias_build += bench::BestSeconds(1, [&] { alias_tables.Build(frames[t].view()); });
      cosine_build += bench::BestSeconds(1, [&] { cosine_tables.Build(frames[t].view(), &cdf_tables.texel_weights()); });
      samplers[t].Build(frames[t].view());
      aliases[t].Build(frames[t].view());
      cosines[t].Build(frames[t].view());
    }
  }
  const double table_ms = 1e3 * build / opt.seq_frames, alias_ms = 1e3 * alias_build / opt.seq_frames,
               cosine_ms = 1e3 * cosine_build / opt.seq_frames;
  fmt::print("tables of a new frame: CDFs {:.2f} ms, alias {:.2f} ms, per normal bin {:.2f} ms\n", table_ms, alias_ms,
             cosine_ms);
  RenderOptions ref_o = opt.base;
  ref_o.estimator = Estimator::kReference;
  ref_o.reference_samples = opt.reference_samples;
  ref_o.seed = 99;
  const FrameLayers ref = RenderFrame(scene, rt, EnvFrame{frames.back().view(), &samplers.back(), {}}, {}, ref_o, 0);
  const nlohmann::json params = {{"scene", "sphere"}, {"material", "lambert"}, {"map", "fixture-moving-lights"},
                                 {"resolution", fmt::format("{}x{}", w, h)}, {"frames", opt.seq_frames}};
  std::map<std::string, bench::Series> series;
  double mis_paper_s = 0;
  for (const Budget& b : Budgets(opt.base, opt.methods)) {
    if (b.estimator != Estimator::kMis && b.estimator != Estimator::kBis && b.estimator != Estimator::kSmc) continue;
    SmcField smc;
    FrameLayers last;
    double seconds = 0;
    for (int t = 0; t < opt.seq_frames; ++t) {
      const EnvSampling tables = b.sampler == EnvSamplerKind::kAlias ? EnvSampling(&aliases[std::size_t(t)])
                                                                       : EnvSampling(&samplers[std::size_t(t)]);
      const EnvFrame env{frames[t].view(), tables, t ? frames[t - 1].view() : ImageView<const float>(),
                         &cosines[std::size_t(t)]};
      const auto t0 = std::chrono::steady_clock::now();
      last = RenderFrame(scene, rt, env, {}, b.options, t, &smc);
      if (t > 0) seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    seconds /= opt.seq_frames - 1;
    const Error e = Compare(last, ref, mask);
    nlohmann::json bp = params;
    bp["budget"] = b.label;
    bp["env_sampler"] = EnvSamplerName(b.sampler);
    report.Add(MethodName(b), false, bp, seconds,
               {{"seconds_per_frame", seconds}, {"rmse", e.rmse}, {"relmse", e.relmse},
                {"mrays_per_s", (last.shadow_rays + last.camera_rays) / seconds * 1e-6},
                {"table_build_ms", (b.sampler == EnvSamplerKind::kAlias ? alias_ms : table_ms) +
                                       (UsesCosineTables(b) ? cosine_ms : 0)},
                {"smc_initialised_last_frame", last.smc.initialised}});
    const std::string key = SeriesName(b);
    series[key].name = key;
    series[key].x.push_back(seconds);
    series[key].y.push_back(e.relmse);
    if (IsPaperMis(b)) mis_paper_s = seconds;
  }
  fmt::print("=== sphere-lambert-moving-lights-{}x{} (last frame)\n", w, h);
  PrintEqualTime(series, mis_paper_s);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"render: time per frame against error for every estimator, beside raw Embree and Cycles"};
  int threads = 2, repeats = 1, smc_frames = 3, reference_samples = 256, seq_frames = 6;
  bool full = false, quick = false, no_cycles = false;
  std::string data = "../shared/data", scratch = "out/bench/tmp-render";
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--repeats", repeats, "best of N for timings")->capture_default_str();
  app.add_option("--data", data, "the shared data folder (real maps, the bunny); empty: fixtures only")->capture_default_str();
  app.add_option("--reference-samples", reference_samples, "MIS samples of each technique for the reference")
      ->capture_default_str();
  app.add_flag("--full", full, "also the bunny with Blinn-Phong, the soft map on the bunny, and 1280x720");
  app.add_flag("--quick", quick, "160x90, one scene (a smoke test)");
  app.add_flag("--no-cycles", no_cycles, "skip Blender Cycles even where installed");
  std::string only;
  std::vector<std::string> methods;
  app.add_option("--only", only, "only the configurations whose name contains this (e.g. sphere-lambert-sun-640x360)");
  app.add_option("--methods", methods, "only these series' budgets (e.g. mis mis-alias mis-random bis-mix); the reference always runs")
      ->delimiter(',');
  CLI11_PARSE(app, argc, argv);
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  if (!data.empty() && !fs::exists(data + "/envmaps/pedestrian_overpass_1k.hdr")) {
    fmt::print("no shared data at {}: procedural maps only, no bunny\n", data);
    data.clear();
  }
  fs::create_directories(scratch);
  // A part of the comparison goes to its own files, so that it never replaces a whole run's.
  const bool partial = !only.empty() || !methods.empty();
  const std::string out_name = partial ? "render-partial" : "render";
  bench::Report report(out_name);

  std::vector<Config> configs;
  const int w = quick ? 160 : 640, h = quick ? 90 : 360;
  configs.push_back({"sphere", "lambert", "sun", w, h});
  if (!quick) {
    configs.push_back({"sphere", "blinn-phong-50", "sun", w, h});
    configs.push_back({"sphere", "lambert", "soft", w, h});
    configs.push_back({"sphere", "blinn-phong-50", "soft", w, h});
    if (!data.empty()) configs.push_back({"bunny", "lambert", "sun", w, h});
    if (full) {
      if (!data.empty()) {
        configs.push_back({"bunny", "blinn-phong-50", "sun", w, h});
        configs.push_back({"bunny", "lambert", "soft", w, h});
      }
      configs.push_back({"sphere", "lambert", "sun", 1280, 720});
    }
  }
  std::map<std::string, ImageF> maps;
  RenderOptions base;
  base.seed = 3;
  const std::string sequence_tag = fmt::format("sphere-lambert-moving-lights-{}x{}", w, h);
  {
    std::vector<std::string> known, tags{sequence_tag, fmt::format("rolling-sphere-lambert-sun-{}x{}", w, h),
                                         fmt::format("helmet-gltf-sun-{}x{}", w, h)};
    for (const Budget& b : Budgets(base))
      if (std::find(known.begin(), known.end(), SeriesName(b)) == known.end()) known.push_back(SeriesName(b));
    for (const std::string& m : methods)
      if (std::find(known.begin(), known.end(), m) == known.end()) {
        fmt::print(stderr, "bench_render: --methods: unknown series '{}' (known: {})\n", m, fmt::join(known, ", "));
        return 2;
      }
    for (const Config& c : configs) tags.push_back(fmt::format("{}-{}-{}-{}x{}", c.scene, c.material, c.map, c.w, c.h));
    if (std::none_of(tags.begin(), tags.end(), [&](const std::string& t) { return t.find(only) != std::string::npos; })) {
      fmt::print(stderr, "bench_render: --only '{}' names none of this run's configurations ({})\n", only,
                 fmt::join(tags, ", "));
      return 2;
    }
  }

  const Settings opt{threads, repeats, smc_frames, reference_samples, seq_frames, quick, no_cycles,
                     data,    scratch, out_name,   methods,           base};
  for (const Config& c : configs) {
    const std::string tag = fmt::format("{}-{}-{}-{}x{}", c.scene, c.material, c.map, c.w, c.h);
    if (tag.find(only) == std::string::npos) continue;
    fmt::print("=== {}\n", tag);
    if (!maps.count(c.map)) maps[c.map] = LoadMap(c.map, opt.data);
    StillRows(report, opt, c, maps[c.map]);
  }

  // The production asset: the DamagedHelmet glTF, textured, beside the untextured sphere and Cycles.
  if (fmt::format("helmet-gltf-sun-{}x{}", w, h).find(only) != std::string::npos) {
    bench::HelmetBenchOptions ho;
    ho.data = data;
    ho.width = w;
    ho.height = h;
    ho.threads = threads;
    ho.repeats = repeats;
    ho.reference_samples = reference_samples;
    ho.cycles = !no_cycles;
    ho.quick = quick;
    ho.scratch = scratch;
    bench::HelmetRows(report, ho);
  }

  const std::string moving_tag = fmt::format("rolling-sphere-lambert-sun-{}x{}", w, h);
  if (moving_tag.find(only) != std::string::npos) {
    if (!maps.count("sun")) maps["sun"] = LoadMap("sun", data);
    MovingCameraRows(report, base, methods, w, h, maps["sun"], reference_samples, quick ? 4 : seq_frames, scratch);
  }

  if (sequence_tag.find(only) != std::string::npos) MovingLightsRows(report, opt, w, h);
  report.Finish();
  return 0;
}
