// Sensor registration from a checkerboard seen by every sensor (OpenCV): the chart's inner
// corners, found and refined sub-pixel in each sensor's raw frame, give each sensor's homography
// to the reference sensor by least squares (cv::findHomography, all points) — or the affine map,
// when the homography's perspective terms do not fit the corners significantly better (an F
// test at 1%): sensors behind one lens and a beam splitter rarely differ by keystone, and the
// terms would extrapolate the corners' noise beyond the chart.
// The raw frames are Bayer mosaics; a grey chart under grey light gives every colour filter the
// same signal, so the mosaic is read as a grey image after subtracting black.
#pragma once

#include <string>
#include <vector>

#include "core/image.h"
#include "core/mat3.h"

namespace vbl::calibrate {

struct Corners {
  std::vector<Point2> points;  // row by row, in vbl pixel coordinates (centres at +0.5)
};

// Throws vbl::Error naming `what` when the board (cols x rows inner corners) is not found.
Corners FindCheckerboard(const ImageU32& raw, double black, int cols, int rows, const std::string& what);

struct Homography {
  Mat3 sensor_to_reference;
  double rms_px = 0;        // reprojection residual of the corners
  std::string model;        // "affine" or "homography" (the perspective terms were significant)
  double perspective_f = 0; // the F statistic of the perspective terms against the affine fit
};

Homography FitHomography(const Corners& sensor, const Corners& reference, const std::string& what);

}  // namespace vbl::calibrate
