#include "pipeline/demo_report.h"

#include "pipeline/demo_report_track.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>

#include "core/atomic_file.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/envmap.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/image_io.h"
#include "core/exr_write.h"
#include "core/sequence.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;

namespace vbl {
namespace {

double Luma(const float* p) { return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]; }

// The exposure that puts the median positive luminance at 0.18 (mid grey) in a preview.
float AutoExposure(ImageView<const float> img) {
  std::vector<float> l;
  for (int y = 0; y < img.height(); y += 2)
    for (int x = 0; x < img.width(); x += 2) {
      const double v = Luma(img.Pixel(x, y));
      if (v > 0 && std::isfinite(v)) l.push_back(float(v));
    }
  if (l.empty()) return 1.0f;
  std::nth_element(l.begin(), l.begin() + l.size() / 2, l.end());
  return 0.18f / l[l.size() / 2];
}

// Box-downsampled copy at most `width` wide.
ImageF Thumbnail(ImageView<const float> img, int width) {
  const int f = std::max(1, (img.width() + width - 1) / width);
  ImageF t(img.width() / f, img.height() / f, 3, 0.0f);
  for (int y = 0; y < t.height(); ++y)
    for (int x = 0; x < t.width(); ++x)
      for (int j = 0; j < f; ++j)
        for (int i = 0; i < f; ++i) {
          const float* p = img.Pixel(x * f + i, y * f + j);
          for (int c = 0; c < 3; ++c) t(x, y, c) += p[std::min(c, img.channels() - 1)] / float(f * f);
        }
  return t;
}

// Median over texels of |s e - t| / t of the luminances, and s: the scale of e onto t (the
// maps' units differ: the probe's are the merge's) is the median ratio t / e — a least-squares
// scale is set by the brightest texels, and a sun clipped in every sensor is a fraction of its
// true value there. t is looked up bilinearly at each texel of e (the sizes may differ); truth
// texels at or below 0 are left out. Robust to the hidden cone, a small part of the sphere.
std::pair<double, double> ScaledMedianRelError(ImageView<const float> e, ImageView<const float> t) {
  std::vector<std::pair<double, double>> v;  // (estimate, truth) luminance
  v.reserve(std::size_t(e.width()) * e.height());
  std::vector<double> ratios;
  for (int y = 0; y < e.height(); ++y)
    for (int x = 0; x < e.width(); ++x) {
      float rgb[4] = {0, 0, 0, 0};
      LatLongBilinear(t, LatLongPixelDirection(x, y, e.width(), e.height()), rgb);
      const double a = Luma(e.Pixel(x, y)), b = Luma(rgb);
      v.push_back({a, b});
      if (a > 0 && b > 0) ratios.push_back(b / a);
    }
  if (ratios.empty()) return {NAN, NAN};
  std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
  const double s = ratios[ratios.size() / 2];
  std::vector<double> rel;
  for (const auto& [a, b] : v)
    if (b > 0) rel.push_back(std::fabs(s * a - b) / b);
  if (rel.empty()) return {NAN, s};
  std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
  return {rel[rel.size() / 2], s};
}

std::string Html(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  return o;
}

// A small inline SVG line chart of y against frame.
std::string SvgCurve(const std::string& title, const std::vector<std::pair<int, double>>& pts, const std::string& unit,
                     std::optional<double> target) {
  const int w = 520, h = 180, l = 50, b = 25;
  double y1 = target.value_or(0);
  for (auto& p : pts) y1 = std::max(y1, std::isfinite(p.second) ? p.second : 0.0);
  if (!(y1 > 0)) y1 = 1;
  y1 *= 1.1;
  const int x0 = pts.empty() ? 0 : pts.front().first, x1 = pts.empty() ? 1 : std::max(pts.back().first, x0 + 1);
  auto X = [&](double f) { return l + (f - x0) / (x1 - x0) * (w - l - 10); };
  auto Y = [&](double v) { return h - b - v / y1 * (h - b - 20); };
  std::string s = fmt::format(R"(<svg width="{}" height="{}" style="background:#fff;border:1px solid #ccc">)", w, h);
  s += fmt::format(R"(<text x="{}" y="14" font-size="12">{}</text>)", l, Html(title));
  s += fmt::format(R"(<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#000"/>)", l, h - b, w - 10, h - b);
  s += fmt::format(R"(<line x1="{}" y1="20" x2="{}" y2="{}" stroke="#000"/>)", l, l, h - b);
  s += fmt::format(R"(<text x="2" y="{}" font-size="10">{:.3g}</text><text x="2" y="{}" font-size="10">0 {}</text>)", Y(y1 / 1.1) + 4,
                   y1 / 1.1, h - b, Html(unit));
  s += fmt::format(R"(<text x="{}" y="{}" font-size="10">frame {}</text><text x="{}" y="{}" font-size="10">{}</text>)", l,
                   h - 8, x0, w - 40, h - 8, x1);
  if (target) {
    s += fmt::format(R"(<line x1="{}" y1="{:.1f}" x2="{}" y2="{:.1f}" stroke="#c00" stroke-dasharray="4"/>)", l, Y(*target),
                     w - 10, Y(*target));
  }
  std::string path;
  for (auto& p : pts)
    if (std::isfinite(p.second)) path += fmt::format("{:.1f},{:.1f} ", X(p.first), Y(p.second));
  s += fmt::format(R"(<polyline fill="none" stroke="#1565c0" stroke-width="1.5" points="{}"/></svg>)", path);
  return s;
}

using Row = ReportRow;

double RelFrobenius(const Mat3& a, const Mat3& b) {
  double d = 0, n = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      d += (a.m[i][j] - b.m[i][j]) * (a.m[i][j] - b.m[i][j]);
      n += b.m[i][j] * b.m[i][j];
    }
  return n > 0 ? std::sqrt(d / n) : NAN;
}

double RotationAngleDeg(const Mat3& r) { return RotationAngle(r) * 180 / kPi; }

// The first number named `key` anywhere in a JSON tree.
std::optional<double> FindNumber(const nlohmann::json& j, const std::string& key) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.key() == key && it.value().is_number()) return it.value().get<double>();
      if (auto v = FindNumber(it.value(), key)) return v;
    }
  } else if (j.is_array()) {
    for (const auto& v : j)
      if (auto r = FindNumber(v, key)) return r;
  }
  return std::nullopt;
}


// Relative MSE of `a` against the reference `r` over the pixels where the reference differs from
// the plate (what the render changed: the object and its shadow); the count of those pixels.
// `scale` (default `r`) gives each pixel's denominator: a converged render, where `r` is noisy.
std::pair<double, int> ChangedPixelsRelMse(const ImageF& a, const ImageF& r, const ImageF& plate,
                                           const ImageF* scale = nullptr) {
  const ImageF& q = scale ? *scale : r;
  double sum = 0;
  int n = 0;
  for (int y = 0; y < r.height(); ++y)
    for (int x = 0; x < r.width(); ++x) {
      const double lr = Luma(q.view().Pixel(x, y)), lp = Luma(plate.view().Pixel(x, y));
      if (!(std::fabs(lr - lp) > 2e-3 * std::max(lp, 1e-3))) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = double(a(x, y, c)) - r(x, y, c);
        sum += d * d / (double(q(x, y, c)) * q(x, y, c) + 1e-4);
      }
      ++n;
    }
  return {n ? sum / (3.0 * n) : NAN, n};
}

// The render rows: the frame in the middle of the run, rendered again with the true maps in the
// plate's colours twice — converged (the reference) and at the run's own settings (its noise).
void AddRenderRows(const fs::path& out, const fs::path& shot, const SequencePattern& truth,
                   const std::optional<ColorTransform>& plate_color, std::vector<Row>* rows) {
  const SequencePattern comp = SequencePattern::Parse((shot / "render/comp.####.exr").string());
  const std::vector<int> frames = comp.FramesOnDisk();
  const auto render = StageExecutable("render");
  if (frames.empty() || !render || !fs::exists(out / "shot.json")) return;
  const int f = frames[frames.size() / 2];
  if (!fs::exists(truth.PathFor(f))) return;
  ImageF t = ReadExr(truth.PathFor(f)).pixels;
  if (plate_color) {
    for (int y = 0; y < t.height(); ++y)
      for (int x = 0; x < t.width(); ++x) plate_color->Apply(t.view().Pixel(x, y));
  }
  const fs::path dir = out / "report/render";
  fs::create_directories(dir / "env");
  Metadata m;
  m.stage = "report";
  m.envmap = "latlong";
  WriteExr((dir / fmt::format("env/true.{:04d}.exr", f)).string(), t.view(), m);
  // The run's render settings, from the shot file it ran.
  const nlohmann::json shot_file = ParseJsonFile((out / "shot.json").string());
  const nlohmann::json ren = shot_file.value("render", nlohmann::json::object());
  std::vector<std::string> run_args = {"--estimator", ren.value("estimator", "mis"), "--spp", std::to_string(ren.value("spp", 1))};
  for (const auto& a : ren.value("args", nlohmann::json::array())) run_args.push_back(a.get<std::string>());
  const std::vector<std::string> true_scene = TrueSceneArgs(out, shot, dir / "true_calibration");
  const std::string plate_pattern = (shot / "plate/plate.####.exr").string();
  auto rerun = [&](const std::string& name, const std::string& env, std::vector<std::string> settings) {
    std::vector<std::string> args = {"--env", env, "--plate", plate_pattern, "--frames", std::to_string(f), "--out",
                                     (dir / name).string(), "--no-previews", "--log-level", "warn"};
    args.insert(args.end(), true_scene.begin(), true_scene.end());
    args.insert(args.end(), settings.begin(), settings.end());
    if (RunProcess(*render, args) != 0) Fail("report: vbl-render of the {} frame failed", name);
    return ReadExr((dir / name / fmt::format("comp.{:04d}.exr", f)).string()).pixels;
  };
  auto with_seed = [&](const std::string& seed) {
    std::vector<std::string> a = run_args;
    a.insert(a.end(), {"--seed", seed});
    return a;
  };
  const std::string true_env = (dir / "env/true.####.exr").string();
  const ImageF reference = rerun("reference", true_env, {"--estimator", "reference", "--reference-samples", "64", "--spp", "4"});
  const ImageF floor = rerun("noise", true_env, with_seed("7"));
  const ImageF floor2 = rerun("noise2", true_env, with_seed("8"));
  const ImageF run = ReadExr(comp.PathFor(f)).pixels;
  const ImageF plate = ReadExr((shot / fmt::format("plate/plate.{:04d}.exr", f)).string()).pixels;
  const auto [e_run, n] = ChangedPixelsRelMse(run, reference, plate);
  const double e_floor = ChangedPixelsRelMse(floor, reference, plate).first;
  rows->push_back({"render",
                   fmt::format("composite of frame {} (everything estimated) against a converged render of the true maps with the "
                               "true calibration: relMSE over the {} pixels the render changes (target: twice the {:.3g} of a "
                               "true render at the run's settings, its Monte Carlo noise)",
                               f, n, e_floor),
                   e_run, "", 2 * e_floor});
  // Against a true render at the run's settings, whose own noise is the floor: two true renders
  // with different seeds differ by twice one's variance, as the run and a true render would if
  // nothing estimated were off.
  const double e_pair = ChangedPixelsRelMse(run, floor, plate, &reference).first;
  const double e_seeds = ChangedPixelsRelMse(floor2, floor, plate, &reference).first;
  rows->push_back({"render",
                   fmt::format("composite of frame {} against a render with the true calibration and maps at the run's settings: "
                               "relMSE over the same pixels (target: 1.5x the {:.3g} between two such renders with different seeds)",
                               f, e_seeds),
                   e_pair, "", 1.5 * e_seeds});
}

}  // namespace

DemoReport WriteDemoReport(const std::string& out, const std::string& bench_folder) {
  const fs::path shot = fs::path(out) / "shot";
  const fs::path dir = fs::path(out) / "report";
  fs::create_directories(dir);
  const nlohmann::json answers = ParseJsonFile((shot / "truth/answers.json").string());
  std::vector<Row> rows;
  // The demo preset's targets hold for its image sizes; smaller shots' errors are noisier by the
  // square root of the pixel ratio (a mean over fewer pixels).
  const double probe_px = answers["probe"]["width"].get<double>() * answers["probe"]["height"].get<double>();
  const double plate_px = answers["plate"].contains("width")
                              ? answers["plate"]["width"].get<double>() * answers["plate"]["height"].get<double>()
                              : 1280.0 * 720;
  const double sp = std::max(1.0, std::sqrt(1024.0 * 1024 / probe_px)), sl = std::max(1.0, std::sqrt(1280.0 * 720 / plate_px));

  // Calibration against the truth.
  if (fs::exists(shot / "calib/rig.json")) {
    const RigCalibration rig = LoadRigCalibration((shot / "calib/rig.json").string());
    double gain = 0, noise = 0, ratio = 0, reg = 0;
    const int pw = answers["probe"]["width"].get<int>(), ph = answers["probe"]["height"].get<int>();
    for (std::size_t k = 0; k < rig.sensors.size() && k < answers["sensors"].size(); ++k) {
      const auto& t = answers["sensors"][k];
      const SensorCalibration& s = rig.sensors[k];
      gain = std::max(gain, std::fabs(s.gain_dn_per_e / t["gain_dn_per_e"].get<double>() - 1));
      noise = std::max(noise, std::fabs(s.read_noise_e / t["read_noise_e"].get<double>() - 1));
      ratio = std::max(ratio, std::fabs(s.exposure_ratio / t["exposure_ratio"].get<double>() - 1));
      const auto h = t["homography_to_reference"].get<std::vector<double>>();
      const Mat3 ht = Mat3::FromRowMajor(h.data());
      double sq = 0;
      int n = 0;
      for (int j = 0; j <= 8; ++j)
        for (int i = 0; i <= 8; ++i) {
          const double x = pw * (0.1 + 0.1 * i), y = ph * (0.1 + 0.1 * j);
          const Point2 a = ApplyHomography(s.homography_to_reference, x, y), b = ApplyHomography(ht, x, y);
          sq += (a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y);
          ++n;
        }
      reg = std::max(reg, std::sqrt(sq / n));
    }
    rows.push_back({"calibrate sensors", "gain, worst sensor", 100 * gain, "%", 2 * sp});
    rows.push_back({"calibrate sensors", "read noise, worst sensor", 100 * noise, "%", 2 * sp});
    rows.push_back({"calibrate sensors", "exposure ratio, worst sensor", 100 * ratio, "%", 0.5 * sp});
    rows.push_back({"calibrate register", "homography RMS over the image, worst sensor", reg, "px", 0.05 * sp});
  }
  if (fs::exists(shot / "calib/probe.json")) {
    const ProbeCalibration p = LoadProbeCalibration((shot / "calib/probe.json").string());
    const auto c = answers["probe"]["reference_center_px"].get<std::vector<double>>();
    rows.push_back({"calibrate probe", "ball centre", std::hypot(p.ball.cx - c[0], p.ball.cy - c[1]), "px", 0.1 * sp});
    rows.push_back({"calibrate probe", "ball radius", std::fabs(p.ball.radius - answers["probe"]["radius_px"].get<double>()), "px", 0.1 * sp});
  }
  // The plate camera, the rig and the ground, against the answers (targets: ISSUE 27's, for the
  // demo's 1280x720 plate; smaller plates scaled by the pixel ratio's root).
  if (fs::exists(shot / "calib/plate_camera.json") && answers["plate"].contains("intrinsics")) {
    const CameraCalibration c = LoadCameraCalibration((shot / "calib/plate_camera.json").string());
    const auto& t = answers["plate"];
    const double fx = t["intrinsics"]["fx"].get<double>(), cx = t["intrinsics"]["cx"].get<double>(),
                 cy = t["intrinsics"]["cy"].get<double>();
    rows.push_back({"calibrate plate", "focal length fx", 100 * std::fabs(c.fx / fx - 1), "%", 0.1 * sl});
    rows.push_back({"calibrate plate", "principal point", std::hypot(c.cx - cx, c.cy - cy), "px", 0.5 * sl});
    const nlohmann::json cj = ParseJsonFile((shot / "calib/plate_camera.json").string());
    if (auto rms = FindNumber(cj, "reprojection_rms_px")) rows.push_back({"calibrate plate", "views' reprojection RMS", *rms, "px", 0.3 * sl});
    const auto r = t["camera_to_world"].get<std::vector<double>>();
    const Mat3 rt = Mat3::FromRowMajor(r.data());
    rows.push_back({"calibrate plate", "pose: rotation", RotationAngleDeg(Transpose(rt) * c.camera_to_world), "°", 0.05 * sl});
    const auto pos = t["position_m"].get<std::vector<double>>();
    rows.push_back({"calibrate plate", "pose: position",
                    1e3 * std::sqrt(std::pow(c.position_m[0] - pos[0], 2) + std::pow(c.position_m[1] - pos[1], 2) +
                                    std::pow(c.position_m[2] - pos[2], 2)),
                    "mm", 5 * sl});
    if (fs::exists(shot / "calib/probe.json") && answers.contains("rig")) {
      const ProbeCalibration p = LoadProbeCalibration((shot / "calib/probe.json").string());
      const auto rr = answers["rig"]["probe_to_plate"].get<std::vector<double>>();
      const Mat3 fitted = Transpose(c.camera_to_world) * p.probe_to_world;
      rows.push_back({"calibrate rig", "rotation probe camera -> plate camera",
                      RotationAngleDeg(Transpose(Mat3::FromRowMajor(rr.data())) * fitted), "°", 0.1 * sp});
    }
  }
  if (fs::exists(shot / "calib/ground.json")) {
    const GroundCalibration g = LoadGroundCalibration((shot / "calib/ground.json").string());
    const auto a = answers["plate"]["ground"]["albedo"].get<std::vector<double>>();
    // In plate colours a ground's colour mixes the channels through the plate's matrix; for a
    // near-grey ground that is within about a percent of its own albedo, which is compared.
    double worst = 0;
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::fabs(g.albedo[c] / a[c] - 1));
    rows.push_back({"calibrate ground", "albedo, worst channel", 100 * worst, "%", 3});
    // The albedo is pi L / E with E the maps' upper-hemisphere irradiance: where the maps miss
    // light (a sun that clipped every sensor) it reads high by as much. This row shows E against
    // the truth's, through the true plate transform, at the middle frame.
    const SequencePattern env = SequencePattern::Parse((shot / "env/env.####.exr").string());
    const SequencePattern truth_env = SequencePattern::Parse((shot / "truth/env.####.exr").string());
    const std::vector<int> fr = env.FramesOnDisk();
    if (!fr.empty() && fs::exists(truth_env.PathFor(fr[fr.size() / 2])) && fs::exists(shot / "truth/calib/color.json")) {
      const int f = fr[fr.size() / 2];
      const ColorTransform pc = LoadColorTransform((shot / "truth/calib/color.json").string());
      ImageF t = ReadExr(truth_env.PathFor(f)).pixels;
      for (int y = 0; y < t.height(); ++y)
        for (int x = 0; x < t.width(); ++x) pc.Apply(t.view().Pixel(x, y));
      const Vec3 et = UpperHemisphereIrradiance(t.view());
      const Vec3 ee = UpperHemisphereIrradiance(ReadExr(env.PathFor(f)).pixels.view());
      const double e_worst = std::max({std::fabs(ee.x / et.x - 1), std::fabs(ee.y / et.y - 1), std::fabs(ee.z / et.z - 1)});
      rows.push_back({"preprocess + color", fmt::format("maps' upper-hemisphere irradiance (what lights the ground), frame {}, worst channel", f),
                      100 * e_worst, "%", 3});
    }
  }
  if (fs::exists(shot / "calib/color.json")) {
    const nlohmann::json cj = ParseJsonFile((shot / "calib/color.json").string());
    if (fs::exists(shot / "truth/calib/color.json")) {
      // The fit maps the probe's units (reference-sensor electrons in camera-native RGB) to the
      // plate; the truth maps scene radiance. Expected: M_true C^-1 / (k t), C the colour filters'
      // response, k photons per unit radiance and second, t the reference exposure.
      Mat3 expected = LoadColorTransform((shot / "truth/calib/color.json").string()).matrix;
      const auto& pr = answers["probe"];
      if (pr.contains("cfa_response") && pr.contains("photons_per_unit_radiance_s")) {
        const auto c = pr["cfa_response"].get<std::vector<double>>();
        const double kt = pr["photons_per_unit_radiance_s"].get<double>() * answers["sensors"][0]["exposure_s"].get<double>();
        expected = expected * Inverse(Mat3::FromRowMajor(c.data()));
        for (auto& row : expected.m)
          for (double& v : row) v /= kt;
      }
      rows.push_back({"calibrate color", "matrix (relative Frobenius, in the probe's units)",
                      100 * RelFrobenius(LoadColorTransform((shot / "calib/color.json").string()).matrix, expected), "%", 1 * sl});
    }
    if (auto de = FindNumber(cj, "delta_e2000_median")) rows.push_back({"calibrate color", "median ΔE2000, held-out pixels", *de, "", 1});
  }

  // Per frame: the tracked centre against the true one, the maps against the truth.
  std::vector<std::pair<int, double>> centre_err, env_err, env_scale_err;
  std::map<int, std::pair<double, double>> true_centres;
  for (const auto& c : answers["probe"]["centers_px"]) true_centres[c[0].get<int>()] = {c[1].get<double>(), c[2].get<double>()};
  for (const char* track : {"env/track.json", "env_nocolor/track.json"}) {
    if (!fs::exists(shot / track)) continue;
    const nlohmann::json tracked = ParseJsonFile((shot / track).string());  // (kept alive for the loop)
    for (const auto& f : tracked["frames"]) {
      const int frame = f["frame"].get<int>();
      if (!true_centres.count(frame)) continue;
      const auto c = f["center_px"].get<std::vector<double>>();
      centre_err.push_back({frame, std::hypot(c[0] - true_centres[frame].first, c[1] - true_centres[frame].second)});
    }
    break;
  }
  const SequencePattern env = SequencePattern::Parse((shot / "env/env.####.exr").string());
  const SequencePattern truth = SequencePattern::Parse((shot / "truth/env.####.exr").string());
  const std::vector<int> env_frames = env.FramesOnDisk();
  // The maps in env/ are in the plate's colours (the fitted transform applied): compare them with
  // the truth taken through the true plate transform, so only the probe chain's errors remain.
  std::optional<ColorTransform> plate_color;
  if (fs::exists(shot / "truth/calib/color.json")) plate_color = LoadColorTransform((shot / "truth/calib/color.json").string());
  for (int f : env_frames) {
    if (!fs::exists(truth.PathFor(f))) continue;
    ImageF t = ReadExr(truth.PathFor(f)).pixels;
    if (plate_color) {
      for (int y = 0; y < t.height(); ++y)
        for (int x = 0; x < t.width(); ++x) plate_color->Apply(t.view().Pixel(x, y));
    }
    const auto [shape, scale] = ScaledMedianRelError(ReadExr(env.PathFor(f)).pixels.view(), t.view());
    env_err.push_back({f, shape});
    env_scale_err.push_back({f, std::fabs(1 / scale - 1)});
  }
  if (!centre_err.empty()) {
    double sq = 0;
    for (auto& p : centre_err) sq += p.second * p.second;
    rows.push_back({"preprocess", "tracked ball centre, RMS over frames", std::sqrt(sq / centre_err.size()), "px", 0.1 * sp});
  }
  if (!env_err.empty()) {
    std::vector<double> v;
    for (auto& p : env_err) v.push_back(p.second);
    std::sort(v.begin(), v.end());
    rows.push_back({"preprocess + color", "lat-long map in plate colours against the truth through the true plate transform: median texel error once scaled by the median ratio, median frame", 100 * v[v.size() / 2], "%", 2 * sp});
    std::vector<double> k;
    for (auto& p : env_scale_err) k.push_back(p.second);
    std::sort(k.begin(), k.end());
    rows.push_back({"preprocess + color", "lat-long map's scale: |median ratio of map to truth - 1|, median frame", 100 * k[k.size() / 2], "%", 2 * sl});
  }
  AddRenderRows(fs::path(out), shot, truth, plate_color, &rows);
  AddTrackRows(fs::path(out), shot, answers, sp, &rows);

  // Images: probe, map and truth, composite at the first, middle and last frame.
  std::string images;
  const SequencePattern probe = SequencePattern::Parse((shot / "hdr/probe.####.exr").string());
  const SequencePattern comp = SequencePattern::Parse((shot / "render/comp.####.exr").string());
  std::vector<int> picks;
  if (!env_frames.empty()) picks = {env_frames.front(), env_frames[env_frames.size() / 2], env_frames.back()};
  picks.erase(std::unique(picks.begin(), picks.end()), picks.end());
  for (int f : picks) {
    images += fmt::format("<h3>Frame {}</h3><div class=row>", f);
    auto add = [&](const std::string& src, const std::string& name, const std::string& caption, int width) {
      if (!fs::exists(src)) return;
      const ImageF img = ReadExr(src).pixels;
      const ImageF t = Thumbnail(img.view(), width);
      WritePreview((dir / name).string(), t.view(), AutoExposure(t.view()));
      images += fmt::format(R"(<figure><img src="report/{}"><figcaption>{}</figcaption></figure>)", name, Html(caption));
    };
    add(probe.PathFor(f), fmt::format("probe.{:04d}.png", f), "merged HDR probe (auto exposure)", 256);
    add(env.PathFor(f), fmt::format("env.{:04d}.png", f), "lat-long map, colour matched to the plate", 512);
    add(truth.PathFor(f), fmt::format("truth.{:04d}.png", f), "true environment (scene radiance)", 512);
    add(comp.PathFor(f), fmt::format("comp.{:04d}.png", f), "composite: the sphere rendered into the plate", 480);
    images += "</div>";
  }
  // Contact sheet of the composites.
  const std::vector<int> comp_frames = comp.FramesOnDisk();
  std::string sheet;
  if (!comp_frames.empty()) {
    const int cols = 5, want = 20, step = std::max<int>(1, int(comp_frames.size() + want - 1) / want);
    std::vector<ImageF> thumbs;
    for (std::size_t i = 0; i < comp_frames.size(); i += std::size_t(step))
      thumbs.push_back(Thumbnail(ReadExr(comp.PathFor(comp_frames[i])).pixels.view(), 192));
    const int tw = thumbs[0].width(), th = thumbs[0].height(), rows_n = (int(thumbs.size()) + cols - 1) / cols;
    ImageF grid(cols * tw, rows_n * th, 3, 0.0f);
    for (std::size_t k = 0; k < thumbs.size(); ++k)
      for (int y = 0; y < th && y < thumbs[k].height(); ++y)
        for (int x = 0; x < tw && x < thumbs[k].width(); ++x)
          for (int c = 0; c < 3; ++c) grid(int(k % cols) * tw + x, int(k / cols) * th + y, c) = thumbs[k](x, y, c);
    WritePreview((dir / "contact_sheet.png").string(), grid.view(), AutoExposure(thumbs[0].view()));
    sheet = fmt::format(R"(<h2>Contact sheet</h2><p>{} of {} composites.</p><img src="report/contact_sheet.png">)",
                        step == 1 ? std::string("Every frame") : fmt::format("One frame in {}", step), comp_frames.size());
  }
  // Benchmarks: the error-against-time plots and a line per row, where they were run.
  std::string bench;
  if (fs::is_directory(bench_folder)) {
    for (const auto& e : fs::directory_iterator(bench_folder)) {
      if (e.path().extension() == ".png") {
        fs::copy_file(e.path(), dir / e.path().filename(), fs::copy_options::overwrite_existing);
        bench += fmt::format(R"(<figure><img src="report/{}" width="600"><figcaption>{}</figcaption></figure>)",
                             e.path().filename().string(), e.path().stem().string());
      }
    }
    for (const auto& e : fs::directory_iterator(bench_folder)) {
      if (e.path().extension() != ".json") continue;
      try {
        const nlohmann::json j = ParseJsonFile(e.path().string());
        bench += fmt::format("<details><summary>bench {} — {}, {} ({} rows)</summary><table><tr><th>method</th><th>params</th><th>s</th><th>metrics</th></tr>",
                             Html(j.value("bench", "")), Html(j.value("date", "")), Html(j.value("machine", "")), j["rows"].size());
        for (const auto& r : j["rows"])
          bench += fmt::format("<tr><td>{}</td><td>{}</td><td>{:.4g}</td><td>{}</td></tr>", Html(r.value("method", "")),
                               Html(r["params"].dump()), r.value("seconds", 0.0), Html(r["metrics"].dump()));
        bench += "</table></details>";
      } catch (const std::exception& ex) {
        spdlog::warn("report: {}: {}", e.path().string(), ex.what());
      }
    }
  }
  if (bench.empty()) bench = "<p>No benchmark results in " + Html(bench_folder) + " (run <code>bench/run</code>).</p>";

  DemoReport report;
  std::string table = "<table><tr><th>stage</th><th>quantity (error against the truth)</th><th>measured</th><th>target</th><th></th></tr>";
  for (const Row& r : rows) {
    // A row without a target informs (the input's own error); one with a target is met or missed.
    const bool has_target = std::isfinite(r.target);
    const bool ok = has_target && r.value <= r.target;  // a NaN value misses
    report.targets += has_target;
    if (has_target && !ok) {
      report.missed.push_back(fmt::format("{}: {}: {:.3g}{} > {:.3g}{}", r.stage, r.quantity, r.value, r.unit, r.target, r.unit));
    }
    const char* cls = !has_target ? "info" : ok ? "ok" : "miss";
    table += fmt::format("<tr class={}><td>{}</td><td>{}</td><td>{:.3g} {}</td><td>{}</td><td class={}>{}</td></tr>", cls,
                         Html(r.stage), Html(r.quantity), r.value, r.unit,
                         has_target ? fmt::format("≤ {:.3g} {}", r.target, r.unit) : "none", cls,
                         !has_target ? "input" : ok ? "met" : "missed");
  }
  table += "</table>";

  std::string html = R"(<!doctype html><html><head><meta charset="utf-8"><title>vbl demo report</title><style>
body{font-family:sans-serif;margin:2em;max-width:1500px} table{border-collapse:collapse;margin:1em 0}
td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px;text-align:left} .ok{color:#080}.miss{color:#c00}
tr.miss td{background:#fdecea}
.row{display:flex;gap:12px;flex-wrap:wrap} figure{margin:0} figcaption{font-size:12px;color:#555}</style></head><body>)";
  html += fmt::format("<h1>vbl demo: {}</h1><p>Shot <code>{}</code>, {} frames; seed {}.</p>", Html(answers.value("preset", "")),
                      Html(fs::absolute(shot).string()), env_frames.size(), answers.value("seed", 0));
  html += "<h2>Accuracy against the truth</h2>" + table;
  html += "<h2>Per frame</h2><div class=row>";
  html += SvgCurve("tracked ball centre error", centre_err, "px", 0.1);
  html += SvgCurve("lat-long map (plate colours): median texel relative error, scale: the median ratio", env_err, "", std::nullopt);
  html += "</div><h2>Frames</h2>" + images + sheet + "<h2>Benchmarks</h2>" + bench + "</body></html>\n";
  report.path = (fs::path(out) / "report.html").string();
  WriteTextAtomically(report.path, html);
  return report;
}

}  // namespace vbl
