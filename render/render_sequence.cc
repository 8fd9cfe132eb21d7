#include "render/render_sequence.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <filesystem>

#include "core/config.h"
#include "core/content_hash.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "core/sequence.h"
#include "core/up_to_date.h"

namespace fs = std::filesystem;

namespace vbl::render {

Scene ShotScene(const std::string& shot, float radius) {
  Scene s;
  s.camera = LoadCameraCalibration(shot + "/truth/calib/plate_camera.json");
  const nlohmann::json answers = ParseJsonFile(shot + "/truth/answers.json");
  Ground g;
  const auto albedo = answers["plate"]["ground"]["albedo"].get<std::vector<double>>();
  g.albedo = {float(albedo[0]), float(albedo[1]), float(albedo[2])};
  s.ground = g;
  // 4 m along the camera's view, projected onto the ground.
  Vec3 forward = s.camera.camera_to_world * Vec3{0, 0, -1};
  forward.y = 0;
  forward = Normalize(forward);
  Mesh sphere = MakeSphere(forward * 4.0f + Vec3{0, radius, 0}, radius);
  sphere.material.kd = {0.7f, 0.7f, 0.7f};
  s.meshes.push_back(std::move(sphere));
  return s;
}

RunSummary RenderSequence(const RenderSequenceOptions& o) {
  RunSummary summary;
  if (o.out.empty()) Fail("--out is required (the render folder)");
  const SequencePattern env = SequencePattern::Parse(o.env);
  const std::vector<int> frames = o.frames.Resolve(env);
  const FramePlan plan = PlanFrames(env, frames, o.frames.policy());
  summary.missing = std::int64_t(plan.missing.size());
  const SequencePattern beauty = SequencePattern::Parse(o.out + "/beauty.####.exr");
  const SequencePattern shadow = SequencePattern::Parse(o.out + "/shadow.####.exr");
  const SequencePattern comp = SequencePattern::Parse(o.out + "/comp.####.exr");
  const std::optional<SequencePattern> plate =
      o.plate.empty() ? std::nullopt : std::optional<SequencePattern>(SequencePattern::Parse(o.plate));
  const EmbreeScene rt(o.scene);
  spdlog::info("Embree BVH of {} mesh(es) built in {:.1f} ms", o.scene.meshes.size(), 1e3 * rt.build_seconds());
  const nlohmann::json params = {{"estimator", EstimatorName(o.render.estimator)},
                                 {"mis", {o.render.mis.bsdf, o.render.mis.light}},
                                 {"bis", {o.render.bis.candidates, o.render.bis.resampled}},
                                 {"samples_per_pixel", o.render.samples_per_axis * o.render.samples_per_axis},
                                 {"seed", o.render.seed}};
  EnvCdfSampler sampler;
  std::string sampler_hash;
  ExrWriteOptions exr = o.output.ExrOptions();
  Progress progress("vbl-render", std::int64_t(plan.frames.size()));
  for (const FrameSource& f : plan.frames) {
    nlohmann::json inputs = {{"env", HashFile(f.path)}, {"scene", o.scene_hash}};
    std::string plate_path;
    if (plate) {
      plate_path = plate->PathFor(f.frame);
      inputs["plate"] = HashFile(plate_path);
    }
    nlohmann::json frame_params = params;
    frame_params["frame"] = f.frame;
    const std::string out_path = plate ? comp.PathFor(f.frame) : beauty.PathFor(f.frame);
    if (!NeedsWrite(out_path, frame_params, inputs, o.output.force)) {
      ++summary.skipped;
      progress.Advance();
      continue;
    }
    const ExrImage map = ReadExr(f.path);
    summary.sanitized.nan += map.nan_count;
    summary.sanitized.inf += map.inf_count;
    if (map.pixels.channels() < 3 || map.pixels.width() != 2 * map.pixels.height()) {
      Fail("{}: frame {}: not an RGB lat-long map ({}x{})", f.path, f.frame, map.pixels.width(), map.pixels.height());
    }
    // A map whose content did not change keeps its sampling tables.
    if (inputs["env"] != sampler_hash) {
      sampler.Build(map.pixels.view());
      sampler_hash = inputs["env"];
    }
    ImageF plate_img;
    if (plate) plate_img = ReadExr(plate_path).pixels;
    const FrameLayers layers = RenderFrame(o.scene, rt, map.pixels.view(), sampler,
                                           plate ? plate_img.view() : ImageView<const float>(), o.render, f.frame);
    Metadata m;
    m.stage = "render";
    m.params = frame_params;
    m.inputs = inputs;
    m.timecode_frame = f.frame;
    summary.sanitized += WriteExr(beauty.PathFor(f.frame), layers.object.view(), m, exr).sanitized;
    WriteExr(shadow.PathFor(f.frame), layers.shadow.view(), m, exr);
    if (plate) {
      WriteExr(comp.PathFor(f.frame), layers.composite.view(), m, exr);
      if (o.previews) WritePreview(o.out + fmt::format("/preview/comp.{:04d}.png", f.frame), layers.composite.view());
    }
    ++summary.written;
    progress.Advance();
  }
  progress.Finish();
  return summary;
}

}  // namespace vbl::render
