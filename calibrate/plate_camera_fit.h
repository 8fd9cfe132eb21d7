// vbl-calibrate plate: the plate camera's lens and its pose on set (OpenCV).
//   intrinsics  checkerboard views (calib/plate/view.####.exr): cv::calibrateCamera fits fx, fy,
//               cx, cy and the distortion k1 k2 p1 p2 k3; the views' RMS reprojection error and
//               the parameters' standard deviations are reported. A view whose board is not
//               found is named and left out; fewer than `min_views` is an error.
//   pose        the ground chart (calib/plate/ground.exr), lying on the ground: cv::solvePnP
//               with the intrinsics. The chart defines the world as a matchmove's ground plane:
//               its first inner corner is the origin, +X along its rows (the first row's
//               corners), +Z down its columns, +Y up (the side the camera sees); the square
//               diagonal to the first corner, outside the chart, is black (so a chart with an
//               odd and an even corner count has one orientation).
// Written as calib/plate_camera.json (vbl.camera/1 with intrinsics and distortion).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "core/calibration_files.h"

namespace vbl::calibrate {

struct PlateOptions {
  std::string views = "calib/plate/view.####.exr";
  std::string ground = "calib/plate/ground.exr";
  int view_cols = 9, view_rows = 6;   // the hand-held board's inner corners
  int chart_cols = 9, chart_rows = 6; // the ground chart's inner corners
  double chart_square_m = 0;          // the ground chart's square (required: the world's scale)
  int min_views = 5;
  bool fit_k3 = true;                 // false: k3 held at 0 (few views, a long lens)
  // A chart seen more edge-on than this (the angle between its normal and the line of sight to
  // its centre) pins the pose poorly: refused.
  double max_viewing_angle_deg = 84;
};

nlohmann::json RunPlate(const PlateOptions& options, const std::string& camera_out);

// The pose of a camera with known lens from an image of the ground chart: camera_to_world and
// position_m filled in on `camera`; the report's fields (rms, viewing angle) returned. Throws
// vbl::Error naming `what` when the chart is not found, is seen edge-on, or fits badly.
nlohmann::json FitGroundPose(const float* rgb, int channels, const PlateOptions& options, const std::string& what,
                             CameraCalibration* camera);

}  // namespace vbl::calibrate
