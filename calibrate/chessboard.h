// Checkerboard inner corners in a grey image (OpenCV): found, then refined sub-pixel with a
// window sized from the squares. Shared by sensor registration (raw mosaics) and the plate
// camera's calibration (plate frames).
#pragma once

#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <vector>

namespace vbl::calibrate {

// `gray`: CV_32F, the chart's white near 1. The corners row by row (cols per row) in OpenCV's
// pixel convention (the first pixel's centre at 0), in the order OpenCV found them (it may start
// at either end); nullopt when the board is not found.
std::optional<std::vector<cv::Point2f>> DetectChessboard(const cv::Mat& gray, int cols, int rows);

// A float grey image from RGB (their mean), stretched so the 99.5th percentile is 1.
cv::Mat GreyForDetection(const float* rgb, int width, int height, int channels);

}  // namespace vbl::calibrate
