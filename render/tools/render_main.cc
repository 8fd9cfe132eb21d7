// vbl-render: CG objects lit by a lat-long sequence, composited into the plate (CPU, Embree).
#include <cstdio>

#include "core/cli.h"
#include "core/content_hash.h"
#include "core/error.h"
#include "render/render_sequence.h"

int main(int argc, char** argv) {
  CLI::App app{"Render objects lit by an environment-map sequence and composite them into the "
               "plate by differential rendering (Embree on the CPU).",
               "vbl-render"};
  vbl::CommonOptions common;
  vbl::render::RenderSequenceOptions o;
  std::string scene_file, shot, estimator = "mis";
  int spp = 4;
  vbl::SetupTool(app, common,
                 {"vbl-render --scene scene.json --env 'env/env.####.exr' --plate 'plate/plate.####.exr' --out render",
                  "vbl-render --shot out/demo/shot          # a grey sphere on the shot's ground",
                  "vbl-render --shot shot --estimator bis --bis-m 400 --bis-n 20 --spp 1"});
  app.add_option("--scene", scene_file, "scene file (vbl.scene/1)");
  app.add_option("--shot", shot, "a vbl-fixture shot: its camera, env/, plate/; output render/");
  app.add_option("--env", o.env, "lat-long sequence");
  app.add_option("--plate", o.plate, "plate sequence to composite into");
  app.add_option("--out", o.out, "output folder");
  app.add_option("--estimator", estimator, "mis, brdf, env or bis")
      ->check(CLI::IsMember({"mis", "brdf", "env", "bis"}))->capture_default_str();
  app.add_option("--spp", spp, "camera samples per pixel (a square: 1, 4, 9, ...)")->capture_default_str();
  app.add_option("--mis-brdf", o.render.mis.bsdf, "N_rho: BSDF samples per camera sample")->capture_default_str();
  app.add_option("--mis-light", o.render.mis.light, "N_L: map samples per camera sample")->capture_default_str();
  app.add_option("--bis-m", o.render.bis.candidates, "BIS candidates M")->capture_default_str();
  app.add_option("--bis-n", o.render.bis.resampled, "BIS resampled N (shadow rays)")->capture_default_str();
  app.add_option("--seed", o.render.seed, "random seed")->capture_default_str();
  app.add_flag("--no-previews", [&](std::int64_t) { o.previews = false; }, "no PNG previews");
  vbl::AddFrameOptions(app, o.frames);
  vbl::AddOutputOptions(app, o.output);
  return vbl::RunTool(app, common, argc, argv, [&] {
    o.render.estimator = vbl::render::ParseEstimator(estimator);
    o.render.samples_per_axis = int(std::lround(std::sqrt(double(spp))));
    if (o.render.samples_per_axis * o.render.samples_per_axis != spp || spp < 1) {
      vbl::Fail("--spp {}: must be a square (1, 4, 9, 16, ...)", spp);
    }
    if (!shot.empty()) {
      o.scene = vbl::render::ShotScene(shot);
      o.scene_hash = vbl::HashFile(shot + "/truth/calib/plate_camera.json");
      if (o.env.empty()) o.env = shot + "/env/env.####.exr";
      if (o.plate.empty()) o.plate = shot + "/plate/plate.####.exr";
      if (o.out.empty()) o.out = shot + "/render";
    } else {
      if (scene_file.empty()) vbl::Fail("--scene or --shot is required");
      o.scene = vbl::render::LoadScene(scene_file);
      o.scene_hash = vbl::HashFile(scene_file);
    }
    if (o.env.empty()) vbl::Fail("--env is required (the lat-long sequence)");
    const vbl::RunSummary s = vbl::render::RenderSequence(o);
    s.Print("vbl-render");
    return 0;
  });
}
