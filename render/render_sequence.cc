#include "render/render_sequence.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>

#include "core/config.h"
#include "core/content_hash.h"
#include "core/rgb_frame.h"
#include "core/color_space.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "core/sequence.h"
#include "core/tool_paths.h"
#include "core/up_to_date.h"

namespace fs = std::filesystem;

namespace vbl::render {

Scene ShotScene(const std::string& shot, float radius) {
  Scene s;
  s.camera = LoadCameraCalibration(shot + "/calib/plate_camera.json");
  const GroundCalibration ground = LoadGroundCalibration(shot + "/calib/ground.json");
  Ground g;
  g.height_m = float(ground.height_m);
  g.albedo = {float(ground.albedo[0]), float(ground.albedo[1]), float(ground.albedo[2])};
  s.ground = g;
  // 4 m along the camera's view, projected onto the ground.
  Vec3 forward = s.camera.camera_to_world * Vec3{0, 0, -1};
  forward.y = 0;
  forward = Normalize(forward);
  const Vec3 foot{float(s.camera.position_m[0]), g.height_m, float(s.camera.position_m[2])};
  Mesh sphere = MakeSphere(foot + forward * 4.0f + Vec3{0, radius, 0}, radius);
  sphere.material.kd = {0.7f, 0.7f, 0.7f};
  s.meshes.push_back(std::move(sphere));
  return s;
}

// preview/comp.mp4 from the PNG previews through ffmpeg, where it is installed (H.264, 24 fps);
// a missing ffmpeg or a failed encode is a warning, never a failed render.
void WritePreviewMovie(const std::string& out, int first_frame) {
  const auto ffmpeg = FindOnPath("ffmpeg");
  if (!ffmpeg) {
    spdlog::info("ffmpeg not installed: no MP4 preview");
    return;
  }
  const std::string movie = out + "/preview/comp.mp4";
  const std::string tmp = out + "/preview/.comp.vbl-tmp.mp4";
  const int rc = RunProcess(*ffmpeg, {"-loglevel", "error", "-y", "-framerate", "24", "-start_number",
                                      std::to_string(first_frame), "-i", out + "/preview/comp.%04d.png", "-vf",
                                      "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p", tmp});
  std::error_code ec;
  if (rc == 0) {
    fs::rename(tmp, movie, ec);
    if (!ec) spdlog::info("preview movie {}", movie);
  } else {
    fs::remove(tmp, ec);
    spdlog::warn("ffmpeg failed (exit {}): no MP4 preview", rc);
  }
}

namespace {

// One RGB frame of any image the project reads: EXR through OpenEXR (the size checked from the
// header before a pixel is decoded), Radiance .hdr, PNG, JPEG, TIFF through OpenImageIO
// (core/image_io.h, as linear float). `check(width, height, rgb)` refuses what the frame may not
// be; NaN/Inf are counted into `summary` and replaced; a fourth channel (alpha) is dropped.
// A frame of the maps or the plate (core/rgb_frame.h), its replaced values counted in the run's.
ImageF ReadInputFrame(const std::string& path, int frame, const std::function<void(int, int, bool)>& check,
                      RunSummary* summary, const std::string& given_space, std::vector<AttributeText>* attributes = nullptr) {
  RgbFrame f = ReadRgbFrame(path, frame, check, given_space);
  summary->input_sanitized += f.replaced;
  if (attributes) *attributes = std::move(f.attributes);
  return std::move(f.pixels);
}

// What a compositor needs of the plate, carried into the layers made from it: its frame rate,
// timecode, camera serial number, capture date and pixel aspect ratio.
void CarryPlateMetadata(const std::vector<AttributeText>& plate, Metadata* m) {
  for (const AttributeText& a : plate) {
    if (a.name == "framesPerSecond") {
      int num = 0, den = 0;
      if (std::sscanf(a.value.c_str(), "%d/%d", &num, &den) == 2 && num > 0 && den > 0) m->frames_per_second = double(num) / den;
    } else if (a.name == "timeCode") {
      m->timecode = a.value.substr(0, 11);
    } else if (a.name == "cameraSerialNumber") {
      m->camera_serial_number = a.value;
    } else if (a.name == "capDate") {
      m->capture_date = a.value;
    } else if (a.name == "pixelAspectRatio") {
      m->pixel_aspect_ratio = std::strtof(a.value.c_str(), nullptr);
    }
  }
}

}  // namespace

RunSummary RenderSequence(const RenderSequenceOptions& o) {
  RunSummary summary;
  if (o.out.empty()) Fail("--out is required (the render folder)");
  const SequencePattern env = SequencePattern::Parse(o.env);
  const std::optional<SequencePattern> plate =
      o.plate.empty() ? std::nullopt : std::optional<SequencePattern>(SequencePattern::Parse(o.plate));
  // One map with a plate sequence: that map lights every frame of the plate.
  const bool one_map = !env.is_sequence() && plate && plate->is_sequence();
  const SequencePattern& frame_source = one_map ? *plate : env;
  const std::vector<int> frames = o.frames.Resolve(frame_source);
  const FramePlan plan = PlanFrames(frame_source, frames, o.frames.policy());
  summary.missing = std::int64_t(plan.missing.size());
  const SequencePattern beauty = SequencePattern::Parse(o.out + "/beauty.####.exr");
  const SequencePattern shadow = SequencePattern::Parse(o.out + "/shadow.####.exr");
  const SequencePattern comp = SequencePattern::Parse(o.out + "/comp.####.exr");
  // The scene at each frame: the camera on its track, the animated meshes at their keys. Every
  // frame's camera is checked before the first is rendered (a frame the track lacks is named).
  Scene posed = o.scene;
  for (const FrameSource& f : plan.frames) posed.CameraAt(f.frame);
  if (!plan.frames.empty()) posed.PoseMeshes(plan.frames.front().frame);
  EmbreeScene rt(posed, o.bvh_update);
  spdlog::info("Embree BVH of {} mesh(es) built in {:.1f} ms", o.scene.meshes.size(), 1e3 * rt.build_seconds());
  double bvh_update_s = 0;
  int bvh_updates = 0;
  const RenderOptions& r = o.render;
  if (r.estimator == Estimator::kSmc && r.smc.reinit_ratio > 0) {
    spdlog::warn("--smc-reinit {}: redrawing a point whose own estimate jumped biases SMC low under moving light "
                 "(half the brightness in five frames of a moving sun); leave it 0 for an unbiased SMC",
                 r.smc.reinit_ratio);
  }
  const nlohmann::json params = {
      {"estimator", EstimatorName(r.estimator)},
      {"env_sampler", EnvSamplerName(o.env_sampler)},
      {"mis", {r.mis.bsdf, r.mis.light, SamplePointsName(r.mis.points)}},
      {"bis", {r.bis.candidates, r.bis.resampled, CandidateSourceName(r.bis.source), SamplePointsName(r.bis.points)}},
      {"smc", {{"particles", r.smc.particles}, {"intermediate", r.smc.intermediate},
               {"ess_fraction", r.smc.ess_fraction}, {"nu", r.smc.local_probability},
               {"step_rad", r.smc.step_rad}, {"reinit_ratio", r.smc.reinit_ratio},
               {"light_change_ratio", r.smc.light_change_ratio},
               {"candidates", r.smc.init_candidates}, {"source", CandidateSourceName(r.smc.source)},
               {"points", SamplePointsName(r.smc.points)}}},
      {"reference_samples", r.reference_samples},
      {"target_error", r.target_error},
      {"max_rounds", r.max_rounds},
      {"samples_per_pixel", r.samples_per_axis * r.samples_per_axis},
      {"seed", r.seed},
      {"cosine_map_draws", r.cosine_map_draws},
      {"color", {{"working", ColorConfig::Current().working()}, {"env_space", o.env_space}, {"plate_space", o.plate_space}}}};
  EnvTables tables(o.env_sampler);
  // MIS and env draw from the map per normal bin on Lambert surfaces (the ground is one): those
  // tables too, rebuilt with the others, where some surface will use them.
  const bool some_lambert = o.scene.ground || std::any_of(o.scene.meshes.begin(), o.scene.meshes.end(),
                                                          [](const Mesh& m) { return DrawsPerNormal(m.material); });
  const bool per_normal = r.cosine_map_draws && some_lambert &&
                          (r.estimator == Estimator::kMis || r.estimator == Estimator::kEnv) && r.mis.light > 0;
  EnvCosineTables cosine;
  std::string sampler_hash;
  // SMC: the particles and the previous frame's map.
  SmcField smc;
  CameraHitsCache camera_hits;  // a still scene's camera samples, traced once for the sequence
  ImageF prev_map;
  int prev_frame = SmcField::kNoFrame;
  double table_ms = 0, first_table_ms = 0;  // the first build also allocates the tables (page faults)
  int tables_built = 0;
  std::int64_t rays = 0;
  bool warned_empty = false;
  ExrWriteOptions exr = o.output.ExrOptions();
  Progress progress("vbl-render", std::int64_t(plan.frames.size()));
  for (const FrameSource& f : plan.frames) {
    const std::string env_path = one_map ? env.text() : f.path;
    nlohmann::json inputs = {{"env", HashFile(env_path)}, {"scene", o.scene_hash}};
    std::string plate_path;
    if (plate) {
      plate_path = plate->PathFor(f.frame);
      inputs["plate"] = HashFile(plate_path);
    }
    nlohmann::json frame_params = params;
    frame_params["frame"] = f.frame;
    if (o.scene.track) {
      const CameraCalibration c = o.scene.CameraAt(f.frame);
      frame_params["camera"] = {{"position_m", {c.position_m[0], c.position_m[1], c.position_m[2]}},
                                {"camera_to_world", RowMajor(c.camera_to_world)}, {"fy", c.fy}};
    }
    const std::string out_path = plate ? comp.PathFor(f.frame) : beauty.PathFor(f.frame);
    if (!NeedsWrite(out_path, frame_params, inputs, o.output.force)) {
      ++summary.skipped;
      progress.Advance();
      continue;
    }
    const ImageF map = ReadInputFrame(env_path, f.frame, [&](int w, int h, bool rgb) {
      if (w != 2 * h || !rgb) Fail("{}: frame {}: not an RGB lat-long map ({}x{})", env_path, f.frame, w, h);
    }, &summary, o.env_space);
    // A map whose content did not change keeps its sampling tables.
    if (inputs["env"] != sampler_hash) {
      const auto t0 = std::chrono::steady_clock::now();
      tables.Build(map.view());
      if (per_normal) cosine.Build(map.view(), &tables.texel_weights());
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      (tables_built == 0 ? first_table_ms : table_ms) += ms;
      ++tables_built;
      sampler_hash = inputs["env"];
    }
    ImageF plate_img;
    std::vector<AttributeText> plate_attributes;
    if (plate) {
      plate_img = ReadInputFrame(plate_path, f.frame, [&](int w, int h, bool rgb) {
        if (w != o.scene.camera.width || h != o.scene.camera.height) {
          Fail("{}: frame {}: the plate is {}x{} but the camera is {}x{}", plate_path, f.frame, w, h, o.scene.camera.width,
               o.scene.camera.height);
        }
        if (!rgb) Fail("{}: frame {}: the plate is not RGB", plate_path, f.frame);
      }, &summary, o.plate_space, &plate_attributes);
    }
    posed.camera = o.scene.CameraAt(f.frame);
    if (posed.PoseMeshes(f.frame)) {
      bvh_update_s += rt.Update();
      ++bvh_updates;
    }
    EnvFrame env_frame{map.view(), tables.sampling(),
                       prev_frame == f.frame - 1 ? prev_map.view() : ImageView<const float>(),
                       per_normal ? &cosine : nullptr};
    const FrameLayers layers = RenderFrame(posed, rt, env_frame, plate ? plate_img.view() : ImageView<const float>(),
                                           o.render, f.frame, &smc, &camera_hits);
    rays += layers.shadow_rays;
    if (layers.shaded_pixels == 0 && !warned_empty) {
      spdlog::warn("{}: frame {}: the camera sees no object and no ground: every pixel is the plate", env_path, f.frame);
      warned_empty = true;
    }
    if (r.estimator == Estimator::kSmc) {
      spdlog::debug("frame {}: smc initialised {} (ratio/lost {}), resampled {}, accepted {:.0f}%, min ESS {:.2f} N",
                    f.frame, layers.smc.initialised, layers.smc.reinit_ratio, layers.smc.resampled,
                    layers.smc.moves ? 100.0 * layers.smc.accepted / layers.smc.moves : 0.0,
                    layers.smc.min_ess_fraction);
      prev_map = map;
      prev_frame = f.frame;
    }
    Metadata m;
    m.stage = "render";
    m.params = frame_params;
    m.inputs = inputs;
    m.timecode_frame = f.frame;
    CarryPlateMetadata(plate_attributes, &m);
    summary.output_sanitized += WriteExr(beauty.PathFor(f.frame), layers.object.view(), m, exr).sanitized;
    WriteExr(shadow.PathFor(f.frame), layers.shadow.view(), m, exr);
    if (plate) {
      WriteExr(comp.PathFor(f.frame), layers.composite.view(), m, exr);
      if (o.previews) WritePreview(o.out + fmt::format("/preview/comp.{:04d}.png", f.frame), layers.composite.view());
    }
    ++summary.written;
    progress.Advance();
  }
  progress.Finish();
  if (o.previews && plate && !plan.frames.empty()) WritePreviewMovie(o.out, plan.frames.front().frame);
  if (bvh_updates > 0) {
    spdlog::info("animated meshes: BVH {} {} time(s), {:.2f} ms each", o.bvh_update == BvhUpdate::kRefit ? "refitted" : "rebuilt",
                 bvh_updates, 1e3 * bvh_update_s / bvh_updates);
  }
  if (tables_built > 0) {
    const std::string later = tables_built > 1 ? fmt::format(", then {:.1f} ms each", table_ms / (tables_built - 1)) : "";
    spdlog::info("map tables built {} time(s): the first in {:.1f} ms (allocating them){}; {:.1f} M shadow rays traced",
                 tables_built, first_table_ms, later, rays * 1e-6);
  }
  return summary;
}

}  // namespace vbl::render
