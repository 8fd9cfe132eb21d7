#include "capture/hdr_merge.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vbl::capture {
namespace {

int CfaIndex(const std::string& cfa, int x, int y) {
  const char c = cfa[std::size_t((y & 1) * 2 + (x & 1))];
  return c == 'R' ? 0 : (c == 'G' ? 1 : 2);
}

// One sensor demosaiced: per pixel and channel, an estimate and its inverse variance (0: none).
struct Demosaiced {
  ImageF value, weight;  // 3 channels each
};

Demosaiced Demosaic(const SensorCalibration& s, const std::string& cfa, const ImageU32& raw) {
  const int w = raw.width(), h = raw.height();
  // Per raw pixel: estimate and inverse variance.
  std::vector<float> f(std::size_t(w) * h), iv(std::size_t(w) * h);
  const double clip = s.saturation_dn - 0.5;
  // The channel of each of the 2x2 CFA sites, looked up once.
  int site[4];
  for (int i = 0; i < 4; ++i) site[i] = CfaIndex(cfa, i & 1, i >> 1);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const double v = raw(x, y);
      const std::size_t i = std::size_t(y) * w + x;
      if (v >= clip) {
        f[i] = 0;
        iv[i] = 0;
        continue;
      }
      const double e = (v - s.black_level_dn) / s.gain_dn_per_e;
      f[i] = float(e / s.exposure_ratio);
      const double var = (std::max(e, 0.0) + s.read_noise_e * s.read_noise_e) / (s.exposure_ratio * s.exposure_ratio);
      iv[i] = float(1.0 / std::max(var, 1e-12));
    }
  });
  Demosaiced d{ImageF(w, h, 3, 0.0f), ImageF(w, h, 3, 0.0f)};
  static const float kernel[3] = {0.5f, 1.0f, 0.5f};
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      float sum[3] = {0, 0, 0}, wsum[3] = {0, 0, 0}, ivsum[3] = {0, 0, 0};
      bool clipped[3] = {false, false, false};
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) {
          const int xx = x + i, yy = y + j;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          const int c = site[(yy & 1) * 2 + (xx & 1)];
          const std::size_t k = std::size_t(yy) * w + xx;
          const float kw = kernel[i + 1] * kernel[j + 1];
          if (iv[k] <= 0) {
            clipped[c] = true;
            continue;
          }
          sum[c] += kw * f[k];
          wsum[c] += kw;
          ivsum[c] += kw * kw / iv[k];  // variance of the weighted mean, numerator
        }
      float* pv = d.value.view().Pixel(x, y);
      float* pw = d.weight.view().Pixel(x, y);
      for (int c = 0; c < 3; ++c) {
        if (wsum[c] <= 0 || clipped[c]) continue;  // a clipped neighbour would bias it low
        pv[c] = sum[c] / wsum[c];
        const float var = ivsum[c] / (wsum[c] * wsum[c]);
        pw[c] = var > 0 ? 1.0f / var : 0.0f;
      }
    }
  });
  return d;
}

}  // namespace

ImageF MergeHdr(const RigCalibration& rig, const std::vector<const ImageU32*>& raws, MergeStats* stats) {
  if (raws.size() != rig.sensors.size()) {
    Fail("merge: {} raw frames for a rig of {} sensors", raws.size(), rig.sensors.size());
  }
  const int w = raws[0]->width(), h = raws[0]->height();
  for (std::size_t k = 1; k < raws.size(); ++k) {
    if (raws[k]->width() != w || raws[k]->height() != h) {
      Fail("merge: {} is {}x{} but {} is {}x{}", rig.sensors[k].id, raws[k]->width(), raws[k]->height(),
           rig.sensors[0].id, w, h);
    }
  }
  std::vector<Demosaiced> d;
  std::vector<Mat3> to_sensor;
  double max_estimate = 0;
  for (std::size_t k = 0; k < raws.size(); ++k) {
    d.push_back(Demosaic(rig.sensors[k], rig.cfa, *raws[k]));
    to_sensor.push_back(Inverse(rig.sensors[k].homography_to_reference));
    const auto& s = rig.sensors[k];
    max_estimate = std::max(max_estimate, (s.saturation_dn - s.black_level_dn) / s.gain_dn_per_e / s.exposure_ratio);
  }
  ImageF out(w, h, 3, 0.0f);
  std::vector<std::int64_t> clipped(std::size_t(h), 0);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      double num[3] = {0, 0, 0}, den[3] = {0, 0, 0};
      for (std::size_t k = 0; k < d.size(); ++k) {
        // Reference pixel centre -> this sensor, bilinear over its demosaiced grid; a sample
        // with any weightless corner is left out (it would mix a clipped value in).
        const Point2 p = ApplyHomography(to_sensor[k], x + 0.5, y + 0.5);
        const double fx = p.x - 0.5, fy = p.y - 0.5;
        // Outside the sensor's frame by more than a pixel: no sample; at the border: clamped.
        if (fx < -1 || fy < -1 || fx > w || fy > h) continue;
        const int x0 = std::clamp(int(std::floor(fx)), 0, w - 2), y0 = std::clamp(int(std::floor(fy)), 0, h - 2);
        const double tx = std::clamp(fx - x0, 0.0, 1.0), ty = std::clamp(fy - y0, 0.0, 1.0);
        const double cw[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
        const int cx[4] = {x0, x0 + 1, x0, x0 + 1}, cy[4] = {y0, y0, y0 + 1, y0 + 1};
        for (int c = 0; c < 3; ++c) {
          double v = 0, var = 0;
          bool ok = true;
          for (int q = 0; q < 4; ++q) {
            const float wq = d[k].weight(cx[q], cy[q], c);
            if (wq <= 0) {
              ok = false;
              break;
            }
            v += cw[q] * d[k].value(cx[q], cy[q], c);
            var += cw[q] * cw[q] / wq;
          }
          if (!ok || !(var > 0)) continue;
          num[c] += v / var;
          den[c] += 1 / var;
        }
      }
      float* o = out.view().Pixel(x, y);
      for (int c = 0; c < 3; ++c) {
        if (den[c] > 0) {
          o[c] = float(num[c] / den[c]);
        } else {
          o[c] = float(max_estimate);  // clipped in every sensor: the largest representable
          ++clipped[std::size_t(y)];
        }
      }
    }
  });
  if (stats) {
    for (auto c : clipped) stats->clipped_everywhere += c;
  }
  return out;
}

}  // namespace vbl::capture
