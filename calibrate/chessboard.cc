#include "calibrate/chessboard.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace vbl::calibrate {

namespace {

bool Find(const cv::Mat& gray, const cv::Size& size, std::vector<cv::Point2f>* found) {
  cv::Mat gray8;
  gray.convertTo(gray8, CV_8U, 255.0);
  bool ok = cv::findChessboardCornersSB(gray8, size, *found, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY);
  if (!ok) ok = cv::findChessboardCorners(gray8, size, *found, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  return ok && found->size() == std::size_t(size.area());
}

}  // namespace

namespace {

// cornerSubPix with a window of a third of the squares' shorter side either way (each corner's
// four edges, no neighbouring corner). Every edge pixel adds to the precision: on 60 px squares
// a 5 px half-window left 0.1 px of noise per corner, 20 px 0.03. A chart seen at a grazing
// angle has short steps down its columns: the shorter direction decides.
void Refine(const cv::Mat& gray, int cols, int rows, std::vector<cv::Point2f>* found) {
  auto median_step = [&](int dr, int dc) {
    std::vector<double> steps;
    for (int r = 0; r + dr < rows; ++r)
      for (int c = 0; c + dc < cols; ++c) {
        const cv::Point2f d = (*found)[std::size_t((r + dr) * cols + c + dc)] - (*found)[std::size_t(r * cols + c)];
        steps.push_back(std::hypot(d.x, d.y));
      }
    std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
    return steps[steps.size() / 2];
  };
  const double step = std::min(median_step(0, 1), median_step(1, 0));
  const int half = std::clamp(int(step / 3), 2, 30);
  cv::cornerSubPix(gray, *found, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
}

}  // namespace

std::optional<std::vector<cv::Point2f>> DetectChessboard(const cv::Mat& gray, int cols, int rows) {
  std::vector<cv::Point2f> found;
  const cv::Size size(cols, rows);
  if (Find(gray, size, &found)) {
    Refine(gray, cols, rows, &found);
    return found;
  }
  // A chart seen at a grazing angle has squares a few pixels tall, below what the detectors'
  // quad search resolves: found on the image enlarged (bicubic), and refined there too (on the
  // original, a window that keeps out the neighbours is 2 px: 1 px of error). Enlarged up to
  // about 2600 px across: beyond, the squares were not too small, and the detector's time grows
  // with the area (a frame without a board tries every scale).
  for (int scale = 2; scale <= 4 && gray.cols * scale <= 2600; scale *= 2) {
    cv::Mat big;
    cv::resize(gray, big, cv::Size(), scale, scale, cv::INTER_CUBIC);
    if (!Find(big, size, &found)) continue;
    Refine(big, cols, rows, &found);
    for (cv::Point2f& p : found) p = (p + cv::Point2f(0.5f, 0.5f)) / float(scale) - cv::Point2f(0.5f, 0.5f);
    return found;
  }
  return std::nullopt;
}

cv::Mat GreyForDetection(const float* rgb, int width, int height, int channels) {
  cv::Mat gray(height, width, CV_32F);
  std::vector<float> values(std::size_t(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float* p = rgb + (std::size_t(y) * width + x) * channels;
      float v = 0;
      for (int c = 0; c < std::min(channels, 3); ++c) v += p[c];
      v /= float(std::min(channels, 3));
      gray.at<float>(y, x) = v;
      values[std::size_t(y) * width + x] = v;
    }
  std::nth_element(values.begin(), values.begin() + values.size() * 995 / 1000, values.end());
  const float top = values[values.size() * 995 / 1000];
  if (top > 0) gray *= 1.0f / top;
  cv::min(gray, 1.0f, gray);
  cv::max(gray, 0.0f, gray);
  return gray;
}

}  // namespace vbl::calibrate
