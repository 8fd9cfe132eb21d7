// vbl-preprocess: mirror-ball HDR frames -> stabilised, colour-matched lat-long environment maps.
#include <cstdio>
#include <filesystem>

#include "core/cli.h"
#include "core/error.h"
#include "core/track_options.h"
#include "preprocess/preprocess.h"

int main(int argc, char** argv) {
  CLI::App app{"Turn mirror-ball HDR frames into stabilised lat-long environment maps: track the "
               "ball, resample with a Jacobian-sized filter, blur the hidden region, apply the "
               "colour calibration.",
               "vbl-preprocess"};
  vbl::CommonOptions common;
  vbl::preprocess::PreprocessOptions o;
  std::string size, shot;
  bool no_stabilise = false, no_hidden = false;
  vbl::SetupTool(app, common,
                 {"vbl-preprocess --input 'hdr/probe.####.exr' --probe calib/probe.json "
                  "--color calib/color.json --output 'env/env.####.exr'",
                  "vbl-preprocess --shot out/demo/shot        # a vbl-fixture shot, true calibration",
                  "vbl-preprocess --input probe.exr --probe probe.json --output env.exr --size 1024x512",
                  "vbl-preprocess --shot shot --camera-track shot/track/plate.chan   # a panning rig (Nuke ZXY)"});
  app.add_option("--input", o.input, "mirror-ball sequence (linear RGB EXR)");
  app.add_option("--output", o.output, "lat-long sequence to write");
  app.add_option("--probe", o.probe_file, "ball calibration (vbl.probe/1)");
  app.add_option("--color", o.color_file, "colour transform to the plate (vbl.color/1)");
  app.add_option("--shot", shot,
                 "a shot folder: input hdr/probe, calibration calib/probe.json (and calib/color.json where it is), output env/");
  app.add_option("--track", o.track_file, "ball track output (default: track.json beside the output)");
  vbl::AddTrackOptions(app, o.camera_track);
  app.add_option("--plate-camera", o.plate_camera, "with --camera-track: the plate camera's calibration (vbl.camera/1)");
  app.add_option("--size", size, "output WxH, W = 2H (default: H = ball diameter in pixels)");
  app.add_flag("--no-stabilise", no_stabilise, "use the calibrated centre for every frame");
  bool no_color = false;
  app.add_flag("--no-color", no_color, "do not apply a colour transform (also with --shot)");
  app.add_flag("--strict", o.strict, "fail on a frame where the ball is not found (default: hold)");
  app.add_option("--search-px", o.tracker.search_px, "how far the ball may move from its last position")
      ->capture_default_str();
  app.add_option("--max-taps", o.max_taps_per_axis, "filter taps per axis at most (1 = bilinear)")
      ->check(CLI::Range(1, 32))->capture_default_str();
  app.add_flag("--no-hidden-blur", no_hidden, "leave the region behind the ball as resampled");
  app.add_option("--hidden-cone-deg", o.hidden.cone_deg,
                 "half-angle of the hidden cone (default: asin(1/d) + sqrt(8/r))");
  app.add_option("--hidden-blend-deg", o.hidden.blend_deg, "width of the blur's fade (default: the cone's)");
  app.add_option("--camera-mask-deg", o.hidden.camera_mask_deg,
                 "also blur this cone around the camera's reflection (0 = off)")->capture_default_str();
  app.add_option("--probe-cache-mb", o.probe_cache_mb,
                 "keep up to this many MiB of decoded probe frames from tracking for resampling (0: read each twice)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  vbl::AddFrameOptions(app, o.frames);
  vbl::AddOutputOptions(app, o.out);
  return vbl::RunTool(app, common, argc, argv, [&] {
    if (!shot.empty()) {
      if (o.input.empty()) o.input = shot + "/hdr/probe.####.exr";
      if (o.probe_file.empty()) o.probe_file = shot + "/calib/probe.json";
      if (o.plate_camera.empty() && !o.camera_track.path.empty()) o.plate_camera = shot + "/calib/plate_camera.json";
      if (o.color_file.empty() && !no_color && std::filesystem::exists(shot + "/calib/color.json")) {
        o.color_file = shot + "/calib/color.json";
      }
      if (o.output.empty()) o.output = shot + "/env/env.####.exr";
    }
    if (!size.empty()) {
      if (std::sscanf(size.c_str(), "%dx%d", &o.width, &o.height) != 2 || o.width <= 0) {
        vbl::Fail("--size '{}': expected WxH, e.g. 2048x1024", size);
      }
    }
    if (no_color) o.color_file.clear();
    o.stabilise = !no_stabilise;
    o.blur_hidden = !no_hidden;
    const vbl::RunSummary s = vbl::preprocess::RunPreprocess(o);
    s.Print("vbl-preprocess");
    return 0;
  });
}
