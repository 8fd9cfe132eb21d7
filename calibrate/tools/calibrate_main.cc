// vbl-calibrate: sensors | register | probe | color | all. Writes the calibration JSON files the
// other stages read, prints the residuals and a verdict.
#include <fmt/format.h>

#include <cstdio>

#include "calibrate/calibrate.h"
#include "core/cli.h"
#include "core/error.h"

namespace {

void Print(const std::string& mode, const nlohmann::json& report, const std::string& file) {
  std::fprintf(stderr, "vbl-calibrate %s -> %s\n%s\n", mode.c_str(), file.c_str(), report.dump(2).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Calibrate the rig: sensor noise (photon transfer), sensor registration "
               "(checkerboard), the mirror ball, and the colour transform to the plate (Ceres).",
               "vbl-calibrate"};
  vbl::CommonOptions common;
  vbl::SetupTool(app, common,
                 {"vbl-calibrate sensors --captures shot/calib --rig calib/rig.json",
                  "vbl-calibrate register --captures shot/calib --rig calib/rig.json",
                  "vbl-calibrate probe --captures shot/calib --rig calib/rig.json --probe calib/probe.json --yaw-deg 90",
                  "vbl-calibrate color --env 'env0/env.####.exr' --plate 'plate/plate.####.exr' "
                  "--camera calib/plate_camera.json --color calib/color.json",
                  "vbl-calibrate all --shot out/demo/shot     # sensors, register, probe into shot/calib/"});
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
  auto* all = app.add_subcommand("all", "sensors, register and probe for a vbl-fixture shot folder");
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
    c->add_option("--reflectance", po.reflectance, "the ball's mirror reflectance")
        ->check(CLI::Range(0.01, 1.0))->capture_default_str();
  }
  all->add_option("--shot", shot, "a vbl-fixture shot: captures shot/calib, outputs into shot/calib")->required();
  color_cmd->add_option("--env", co.env, "lat-long sequence without colour transform")->required();
  color_cmd->add_option("--plate", co.plate, "plate sequence")->required();
  color_cmd->add_option("--camera", co.camera, "plate camera (vbl.camera/1)")->required();
  color_cmd->add_option("--color", color, "colour transform to write")->capture_default_str();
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
    } else if (*all) {
      const auto cap = OpenCaptureFolder(shot + "/calib");
      const std::string out_rig = shot + "/calib/rig.json";
      Print("sensors", RunSensors(cap, out_rig), out_rig);
      Print("register", RunRegister(cap, out_rig, reg), out_rig);
      if (probe == "calib/probe.json") probe = shot + "/calib/probe.json";
      Print("probe", RunProbe(cap, out_rig, probe, po), probe);
    }
    return 0;
  });
}
