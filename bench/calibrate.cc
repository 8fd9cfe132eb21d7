// bench/calibrate: time and error of each vbl-calibrate mode on a demo-size vbl-fixture shot
// (1024^2 probe, 4 sensors), and the colour fit — Ceres with a robust loss beside closed-form
// least squares (Eigen) — on the same correspondences: 100k synthetic ones with 5% outliers,
// and those of the shot's plate and true map.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>

#include "bench/common/bench_report.h"
#include "calibrate/calibrate.h"
#include "calibrate/color_fit.h"
#include "calibrate/plate_camera_fit.h"
#include "calibrate/rig_rotation.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/exr_read.h"
#include "fixtures/fixture.h"

namespace fs = std::filesystem;
using namespace vbl;
using namespace vbl::calibrate;

namespace {

double Seconds(const std::function<void()>& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double MatrixError(const ColorTransform& t, const Mat3& m) {
  double num = 0, den = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      num += std::pow(t.matrix.m[i][j] - m.m[i][j], 2);
      den += m.m[i][j] * m.m[i][j];
    }
  return std::sqrt(num / den);
}

double MedianDeltaE(const ColorTransform& t, const std::vector<Correspondence>& data) {
  std::vector<double> de;
  for (std::size_t i = 0; i < data.size(); i += 10) {
    float p[3] = {float(data[i].probe[0]), float(data[i].probe[1]), float(data[i].probe[2])};
    t.Apply(p);
    const double pd[3] = {p[0], p[1], p[2]};
    de.push_back(DeltaE2000(pd, data[i].plate, 1.0));
  }
  std::nth_element(de.begin(), de.begin() + de.size() / 2, de.end());
  return de[de.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"vbl-calibrate: time and error of every mode; Ceres beside Eigen least squares"};
  std::string scratch = "out/bench/tmp-calibrate";
  int threads = 2;
  app.add_option("--threads", threads)->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  fs::remove_all(scratch);
  nlohmann::json j = fixtures::PresetJson("demo");
  fixtures::ApplySetting(j, "frames=1");
  const fixtures::Fixture fixture(fixtures::FromJson(j, "bench/calibrate"));
  fixtures::WriteShot(fixture, scratch + "/shot", {});
  const nlohmann::json answers = ParseJsonFile(scratch + "/shot/truth/answers.json");
  const auto cap = OpenCaptureFolder(scratch + "/shot/calib");
  const std::string rig_path = scratch + "/rig.json";
  bench::Report report("calibrate");
  const nlohmann::json params = {{"probe", "1024x1024"}, {"sensors", cap.sensors}, {"threads", threads}};

  const double t_sensors = Seconds([&] { RunSensors(cap, rig_path); });
  const double t_register = Seconds([&] { RunRegister(cap, rig_path, {}); });
  RigCalibration rig = LoadRigCalibration(rig_path);
  double gain = 0, noise = 0, ratio = 0, reg_ss = 0;
  int reg_n = 0;
  for (int k = 0; k < cap.sensors; ++k) {
    const auto& t = answers["sensors"][std::size_t(k)];
    const auto& s = rig.sensors[std::size_t(k)];
    gain = std::max(gain, std::fabs(s.gain_dn_per_e / t["gain_dn_per_e"].get<double>() - 1));
    noise = std::max(noise, std::fabs(s.read_noise_e / t["read_noise_e"].get<double>() - 1));
    ratio = std::max(ratio, std::fabs(s.exposure_ratio / t["exposure_ratio"].get<double>() - 1));
    const auto h = t["homography_to_reference"].get<std::vector<double>>();
    const Mat3 g = Mat3::FromRowMajor(h.data());
    for (int y = 64; y < 1024; y += 64)
      for (int x = 64; x < 1024; x += 64) {
        const Point2 a = ApplyHomography(s.homography_to_reference, x, y), b = ApplyHomography(g, x, y);
        reg_ss += std::pow(a.x - b.x, 2) + std::pow(a.y - b.y, 2);
        ++reg_n;
      }
  }
  report.Add("sensors", false, params, t_sensors,
             {{"gain_rel_err", gain}, {"read_noise_rel_err", noise}, {"ratio_rel_err", ratio}});
  report.Add("register", false, params, t_register, {{"rms_px", std::sqrt(reg_ss / reg_n)}});

  ProbeOptions po;
  po.yaw_deg = 90;
  po.reflectance = fixture.params().probe.reflectance;  // the ball's spec sheet
  const double t_probe = Seconds([&] { RunProbe(cap, rig_path, scratch + "/probe.json", po); });
  const ProbeCalibration probe = LoadProbeCalibration(scratch + "/probe.json");
  const auto centre = answers["probe"]["reference_center_px"];
  report.Add("probe", false, params, t_probe,
             {{"center_err_px", std::hypot(probe.ball.cx - centre[0].get<double>(), probe.ball.cy - centre[1].get<double>())},
              {"radius_err_px", std::fabs(probe.ball.radius - answers["probe"]["radius_px"].get<double>())}});

  // The plate camera: OpenCV's calibrateCamera and solvePnP are the tool (vbl-calibrate plate
  // drives them), so the row is their accuracy on the fixture's captures.
  PlateOptions plo;
  plo.views = scratch + "/shot/calib/plate/view.####.exr";
  plo.ground = scratch + "/shot/calib/plate/ground.exr";
  plo.chart_square_m = fixture.params().plate.ground_chart_square_m;
  nlohmann::json plate_report;
  const double t_plate = Seconds([&] { plate_report = RunPlate(plo, scratch + "/plate_camera.json"); });
  const CameraCalibration cam = LoadCameraCalibration(scratch + "/plate_camera.json");
  const auto& tp = answers["plate"];
  const auto rt = tp["camera_to_world"].get<std::vector<double>>();
  const Mat3 dr = Transpose(Mat3::FromRowMajor(rt.data())) * cam.camera_to_world;
  const auto angle = [](const Mat3& r) {
    return std::acos(std::clamp((r.m[0][0] + r.m[1][1] + r.m[2][2] - 1) / 2, -1.0, 1.0)) * 180 / kPi;
  };
  const auto pos = tp["position_m"].get<std::vector<double>>();
  report.Add("plate-opencv", false, {{"plate", "1280x720"}, {"views", plate_report["views_used"]}}, t_plate,
             {{"fx_rel_err", std::fabs(cam.fx / tp["intrinsics"]["fx"].get<double>() - 1)},
              {"principal_point_err_px", std::hypot(cam.cx - tp["intrinsics"]["cx"].get<double>(), cam.cy - tp["intrinsics"]["cy"].get<double>())},
              {"reprojection_rms_px", plate_report["reprojection_rms_px"]},
              {"pose_rotation_err_deg", angle(dr)},
              {"pose_position_err_mm", 1e3 * std::hypot(cam.position_m[0] - pos[0], cam.position_m[1] - pos[1], cam.position_m[2] - pos[2])}});
  RigRotationOptions rro;
  rro.lights = scratch + "/shot/calib/lights";
  rro.rig = rig_path;
  rro.probe = scratch + "/probe.json";
  rro.camera = scratch + "/plate_camera.json";
  nlohmann::json rig_report;
  const double t_rig = Seconds([&] { rig_report = RunRigRotation(rro); });
  const auto want = answers["rig"]["probe_to_plate"].get<std::vector<double>>();
  const auto got = rig_report["probe_to_plate"].get<std::vector<double>>();
  report.Add("rig-lights", false, {{"lights", rig_report["lights_used"].size()}}, t_rig,
             {{"rotation_err_deg", angle(Transpose(Mat3::FromRowMajor(want.data())) * Mat3::FromRowMajor(got.data()))},
              {"residual_rms_deg", rig_report["residual_rms_deg"]}});

  // Colour, synthetic: 100k correspondences, 1% noise, 5% outliers.
  const Mat3 m = LoadColorTransform(scratch + "/shot/truth/calib/color.json").matrix;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> z(0, 1);
  std::vector<Correspondence> synth;
  for (int i = 0; i < 100000; ++i) {
    Correspondence c;
    for (double& v : c.probe) v = 0.02 + u(rng);
    for (int r = 0; r < 3; ++r) {
      c.plate[r] = (m.m[r][0] * c.probe[0] + m.m[r][1] * c.probe[1] + m.m[r][2] * c.probe[2]) * (1 + 0.01 * z(rng));
    }
    if (u(rng) < 0.05) for (double& v : c.plate) v = 3 * u(rng);
    synth.push_back(c);
  }
  // Colour, the shot: the plate against the true map (what preprocess --no-color gives).
  const CameraCalibration camera = LoadCameraCalibration(scratch + "/shot/truth/calib/plate_camera.json");
  const ExrImage env = ReadExr(scratch + "/shot/truth/env.0001.exr");
  const ExrImage plate = ReadExr(scratch + "/shot/plate/plate.0001.exr");
  const std::vector<Correspondence> shot = CollectCorrespondences(plate.pixels.view(), env.pixels.view(), camera, {});
  const std::vector<std::pair<std::string, const std::vector<Correspondence>*>> sets = {
      {"synthetic-100k-5%-outliers", &synth}, {"demo-shot", &shot}};
  for (const auto& [name, data] : sets) {
    nlohmann::json p = params;
    p["data"] = name;
    p["correspondences"] = data->size();
    for (const auto& [loss, label] : {std::pair{RobustLoss::kCauchy, "cauchy"}, std::pair{RobustLoss::kHuber, "huber"}}) {
      ColorFitOptions o;
      o.loss = loss;
      o.threads = threads;
      o.holdout_fraction = 0;
      ColorTransform t;
      const double s = Seconds([&] { t = FitColor(*data, o, nullptr); });
      nlohmann::json pl = p;
      pl["loss"] = label;
      report.Add("color-ceres", false, pl, s,
                 nlohmann::json{{"matrix_rel_err", MatrixError(t, m)}, {"delta_e_median", MedianDeltaE(t, *data)}});
    }
    ColorTransform t;
    const double s = Seconds([&] { t = FitColorLeastSquares(*data); });
    report.Add("color-eigen-ls", true, p, s,
               nlohmann::json{{"matrix_rel_err", MatrixError(t, m)}, {"delta_e_median", MedianDeltaE(t, *data)}});
  }
  report.Finish();
  fs::remove_all(scratch);
  return 0;
}
