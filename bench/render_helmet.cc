#include "bench/render_helmet.h"

#include <OpenImageIO/texture.h>
#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "bench/common/cycles_script.h"
#include "bench/common/plot.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "render/cpu/embree_scene.h"
#include "render/cpu/render_frame.h"
#include "render/cpu/surface_at_hit.h"
#include "render/scene.h"

namespace fs = std::filesystem;

namespace vbl::bench {
namespace {

using namespace vbl::render;

constexpr float kCameraZ = 3.2f;  // the helmet (2 units tall) fills two thirds of the frame

Scene HelmetScene(const std::string& gltf, int w, int h, bool occlusion) {
  Scene s;
  s.camera.width = w;
  s.camera.height = h;
  s.camera.fov_y_deg = 40;
  s.camera.position_m[2] = kCameraZ;
  s.camera = s.camera.Resolved();
  s.meshes.push_back(LoadMesh(gltf, {}, 1, 0));
  for (SurfaceMaterial& m : s.meshes[0].surfaces) m.apply_occlusion = occlusion;
  return s;
}

struct ObjectError {
  double rmse = 0, relmse = 0;
  int pixels = 0;
};

// Luminance errors over the pixels the reference's object covers fully (the peer's measure too).
ObjectError CompareObject(ImageView<const float> image, ImageView<const float> reference) {
  ObjectError e;
  double sq = 0, rel = 0;
  for (int y = 0; y < reference.height(); ++y)
    for (int x = 0; x < reference.width(); ++x) {
      if (reference.Pixel(x, y)[3] < 1) continue;
      const float* r = reference.Pixel(x, y);
      const float* q = image.Pixel(x, y);
      const double a = Luminance({q[0], q[1], q[2]}), b = Luminance({r[0], r[1], r[2]});
      sq += (a - b) * (a - b);
      rel += (a - b) * (a - b) / (b * b + 1e-2);
      ++e.pixels;
    }
  e.rmse = std::sqrt(sq / std::max(e.pixels, 1));
  e.relmse = rel / std::max(e.pixels, 1);
  return e;
}

struct Timed {
  double seconds = 0;
  FrameLayers layers;
  double mrays() const { return (layers.shadow_rays + layers.camera_rays) / seconds * 1e-6; }
};

Timed RenderTimed(const Scene& scene, const EmbreeScene& rt, const EnvFrame& env, const RenderOptions& o, int repeats) {
  Timed t;
  t.seconds = BestSeconds(repeats, [&] { t.layers = RenderFrame(scene, rt, env, {}, o, 0); });
  return t;
}

// Blender's glTF importer turns glTF's +Y up into its +Z; the bench's map is in vbl's frame,
// which is Blender's after (X, Y, Z)_blender = (z, x, y) (bench/render.cc's Cycles rows): a
// quarter turn about Z takes the imported asset there.
std::string CyclesHelmetScript(const std::string& gltf, const std::string& map_path, const std::string& out_prefix,
                               const std::vector<int>& spp, int threads, int w, int h) {
  return fmt::format(R"PY(
import bpy, math, time, mathutils, numpy
# Debian's Blender 3.4 glTF importer still uses numpy's aliases that numpy 1.24 removed.
for alias, builtin in (("bool", bool), ("int", int), ("float", float), ("object", object)):
    if alias not in numpy.__dict__: setattr(numpy, alias, builtin)
scene = bpy.context.scene
for o in list(bpy.data.objects): bpy.data.objects.remove(o, do_unlink=True)
bpy.ops.import_scene.gltf(filepath="{gltf}")
turn = mathutils.Matrix.Rotation(math.radians(90), 4, "Z")
for o in list(scene.objects):
    if o.parent is None: o.matrix_world = turn @ o.matrix_world
cam_data = bpy.data.cameras.new("cam"); cam_data.sensor_fit = "VERTICAL"; cam_data.angle = math.radians(40)
cam = bpy.data.objects.new("cam", cam_data); scene.collection.objects.link(cam)
cam.matrix_world = mathutils.Matrix(((0, 0, 1, {cz}), (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
scene.camera = cam
)PY",
                     fmt::arg("gltf", gltf), fmt::arg("cz", kCameraZ)) +
         CyclesWorldAndRenders(map_path, threads, w, h, spp, out_prefix, true);
}

// The texture lookups of a frame's camera hits on the helmet, by vbl's mip chains and by
// OpenImageIO's TextureSystem (trilinear, the same isotropic footprint), nanoseconds a lookup.
void TextureLookupRows(Report& report, const Scene& scene, const nlohmann::json& params, int threads) {
  const Mesh& m = scene.meshes[0];
  const SurfaceMaterial& s = m.surfaces[0];
  const EmbreeScene rt(scene);
  const CameraCalibration& c = scene.camera;
  const Vec3 o{float(c.position_m[0]), float(c.position_m[1]), float(c.position_m[2])};
  const float spread = float(1.0 / c.fy);
  std::vector<SurfaceQuery> queries;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const Vec3 d = c.PixelDirection(x + 0.5, y + 0.5);
      const Hit hit = rt.Intersect(o, d);
      if (hit.hit) queries.push_back(QueryAtHit(m, hit, d, spread));
    }
  const std::vector<const TextureRef*> maps = {&s.base_color_map, &s.metallic_roughness_map, &s.normal_map,
                                               &s.emissive_map, &s.occlusion_map};
  const std::size_t lookups = queries.size() * maps.size();
  std::atomic<double> sink{0};
  const double vbl_s = BestSeconds(3, [&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, queries.size(), 1024), [&](const auto& r) {
      double acc = 0;
      for (std::size_t i = r.begin(); i < r.end(); ++i)
        for (const TextureRef* t : maps) {
          float v[4];
          const float lod = queries[i].footprint_log2 + 0.5f * std::log2(float(t->texture->width()) * t->texture->height());
          t->texture->Sample(queries[i].uv, lod, t->sampler, v);
          acc += v[0];
        }
      sink = sink + acc;
    });
  });
  OIIO::TextureSystem* ts = OIIO::TextureSystem::create(false);
  ts->attribute("automip", 1);
  ts->attribute("max_memory_MB", 1024.0f);
  std::vector<OIIO::ustring> files;
  for (const TextureRef* t : maps) files.emplace_back(t->texture->name());
  OIIO::TextureOpt opt;
  opt.mipmode = OIIO::TextureOpt::MipModeTrilinear;
  opt.interpmode = OIIO::TextureOpt::InterpBilinear;
  auto oiio_pass = [&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, queries.size(), 1024), [&](const auto& r) {
      double acc = 0;
      OIIO::TextureSystem::Perthread* thread = ts->get_perthread_info();
      std::vector<OIIO::TextureSystem::TextureHandle*> handles;
      for (const OIIO::ustring& f : files) handles.push_back(ts->get_texture_handle(f, thread));
      for (std::size_t i = r.begin(); i < r.end(); ++i)
        for (OIIO::TextureSystem::TextureHandle* handle : handles) {
          float v[3];
          const float width = std::exp2(queries[i].footprint_log2);
          ts->texture(handle, thread, opt, queries[i].uv.u, 1.0f - queries[i].uv.v, width, 0, 0, width, 3, v);
          acc += v[0];
        }
      sink = sink + acc;
    });
  };
  const auto t0 = std::chrono::steady_clock::now();
  oiio_pass();  // the first pass reads the files and builds their mip levels
  const double oiio_first_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double oiio_s = BestSeconds(3, oiio_pass);
  OIIO::TextureSystem::destroy(ts);
  nlohmann::json p = params;
  p["lookups"] = lookups;
  p["filter"] = "trilinear, isotropic footprint";
  report.Add("vbl-mip", false, p, vbl_s, {{"ns_per_lookup", 1e9 * vbl_s / double(lookups)}, {"threads", threads}});
  report.Add("oiio-texturesystem", true, p, oiio_s,
             {{"ns_per_lookup", 1e9 * oiio_s / double(lookups)}, {"first_pass_seconds", oiio_first_s}, {"threads", threads}});
  fmt::print("texture lookups ({} a frame, 5 maps): vbl mip chains {:.1f} ns, OpenImageIO TextureSystem {:.1f} ns "
             "({:.1f}x; its first pass, reading and mip-mapping the JPEGs, {:.2f} s)\n",
             lookups, 1e9 * vbl_s / double(lookups), 1e9 * oiio_s / double(lookups), oiio_s / vbl_s, oiio_first_s);
}

}  // namespace

void HelmetRows(Report& report, const HelmetBenchOptions& o) {
  const std::string gltf = o.data + "/models/DamagedHelmet/DamagedHelmet.gltf";
  const std::string hdr = o.data + "/envmaps/pedestrian_overpass_1k.hdr";
  if (o.data.empty() || !fs::exists(gltf) || !fs::exists(hdr)) {
    fmt::print("helmet: no {} or {}: rows skipped\n", gltf, hdr);
    return;
  }
  const int w = o.width, h = o.height;
  fmt::print("=== helmet-gltf-sun-{}x{}\n", w, h);
  const ImageF map = LoadImage(hdr).pixels;
  EnvCdfSampler sampler(map.view());
  EnvCosineTables cosine(map.view(), &sampler.texel_weights());
  const EnvFrame env{map.view(), &sampler, {}, &cosine};
  const auto load0 = std::chrono::steady_clock::now();
  const Scene textured = HelmetScene(gltf, w, h, true);
  const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - load0).count();
  std::size_t texture_bytes = 0;
  for (const SurfaceMaterial& s : textured.meshes[0].surfaces)
    for (const TextureRef* t : {&s.base_color_map, &s.metallic_roughness_map, &s.normal_map, &s.emissive_map, &s.occlusion_map})
      if (*t) texture_bytes += t->texture->bytes();
  fmt::print("helmet: loaded with its 5 textures and their mip chains in {:.2f} s ({:.0f} MiB)\n", load_s,
             double(texture_bytes) / (1 << 20));
  Scene untextured = textured;
  untextured.meshes[0].surfaces.clear();
  untextured.meshes[0].material.kind = MaterialKind::kLambert;
  untextured.meshes[0].material.kd = {0.7f, 0.7f, 0.7f};
  Scene sphere = textured;
  sphere.meshes = {MakeSphere({0, 0, 0}, 1.0f, 128)};
  sphere.meshes[0].material.kd = {0.7f, 0.7f, 0.7f};
  const Scene no_occlusion = HelmetScene(gltf, w, h, false);
  const EmbreeScene rt_textured(textured), rt_untextured(untextured), rt_sphere(sphere), rt_no_occlusion(no_occlusion);

  const nlohmann::json params = {{"scene", "helmet"}, {"map", "sun"}, {"resolution", fmt::format("{}x{}", w, h)},
                                 {"asset", "DamagedHelmet.gltf"}};
  RenderOptions base;
  base.seed = 3;
  RenderOptions ref_o = base;
  ref_o.estimator = Estimator::kReference;
  ref_o.reference_samples = o.quick ? 64 : o.reference_samples;
  ref_o.seed = 99;
  const FrameLayers ref = RenderFrame(textured, rt_textured, env, {}, ref_o, 0);
  const FrameLayers ref_no_occlusion = RenderFrame(no_occlusion, rt_no_occlusion, env, {}, ref_o, 0);

  // Rays per second, textured against untextured, in the same run.
  const Timed t_sphere = RenderTimed(sphere, rt_sphere, env, base, o.repeats);
  const Timed t_plain = RenderTimed(untextured, rt_untextured, env, base, o.repeats);
  const Timed t_tex = RenderTimed(textured, rt_textured, env, base, o.repeats);
  const ObjectError e_tex = CompareObject(t_tex.layers.object.view(), ref.object.view());
  auto add = [&](const std::string& what, const Timed& t, const nlohmann::json& extra = nlohmann::json::object()) {
    nlohmann::json p = params;
    p["material"] = what;
    p["budget"] = "N_rho=N_L=15";
    nlohmann::json metrics = {{"seconds_per_frame", t.seconds}, {"mrays_per_s", t.mrays()}};
    metrics.update(extra);
    report.Add("mis", false, p, t.seconds, metrics);
  };
  add("untextured-sphere", t_sphere);
  add("untextured-lambert", t_plain);
  add("gltf-textured", t_tex,
      {{"rmse", e_tex.rmse}, {"relmse", e_tex.relmse}, {"mrays_ratio_to_untextured_sphere", t_tex.mrays() / t_sphere.mrays()},
       {"mrays_ratio_to_untextured_helmet", t_tex.mrays() / t_plain.mrays()}, {"load_seconds", load_s},
       {"texture_mib", double(texture_bytes) / (1 << 20)}});
  fmt::print("MIS 15+15: untextured sphere {:.1f} Mrays/s ({:.1f} ms), untextured helmet {:.1f} Mrays/s ({:.1f} ms), "
             "textured helmet {:.1f} Mrays/s ({:.1f} ms, relMSE {:.4g}): textured / sphere {:.0f}%\n",
             t_sphere.mrays(), 1e3 * t_sphere.seconds, t_plain.mrays(), 1e3 * t_plain.seconds, t_tex.mrays(),
             1e3 * t_tex.seconds, e_tex.relmse, 100 * t_tex.mrays() / t_sphere.mrays());

  // vbl's error against time (occlusion off, as Blender's importer leaves it) for the
  // equal-error comparison.
  Series ours{"vbl-mis", {}, {}};
  FrameLayers ours_15;
  for (int n : {2, 4, 8, 15, 32}) {
    RenderOptions b = base;
    b.mis = {n, n};
    const Timed t = RenderTimed(no_occlusion, rt_no_occlusion, env, b, o.repeats);
    const ObjectError e = CompareObject(t.layers.object.view(), ref_no_occlusion.object.view());
    nlohmann::json p = params;
    p["material"] = "gltf-textured-no-occlusion";
    p["budget"] = fmt::format("N_rho=N_L={}", n);
    report.Add("mis", false, p, t.seconds,
               {{"seconds_per_frame", t.seconds}, {"mrays_per_s", t.mrays()}, {"rmse", e.rmse}, {"relmse", e.relmse}});
    ours.x.push_back(t.seconds);
    ours.y.push_back(e.relmse);
    if (n == 15) ours_15 = t.layers;
  }
  TextureLookupRows(report, textured, params, o.threads);

  if (!o.cycles || std::system("command -v blender >/dev/null 2>&1") != 0) {
    fmt::print("helmet: no Blender: no Cycles rows\n");
    return;
  }
  const std::string map_path = fs::absolute(o.scratch + "/helmet_map.exr").string();
  ExrWriteOptions fo;
  fo.pixel_type = ExrPixelType::kFloat;
  WriteExr(map_path, map.view(), {}, fo);
  const std::vector<int> spp = o.quick ? std::vector<int>{1, 4, 16, 64} : std::vector<int>{1, 4, 16, 64, 256, 1024};
  const std::string prefix = fs::absolute(o.scratch + "/cycles_helmet_").string();
  std::map<int, double> seconds = RunCyclesScript(
      o.scratch, "cycles_helmet", CyclesHelmetScript(fs::absolute(gltf).string(), map_path, prefix, spp, o.threads, w, h), spp);
  if (seconds.empty()) return;
  // Each renderer's noise against its own converged image (Cycles' BSDF is Blender's Principled,
  // not the glTF appendix's: the two converged images differ by the model, reported apart).
  const ImageF cycles_ref = ReadExr(prefix + std::to_string(spp.back()) + ".exr").pixels;
  const ObjectError model = CompareObject(cycles_ref.view(), ref_no_occlusion.object.view());
  double ours_sum = 0, theirs_sum = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (ref_no_occlusion.object(x, y, 3) < 1) continue;
      const float* a = ref_no_occlusion.object.view().Pixel(x, y);
      const float* b = cycles_ref.view().Pixel(x, y);
      ours_sum += Luminance({a[0], a[1], a[2]});
      theirs_sum += Luminance({b[0], b[1], b[2]});
    }
  const double brightness_ratio = theirs_sum > 0 ? ours_sum / theirs_sum : 0;
  fmt::print("helmet: Cycles {} spp against vbl's reference: relMSE {:.4g}, mean luminance vbl / Cycles {:.3f} (the two "
             "BSDFs' difference)\n", spp.back(), model.relmse, brightness_ratio);
  ImageF cycles_shown;
  for (std::size_t i = 1; i + 1 < spp.size(); ++i) {  // 1 spp is the warm-up (scene sync, textures)
    const int s = spp[i];
    const ImageF img = ReadExr(prefix + std::to_string(s) + ".exr").pixels;
    const ObjectError e = CompareObject(img.view(), cycles_ref.view());
    const double sampling = seconds[s] - seconds[spp.front()];
    nlohmann::json p = params;
    p["material"] = "gltf-textured-no-occlusion";
    p["budget"] = fmt::format("{} spp", s);
    nlohmann::json metrics = {{"seconds_per_frame", seconds[s]}, {"sampling_seconds_over_1spp", sampling}, {"rmse", e.rmse},
                              {"relmse", e.relmse}, {"relmse_against_vbl_reference", CompareObject(img.view(), ref_no_occlusion.object.view()).relmse},
                              {"model_difference_relmse", model.relmse}, {"mean_luminance_ratio_vbl_to_cycles", brightness_ratio}};
    // vbl's time at the same noise (its error against its own reference), interpolated.
    std::optional<double> vbl_s;
    for (std::size_t k = 1; k < ours.x.size(); ++k) {
      const double a = ours.y[k - 1], b = ours.y[k];
      if (e.relmse <= std::max(a, b) && e.relmse >= std::min(a, b) && a > 0 && b > 0 && a != b) {
        const double f = (std::log(e.relmse) - std::log(a)) / (std::log(b) - std::log(a));
        vbl_s = std::exp(std::log(ours.x[k - 1]) + f * (std::log(ours.x[k]) - std::log(ours.x[k - 1])));
      }
    }
    if (vbl_s) {
      metrics["vbl_mis_seconds_at_equal_error"] = *vbl_s;
      metrics["speedup_equal_error"] = seconds[s] / *vbl_s;
      metrics["speedup_equal_error_sampling"] = sampling / *vbl_s;
    }
    report.Add("cycles", true, p, seconds[s], metrics);
    fmt::print("cycles {:4d} spp: relMSE {:.4g} against its {} spp, {:.2f} s ({:.2f} s sampling){}\n", s, e.relmse, spp.back(),
               seconds[s], sampling,
               vbl_s ? fmt::format("; vbl MIS at that error {:.3f} s: {:.0f}x ({:.0f}x sampling only)", *vbl_s, seconds[s] / *vbl_s,
                                   sampling / *vbl_s)
                     : std::string("; outside vbl's budgets' errors"));
    if (s == 64 || cycles_shown.empty()) cycles_shown = img;
  }
  // Side by side for people: vbl MIS 15+15 | Cycles 64 spp, and the two converged images below.
  ImageF sheet(2 * w, 2 * h, 3, 0.0f);
  auto paste = [&](ImageView<const float> img, int ox, int oy) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) sheet(ox + x, oy + y, c) = img.Pixel(x, y)[c];
  };
  paste(ours_15.object.view(), 0, 0);
  paste(cycles_shown.view(), w, 0);
  paste(ref_no_occlusion.object.view(), 0, h);
  paste(cycles_ref.view(), w, h);
  WritePreview("out/bench/render-helmet.png", sheet.view());
  fmt::print("helmet: out/bench/render-helmet.png: vbl MIS 15+15 | Cycles 64 spp (top), vbl's reference | Cycles {} spp\n",
             spp.back());
}

}  // namespace vbl::bench
