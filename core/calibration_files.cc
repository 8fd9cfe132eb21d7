#include "core/calibration_files.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>

#include "core/atomic_file.h"
#include "core/bayer.h"
#include "core/config.h"
#include "core/error.h"
#include "core/image.h"

namespace vbl {
namespace {

Mat3 ReadMatrix(ConfigNode& node, const std::string& key) {
  const auto v = node.Required<std::vector<double>>(key);
  if (v.size() != 9) node.FailAt(key, fmt::format("expected 9 numbers (row-major 3x3), got {}", v.size()));
  for (double x : v) {
    if (!std::isfinite(x)) node.FailAt(key, "every entry must be finite");
  }
  return Mat3::FromRowMajor(v.data());
}

// "width" and "height" of the image a calibration is for: required, each 1 to 65536, and at
// most kMaxImagePixels together (what a frame's buffers may take on the machines vbl runs on).
void ReadImageSize(ConfigNode& node, int* width, int* height) {
  *width = node.Required<int>("width");
  *height = node.Required<int>("height");
  for (auto [key, v] : {std::pair{"width", *width}, std::pair{"height", *height}}) {
    if (v < 1 || v > (1 << 16)) node.FailAt(key, fmt::format("{} is out of range [1, 65536]", v));
  }
  if (std::int64_t(*width) * *height > kMaxImagePixels) {
    node.FailAt("height", fmt::format("{}x{} is {} pixels, more than the {} vbl accepts", *width, *height,
                                      std::int64_t(*width) * *height, kMaxImagePixels));
  }
}

// A sensor-to-reference homography of a beam-splitter rig (sensors see the same view within a
// few pixels and percent): after scaling h22 to 1, the linear part within [-10, 10] and not
// folding (determinant > 0.01), the shift within 1e5 px, the perspective terms within 1e-2 a
// pixel. A value past these (1e308, say) is a damaged file, not a registration.
Mat3 ReadHomography(ConfigNode& node, const std::string& key) {
  Mat3 h = ReadMatrix(node, key);
  if (!(std::fabs(h.m[2][2]) > 1e-12)) node.FailAt(key, "entry [2][2] must not be 0 (the homography's scale)");
  const double s = 1.0 / h.m[2][2];
  for (auto& row : h.m)
    for (double& v : row) v *= s;
  auto check = [&](int i, int j, double limit, const char* what) {
    if (!(std::fabs(h.m[i][j]) <= limit)) {
      node.FailAt(key, fmt::format("entry [{}][{}] = {:.6g} (h22 = 1): {} beyond {:.6g}", i, j, h.m[i][j], what, limit));
    }
  };
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) check(i, j, 10, "a scale or shear");
  check(0, 2, 1e5, "a shift (px)");
  check(1, 2, 1e5, "a shift (px)");
  check(2, 0, 1e-2, "a perspective term (1/px)");
  check(2, 1, 1e-2, "a perspective term (1/px)");
  const double det = h.m[0][0] * h.m[1][1] - h.m[0][1] * h.m[1][0];
  if (!(det > 0.01)) node.FailAt(key, fmt::format("the linear part's determinant {:.6g} folds or collapses the image", det));
  return h;
}

}  // namespace

ProbeCalibration LoadProbeCalibration(const std::string& path) {
  ConfigFile file(path, "vbl.probe", 1);
  ConfigNode& r = file.root();
  ProbeCalibration c;
  ReadImageSize(r, &c.width, &c.height);
  const auto centre = r.Required<std::vector<double>>("center_px");
  if (centre.size() != 2) r.FailAt("center_px", "expected [x, y]");
  c.ball.cx = centre[0];
  c.ball.cy = centre[1];
  c.ball.radius = r.RequiredNumber("radius_px", 1, 1e6);
  const std::string camera = r.Choice("camera", "orthographic", {"orthographic", "perspective"});
  c.ball.distance = camera == "perspective" ? r.RequiredNumber("distance_radii", 1.01, 1e9) : 0.0;
  if (camera != "perspective" && r.Has("distance_radii")) r.Required<double>("distance_radii");
  c.probe_to_world = ReadMatrix(r, "probe_to_world");
  c.reflectance = r.Number("reflectance", 1.0, 0.01, 1.0);
  r.Finish();
  if (c.ball.cx - c.ball.radius < -0.5 || c.ball.cy - c.ball.radius < -0.5 ||
      c.ball.cx + c.ball.radius > c.width + 0.5 || c.ball.cy + c.ball.radius > c.height + 0.5) {
    Fail("{}: the ball (centre {:.2f}, {:.2f}, radius {:.2f}) runs off the {}x{} image", path,
         c.ball.cx, c.ball.cy, c.ball.radius, c.width, c.height);
  }
  const Mat3 should_be_identity = c.probe_to_world * Transpose(c.probe_to_world);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (std::fabs(should_be_identity.m[i][j] - (i == j)) > 1e-4) {
        Fail("{}: /probe_to_world: not a rotation (R R^T differs from I by {:.2g})", path,
             std::fabs(should_be_identity.m[i][j] - (i == j)));
      }
  if (Determinant(c.probe_to_world) < 0) Fail("{}: /probe_to_world: a reflection, not a rotation", path);
  return c;
}

void SaveProbeCalibration(const std::string& path, const ProbeCalibration& c) {
  nlohmann::json j = {{"schema", "vbl.probe/1"},
                      {"width", c.width},
                      {"height", c.height},
                      {"center_px", {c.ball.cx, c.ball.cy}},
                      {"radius_px", c.ball.radius},
                      {"camera", c.ball.orthographic() ? "orthographic" : "perspective"},
                      {"probe_to_world", RowMajor(c.probe_to_world)},
                      {"reflectance", c.reflectance}};
  if (!c.ball.orthographic()) j["distance_radii"] = c.ball.distance;
  WriteTextAtomically(path, j.dump(2) + "\n");
}

bool ColorTransform::identity() const {
  for (int i = 0; i < 3; ++i) {
    if (offset[i] != 0 || exponent[i] != 1) return false;
    for (int j = 0; j < 3; ++j)
      if (matrix.m[i][j] != (i == j ? 1.0 : 0.0)) return false;
  }
  return true;
}

void ColorTransform::Apply(float* rgb) const {
  double out[3];
  for (int i = 0; i < 3; ++i) {
    double v = offset[i];
    for (int j = 0; j < 3; ++j) v += matrix.m[i][j] * rgb[j];
    out[i] = exponent[i] == 1.0 ? v : std::pow(std::max(0.0, v), exponent[i]);
  }
  for (int i = 0; i < 3; ++i) rgb[i] = float(out[i]);
}

ColorTransform LoadColorTransform(const std::string& path) {
  ConfigFile file(path, "vbl.color", 1);
  ConfigNode& r = file.root();
  ColorTransform t;
  // Physical ranges: the plate is scene-linear (values of order 1, a sun 1e5), the probe in
  // electrons (up to ~1e9), so a matrix entry beyond 1e6 or an offset beyond 1e3 in plate units
  // is no fit anyone made; nothing past them runs (every value clipped) with exit 0.
  t.matrix = ReadMatrix(r, "matrix");
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (!(std::fabs(t.matrix.m[i][j]) <= 1e6)) {
        r.FailAt("matrix", fmt::format("entry [{}][{}] = {:.6g} is beyond 1e6", i, j, t.matrix.m[i][j]));
      }
  const auto offset = r.Optional<std::vector<double>>("offset", {0, 0, 0});
  const auto exponent = r.Optional<std::vector<double>>("exponent", {1, 1, 1});
  if (offset.size() != 3) r.FailAt("offset", "expected 3 numbers");
  if (exponent.size() != 3) r.FailAt("exponent", "expected 3 numbers");
  for (int i = 0; i < 3; ++i) {
    t.offset[i] = offset[i];
    t.exponent[i] = exponent[i];
    if (!(std::fabs(offset[i]) <= 1e3)) r.FailAt("offset", fmt::format("{:.6g} is out of range [-1000, 1000] (plate units)", offset[i]));
    if (!(exponent[i] > 0.1 && exponent[i] < 10)) r.FailAt("exponent", fmt::format("{:.6g} is out of range (0.1, 10)", exponent[i]));
  }
  r.Allow("report");  // the fit's residuals and ΔE, for people; not read
  r.Finish();
  // Singular relative to its own scale (a probe in electrons maps to a plate in [0, 1] with
  // entries ~1e-4): the determinant over the cube of the RMS entry.
  double ss = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) ss += t.matrix.m[i][j] * t.matrix.m[i][j];
  const double rms = std::sqrt(ss / 9), det = Determinant(t.matrix);
  if (!(rms > 0) || !(std::fabs(det) / (rms * rms * rms) > 1e-6)) {
    Fail("{}: /matrix: singular colour matrix (determinant {:.3g} at entry scale {:.3g})", path, det, rms);
  }
  return t;
}

void SaveColorTransform(const std::string& path, const ColorTransform& t) {
  const nlohmann::json j = {{"schema", "vbl.color/1"},
                            {"matrix", RowMajor(t.matrix)},
                            {"offset", {t.offset[0], t.offset[1], t.offset[2]}},
                            {"exponent", {t.exponent[0], t.exponent[1], t.exponent[2]}}};
  WriteTextAtomically(path, j.dump(2) + "\n");
}

RigCalibration LoadRigCalibration(const std::string& path) {
  ConfigFile file(path, "vbl.rig", 1);
  ConfigNode& r = file.root();
  RigCalibration rig;
  rig.cfa = r.Choice("cfa", "RGGB", BayerPatterns());
  rig.bits = r.Integer("bits", 12, 8, 32);
  rig.fps = r.Number("fps", 30, 1e-3, 1e5);
  for (ConfigNode& s : r.Array("sensors")) {
    SensorCalibration c;
    c.id = s.Required<std::string>("id");
    c.black_level_dn = s.Number("black_level_dn", 0, 0, 1e9);
    c.calibrated = s.Has("gain_dn_per_e");
    c.gain_dn_per_e = s.Number("gain_dn_per_e", 1, 1e-6, 1e6);
    if (s.Has("acquisition")) {
      ConfigNode a = s.Object("acquisition");
      SensorAcquisition& q = c.acquisition;
      q.source = a.Required<std::string>("source");
      if (q.source.rfind("aravis:", 0) != 0 && q.source.rfind("v4l2:", 0) != 0 && q.source.rfind("replay:", 0) != 0) {
        a.FailAt("source", fmt::format("'{}': expected aravis:<id>, v4l2:/dev/videoN or replay:<pattern>", q.source));
      }
      q.pixel_format = a.Optional<std::string>("pixel_format", q.pixel_format);
      const auto roi = a.Optional<std::vector<int>>("roi", {0, 0, 0, 0});
      if (roi.size() != 4 || roi[0] < 0 || roi[1] < 0 || roi[2] < 0 || roi[3] < 0) a.FailAt("roi", "expected [x, y, width, height], none negative");
      for (int i = 0; i < 4; ++i) q.roi[i] = roi[std::size_t(i)];
      q.exposure_us = a.Number("exposure_us", 0, 0, 1e9);
      q.gain = a.Number("gain", -1, -1, 1e6);
      q.trigger = a.Choice("trigger", "free", {"free", "software"});
      q.packet_size = int(a.Number("packet_size", 1400, 576, 65000));
    }
    c.read_noise_e = s.Number("read_noise_e", 0, 0, 1e6);
    s.Allow("read_noise_dn");
    c.saturation_dn = s.Number("saturation_dn", std::pow(2.0, rig.bits) - 1, 1, 1e10);
    c.exposure_ratio = s.Number("exposure_ratio", 1, 1e-12, 1e12);
    if (s.Has("homography_to_reference")) c.homography_to_reference = ReadHomography(s, "homography_to_reference");
    rig.sensors.push_back(c);
  }
  if (rig.sensors.empty()) r.FailAt("sensors", "at least one sensor is needed");
  r.Allow("report");
  r.Finish();
  return rig;
}

void SaveRigCalibration(const std::string& path, const RigCalibration& rig,
                        const std::string& report_json) {
  nlohmann::json sensors = nlohmann::json::array();
  for (const auto& c : rig.sensors) {
    sensors.push_back({{"id", c.id},
                       {"black_level_dn", c.black_level_dn},
                       {"gain_dn_per_e", c.gain_dn_per_e},
                       {"read_noise_e", c.read_noise_e},
                       {"read_noise_dn", c.read_noise_e * c.gain_dn_per_e},
                       {"saturation_dn", c.saturation_dn},
                       {"exposure_ratio", c.exposure_ratio},
                       {"homography_to_reference", RowMajor(c.homography_to_reference)}});
    if (!c.acquisition.source.empty()) {
      const SensorAcquisition& q = c.acquisition;
      sensors.back()["acquisition"] = {{"source", q.source},           {"pixel_format", q.pixel_format},
                                       {"roi", {q.roi[0], q.roi[1], q.roi[2], q.roi[3]}},
                                       {"exposure_us", q.exposure_us}, {"gain", q.gain},
                                       {"trigger", q.trigger},          {"packet_size", q.packet_size}};
    }
  }
  const nlohmann::json j = {{"schema", "vbl.rig/1"},
                            {"cfa", rig.cfa},
                            {"bits", rig.bits},
                            {"fps", rig.fps},
                            {"sensors", sensors},
                            {"report", nlohmann::json::parse(report_json)}};
  WriteTextAtomically(path, j.dump(2) + "\n");
}

CameraCalibration CameraCalibration::Resolved() const {
  CameraCalibration c = *this;
  if (c.fx <= 0) {
    c.fy = c.fx = 0.5 * c.height / std::tan(c.fov_y_deg * kPi / 360.0);
    c.cx = 0.5 * c.width - 0.5;
    c.cy = 0.5 * c.height - 0.5;
  }
  c.fov_y_deg = 2.0 * std::atan(0.5 * c.height / c.fy) * 180.0 / kPi;
  return c;
}

bool CameraCalibration::distorted() const {
  for (double k : distortion)
    if (k != 0) return true;
  return false;
}

Vec3 CameraCalibration::PixelDirection(double px, double py) const { return PixelDirections(*this)(px, py); }

Point2 CameraCalibration::ProjectCameraDirection(Vec3 d) const {
  // A resolved camera (fx given) projects as it is: SMC's back projection calls this for every
  // camera sample, and resolving copies the calibration and takes an arctangent.
  if (fx <= 0) return Resolved().ProjectCameraDirection(d);
  const CameraCalibration& c = *this;
  const double x = d.x / -d.z, y = -d.y / -d.z;  // OpenCV's normalised coordinates
  const double* k = distortion;
  const double r2 = x * x + y * y;
  const double s = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
  const double xd = x * s + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x);
  const double yd = y * s + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y;
  return {c.fx * xd + c.cx + 0.5, c.fy * yd + c.cy + 0.5};
}

PixelDirections::PixelDirections(const CameraCalibration& camera) : camera_to_world_(camera.camera_to_world) {
  const CameraCalibration c = camera.Resolved();
  inv_fx_ = 1.0 / c.fx;
  inv_fy_ = 1.0 / c.fy;
  cx_ = c.cx;
  cy_ = c.cy;
  for (int i = 0; i < 5; ++i) k_[i] = c.distortion[i];
  distorted_ = c.distorted();
}

void PixelDirections::Undistort(double* px, double* py) const {
  // Fixed point of x = (xd - tangential(x)) / radial(x): converges in a few steps for the
  // distortions real lenses have (a few percent at the corners); capped for safety.
  const double xd = *px, yd = *py;
  double x = xd, y = yd;
  for (int it = 0; it < 40; ++it) {
    const double r2 = x * x + y * y;
    const double s = 1 + r2 * (k_[0] + r2 * (k_[1] + r2 * k_[4]));
    const double dx = 2 * k_[2] * x * y + k_[3] * (r2 + 2 * x * x);
    const double dy = k_[2] * (r2 + 2 * y * y) + 2 * k_[3] * x * y;
    const double nx = (xd - dx) / s, ny = (yd - dy) / s;
    const bool done = std::fabs(nx - x) + std::fabs(ny - y) < 1e-12;
    x = nx;
    y = ny;
    if (done) break;
  }
  *px = x;
  *py = y;
}

CameraCalibration LoadCameraCalibration(const std::string& path) {
  ConfigFile file(path, "vbl.camera", 1);
  ConfigNode& r = file.root();
  CameraCalibration c;
  ReadImageSize(r, &c.width, &c.height);
  if (r.Has("intrinsics")) {
    ConfigNode in = r.Object("intrinsics");
    c.fx = in.RequiredNumber("fx", 1e-3, 1e7);
    c.fy = in.RequiredNumber("fy", 1e-3, 1e7);
    c.cx = in.RequiredNumber("cx", -10.0 * c.width, 11.0 * c.width);
    c.cy = in.RequiredNumber("cy", -10.0 * c.height, 11.0 * c.height);
    in.Finish();
    // Written alongside for the first version's readers; the intrinsics decide.
    r.Allow("fov_y_deg");
    if (r.Has("distortion")) {
      const auto k = r.Required<std::vector<double>>("distortion");
      if (k.size() != 5) r.FailAt("distortion", fmt::format("expected [k1, k2, p1, p2, k3], got {} numbers", k.size()));
      for (int i = 0; i < 5; ++i) {
        if (!(std::fabs(k[i]) <= 100)) r.FailAt("distortion", fmt::format("coefficient {} = {:.6g} is not a lens", i, k[i]));
        c.distortion[i] = k[i];
      }
    }
  } else {
    c.fov_y_deg = r.RequiredNumber("fov_y_deg", 0.1, 179);
    if (r.Has("distortion")) r.FailAt("distortion", "needs the intrinsics it belongs to (\"intrinsics\": {fx, fy, cx, cy})");
  }
  c.camera_to_world = ReadMatrix(r, "camera_to_world");
  const auto pos = r.Optional<std::vector<double>>("position_m", {0, 0, 0});
  if (pos.size() != 3) r.FailAt("position_m", "expected [x, y, z]");
  for (int i = 0; i < 3; ++i) {
    c.position_m[i] = pos[i];
    if (!(std::fabs(pos[i]) <= 1e6)) r.FailAt("position_m", fmt::format("{:.6g} m is beyond 1000 km", pos[i]));
  }
  r.Allow("report");  // the calibration's reprojection errors, for people; not read
  r.Finish();
  return c.Resolved();
}

void SaveCameraCalibration(const std::string& path, const CameraCalibration& camera, const nlohmann::json& report) {
  const CameraCalibration c = camera.Resolved();
  nlohmann::json j = {{"schema", "vbl.camera/1"},
                      {"width", c.width},
                      {"height", c.height},
                      {"fov_y_deg", c.fov_y_deg},
                      {"intrinsics", {{"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}}},
                      {"distortion", {c.distortion[0], c.distortion[1], c.distortion[2], c.distortion[3], c.distortion[4]}},
                      {"camera_to_world", RowMajor(c.camera_to_world)},
                      {"position_m", {c.position_m[0], c.position_m[1], c.position_m[2]}}};
  if (!report.is_null() && !report.empty()) j["report"] = report;
  WriteTextAtomically(path, j.dump(2) + "\n");
}

GroundCalibration LoadGroundCalibration(const std::string& path) {
  ConfigFile file(path, "vbl.ground", 1);
  ConfigNode& r = file.root();
  GroundCalibration g;
  g.height_m = r.Number("height_m", 0, -1e4, 1e4);
  const auto a = r.Required<std::vector<double>>("albedo");
  if (a.size() != 3) r.FailAt("albedo", fmt::format("expected [r, g, b], got {} numbers", a.size()));
  for (int c = 0; c < 3; ++c) {
    // Above 1 is possible in plate colours (a white balance gain), not beyond a few.
    if (!(a[c] >= 0 && a[c] <= 4)) r.FailAt("albedo", fmt::format("{:.6g} is not an albedo (0 to 4 in plate colours)", a[c]));
    g.albedo[c] = a[c];
  }
  r.Allow("report");
  r.Finish();
  return g;
}

void SaveGroundCalibration(const std::string& path, const GroundCalibration& g, const nlohmann::json& report) {
  nlohmann::json j = {{"schema", "vbl.ground/1"}, {"height_m", g.height_m}, {"albedo", {g.albedo[0], g.albedo[1], g.albedo[2]}}};
  if (!report.is_null() && !report.empty()) j["report"] = report;
  WriteTextAtomically(path, j.dump(2) + "\n");
}

}  // namespace vbl
