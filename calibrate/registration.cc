#include "calibrate/registration.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "calibrate/chessboard.h"
#include "core/error.h"

namespace vbl::calibrate {

Corners FindCheckerboard(const ImageU32& raw, double black, int cols, int rows, const std::string& what) {
  // To 8 bits for the detector, stretched between black and the 99.5th percentile.
  std::vector<std::uint32_t> sorted(raw.pixels());
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 995 / 1000, sorted.end());
  const double top = std::max(black + 1.0, double(sorted[sorted.size() * 995 / 1000]));
  cv::Mat gray(raw.height(), raw.width(), CV_32F);
  for (int y = 0; y < raw.height(); ++y)
    for (int x = 0; x < raw.width(); ++x) gray.at<float>(y, x) = float((raw(x, y) - black) / (top - black));
  // A light blur evens the mosaic's fixed pattern (PRNU) before corner refinement.
  cv::GaussianBlur(gray, gray, cv::Size(3, 3), 0.7);
  const auto corners = DetectChessboard(gray, cols, rows);
  if (!corners) Fail("{}: checkerboard of {}x{} inner corners not found", what, cols, rows);
  std::vector<cv::Point2f> found = *corners;
  // OpenCV may start from either end of the board: order the corners like the reference
  // (first corner nearest the image's top-left).
  const float d_first = std::hypot(found.front().x, found.front().y);
  const float d_last = std::hypot(found.back().x, found.back().y);
  if (d_last < d_first) std::reverse(found.begin(), found.end());
  Corners c;
  for (const auto& p : found) c.points.push_back({p.x + 0.5, p.y + 0.5});  // OpenCV centres at 0
  return c;
}

namespace {

double ResidualSumOfSquares(const Mat3& h, const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b) {
  double ss = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Point2 p = ApplyHomography(h, a[i].x, a[i].y);
    ss += std::pow(p.x - b[i].x, 2) + std::pow(p.y - b[i].y, 2);
  }
  return ss;
}

// The affine map a -> b by least squares (both coordinates share the design), or the identity's
// shape with zeros when the points are degenerate.
bool FitAffine(const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b, Mat3* out) {
  cv::Mat design(int(a.size()), 3, CV_64F), rhs(int(a.size()), 2, CV_64F), x;
  for (std::size_t i = 0; i < a.size(); ++i) {
    design.at<double>(int(i), 0) = a[i].x;
    design.at<double>(int(i), 1) = a[i].y;
    design.at<double>(int(i), 2) = 1;
    rhs.at<double>(int(i), 0) = b[i].x;
    rhs.at<double>(int(i), 1) = b[i].y;
  }
  if (!cv::solve(design, rhs, x, cv::DECOMP_SVD | cv::DECOMP_NORMAL)) return false;
  *out = Mat3::Identity();
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) out->m[r][c] = x.at<double>(c, r);
  return true;
}

}  // namespace

Homography FitHomography(const Corners& sensor, const Corners& reference, const std::string& what) {
  if (sensor.points.size() != reference.points.size() || sensor.points.size() < 5) {
    Fail("{}: {} corners against {} on the reference; need the same number, at least 5", what,
         sensor.points.size(), reference.points.size());
  }
  std::vector<cv::Point2d> a, b;
  for (std::size_t i = 0; i < sensor.points.size(); ++i) {
    a.emplace_back(sensor.points[i].x, sensor.points[i].y);
    b.emplace_back(reference.points[i].x, reference.points[i].y);
  }
  const cv::Mat h = cv::findHomography(a, b, 0);
  if (h.empty()) Fail("{}: the homography fit failed (degenerate corners)", what);
  Mat3 full;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) full.m[i][j] = h.at<double>(i, j) / h.at<double>(2, 2);
  Homography out;
  out.sensor_to_reference = full;
  out.model = "homography";
  const double n = 2.0 * a.size();  // equations
  const double rss_full = ResidualSumOfSquares(full, a, b);
  Mat3 affine;
  if (a.size() > 4 && FitAffine(a, b, &affine)) {
    // Nested models: the homography's two perspective terms must explain significantly more
    // than noise (F test at 1%; for 2 numerator degrees of freedom the tail is closed-form,
    // P(F > f) = (1 + 2 f / nu)^(-nu / 2)). Otherwise they only fit the corners' noise, and
    // beyond the chart, which rarely fills the frame, that noise is extrapolated: on the demo
    // fixture (a 600 x 420 px chart in a 1024 px frame) the full homography was 0.02 px off on
    // the chart and 0.05-0.13 px RMS over the frame.
    const double rss_affine = ResidualSumOfSquares(affine, a, b);
    const double nu = n - 8;
    const double f_crit = 0.5 * nu * (std::pow(0.01, -2.0 / nu) - 1);
    const double f = rss_affine - rss_full > 1e-12 * n ? 0.5 * (rss_affine - rss_full) / (rss_full / nu) : 0.0;
    out.perspective_f = f;
    if (!(f > f_crit)) {
      out.sensor_to_reference = affine;
      out.model = "affine";
    }
  }
  out.rms_px = std::sqrt(ResidualSumOfSquares(out.sensor_to_reference, a, b) / a.size());
  return out;
}

}  // namespace vbl::calibrate
