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
                                    const SensorLevels& l) {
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
  // The mask: pixels the reference exposes well and the sensor does not clip, eroded by 4 px so
  // the sensors' few pixels of misregistration never carry a clipped light or a dark edge into a
  // selected pixel. Selection uses the mean of the eight neighbours in the reference: selecting on
  // a pixel's own noisy value would bias its sum.
  const int w = ref.width(), h = ref.height();
  cv::Mat mask(h, w, CV_8U, cv::Scalar(0));
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      double around = 0;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i)
          if (i != 0 || j != 0) around += ref(x + i, y + j);
      if (ok_ref(around / 8, rl) && ok_dim(img(x, y), l) && ok_dim(ref(x, y), rl)) mask.at<std::uint8_t>(y, x) = 1;
    }
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(9, 9)));
  const int b = 16;
  std::vector<double> ratios;
  for (int y0 = 0; y0 + b <= h; y0 += b) {
    for (int x0 = 0; x0 + b <= w; x0 += b) {
      double er = 0, es = 0;
      int valid = 0;
      for (int y = y0; y < y0 + b; ++y) {
        for (int x = x0; x < x0 + b; ++x) {
          if (!mask.at<std::uint8_t>(y, x)) continue;
          er += (ref(x, y) - rl.black) / rl.gain;
          es += (img(x, y) - l.black) / l.gain;
          ++valid;
        }
      }
      if (valid >= b * b / 4 && er > 0) ratios.push_back(es / er);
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
