// Importance sampling of a lat-long environment map (ALGORITHMS.md §2), two ways:
//  - EnvCdfSampler: tabulated marginal (rows) and conditional (columns) CDFs, inverted by binary
//    search, then a uniform point inside the texel — the paper's method; keeps stratification.
//  - EnvAliasSampler: a Walker/Vose alias table over all texels — O(1) per sample.
// Both draw texel (x, y) with probability w_xy / sum w, w = luminance x sin(theta) (the texel's
// share of the sphere), then (u, v) uniformly inside it, so p(u, v) = W H w_xy / sum w and
// p(omega) = p(u, v) / (2 pi^2 sin theta); sin theta = 0 gives pdf 0.
// Tables are prefix sums in double, normalised, the last entry forced to 1; a zero row gets a
// uniform conditional (it is never drawn); an all-zero map falls back to uniform. Header-only,
// no exceptions in the sampling path, so a CUDA build can share it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/envmap.h"
#include "core/image.h"
#include "core/math.h"

namespace vbl::render {

struct EnvSample {
  Vec3 direction;
  float pdf = 0;  // solid angle
  int x = 0, y = 0;
};

// Texel weights of a map: luminance x sin(theta) at the row centre, non-negative, finite.
inline std::vector<double> EnvTexelWeights(ImageView<const float> map) {
  const int w = map.width(), h = map.height();
  std::vector<double> weights(std::size_t(w) * h);
  for (int y = 0; y < h; ++y) {
    const double s = std::sin(kPi * (y + 0.5) / h);
    for (int x = 0; x < w; ++x) {
      const float* p = map.Pixel(x, y);
      const double l = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
      weights[std::size_t(y) * w + x] = std::isfinite(l) && l > 0 ? l * s : 0.0;
    }
  }
  return weights;
}

// Solid-angle density of drawing direction d, given the probability of its texel.
inline float EnvDirectionPdf(double texel_probability, int w, int h, Vec3 d) {
  const float sin_theta = std::sqrt(std::max(0.0f, 1.0f - d.y * d.y));
  if (sin_theta <= 0 || texel_probability <= 0) return 0.0f;
  return float(texel_probability * double(w) * h / (2.0 * kPi * kPi * sin_theta));
}

// The texel of a w x h map holding direction d.
inline std::size_t EnvTexelIndex(Vec3 d, int w, int h) {
  const LatLongUV uv = DirectionToLatLong(d);
  const int x = std::min(int(uv.u * w), w - 1), y = std::min(int(uv.v * h), h - 1);
  return std::size_t(y) * std::size_t(w) + std::size_t(x);
}

class EnvCdfSampler {
 public:
  EnvCdfSampler() = default;
  explicit EnvCdfSampler(ImageView<const float> map) { Build(map); }

  void Build(ImageView<const float> map) {
    w_ = map.width();
    h_ = map.height();
    const std::vector<double> weights = EnvTexelWeights(map);
    conditional_.assign(std::size_t(w_ + 1) * h_, 0.0f);
    marginal_.assign(std::size_t(h_) + 1, 0.0f);
    row_probability_.assign(std::size_t(h_), 0.0);
    texel_probability_.assign(std::size_t(w_) * h_, 0.0);
    std::vector<double> row_sum(std::size_t(h_), 0.0);
    double total = 0;
    for (int y = 0; y < h_; ++y) {
      double s = 0;
      for (int x = 0; x < w_; ++x) s += weights[std::size_t(y) * w_ + x];
      row_sum[std::size_t(y)] = s;
      total += s;
    }
    uniform_ = !(total > 0);
    for (int y = 0; y < h_; ++y) {
      float* cdf = &conditional_[std::size_t(y) * (w_ + 1)];
      double acc = 0;
      const double rs = row_sum[std::size_t(y)];
      for (int x = 0; x < w_; ++x) {
        acc += rs > 0 ? weights[std::size_t(y) * w_ + x] / rs : 1.0 / w_;
        cdf[x + 1] = float(acc);
      }
      cdf[w_] = 1.0f;
    }
    double acc = 0;
    for (int y = 0; y < h_; ++y) {
      // Uniform fallback: rows in proportion to their solid angle.
      const double p = uniform_ ? LatLongTexelSolidAngle(y, w_, h_) * w_ / (4 * kPi) : row_sum[std::size_t(y)] / total;
      row_probability_[std::size_t(y)] = p;
      acc += p;
      marginal_[std::size_t(y) + 1] = float(acc);
      for (int x = 0; x < w_; ++x) {
        const double px = uniform_ || row_sum[std::size_t(y)] <= 0
                              ? 1.0 / w_
                              : weights[std::size_t(y) * w_ + x] / row_sum[std::size_t(y)];
        texel_probability_[std::size_t(y) * w_ + x] = p * px;
      }
    }
    marginal_[std::size_t(h_)] = 1.0f;
  }

  int width() const { return w_; }
  int height() const { return h_; }
  bool uniform() const { return uniform_; }

  // u1 picks the row, u2 the column; u1 and u2 are then reused for the point inside the texel.
  EnvSample Sample(float u1, float u2) const {
    EnvSample s;
    float r1 = 0, r2 = 0;
    s.y = Invert(marginal_.data(), h_, u1, &r1);
    s.x = Invert(&conditional_[std::size_t(s.y) * (w_ + 1)], w_, u2, &r2);
    const float u = (s.x + r2) / w_, v = (s.y + r1) / h_;
    s.direction = LatLongToDirection(u, v);
    s.pdf = EnvDirectionPdf(texel_probability_[std::size_t(s.y) * w_ + s.x], w_, h_, s.direction);
    return s;
  }

  float Pdf(Vec3 d) const {
    return EnvDirectionPdf(texel_probability_[EnvTexelIndex(d, w_, h_)], w_, h_, Normalize(d));
  }
  // The same for a unit direction whose texel index is known (saves the lookup).
  float PdfAtTexel(std::size_t texel, Vec3 unit_d) const {
    return EnvDirectionPdf(texel_probability_[texel], w_, h_, unit_d);
  }

  double TexelProbability(int x, int y) const { return texel_probability_[std::size_t(y) * w_ + x]; }

 private:
  // The step of `cdf` (n + 1 entries, cdf[0] = 0, cdf[n] = 1) holding u, and u's position inside
  // it; a zero-width step (never drawn by a u inside it) is guarded.
  static int Invert(const float* cdf, int n, float u, float* remainder) {
    const float* it = std::upper_bound(cdf, cdf + n + 1, u);
    int i = int(it - cdf) - 1;
    i = std::clamp(i, 0, n - 1);
    const float width = cdf[i + 1] - cdf[i];
    *remainder = width > 0 ? std::clamp((u - cdf[i]) / width, 0.0f, 0.99999994f) : 0.5f;
    return i;
  }

  int w_ = 0, h_ = 0;
  bool uniform_ = true;
  std::vector<float> conditional_, marginal_;
  std::vector<double> row_probability_, texel_probability_;
};

// Walker/Vose alias table over the texels.
class EnvAliasSampler {
 public:
  EnvAliasSampler() = default;
  explicit EnvAliasSampler(ImageView<const float> map) { Build(map); }

  void Build(ImageView<const float> map) {
    w_ = map.width();
    h_ = map.height();
    std::vector<double> p = EnvTexelWeights(map);
    const std::size_t n = p.size();
    double total = 0;
    for (double v : p) total += v;
    if (!(total > 0)) {
      for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) p[std::size_t(y) * w_ + x] = LatLongTexelSolidAngle(y, w_, h_);
      total = 4 * kPi;
    }
    probability_.resize(n);
    threshold_.assign(n, 1.0f);
    alias_.resize(n);
    std::vector<double> scaled(n);
    std::vector<std::uint32_t> small, large;
    for (std::size_t i = 0; i < n; ++i) {
      probability_[i] = p[i] / total;
      scaled[i] = probability_[i] * n;
      alias_[i] = std::uint32_t(i);
      (scaled[i] < 1.0 ? small : large).push_back(std::uint32_t(i));
    }
    while (!small.empty() && !large.empty()) {
      const std::uint32_t s = small.back(), l = large.back();
      small.pop_back();
      threshold_[s] = float(scaled[s]);
      alias_[s] = l;
      scaled[l] -= 1.0 - scaled[s];
      if (scaled[l] < 1.0) {
        large.pop_back();
        small.push_back(l);
      }
    }
  }

  // u1 picks a slot and its coin; u2, u3 place the point inside the texel.
  EnvSample Sample(float u1, float u2, float u3) const {
    const std::size_t n = probability_.size();
    const float scaled = u1 * float(n);
    std::size_t i = std::min(std::size_t(scaled), n - 1);
    const float coin = scaled - float(i);
    if (coin >= threshold_[i]) i = alias_[i];
    EnvSample s;
    s.x = int(i % std::size_t(w_));
    s.y = int(i / std::size_t(w_));
    s.direction = LatLongToDirection((s.x + u2) / w_, (s.y + u3) / h_);
    s.pdf = EnvDirectionPdf(probability_[i], w_, h_, s.direction);
    return s;
  }

  float Pdf(Vec3 d) const {
    return EnvDirectionPdf(probability_[EnvTexelIndex(d, w_, h_)], w_, h_, Normalize(d));
  }
  float PdfAtTexel(std::size_t texel, Vec3 unit_d) const { return EnvDirectionPdf(probability_[texel], w_, h_, unit_d); }

 private:
  int w_ = 0, h_ = 0;
  std::vector<double> probability_;
  std::vector<float> threshold_;
  std::vector<std::uint32_t> alias_;
};

}  // namespace vbl::render
