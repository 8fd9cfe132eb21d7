#include "calibrate/exposure_ratio.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace vbl::calibrate {
namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

RatioEstimate EstimateExposureRatio(const ImageU32& ref, const SensorLevels& rl, const ImageU32& img,
                                    const SensorLevels& l, const Mat3& to_sensor) {
  if (ref.width() != img.width() || ref.height() != img.height()) {
    Fail("exposure ratio: the frames differ in size ({}x{} and {}x{})", ref.width(), ref.height(),
         img.width(), img.height());
  }
  // Pixels are chosen by the reference (brighter) sensor alone: choosing by the dimmer one's
  // own noisy values would bias its sum. The dimmer one need only be below saturation.
  auto ok_ref = [](double v, const SensorLevels& s) {
    return v > s.black + 20 * s.read_noise_e * s.gain && v < s.black + 0.8 * (s.saturation - s.black);
  };
  auto ok_dim = [](double v, const SensorLevels& s) { return v < s.black + 0.8 * (s.saturation - s.black); };
  // The mask: pixels the reference exposes well, eroded by 2 px away from clipped lights and the
  // noise floor. Selection uses the mean of the eight neighbours in the reference: selecting on
  // a pixel's own noisy value would bias its sum.
  const int w = ref.width(), h = ref.height();
  cv::Mat mask(h, w, CV_8U, cv::Scalar(0));
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      double around = 0;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i)
          if (i != 0 || j != 0) around += ref(x + i, y + j);
      if (ok_ref(around / 8, rl) && ok_dim(ref(x, y), rl)) mask.at<std::uint8_t>(y, x) = 1;
    }
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  // Summed-area tables of the sensor's electrons and of its clipped pixels.
  std::vector<double> sat_e(std::size_t(w + 1) * (h + 1), 0.0), sat_clip(sat_e.size(), 0.0);
  auto at = [&](std::vector<double>& t, int x, int y) -> double& { return t[std::size_t(y) * (w + 1) + x]; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      at(sat_e, x + 1, y + 1) = (img(x, y) - l.black) / l.gain + at(sat_e, x, y + 1) + at(sat_e, x + 1, y) - at(sat_e, x, y);
      at(sat_clip, x + 1, y + 1) = (ok_dim(img(x, y), l) ? 0.0 : 1.0) + at(sat_clip, x, y + 1) + at(sat_clip, x + 1, y) - at(sat_clip, x, y);
    }
  // The table at a fractional corner: bilinear between integer corners (exact for a box over
  // piecewise-constant pixels).
  auto corner = [&](std::vector<double>& t, double x, double y) {
    x = std::clamp(x, 0.0, double(w));
    y = std::clamp(y, 0.0, double(h));
    const int x0 = std::min(int(x), w - 1), y0 = std::min(int(y), h - 1);
    const double fx = x - x0, fy = y - y0;
    return (1 - fx) * (1 - fy) * at(t, x0, y0) + fx * (1 - fy) * at(t, x0 + 1, y0) +
           (1 - fx) * fy * at(t, x0, y0 + 1) + fx * fy * at(t, x0 + 1, y0 + 1);
  };
  auto box = [&](std::vector<double>& t, double x0, double y0, double s) {
    return corner(t, x0 + s, y0 + s) - corner(t, x0, y0 + s) - corner(t, x0 + s, y0) + corner(t, x0, y0);
  };
  const int b = 8;
  std::vector<double> ratios;
  for (int y0 = 0; y0 + b <= h; y0 += b) {
    for (int x0 = 0; x0 + b <= w; x0 += b) {
      double er = 0;
      bool good = true;
      for (int y = y0; y < y0 + b && good; ++y)
        for (int x = x0; x < x0 + b; ++x) {
          if (!mask.at<std::uint8_t>(y, x)) {
            good = false;
            break;
          }
          er += (ref(x, y) - rl.black) / rl.gain;
        }
      if (!good || !(er > 0)) continue;
      // The same scene patch in the sensor: the window moved by the block centre's offset.
      const Point2 c = ApplyHomography(to_sensor, x0 + 0.5 * b, y0 + 0.5 * b);
      const double sx = c.x - 0.5 * b, sy = c.y - 0.5 * b;
      if (sx < 1 || sy < 1 || sx + b > w - 1 || sy + b > h - 1) continue;
      if (box(sat_clip, std::floor(sx), std::floor(sy), b + 1) > 0) continue;
      ratios.push_back(box(sat_e, sx, sy, b) / er);
    }
  }
  if (ratios.size() < 3) {
    Fail("exposure ratio: only {} blocks are well exposed in both sensors (need 3)", ratios.size());
  }
  RatioEstimate r;
  r.ratio = Median(ratios);
  r.blocks = int(ratios.size());
  std::vector<double> dev;
  for (double x : ratios) dev.push_back(std::fabs(x / r.ratio - 1));
  r.spread = 1.4826 * Median(dev);
  return r;
}

}  // namespace vbl::calibrate
