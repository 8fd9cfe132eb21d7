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
