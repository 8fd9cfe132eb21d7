// The calibration files calibrate writes and the other stages read, one reader and writer each:
//   calib/probe.json  (vbl.probe/1)  the mirror ball in the probe image and the rig pose
//   calib/color.json  (vbl.color/1)  the probe -> plate colour transform
// The fixtures write the true ones beside their answers, for the report and tests to compare
// with; no stage reads them.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "core/mat3.h"
#include "core/mirror_ball.h"

namespace vbl {

struct ProbeCalibration {
  int width = 0, height = 0;  // the probe image this calibration is for
  MirrorBall ball;            // reference centre, radius, camera model
  Mat3 probe_to_world;        // probe camera frame -> world
  double reflectance = 1.0;   // the ball's mirror reflectance (radiance is divided by it)
};

// Reads and validates calib/probe.json: schema, ranges (radius > 0, ball inside the image,
// distance > 1 radius for perspective, a rotation matrix); errors name the file and field.
ProbeCalibration LoadProbeCalibration(const std::string& path);
void SaveProbeCalibration(const std::string& path, const ProbeCalibration& calibration);

// plate = exponent-wise power of (matrix * probe + offset), per channel.
struct ColorTransform {
  Mat3 matrix;
  double offset[3] = {0, 0, 0};
  double exponent[3] = {1, 1, 1};

  bool identity() const;
  void Apply(float* rgb) const;
};

ColorTransform LoadColorTransform(const std::string& path);
void SaveColorTransform(const std::string& path, const ColorTransform& transform);

}  // namespace vbl

namespace vbl {

// How vbl-capture record acquires a sensor (optional in rig.json: a rig that is only merged
// needs none of it).
struct SensorAcquisition {
  std::string source;             // aravis:<device id>, v4l2:/dev/videoN or replay:<pattern>
  std::string pixel_format = "Mono16";
  int roi[4] = {0, 0, 0, 0};      // x, y, width, height; width 0: the whole sensor
  double exposure_us = 0;         // 0: as the camera is
  double gain = -1;               // < 0: as the camera is
  std::string trigger = "free";   // free (free-running at the rig's fps) or software
  // GigE Vision stream packet size in bytes: 1400 fits any network; jumbo frames (8000-9000)
  // need every NIC and switch on the path set to that MTU, and cost far fewer packets a frame.
  int packet_size = 1400;
};

// calib/rig.json (vbl.rig/1): what the merge needs of each sensor, as calibrate measures it, and
// how each is acquired.
struct SensorCalibration {
  std::string id;                // "sensor0"
  double black_level_dn = 0;
  double gain_dn_per_e = 1;      // K
  double read_noise_e = 0;
  double saturation_dn = 4095;   // values at or above are clipped
  double exposure_ratio = 1;     // exposure x ND relative to the reference sensor
  Mat3 homography_to_reference;  // sensor pixel -> reference pixel
  bool calibrated = true;        // false: gain_dn_per_e was absent (a rig only for recording)
  SensorAcquisition acquisition;
};

struct RigCalibration {
  std::string cfa = "RGGB";
  int bits = 12;
  double fps = 30;  // the rig's frame rate (recording; replay at the recorded rate)
  std::vector<SensorCalibration> sensors;
};

RigCalibration LoadRigCalibration(const std::string& path);
void SaveRigCalibration(const std::string& path, const RigCalibration& rig,
                        const std::string& report_json = "{}");

// calib/plate_camera.json (vbl.camera/1): the plate camera, looking along its -Z (+Y up), placed
// in the world by `camera_to_world` and `position_m`. Its lens is OpenCV's pinhole model with
// radial-tangential distortion, in OpenCV's pixel convention (the first pixel's centre is (0, 0)):
// a camera-frame direction (x, -y, -1) (OpenCV's (x, y, 1)) lands at
//   r2 = x^2 + y^2,  s = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//   xd = x s + 2 p1 x y + p2 (r2 + 2 x^2),  yd = y s + p1 (r2 + 2 y^2) + 2 p2 x y
//   u = fx xd + cx,  v = fy yd + cy.
// A file with only fov_y_deg (the first version) is the centred pinhole: fx = fy =
// (height / 2) / tan(fov_y / 2), cx = width / 2 - 0.5, cy = height / 2 - 0.5, no distortion; the
// writer keeps fov_y_deg (from fy) so readers of that version still work.
struct CameraCalibration {
  int width = 0, height = 0;
  double fov_y_deg = 40;       // used only where fx is 0 (a first-version file)
  double fx = 0, fy = 0;       // focal lengths in pixels; 0: from fov_y_deg
  double cx = 0, cy = 0;       // principal point, OpenCV pixel convention
  double distortion[5] = {0, 0, 0, 0, 0};  // k1 k2 p1 p2 k3
  Mat3 camera_to_world;
  double position_m[3] = {0, 0, 0};

  // fx..cy resolved (from fov_y_deg where fx is 0).
  CameraCalibration Resolved() const;
  bool distorted() const;
  // The world direction through pixel position (px, py) (pixel centres at +0.5, as every
  // stage's images) through the lens model.
  Vec3 PixelDirection(double px, double py) const;
  // The pixel position (pixel centres at +0.5) where camera-frame direction d (d.z < 0) lands.
  Point2 ProjectCameraDirection(Vec3 d) const;
};

// PixelDirection for many positions of one camera: the intrinsics resolved once, so a camera
// ray without distortion costs two multiply-adds and the rotation (a tan and two divisions per
// ray were 2% of a MIS frame at 640x360); with distortion, the lens model is inverted by fixed-
// point iteration (as OpenCV's undistortPoints), to 1e-12 in normalised coordinates.
class PixelDirections {
 public:
  explicit PixelDirections(const CameraCalibration& c);
  Vec3 operator()(double px, double py) const {
    double x = (px - 0.5 - cx_) * inv_fx_, y = (py - 0.5 - cy_) * inv_fy_;
    if (distorted_) Undistort(&x, &y);
    return Normalize(camera_to_world_ * Vec3{float(x), float(-y), -1.0f});
  }
  // Camera frame: the direction before camera_to_world.
  Vec3 CameraFrame(double px, double py) const {
    double x = (px - 0.5 - cx_) * inv_fx_, y = (py - 0.5 - cy_) * inv_fy_;
    if (distorted_) Undistort(&x, &y);
    return Normalize(Vec3{float(x), float(-y), -1.0f});
  }

 private:
  void Undistort(double* x, double* y) const;
  double inv_fx_, inv_fy_, cx_, cy_;
  double k_[5];
  bool distorted_;
  Mat3 camera_to_world_;
};

CameraCalibration LoadCameraCalibration(const std::string& path);
void SaveCameraCalibration(const std::string& path, const CameraCalibration& camera,
                           const nlohmann::json& report = {});

// calib/ground.json (vbl.ground/1): the shadow catcher's plane y = height_m (the ground chart's
// plane is 0) and its diffuse albedo, in the plate's colours.
struct GroundCalibration {
  double height_m = 0;
  double albedo[3] = {0, 0, 0};
};

GroundCalibration LoadGroundCalibration(const std::string& path);
void SaveGroundCalibration(const std::string& path, const GroundCalibration& ground, const nlohmann::json& report = {});

}  // namespace vbl
