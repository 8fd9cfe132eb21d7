// vbl-calibrate rig: the rotation from the probe camera's frame to the plate camera's, from a
// calibration capture of small bright lights (a torch, a bulb) in a dark stage, each seen by the
// plate camera (calib/lights/plate.####.exr) and in the ball by the probe sensors
// (calib/lights/sensor<k>.####.exr). Each light's direction is the radiance-weighted mean of
// its pixels' directions, in each camera (the plate's through its lens model, the ball's through
// the mirror-ball model: an orthographic ball gives every pixel the same solid angle, so the
// mean is the light's centre); the probe side uses the longest-exposed sensor that does not
// clip, through its registration. The rotation is the least-squares fit (Kabsch, SVD), lights
// whose residual stands out (over 5x the median and 0.3 deg) are named and dropped, at least 3
// are needed and they must not all lie in one direction. Lights far from the rig: the baseline
// between the plate camera and the ball is neglected (1 cm at 10 m is 0.06 deg).
// The probe's pose follows: probe_to_world = plate camera_to_world x probe_to_plate.
#pragma once

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

#include "core/mat3.h"

namespace vbl::calibrate {

struct RigRotationOptions {
  std::string lights;       // folder with plate.####.exr and sensor<k>.####.exr
  std::string rig;          // calib/rig.json (the sensors' black, saturation, registration)
  std::string probe;        // calib/probe.json: the ball; its probe_to_world is rewritten
  std::string camera;       // calib/plate_camera.json
  // Known mechanically (the rig's drawing): used instead of the lights.
  std::optional<Mat3> probe_to_plate;
};

nlohmann::json RunRigRotation(const RigRotationOptions& options);

// The rotation R minimising sum w_i |R a_i - b_i|^2 (unit vectors); throws when the pairs do
// not determine it (fewer than 2, or all parallel).
Mat3 FitRotation(const std::vector<Vec3>& a, const std::vector<Vec3>& b, const std::vector<double>& w);

}  // namespace vbl::calibrate
