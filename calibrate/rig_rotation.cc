#include "calibrate/rig_rotation.h"

#include <Eigen/Dense>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/calibration_files.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/mirror_ball.h"
#include "core/sequence.h"

namespace fs = std::filesystem;

namespace vbl::calibrate {
namespace {

// A pixel belongs to the light above this fraction of the way from the background to the peak.
constexpr double kBlobThreshold = 0.25;

struct Blob {
  Vec3 direction;
  double weight = 0;
  bool touches_border = false;
};

// Accumulates a weighted direction sum in double.
struct DirectionSum {
  double s[3] = {0, 0, 0}, w = 0;
  void Add(Vec3 d, double weight) {
    s[0] += weight * d.x;
    s[1] += weight * d.y;
    s[2] += weight * d.z;
    w += weight;
  }
  Vec3 Mean() const { return Normalize(Vec3{float(s[0]), float(s[1]), float(s[2])}); }
};

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double AngleDeg(Vec3 a, Vec3 b) { return std::acos(std::clamp(double(Dot(a, b)), -1.0, 1.0)) * 180 / kPi; }

// The light in a plate frame, camera-frame direction.
std::optional<Blob> PlateLight(const std::string& path, const CameraCalibration& camera) {
  const ExrImage img = ReadExr(path);
  const ImageF& p = img.pixels;
  if (p.width() != camera.width || p.height() != camera.height) {
    Fail("{}: {}x{}, but the plate camera is {}x{}", path, p.width(), p.height(), camera.width, camera.height);
  }
  const int nc = std::min(3, p.channels());
  std::vector<double> grey(std::size_t(p.width()) * p.height());
  for (int y = 0; y < p.height(); ++y)
    for (int x = 0; x < p.width(); ++x) {
      double v = 0;
      for (int c = 0; c < nc; ++c) v += p(x, y, c);
      grey[std::size_t(y) * p.width() + x] = v / nc;
    }
  const double bg = Median(grey), peak = *std::max_element(grey.begin(), grey.end());
  if (!(peak > 10 * std::max(bg, 1e-12))) return std::nullopt;
  const double thr = bg + kBlobThreshold * (peak - bg);
  CameraCalibration local = camera;
  local.camera_to_world = Mat3();
  const PixelDirections dir(local);
  DirectionSum sum;
  Blob b;
  for (int y = 0; y < p.height(); ++y)
    for (int x = 0; x < p.width(); ++x) {
      const double v = grey[std::size_t(y) * p.width() + x];
      if (v < thr) continue;
      if (x == 0 || y == 0 || x == p.width() - 1 || y == p.height() - 1) b.touches_border = true;
      const Vec3 d = dir(x + 0.5, y + 0.5);
      // The pixel's solid angle: the lens makes it vary over the frame.
      const Vec3 dx = dir(x + 1.5, y + 0.5) - d, dy = dir(x + 0.5, y + 1.5) - d;
      sum.Add(d, (v - bg) * Length(Cross(dx, dy)));
    }
  b.direction = sum.Mean();
  b.weight = sum.w;
  return b;
}

struct ProbeLight {
  Blob blob;
  int sensor = -1;
};

// The light in the ball: the longest-exposed sensor whose light does not clip.
std::optional<ProbeLight> BallLight(const std::string& lights, int frame, const RigCalibration& rig,
                                    const ProbeCalibration& probe, std::string* why) {
  std::vector<int> order(rig.sensors.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = int(k);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return rig.sensors[a].exposure_ratio > rig.sensors[b].exposure_ratio; });
  for (int k : order) {
    const SensorCalibration& s = rig.sensors[k];
    const std::string path = (fs::path(lights) / fmt::format("{}.{:04d}.exr", s.id, frame)).string();
    if (!fs::exists(path)) continue;
    const ExrImage img = ReadExr(path);
    if (!img.is_uint || img.uint_pixels.channels() != 1) Fail("{}: expected one UINT channel of raw sensor data", path);
    const ImageU32& raw = img.uint_pixels;
    const int bw = raw.width() / 2, bh = raw.height() / 2;
    std::vector<double> binned(std::size_t(bw) * bh);
    std::uint32_t top = 0;
    for (int j = 0; j < bh; ++j)
      for (int i = 0; i < bw; ++i) {
        double v = 0;
        for (int q = 0; q < 4; ++q) {
          const std::uint32_t r = raw(2 * i + (q & 1), 2 * j + (q >> 1));
          top = std::max(top, r);
          v += double(r) - s.black_level_dn;
        }
        binned[std::size_t(j) * bw + i] = v;
      }
    if (top >= s.saturation_dn) {
      *why = fmt::format("{} clips", s.id);
      continue;
    }
    const double bg = Median(binned), peak = *std::max_element(binned.begin(), binned.end());
    if (!(peak - bg > 50 * std::sqrt(4.0) * std::max(1.0, s.read_noise_e * s.gain_dn_per_e))) {
      *why = fmt::format("no light above the noise in {}", s.id);
      return std::nullopt;  // the longest exposure sees nothing: the others see less
    }
    const double thr = bg + kBlobThreshold * (peak - bg);
    DirectionSum sum;
    ProbeLight out;
    out.sensor = k;
    for (int j = 0; j < bh; ++j)
      for (int i = 0; i < bw; ++i) {
        const double v = binned[std::size_t(j) * bw + i];
        if (v < thr) continue;
        const Point2 ref = ApplyHomography(s.homography_to_reference, 2.0 * i + 1, 2.0 * j + 1);
        const BallRay ray = TraceBall(probe.ball, ref.x, ref.y);
        if (!ray.on_ball) continue;  // the light seen past the ball
        sum.Add(ray.direction, v - bg);
      }
    if (sum.w <= 0) {
      *why = "the light is not on the ball";
      return std::nullopt;
    }
    out.blob.direction = sum.Mean();
    out.blob.weight = sum.w;
    return out;
  }
  if (why->empty()) *why = "no sensor frame";
  return std::nullopt;
}

}  // namespace

Mat3 FitRotation(const std::vector<Vec3>& a, const std::vector<Vec3>& b, const std::vector<double>& w) {
  if (a.size() < 2 || a.size() != b.size() || a.size() != w.size()) Fail("a rotation needs at least 2 direction pairs");
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Eigen::Vector3d ai(a[i].x, a[i].y, a[i].z), bi(b[i].x, b[i].y, b[i].z);
    h += w[i] * ai * bi.transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (!(sv(1) > 1e-4 * sv(0))) Fail("the directions all lie along one line: they do not fix a rotation");
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();
  Mat3 out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.m[i][j] = r(i, j);
  return out;
}

nlohmann::json RunRigRotation(const RigRotationOptions& o) {
  ProbeCalibration probe = LoadProbeCalibration(o.probe);
  const CameraCalibration camera = LoadCameraCalibration(o.camera);
  nlohmann::json report;
  Mat3 probe_to_plate;
  if (o.probe_to_plate) {
    probe_to_plate = *o.probe_to_plate;
    report["source"] = "given (the rig's drawing)";
  } else {
    const RigCalibration rig = LoadRigCalibration(o.rig);
    const SequencePattern plates = SequencePattern::Parse((fs::path(o.lights) / "plate.####.exr").string());
    const std::vector<int> frames = plates.FramesOnDisk();
    if (frames.empty()) Fail("{}: no light frames (plate.####.exr)", o.lights);
    std::vector<Vec3> a, b;
    std::vector<double> w;
    std::vector<int> used;
    nlohmann::json left_out = nlohmann::json::array();
    for (int f : frames) {
      const std::string path = plates.PathFor(f);
      const auto plate = PlateLight(path, camera);
      if (!plate) {
        spdlog::warn("{}: frame {}: no light seen by the plate camera; frame left out", path, f);
        left_out.push_back({{"frame", f}, {"why", "no light in the plate"}});
        continue;
      }
      if (plate->touches_border) {
        spdlog::warn("{}: frame {}: the light touches the frame's edge (cut off); frame left out", path, f);
        left_out.push_back({{"frame", f}, {"why", "cut off by the plate's edge"}});
        continue;
      }
      std::string why;
      const auto ball = BallLight(o.lights, f, rig, probe, &why);
      if (!ball) {
        spdlog::warn("{}/sensor*.{:04d}.exr: frame {}: the light is not seen in the ball ({}); frame left out", o.lights, f, f, why);
        left_out.push_back({{"frame", f}, {"why", "not in the ball: " + why}});
        continue;
      }
      a.push_back(ball->blob.direction);
      b.push_back(plate->direction);
      w.push_back(1.0);
      used.push_back(f);
    }
    if (a.size() < 3) Fail("{}: {} light(s) seen by both cameras; the rig's rotation needs at least 3", o.lights, a.size());
    // Fit, then drop the light that stands out most, while one does.
    std::vector<double> residual;
    for (;;) {
      probe_to_plate = FitRotation(a, b, w);
      residual.clear();
      for (std::size_t i = 0; i < a.size(); ++i) residual.push_back(AngleDeg(probe_to_plate * a[i], b[i]));
      const auto worst = std::max_element(residual.begin(), residual.end());
      const double med = Median(residual);
      if (a.size() <= 3 || *worst <= std::max(5 * med, 0.3)) break;
      const std::size_t i = std::size_t(worst - residual.begin());
      spdlog::warn("{}: frame {}: the light is {:.2f} deg off the fit of the others (median {:.3f}); left out", o.lights,
                   used[i], *worst, med);
      left_out.push_back({{"frame", used[i]}, {"why", fmt::format("outlier: {:.2f} deg", *worst)}});
      a.erase(a.begin() + long(i));
      b.erase(b.begin() + long(i));
      w.erase(w.begin() + long(i));
      used.erase(used.begin() + long(i));
    }
    double ss = 0;
    for (double r : residual) ss += r * r;
    report["source"] = "lights";
    report["lights_used"] = used;
    report["lights_left_out"] = left_out;
    report["residual_rms_deg"] = std::sqrt(ss / double(residual.size()));
    report["residual_max_deg"] = *std::max_element(residual.begin(), residual.end());
  }
  probe.probe_to_world = camera.camera_to_world * probe_to_plate;
  report["probe_to_plate"] = RowMajor(probe_to_plate);
  SaveProbeCalibration(o.probe, probe);
  return report;
}

}  // namespace vbl::calibrate
