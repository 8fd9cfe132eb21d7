// vbl-calibrate ground: the shadow catcher's albedo from the plate's own ground pixels. A ground
// pixel (its ray through the lens meets the plane y = height below the camera) of an unoccluded
// diffuse ground shows L_c = albedo_c E_c / pi, with E the irradiance from the upper hemisphere of
// the frame's lat-long map in plate colours (preprocess with the colour transform). Per frame,
// the median over ground pixels of pi L_c / E_c; the result is the median over frames, with the
// frames' spread (median absolute deviation) reported. Pixels within `horizon_deg` of the horizon
// are left out (their ground is far and the plate's lines there are thin).
// That estimate carries the maps' own error (a sun that clipped every sensor leaves the maps'
// irradiance low, and the albedo high by as much). Where the shot has the ground chart's image
// (calib/plate/ground.exr), the albedo is measured against the chart instead: its white squares
// (of known reflectance, the chart's spec) lie on the same ground under the same sky, so
// albedo_c = white x median(ground pixels)_c / median(white-square pixels)_c, independent of
// the maps; the pixels are placed through the calibrated camera (squares' insides, 20% in from
// their edges; ground from one square beyond the chart's margin out to 3 m).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "core/cli.h"

namespace vbl::calibrate {

struct GroundOptions {
  std::string env;     // lat-long maps in plate colours
  std::string plate;   // the plate (EXR, .hdr, PNG, JPEG, TIFF: core/rgb_frame.h)
  std::string plate_space;  // its OCIO colour space (empty: its own, else the working space)
  std::string camera;  // calib/plate_camera.json
  double height_m = 0; // the ground plane (the chart's is 0)
  double horizon_deg = 2;
  int max_frames = 12; // spread evenly over the take
  FrameOptions frames;
  // The ground chart (plate_camera_fit.h's world): its image, corners, square, white's
  // reflectance. Empty chart: the maps' estimate.
  std::string chart;
  int chart_cols = 9, chart_rows = 6;
  double chart_square_m = 0;
  double chart_white = 0;  // required with `chart`: the spec sheet's
};

nlohmann::json RunGround(const GroundOptions& options, const std::string& ground_out);

}  // namespace vbl::calibrate
