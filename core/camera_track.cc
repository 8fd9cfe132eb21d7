#include "core/camera_track.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "core/error.h"

namespace vbl {
namespace {

// The axes of an order, in the order they are applied.
void AxesOf(RotationOrder order, int axes[3]) {
  static constexpr int kAxes[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int i = 0; i < 3; ++i) axes[i] = kAxes[int(order)][i];
}

Mat3 AxisRotation(int axis, double radians) {
  return axis == 0 ? RotationX(radians) : axis == 1 ? RotationY(radians) : RotationZ(radians);
}

std::string Lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

RotationOrder ParseRotationOrder(const std::string& name) {
  static const char* kNames[] = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};
  for (int i = 0; i < 6; ++i) {
    if (Lower(name) == Lower(kNames[i])) return RotationOrder(i);
  }
  Fail("unknown rotation order '{}' (allowed: XYZ, XZY, YXZ, YZX, ZXY, ZYX; the first letter turns first)", name);
}

const char* RotationOrderName(RotationOrder order) {
  static const char* kNames[] = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};
  return kNames[int(order)];
}

Mat3 EulerToMatrix(const double degrees[3], RotationOrder order) {
  int a[3];
  AxesOf(order, a);
  const double k = kPi / 180;
  // The first axis turns first: R = R_a2 R_a1 R_a0.
  return AxisRotation(a[2], degrees[a[2]] * k) * AxisRotation(a[1], degrees[a[1]] * k) *
         AxisRotation(a[0], degrees[a[0]] * k);
}

// R = R_p(alpha) R_q(beta) R_r(gamma) with (p, q, r) the axes from the last applied to the first;
// e = +1 where (p, q, r) is a cyclic order of (x, y, z), -1 otherwise. Then
//   beta = asin(e R_pr),  alpha = atan2(-e R_qr, R_rr),  gamma = atan2(-e R_pq, R_pp)
// (the Tait-Bryan decomposition; at beta = +-90 degrees gamma is taken 0).
void MatrixToEuler(const Mat3& r, RotationOrder order, double degrees[3]) {
  int a[3];
  AxesOf(order, a);
  const int p = a[2], q = a[1], s = a[0];
  const double e = (q == (p + 1) % 3) ? 1.0 : -1.0;
  const double sb = std::clamp(e * r.m[p][s], -1.0, 1.0);
  double alpha, beta = std::asin(sb), gamma;
  if (std::fabs(sb) < 1 - 1e-12) {
    alpha = std::atan2(-e * r.m[q][s], r.m[s][s]);
    gamma = std::atan2(-e * r.m[p][q], r.m[p][p]);
  } else {  // gimbal lock: only alpha + gamma is defined
    gamma = 0;
    alpha = std::atan2(e * r.m[s][q], r.m[q][q]);
  }
  const double k = 180 / kPi;
  degrees[p] = alpha * k;
  degrees[q] = beta * k;
  degrees[s] = gamma * k;
}

const CameraPose& CameraTrack::At(int frame) const {
  if (frames.empty()) Fail("{}: the track has no frames", source);
  if (constant) return frames.begin()->second;
  const auto it = frames.find(frame);
  if (it == frames.end()) {
    Fail("{}: no camera for frame {} (the track has frames {}-{}, {} in all)", source, frame, frames.begin()->first,
         frames.rbegin()->first, frames.size());
  }
  return it->second;
}

CameraTrack ParseChan(const std::string& text, const std::string& source, RotationOrder order) {
  CameraTrack track;
  track.source = source;
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream in(line);
    std::vector<double> v;
    std::string word;
    while (in >> word) {
      char* end = nullptr;
      const double x = std::strtod(word.c_str(), &end);
      if (end == word.c_str() || *end != '\0') Fail("{}: line {}: '{}' is not a number", source, number, word);
      if (!std::isfinite(x)) Fail("{}: line {}: '{}' is not a finite number", source, number, word);
      v.push_back(x);
    }
    if (v.empty()) continue;
    if (v.size() != 7 && v.size() != 8) {
      Fail("{}: line {}: {} columns; a channel file has 7 (frame tx ty tz rx ry rz) or 8 (and the vertical field of "
           "view)", source, number, v.size());
    }
    if (v[0] != std::round(v[0]) || std::fabs(v[0]) > 1e9) Fail("{}: line {}: frame {} is not a whole number", source, number, v[0]);
    const int frame = int(v[0]);
    if (track.frames.count(frame)) Fail("{}: line {}: frame {} is given twice", source, number, frame);
    CameraPose pose;
    for (int i = 0; i < 3; ++i) pose.position_m[i] = v[1 + i];
    const double angles[3] = {v[4], v[5], v[6]};
    pose.camera_to_world = EulerToMatrix(angles, order);
    if (v.size() == 8) {
      if (!(v[7] > 0 && v[7] < 180)) Fail("{}: line {}: field of view {} degrees is outside (0, 180)", source, number, v[7]);
      pose.vfov_deg = v[7];
    }
    track.frames.emplace(frame, pose);
  }
  if (track.frames.empty()) Fail("{}: the channel file has no frames", source);
  return track;
}

std::string ChanText(const CameraTrack& track, RotationOrder order) {
  std::string out;
  for (const auto& [frame, pose] : track.frames) {
    double angles[3];
    MatrixToEuler(pose.camera_to_world, order, angles);
    out += fmt::format("{} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}", frame, pose.position_m[0], pose.position_m[1],
                       pose.position_m[2], angles[0], angles[1], angles[2]);
    if (pose.vfov_deg > 0) out += fmt::format(" {:.9g}", pose.vfov_deg);
    out += '\n';
  }
  return out;
}

CameraTrack LoadCameraTrack(const std::string& path, const TrackReadOptions& options) {
  if (!std::filesystem::is_regular_file(path)) Fail("{}: no such camera track", path);
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  if (ext == ".chan") {
    std::ifstream in(path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    if (!in && !in.eof()) Fail("{}: cannot read the camera track", path);
    return ParseChan(text.str(), path, options.rotation_order);
  }
  return LoadAnimatedCameraTrack(path, options);
}

CameraCalibration CameraAtPose(const CameraCalibration& lens, const CameraPose& pose) {
  CameraCalibration c = lens.Resolved();
  c.camera_to_world = pose.camera_to_world;
  for (int i = 0; i < 3; ++i) c.position_m[i] = pose.position_m[i];
  if (pose.vfov_deg > 0) {
    const double fy = 0.5 * c.height / std::tan(pose.vfov_deg * kPi / 360);
    c.fx *= fy / c.fy;
    c.fy = fy;
    c.fov_y_deg = pose.vfov_deg;
  }
  return c;
}

}  // namespace vbl
