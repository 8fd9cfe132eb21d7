// The homography fit's model choice (calibrate/registration.h) on synthetic corners: a chart
// covering the middle of a 1024 px frame, corners with 0.05 px of noise.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <opencv2/calib3d.hpp>

#include "calibrate/registration.h"

namespace vbl::calibrate {
namespace {

// The chart's corners in the reference, and the same corners seen through `to_sensor`
// (reference -> sensor), each with independent noise.
void Corners(const Mat3& to_sensor, std::uint32_t seed, Corners* sensor, Corners* reference) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 0.05);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 9; ++c) {
      const double x = 272 + 60 * c, y = 362 + 60 * r;
      const Point2 s = ApplyHomography(to_sensor, x, y);
      reference->points.push_back({x + noise(rng), y + noise(rng)});
      sensor->points.push_back({s.x + noise(rng), s.y + noise(rng)});
    }
}

// RMS over the whole frame of the fitted sensor -> reference map against the truth.
double FrameError(const Mat3& fitted, const Mat3& truth_sensor_to_reference) {
  double ss = 0;
  int n = 0;
  for (int y = 0; y <= 1024; y += 64)
    for (int x = 0; x <= 1024; x += 64) {
      const Point2 a = ApplyHomography(fitted, x, y), b = ApplyHomography(truth_sensor_to_reference, x, y);
      ss += std::pow(a.x - b.x, 2) + std::pow(a.y - b.y, 2);
      ++n;
    }
  return std::sqrt(ss / n);
}

TEST(Registration, KeepsTheAffineMapWhenKeystoneIsNoise) {
  // A rotation, scale and shift (what a beam splitter gives): the perspective terms only fit
  // noise, and the affine map extrapolates it less over the frame.
  Mat3 m = Mat3::Identity();
  const double a = 0.1 * 3.14159265 / 180, s = 0.9995;
  m.m[0][0] = s * std::cos(a), m.m[0][1] = -s * std::sin(a), m.m[0][2] = 0.45;
  m.m[1][0] = s * std::sin(a), m.m[1][1] = s * std::cos(a), m.m[1][2] = -0.65;
  int affine = 0;
  double err = 0, err_full = 0;
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    ::vbl::calibrate::Corners sensor, reference;
    Corners(m, seed, &sensor, &reference);
    const Homography h = FitHomography(sensor, reference, "sensor1");
    affine += h.model == "affine";
    err += std::pow(FrameError(h.sensor_to_reference, Inverse(m)), 2);
    // The full homography on the same corners.
    std::vector<cv::Point2d> a, b;
    for (std::size_t i = 0; i < sensor.points.size(); ++i) {
      a.emplace_back(sensor.points[i].x, sensor.points[i].y);
      b.emplace_back(reference.points[i].x, reference.points[i].y);
    }
    const cv::Mat hf = cv::findHomography(a, b, 0);
    Mat3 full;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) full.m[i][j] = hf.at<double>(i, j) / hf.at<double>(2, 2);
    err_full += std::pow(FrameError(full, Inverse(m)), 2);
  }
  std::printf("over the frame: chosen %.4f px, full homography %.4f px; affine %d of 20\n",
              std::sqrt(err / 20), std::sqrt(err_full / 20), affine);
  // The F test at 1% keeps the homography by chance about once in 100 fits.
  EXPECT_GE(affine, 18);
  EXPECT_LT(std::sqrt(err / 20), 0.7 * std::sqrt(err_full / 20));
}

TEST(Registration, KeepsTheHomographyWhenKeystoneIsReal) {
  // 1e-5 / px of perspective: 0.5% scale change across the chart, far above the noise.
  Mat3 m = Mat3::Identity();
  m.m[2][0] = 1e-5;
  m.m[2][1] = -0.5e-5;
  m.m[0][2] = 0.3;
  ::vbl::calibrate::Corners sensor, reference;
  Corners(m, 7, &sensor, &reference);
  const Homography h = FitHomography(sensor, reference, "sensor1");
  EXPECT_EQ(h.model, "homography");
  EXPECT_GT(h.perspective_f, 100);
  const double frame = FrameError(h.sensor_to_reference, Inverse(m));
  std::printf("keystone: over the frame %.4f px, corners %.4f px RMS\n", frame, h.rms_px);
  EXPECT_LT(frame, 0.2);
  EXPECT_LT(h.rms_px, 0.1);
}

}  // namespace
}  // namespace vbl::calibrate
