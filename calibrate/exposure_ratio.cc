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

// The levels of a sum of `frames` frames, as one frame's: read noise adds in quadrature.
SensorLevels OfTheSum(const SensorLevels& s) {
  const double n = std::max(1, s.frames);
  return {s.black * n, s.gain, s.read_noise_e * std::sqrt(n), s.saturation * n, 1};
}

}  // namespace

RatioEstimate EstimateExposureRatio(const ImageU32& ref, const SensorLevels& ref_frame_levels, const ImageU32& img,
                                    const SensorLevels& frame_levels, const Mat3& to_sensor) {
  const SensorLevels rl = OfTheSum(ref_frame_levels), l = OfTheSum(frame_levels);
  if (ref.width() != img.width() || ref.height() != img.height()) {
    Fail("exposure ratio: the frames differ in size ({}x{} and {}x{})", ref.width(), ref.height(),
         img.width(), img.height());
  }
  // Pixels are chosen by the reference (brighter) sensor alone: choosing by the dimmer one's
  // own noisy values would bias its sum. The dimmer one need only be below saturation.
  auto ok_ref = [](double v, const SensorLevels& s) {
    return v > s.black + 10 * s.read_noise_e * s.gain && v < s.black + 0.8 * (s.saturation - s.black);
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
  struct Block {
    double sensor_e, ref_e;  // sums
    double read_variance;    // the sensor's read noise and quantisation over the block
    double ref_variance;     // the reference's noise
  };
  std::vector<Block> blocks;
  const double quant_ref = std::max(1, ref_frame_levels.frames) / (12 * rl.gain * rl.gain),
               quant = std::max(1, frame_levels.frames) / (12 * l.gain * l.gain);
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
      const double es = box(sat_e, sx, sy, b);
      // Shot and read noise (and quantisation) of each sum, in electrons.
      const double n = b * b;
      blocks.push_back({es, er, n * (l.read_noise_e * l.read_noise_e + quant),
                        er + n * (rl.read_noise_e * rl.read_noise_e + quant_ref)});
    }
  }
  if (blocks.size() < 3) {
    Fail("exposure ratio: only {} blocks are well exposed in both sensors (need 3)", blocks.size());
  }
  // The fit: sensor = ratio * reference + offset over the blocks, weighted by the noise model.
  // The offset (per pixel, in electrons) absorbs both sensors' black-level errors: a few
  // thousandths of a DN of error are 0.2% of a dim sensor's signal in the sky, where most of
  // the blocks lie (measured on the demo fixture); the brightness range of the blocks, 10 read
  // noise sigmas to 80% of saturation in the reference, fixes the slope. Blocks beyond 5 sigmas
  // of the noise model (plus 1% of the block: misregistration across an edge, fixed-pattern
  // gain) are left out. Started from the median of the block ratios, refitted until the blocks
  // kept stop changing.
  std::vector<double> ratios;
  for (const Block& k : blocks) ratios.push_back(k.sensor_e / k.ref_e);
  double ratio = Median(ratios), offset = 0;
  const double n = b * b;
  RatioEstimate r;
  std::vector<char> keep(blocks.size(), 1);
  // The variance of a block's residual, from the model's prediction of the sensor's sum (its
  // shot noise), never from the observed sum: weights that follow the observation favour the
  // blocks whose noise came out low and bias the ratio low (0.2% on the dimmest sensor).
  // `relative`: a floor proportional to the block.
  const auto variance = [&](const Block& k, double relative) {
    const double predicted = std::max(0.0, ratio * k.ref_e + offset * n);
    return predicted + k.read_variance + ratio * ratio * k.ref_variance + std::pow(relative * predicted, 2);
  };
  for (int pass = 0; pass < 8; ++pass) {
    bool changed = false;
    int used = 0;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      const Block& k = blocks[i];
      const double d = k.sensor_e - ratio * k.ref_e - offset * n;
      const double tol = variance(k, 0.01);
      const char now = d * d <= 25 * tol;
      changed |= now != keep[i];
      keep[i] = now;
      used += now;
    }
    if (used < 3) Fail("exposure ratio: only {} of {} blocks agree on a ratio (need 3)", used, blocks.size());
    if (pass > 0 && !changed) break;
    // Weighted least squares for (ratio, offset): the noise model's variance, with the
    // fixed-pattern gain (~0.5% a pixel, 0.06% a block) as a floor.
    double sww = 0, swx = 0, swy = 0, swxx = 0, swxy = 0;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      if (!keep[i]) continue;
      const Block& k = blocks[i];
      const double var = variance(k, 1e-3);
      const double wt = 1 / var, x = k.ref_e, y = k.sensor_e;
      sww += wt * n * n;
      swx += wt * x * n;
      swy += wt * y * n;
      swxx += wt * x * x;
      swxy += wt * x * y;
    }
    const double det = swxx * sww - swx * swx;
    if (!(det > 1e-12 * swxx * sww)) {
      Fail("exposure ratio: the {} blocks span too narrow a range of brightness to separate the "
           "ratio from the black levels", used);
    }
    ratio = (swxy * sww - swx * swy) / det;
    offset = (swxx * swy - swx * swxy) / det;
    // The slope's variance, scaled by the fit's own chi-square when the noise model
    // underestimates the scatter.
    double chi2 = 0;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      if (!keep[i]) continue;
      const Block& k = blocks[i];
      const double var = variance(k, 1e-3);
      chi2 += std::pow(k.sensor_e - ratio * k.ref_e - offset * n, 2) / var;
    }
    const double scale = used > 2 ? std::max(1.0, chi2 / (used - 2)) : 1.0;
    r.std_error = std::sqrt(scale * sww / det);
    r.blocks = used;
    r.rejected = int(blocks.size()) - used;
  }
  if (!(ratio > 0)) Fail("exposure ratio: the fit gave a ratio of {} from {} blocks", ratio, r.blocks);
  r.ratio = ratio;
  r.offset_e = offset;
  return r;
}

CombinedRatio CombineRatioLinks(const std::vector<RatioLink>& links) {
  double sw = 0, swr = 0;
  for (const RatioLink& l : links) {
    const double est = l.base_ratio * l.estimate.ratio;
    const double var = std::pow(l.base_ratio * l.estimate.std_error, 2) +
                       std::pow(l.estimate.ratio, 2) * l.base_variance;
    // A perfect link (no scatter at all) would take every weight: floor it at 1e-8 relative.
    const double w = 1.0 / std::max(var, 1e-16 * est * est);
    sw += w;
    swr += w * est;
  }
  if (!(sw > 0)) Fail("exposure ratio: no sensor to compare with");
  return {swr / sw, 1.0 / sw};
}

}  // namespace vbl::calibrate
