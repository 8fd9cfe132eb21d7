// vbl-calibrate: sensors | register | probe | color | all. Writes the calibration JSON files the
// other stages read, prints the residuals and a verdict.
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>

#include "calibrate/calibrate.h"
#include "calibrate/ground_albedo.h"
#include "calibrate/plate_camera_fit.h"
#include "calibrate/rig_rotation.h"
#include "core/cli.h"
#include "core/error.h"

namespace {

void Print(const std::string& mode, const nlohmann::json& report, const std::string& file) {
  std::fprintf(stderr, "vbl-calibrate %s -> %s\n%s\n", mode.c_str(), file.c_str(), report.dump(2).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Calibrate the rig: sensor noise (photon transfer), sensor registration "
               "(checkerboard), the mirror ball, the plate camera's lens and pose (OpenCV), the rig's "
               "rotation (lights), the colour transform to the plate (Ceres) and the ground's albedo.",
               "vbl-calibrate"};
  vbl::CommonOptions common;
  vbl::SetupTool(app, common,
                 {"vbl-calibrate sensors --captures shot/calib --rig calib/rig.json",
                  "vbl-calibrate register --captures shot/calib --rig calib/rig.json",
                  "vbl-calibrate probe --captures shot/calib --rig calib/rig.json --probe calib/probe.json --reflectance 0.7",
                  "vbl-calibrate plate --views 'shot/calib/plate/view.####.exr' --ground shot/calib/plate/ground.exr "
                  "--chart-square-m 0.25 --camera shot/calib/plate_camera.json",
                  "vbl-calibrate rig --lights shot/calib/lights --rig shot/calib/rig.json --probe shot/calib/probe.json "
                  "--camera shot/calib/plate_camera.json",
                  "vbl-calibrate ground --env 'env/env.####.exr' --plate 'plate/plate.####.exr' "
                  "--camera calib/plate_camera.json --ground calib/ground.json",
                  "vbl-calibrate color --env 'env0/env.####.exr' --plate 'plate/plate.####.exr' "
                  "--camera calib/plate_camera.json --color calib/color.json",
                  "vbl-calibrate color --env 'env0/env.####.exr' --plate 'plate/plate.####.exr' "
                  "--camera calib/plate_camera.json --camera-track track/plate.chan   # a moving camera",
                  "vbl-calibrate all --shot out/demo/shot --reflectance 0.7 --chart-square-m 0.25   "
                  "# sensors, register, probe, plate, rig into shot/calib/"});
  app.require_subcommand(1);
  std::string captures, rig = "calib/rig.json", probe = "calib/probe.json", color = "calib/color.json", shot;
  vbl::calibrate::RegisterOptions reg;
  vbl::calibrate::ProbeOptions po;
  vbl::calibrate::ColorOptions co;
  std::string loss = "cauchy";

  auto* sensors = app.add_subcommand("sensors", "black level, gain, read noise, saturation, exposure ratios -> rig.json");
  auto* registration = app.add_subcommand("register", "each sensor's homography to the reference -> rig.json");
  auto* probe_cmd = app.add_subcommand("probe", "ball centre and radius, camera model, pose -> probe.json");
  auto* color_cmd = app.add_subcommand("color", "probe -> plate colour transform (Ceres) -> color.json");
  auto* plate_cmd = app.add_subcommand("plate", "the plate camera's intrinsics, distortion and pose on the ground chart -> plate_camera.json");
  auto* rig_cmd = app.add_subcommand("rig", "the probe camera's rotation to the plate camera (lights, or given) -> probe.json's pose");
  auto* ground_cmd = app.add_subcommand("ground", "the ground's albedo from the plate's ground pixels and the maps -> ground.json");
  auto* all = app.add_subcommand("all", "sensors, register, probe, and (where their captures are) plate and rig, for a shot folder");
  vbl::calibrate::PlateOptions plo;
  vbl::calibrate::RigRotationOptions rro;
  vbl::calibrate::GroundOptions gro;
  std::string camera = "calib/plate_camera.json", ground = "calib/ground.json";
  std::vector<double> probe_to_plate;
  for (auto* c : {plate_cmd, all}) {
    c->add_option("--view-cols", plo.view_cols, "the hand-held board's inner corners across")->capture_default_str();
    c->add_option("--view-rows", plo.view_rows, "the hand-held board's inner corners down")->capture_default_str();
    c->add_option("--chart-cols", plo.chart_cols, "the ground chart's inner corners across (along +X)")->capture_default_str();
    c->add_option("--chart-rows", plo.chart_rows, "the ground chart's inner corners down (along +Z)")->capture_default_str();
    c->add_option("--chart-square-m", plo.chart_square_m, "the ground chart's square side in metres (the world's scale)")
        ->check(CLI::Range(1e-3, 100.0));
    c->add_option("--min-views", plo.min_views, "fewest usable views")->check(CLI::Range(3, 1000))->capture_default_str();
    c->add_flag("!--no-k3", plo.fit_k3, "hold the distortion's k3 at 0");
    c->add_option("--max-viewing-angle-deg", plo.max_viewing_angle_deg,
                  "refuse a ground chart seen more edge-on than this")->check(CLI::Range(10.0, 89.0))->capture_default_str();
  }
  plate_cmd->add_option("--views", plo.views, "checkerboard views (sequence)")->capture_default_str();
  plate_cmd->add_option("--ground", plo.ground, "the ground chart's image")->capture_default_str();
  plate_cmd->add_option("--camera", camera, "plate camera file to write")->capture_default_str();
  rig_cmd->add_option("--lights", rro.lights, "folder with plate.####.exr and sensor<k>.####.exr");
  rig_cmd->add_option("--rig", rig, "rig calibration (sensors)")->capture_default_str();
  rig_cmd->add_option("--probe", probe, "probe calibration: its pose is rewritten")->capture_default_str();
  rig_cmd->add_option("--camera", camera, "plate camera (vbl.camera/1)")->capture_default_str();
  for (auto* c : {rig_cmd, all}) {
    c->add_option("--probe-to-plate", probe_to_plate, "the rotation, row by row (9 numbers), when known mechanically")
        ->expected(9);
  }
  ground_cmd->add_option("--env", gro.env, "lat-long maps in plate colours")->required();
  ground_cmd->add_option("--plate", gro.plate, "plate sequence (EXR, .hdr, PNG, JPEG, TIFF)")->required();
  ground_cmd->add_option("--plate-space", gro.plate_space, "the plate's OCIO colour space (default: its own, else the working space)");
  ground_cmd->add_option("--camera", gro.camera, "plate camera (vbl.camera/1)")->required();
  ground_cmd->add_option("--ground", ground, "ground file to write")->capture_default_str();
  ground_cmd->add_option("--height-m", gro.height_m, "the ground plane's height (the chart's plane is 0)")->capture_default_str();
  ground_cmd->add_option("--chart", gro.chart, "the ground chart's image: measure the albedo against its white squares");
  ground_cmd->add_option("--chart-cols", gro.chart_cols, "the ground chart's inner corners across")->capture_default_str();
  ground_cmd->add_option("--chart-rows", gro.chart_rows, "the ground chart's inner corners down")->capture_default_str();
  ground_cmd->add_option("--chart-square-m", gro.chart_square_m, "the ground chart's square side in metres");
  ground_cmd->add_option("--chart-white", gro.chart_white, "the reflectance of the chart's white squares (its spec sheet)")
      ->check(CLI::Range(0.01, 1.0));
  ground_cmd->add_option("--max-frames", gro.max_frames, "frames used, spread over the take")->check(CLI::Range(1, 100000))->capture_default_str();
  vbl::AddFrameOptions(*ground_cmd, gro.frames);
  for (auto* c : {sensors, registration, probe_cmd}) {
    c->add_option("--captures", captures, "folder with dark/, flat/, checkerboard/, ball/")->required();
    c->add_option("--rig", rig, "rig calibration file")->capture_default_str();
  }
  for (auto* c : {registration, all}) {
    c->add_option("--cols", reg.cols, "inner corners across")->capture_default_str();
    c->add_option("--rows", reg.rows, "inner corners down")->capture_default_str();
  }
  for (auto* c : {probe_cmd, all}) {
    c->add_option("--probe", probe, "probe calibration to write")->capture_default_str();
    c->add_option("--camera-model", po.camera, "orthographic or perspective")
        ->check(CLI::IsMember({"orthographic", "perspective"}))->capture_default_str();
    c->add_option("--distance-radii", po.distance_radii, "camera distance in ball radii (perspective)");
    c->add_option("--yaw-deg", po.yaw_deg, "probe camera frame -> world: yaw about +Y")->capture_default_str();
    c->add_option("--pitch-deg", po.pitch_deg, "then pitch about +X")->capture_default_str();
    c->add_option("--reflectance", po.reflectance, "the ball's mirror reflectance (its spec sheet; chrome 0.6-0.8)")
        ->check(CLI::Range(0.01, 1.0))->required();
  }
  all->add_option("--shot", shot, "a vbl-fixture shot: captures shot/calib, outputs into shot/calib")->required();
  color_cmd->add_option("--env", co.env, "lat-long sequence without colour transform")->required();
  color_cmd->add_option("--plate", co.plate, "plate sequence (EXR, .hdr, PNG, JPEG, TIFF)")->required();
  color_cmd->add_option("--plate-space", co.plate_space,
                        "the plate's OCIO colour space (default: each frame's oiio:ColorSpace, else the working space), e.g. 'ARRI LogC3 (EI800) - AWG'");
  color_cmd->add_option("--camera", co.camera, "plate camera (vbl.camera/1)")->required();
  color_cmd->add_option("--color", color, "colour transform to write")->capture_default_str();
  vbl::AddTrackOptions(*color_cmd, co.camera_track);
  color_cmd->add_option("--loss", loss, "robust loss: cauchy, huber or none")
      ->check(CLI::IsMember({"cauchy", "huber", "none"}))->capture_default_str();
  color_cmd->add_option("--loss-scale", co.fit.loss_scale, "loss scale relative to the plate's mean")->capture_default_str();
  color_cmd->add_flag("--fit-offset", co.fit.fit_offset, "also fit a per-channel offset");
  color_cmd->add_flag("--fit-exponent", co.fit.fit_exponent, "also fit a per-channel exponent");
  color_cmd->add_option("--step", co.correspondences.step_px, "sample every n-th plate pixel")->capture_default_str();
  color_cmd->add_option("--max-correspondences", co.max_correspondences, "thin evenly beyond this many")->capture_default_str();
  vbl::AddFrameOptions(*color_cmd, co.frames);

  return vbl::RunTool(app, common, argc, argv, [&] {
    using namespace vbl::calibrate;
    if (*sensors) {
      Print("sensors", RunSensors(OpenCaptureFolder(captures), rig), rig);
    } else if (*registration) {
      Print("register", RunRegister(OpenCaptureFolder(captures), rig, reg), rig);
    } else if (*probe_cmd) {
      Print("probe", RunProbe(OpenCaptureFolder(captures), rig, probe, po), probe);
    } else if (*color_cmd) {
      co.fit.loss = ParseLoss(loss);
      co.fit.threads = common.threads > 0 ? common.threads : 2;
      const auto r = RunColor(co, color);
      Print("color", r, color);
      if (r["delta_e2000_median"].get<double>() > 2.0) {
        std::fprintf(stderr, "vbl-calibrate color: verdict: poor (median ΔE2000 %.2f > 2)\n",
                     r["delta_e2000_median"].get<double>());
      } else {
        std::fprintf(stderr, "vbl-calibrate color: verdict: good\n");
      }
    } else if (*plate_cmd) {
      Print("plate", RunPlate(plo, camera), camera);
    } else if (*rig_cmd) {
      if (!probe_to_plate.empty()) rro.probe_to_plate = vbl::Mat3::FromRowMajor(probe_to_plate.data());
      if (rro.lights.empty() && !rro.probe_to_plate) throw CLI::ValidationError("rig", "needs --lights or --probe-to-plate");
      rro.rig = rig;
      rro.probe = probe;
      rro.camera = camera;
      Print("rig", RunRigRotation(rro), probe);
    } else if (*ground_cmd) {
      Print("ground", RunGround(gro, ground), ground);
    } else if (*all) {
      namespace fs = std::filesystem;
      const auto cap = OpenCaptureFolder(shot + "/calib");
      const std::string out_rig = shot + "/calib/rig.json";
      Print("sensors", RunSensors(cap, out_rig), out_rig);
      Print("register", RunRegister(cap, out_rig, reg), out_rig);
      if (probe == "calib/probe.json") probe = shot + "/calib/probe.json";
      Print("probe", RunProbe(cap, out_rig, probe, po), probe);
      // The plate camera and the rig, where the shot has their captures.
      const std::string cam_out = shot + "/calib/plate_camera.json";
      if (fs::is_directory(shot + "/calib/plate")) {
        plo.views = shot + "/calib/plate/view.####.exr";
        plo.ground = shot + "/calib/plate/ground.exr";
        Print("plate", RunPlate(plo, cam_out), cam_out);
      }
      if (!probe_to_plate.empty()) rro.probe_to_plate = vbl::Mat3::FromRowMajor(probe_to_plate.data());
      if (rro.probe_to_plate && !fs::exists(cam_out)) {
        vbl::Fail("--probe-to-plate: {} is missing (no calib/plate/ captures): the probe's pose needs the plate camera's", cam_out);
      }
      if ((rro.probe_to_plate || fs::is_directory(shot + "/calib/lights")) && fs::exists(cam_out)) {
        rro.lights = shot + "/calib/lights";
        rro.rig = out_rig;
        rro.probe = probe;
        rro.camera = cam_out;
        Print("rig", RunRigRotation(rro), probe);
      }
    }
    return 0;
  });
}
