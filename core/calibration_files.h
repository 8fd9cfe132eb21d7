// The calibration files calibrate writes and the other stages read, one reader and writer each:
//   calib/probe.json  (vbl.probe/1)  the mirror ball in the probe image and the rig pose
//   calib/color.json  (vbl.color/1)  the probe -> plate colour transform
// The fixtures write the true ones to truth/calib/ so stages can run before calibrate does.
#pragma once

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

// calib/plate_camera.json (vbl.camera/1): a pinhole camera (the plate's), looking along its -Z.
struct CameraCalibration {
  int width = 0, height = 0;
  double fov_y_deg = 40;
  Mat3 camera_to_world;
  double position_m[3] = {0, 0, 0};

  // The world direction through pixel position (px, py) (pixel centres at +0.5).
  Vec3 PixelDirection(double px, double py) const;
};

// PixelDirection for many positions of one camera: what does not depend on the pixel (the
// field of view's tangent, the steps of a pixel in the image plane) computed once, so a camera
// ray costs two multiply-adds and the rotation (a tan and two divisions per ray were 2% of a
// MIS frame at 640x360). PixelDirection is this, made for one call.
class PixelDirections {
 public:
  explicit PixelDirections(const CameraCalibration& c);
  Vec3 operator()(double px, double py) const {
    const double x = px * step_x_ - half_x_, y = half_y_ - py * step_y_;
    return Normalize(camera_to_world_ * Vec3{float(x), float(y), -1.0f});
  }

 private:
  double step_x_, step_y_;  // the image plane (at distance 1) per pixel
  double half_x_, half_y_;  // its half width and half height
  Mat3 camera_to_world_;
};

CameraCalibration LoadCameraCalibration(const std::string& path);
void SaveCameraCalibration(const std::string& path, const CameraCalibration& camera);

}  // namespace vbl
