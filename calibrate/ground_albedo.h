// vbl-calibrate ground: the shadow catcher's albedo from the plate's own ground pixels. A ground
// pixel (its ray through the lens meets the plane y = height below the camera) of an unoccluded
// diffuse ground shows L_c = albedo_c E_c / pi, with E the irradiance from the upper hemisphere of
// the frame's lat-long map in plate colours (preprocess with the colour transform). Per frame,
// the median over ground pixels of pi L_c / E_c; the result is the median over frames, with the
// frames' spread (median absolute deviation) reported. Pixels within `horizon_deg` of the horizon
// are left out (their ground is far and the plate's lines there are thin).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "core/cli.h"

namespace vbl::calibrate {

struct GroundOptions {
  std::string env;     // lat-long maps in plate colours
  std::string plate;   // the plate
  std::string camera;  // calib/plate_camera.json
  double height_m = 0; // the ground plane (the chart's is 0)
  double horizon_deg = 2;
  int max_frames = 12; // spread evenly over the take
  FrameOptions frames;
};

nlohmann::json RunGround(const GroundOptions& options, const std::string& ground_out);

}  // namespace vbl::calibrate
