#include "calibrate/registration.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vbl::calibrate {

Corners FindCheckerboard(const ImageU32& raw, double black, int cols, int rows, const std::string& what) {
  // To 8 bits for the detector, stretched between black and the 99.5th percentile.
  std::vector<std::uint32_t> sorted(raw.pixels());
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 995 / 1000, sorted.end());
  const double top = std::max(black + 1.0, double(sorted[sorted.size() * 995 / 1000]));
  cv::Mat gray(raw.height(), raw.width(), CV_32F), gray8;
  for (int y = 0; y < raw.height(); ++y)
    for (int x = 0; x < raw.width(); ++x) gray.at<float>(y, x) = float((raw(x, y) - black) / (top - black));
  // A light blur evens the mosaic's fixed pattern (PRNU) before corner refinement.
  cv::GaussianBlur(gray, gray, cv::Size(3, 3), 0.7);
  gray.convertTo(gray8, CV_8U, 255.0);
  std::vector<cv::Point2f> found;
  const cv::Size size(cols, rows);
  bool ok = cv::findChessboardCornersSB(gray8, size, found, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY);
  if (!ok) {
    ok = cv::findChessboardCorners(gray8, size, found, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  }
  if (!ok || found.size() != std::size_t(cols * rows)) {
    Fail("{}: checkerboard of {}x{} inner corners not found", what, cols, rows);
  }
  cv::cornerSubPix(gray, found, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  // OpenCV may start from either end of the board: order the corners like the reference
  // (first corner nearest the image's top-left).
  const float d_first = std::hypot(found.front().x, found.front().y);
  const float d_last = std::hypot(found.back().x, found.back().y);
  if (d_last < d_first) std::reverse(found.begin(), found.end());
  Corners c;
  for (const auto& p : found) c.points.push_back({p.x + 0.5, p.y + 0.5});  // OpenCV centres at 0
  return c;
}

Homography FitHomography(const Corners& sensor, const Corners& reference, const std::string& what) {
  if (sensor.points.size() != reference.points.size() || sensor.points.size() < 4) {
    Fail("{}: {} corners against {} on the reference; need the same number, at least 4", what,
         sensor.points.size(), reference.points.size());
  }
  std::vector<cv::Point2d> a, b;
  for (std::size_t i = 0; i < sensor.points.size(); ++i) {
    a.emplace_back(sensor.points[i].x, sensor.points[i].y);
    b.emplace_back(reference.points[i].x, reference.points[i].y);
  }
  const cv::Mat h = cv::findHomography(a, b, 0);
  if (h.empty()) Fail("{}: the homography fit failed (degenerate corners)", what);
  Homography out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.sensor_to_reference.m[i][j] = h.at<double>(i, j) / h.at<double>(2, 2);
  double ss = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Point2 p = ApplyHomography(out.sensor_to_reference, a[i].x, a[i].y);
    ss += std::pow(p.x - b[i].x, 2) + std::pow(p.y - b[i].y, 2);
  }
  out.rms_px = std::sqrt(ss / a.size());
  return out;
}

}  // namespace vbl::calibrate
