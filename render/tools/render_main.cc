// vbl-render: CG objects lit by a lat-long sequence, composited into the plate (CPU, Embree).
#include <cstdio>

#include "core/cli.h"
#include "core/content_hash.h"
#include "core/error.h"
#include "core/track_options.h"
#include "render/render_sequence.h"

int main(int argc, char** argv) {
  CLI::App app{"Render objects lit by an environment-map sequence and composite them into the "
               "plate by differential rendering (Embree on the CPU).",
               "vbl-render"};
  vbl::CommonOptions common;
  vbl::render::RenderSequenceOptions o;
  std::string scene_file, shot, estimator = "mis", env_sampler = "cdf", points = "owen-sobol";
  int spp = 4;
  vbl::SetupTool(app, common,
                 {"vbl-render --scene scene.json --env 'env/env.####.exr' --plate 'plate/plate.####.exr' --out render",
                  "vbl-render --shot out/demo/shot          # a grey sphere on the shot's ground",
                  "vbl-render --shot shot --estimator bis --bis-m 400 --bis-n 20 --spp 1",
                  "vbl-render --shot shot --estimator smc --smc-n 8 --smc-k 3     # particles across frames",
                  "vbl-render --shot shot --target-error 0.02 --max-rounds 32   # adaptive per pixel",
                  "vbl-render --shot shot --camera-track shot/track/plate.chan  # a moving camera (Nuke ZXY)"});
  app.add_option("--scene", scene_file, "scene file (vbl.scene/1)");
  app.add_option("--shot", shot, "a vbl-fixture shot: its camera, env/, plate/; output render/");
  vbl::TrackOptions track;
  vbl::AddTrackOptions(app, track);
  app.add_option("--env", o.env, "lat-long map sequence, or one map for every plate frame (EXR, .hdr, PNG, JPEG, TIFF)");
  app.add_option("--plate", o.plate, "plate sequence to composite into (EXR, or any image OpenImageIO reads)");
  app.add_option("--env-space", o.env_space, "the maps' OCIO colour space (default: each EXR's oiio:ColorSpace, else the working space; .hdr: linear Rec.709)");
  app.add_option("--plate-space", o.plate_space, "the plate's OCIO colour space (default: each EXR's oiio:ColorSpace, else the working space; 8-bit: sRGB)");
  app.add_option("--out", o.out, "output folder");
  app.add_option("--estimator", estimator, "mis, brdf, env, bis, smc or reference (converged MIS)")
      ->check(CLI::IsMember({"mis", "brdf", "env", "bis", "smc", "reference"}))->capture_default_str();
  app.add_option("--env-sampler", env_sampler,
                 "the map's tables: cdf (marginal and conditional CDFs, the paper's) or alias (O(1) draws)")
      ->check(CLI::IsMember({"cdf", "alias"}))->capture_default_str();
  app.add_option("--spp", spp, "camera samples per pixel (a square: 1, 4, 9, ... 1024)")
      ->check(CLI::Range(1, 1024))->capture_default_str();
  app.add_option("--mis-brdf", o.render.mis.bsdf, "N_rho: BSDF samples per camera sample (0 to 4096)")
      ->check(CLI::Range(0, 4096))->capture_default_str();
  app.add_option("--mis-light", o.render.mis.light, "N_L: map samples per camera sample (0 to 4096)")
      ->check(CLI::Range(0, 4096))->capture_default_str();
  app.add_option("--sample-points", points,
                 "how MIS, BIS and SMC's BIS draw place each technique's samples: owen-sobol (stratified, scrambled per shading point) or random")
      ->check(CLI::IsMember({"owen-sobol", "random"}))->capture_default_str();
  app.add_flag("--own-map-draws", [&](std::int64_t) { o.render.share_map_draws = false; },
               "MIS and env: each shading point draws its own map samples (default: a random block of 2^16 draws made once a frame, the same statistics per pixel for less time)");
  app.add_flag("--plain-map-draws", [&](std::int64_t) { o.render.cosine_map_draws = false; },
               "MIS and env: draw from the map in proportion to radiance alone (default: radiance x a bound of the cosine for the point's normal bin, no draws below its horizon; 5x less error on a sunlit sphere)");
  app.add_flag("--trace-every-ray", [&](std::int64_t) { o.render.skip_unblockable_rays = false; },
               "trace shadow rays that miss every object's bounding sphere too (default: those are visible without tracing, the same answer)");
  app.add_option("--bis-m", o.render.bis.candidates, "BIS candidates M")
      ->check(CLI::Range(1, vbl::render::kMaxCandidates))->capture_default_str();
  app.add_option("--bis-n", o.render.bis.resampled, "BIS resampled N (shadow rays)")
      ->check(CLI::Range(1, 1 << 16))->capture_default_str();
  std::string bis_source = "brdf", smc_source = "brdf";
  const std::vector<std::string> sources{"brdf", "env", "mix"};
  app.add_option("--bis-source", bis_source, "where BIS candidates come from: brdf (the paper's), env or mix")
      ->check(CLI::IsMember(sources))->capture_default_str();
  vbl::render::SmcParams& smc = o.render.smc;
  app.add_option("--smc-source", smc_source, "SMC's initial candidates and independent moves: brdf, env or mix")
      ->check(CLI::IsMember(sources))->capture_default_str();
  app.add_option("--smc-n", smc.particles, "SMC particles N per camera sample")
      ->check(CLI::Range(1, vbl::render::kMaxSmcParticles))->capture_default_str();
  app.add_option("--smc-k", smc.intermediate, "SMC intermediate (bridging) targets K per frame")
      ->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--smc-ess", smc.ess_fraction, "resample when ESS < this x N")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--smc-nu", smc.local_probability, "probability of a local MH step (else an independent BSDF draw)")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--smc-step", smc.step_rad, "local step radius (rad) for a lobe 1 rad wide")
      ->check(CLI::Range(1e-4, 3.2))->capture_default_str();
  app.add_option("--smc-reinit", smc.reinit_ratio,
                 "also reinitialise a point when its own Z_t/Z_t-1 leaves [1/r, r] (the paper's; biased low under moving light); 0: never")
      ->check(CLI::Range(0.0, 1e30))->capture_default_str();
  app.add_option("--smc-light-change", smc.light_change_ratio,
                 "reinitialise every point when over 0.1% of a frame's light lies in texels this many times brighter than the frame before")
      ->check(CLI::Range(1.0, 1e30))->capture_default_str();
  app.add_option("--smc-m", smc.init_candidates, "BIS candidates M when (re)initialising")
      ->check(CLI::Range(1, vbl::render::kMaxCandidates))->capture_default_str();
  app.add_option("--reference-samples", o.render.reference_samples, "samples of each technique for `reference`")
      ->check(CLI::Range(1, 1 << 20))->capture_default_str();
  app.add_option("--target-error", o.render.target_error,
                 "stop shading a pixel once its relative standard error is below this (0: off)")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--max-rounds", o.render.max_rounds, "most estimator rounds per pixel with --target-error")
      ->check(CLI::Range(vbl::render::kMinRounds, 4096))->capture_default_str();
  app.add_option("--seed", o.render.seed, "random seed")->capture_default_str();
  app.add_flag("--no-previews", [&](std::int64_t) { o.previews = false; }, "no PNG previews");
  vbl::AddFrameOptions(app, o.frames);
  vbl::AddOutputOptions(app, o.output);
  return vbl::RunTool(app, common, argc, argv, [&] {
    o.render.estimator = vbl::render::ParseEstimator(estimator);
    o.env_sampler = env_sampler == "alias" ? vbl::render::EnvSamplerKind::kAlias : vbl::render::EnvSamplerKind::kCdf;
    const auto sample_points = points == "random" ? vbl::render::SamplePoints::kIndependent : vbl::render::SamplePoints::kOwenSobol;
    o.render.mis.points = o.render.bis.points = o.render.smc.points = sample_points;
    o.render.bis.source = vbl::render::ParseCandidateSource(bis_source);
    o.render.smc.source = vbl::render::ParseCandidateSource(smc_source);
    if (o.render.target_error > 0 && o.render.estimator == vbl::render::Estimator::kSmc) {
      vbl::Fail("--target-error does not combine with --estimator smc (its particles are one per sample)");
    }
    o.render.samples_per_axis = int(std::lround(std::sqrt(double(spp))));
    if (o.render.samples_per_axis * o.render.samples_per_axis != spp || spp < 1) {
      vbl::Fail("--spp {}: must be a square (1, 4, 9, 16, ...)", spp);
    }
    if (!shot.empty()) {
      o.scene = vbl::render::ShotScene(shot);
      o.scene_hash = vbl::HashBytes(vbl::HashFile(shot + "/calib/plate_camera.json") + vbl::HashFile(shot + "/calib/ground.json"));
      if (o.env.empty()) o.env = shot + "/env/env.####.exr";
      if (o.plate.empty()) o.plate = shot + "/plate/plate.####.exr";
      if (o.out.empty()) o.out = shot + "/render";
    } else {
      if (scene_file.empty()) vbl::Fail("--scene or --shot is required");
      o.scene = vbl::render::LoadScene(scene_file);
    }
    if (auto t = track.Load()) o.scene.track = std::move(*t);  // overrides the scene file's
    if (scene_file.empty()) o.scene.inputs.insert(o.scene.inputs.begin(), o.scene_hash);
    // What defines the scene: its files' content (and the track's).
    std::string hashes = track.Key();
    for (const std::string& f : o.scene.inputs) hashes += f == o.scene_hash ? f : vbl::HashFile(f);
    o.scene_hash = vbl::HashBytes(hashes);
    if (o.env.empty()) vbl::Fail("--env is required (the lat-long sequence)");
    const vbl::RunSummary s = vbl::render::RenderSequence(o);
    s.Print("vbl-render");
    return 0;
  });
}
