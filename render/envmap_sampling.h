// Importance sampling of a lat-long environment map (ALGORITHMS.md §2), two ways:
//  - EnvCdfSampler: tabulated marginal (rows) and conditional (columns) CDFs, inverted exactly as
//    a binary search would (render/cdf_search.h: two index lines, then a sub-block's entries),
//    then a uniform point inside the texel — the paper's method; keeps stratification.
//  - EnvAliasSampler: a Walker/Vose alias table over all texels — O(1) per sample, one 16-byte
//    slot read where the CDFs take a few dependent reads down two searches; but a peaked
//    map's CDF walks stay in the few cache lines of its bright rows while alias slots are
//    uniform over all texels: measured within +-20% of each other (docs/findings.md).
// Both draw texel (x, y) with probability w_xy / sum w, w = luminance x sin(theta) (the texel's
// share of the sphere), then (u, v) uniformly inside it, so p(u, v) = W H w_xy / sum w and
// p(omega) = p(u, v) / (2 pi^2 sin theta); sin theta = 0 gives pdf 0.
// Tables are prefix sums in double, normalised, the last entry forced to 1; a zero row gets a
// uniform conditional (it is never drawn); an all-zero map falls back to uniform. Header-only,
// no exceptions in the sampling path, so a CUDA build can share it. EnvSampling is the handle the
// estimators take: either table, chosen per run (`--env-sampler`), without virtual calls.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/envmap.h"
#include "core/image.h"
#include "core/math.h"
#include "render/batch_math.h"
#include "render/cdf_search.h"
#include "render/sample_points.h"

namespace vbl::render {

struct EnvSample {
  Vec3 direction;
  float pdf = 0;  // solid angle
  int x = 0, y = 0;
};

// What a sample's evaluation needs of its texel, in one 16-byte record: the radiance (a copy of
// the map's) and the probability of drawing the texel. The estimators' time goes to random reads
// of the map and of the densities (a 1024x512 map and its tables are ~14 MB), so one cache line
// instead of two for every direction evaluated was 12-17% of a MIS frame (bench/render).
struct EnvTexel {
  float r = 0, g = 0, b = 0;
  float probability = 0;
};

inline EnvTexel EnvTexelOf(ImageView<const float> map, int x, int y, double probability) {
  const float* p = map.Pixel(x, y);
  return {p[0], p[1], p[2], float(probability)};
}

// The table builds' per-row work over every core (rows are independent; what sums across rows
// stays in one serial loop, so the tables are the same to the bit however the rows are split). A
// new map each frame is a serial step between two parallel frames (host code only).
template <class F>
void ForEachRow(int h, F&& f) {
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y < r.end(); ++y) f(y);
  });
}

// Texel weights of a map: luminance x sin(theta) at the row centre, non-negative, finite. Into
// a buffer the caller keeps: a new one per frame costs its page faults again (a 1024x512 map's
// tables took 25 ms that way instead of 3).
inline void EnvTexelWeights(ImageView<const float> map, std::vector<double>* out) {
  const int w = map.width(), h = map.height();
  std::vector<double>& weights = *out;
  weights.resize(std::size_t(w) * h);
  ForEachRow(h, [&](int y) {
    const double s = std::sin(kPi * (y + 0.5) / h);
    for (int x = 0; x < w; ++x) {
      const float* p = map.Pixel(x, y);
      const double l = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
      weights[std::size_t(y) * w + x] = std::isfinite(l) && l > 0 ? l * s : 0.0;
    }
  });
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

// EnvTexelIndex(d[i], w, h) for i < n <= kBatchMathMax, a vector at a time (render/batch_math.h;
// the same arithmetic, the angles by its polynomials). d need not be unit; a zero d gets the
// texel of (0.5, 0.5), as DirectionToLatLong gives it.
inline void EnvTexelIndices(const Vec3* d, int n, int w, int h, std::size_t* out) {
#if defined(VBL_BATCH_VECTORS)
  if (double(w) * h < 2147483648.0) {  // indices in 32-bit lanes
    using namespace lanes;
    float x[kBatchMathMax] = {}, y[kBatchMathMax] = {}, z[kBatchMathMax] = {};
    for (int i = 0; i < n; ++i) x[i] = d[i].x, y[i] = d[i].y, z[i] = d[i].z;
    const FV inv_pi = Splat(float(1 / kPi)), one = Splat(1.0f), half = Splat(0.5f), zero = Splat(0.0f);
    const IV last_x = IV{} + (w - 1), last_y = IV{} + (h - 1);
    for (int i = 0; i < n; i += kLanes) {
      const FV vx = Load(x + i), vy = Load(y + i), vz = Load(z + i);
      const FV len = Sqrt(vx * vx + vy * vy + vz * vz);
      const IV degenerate = ~(len > zero);
      FV c = Select(degenerate, zero, vy / len);
      c = Select(c < -one, -one, Select(c > one, one, c));
      FV u = half * (one - Atan2(vx, vz) * inv_pi), v = Acos(c) * inv_pi;
      u = Select(u >= one, u - one, u);
      u = Select(u < zero, u + one, u);
      v = Select(v < zero, zero, Select(v > one, one, v));
      u = Select(degenerate, half, u);
      v = Select(degenerate, half, v);
      IV tx = __builtin_convertvector(u * Splat(float(w)), IV), ty = __builtin_convertvector(v * Splat(float(h)), IV);
      tx = tx > last_x ? last_x : tx;
      ty = ty > last_y ? last_y : ty;
      const IV t = ty * w + tx;
      for (int k = 0; k < kLanes && i + k < n; ++k) out[i + k] = std::size_t(std::uint32_t(t[k]));
    }
    return;
  }
#endif
  for (int i = 0; i < n; ++i) out[i] = EnvTexelIndex(d[i], w, h);
}

// The most draws one DrawBatch call makes.
inline constexpr int kEnvBatch = kCdfBatch;
static_assert(kEnvBatch <= kBatchMathMax, "a batch of draws is converted in one batch_math call");

class EnvCdfSampler {
 public:
  EnvCdfSampler() = default;
  explicit EnvCdfSampler(ImageView<const float> map) { Build(map); }

  void Build(ImageView<const float> map) {
    w_ = map.width();
    h_ = map.height();
    EnvTexelWeights(map, &weights_);
    const std::vector<double>& weights = weights_;
    conditional_.Resize(w_, h_);
    marginal_.Resize(h_, 1);
    texels_.resize(std::size_t(w_) * h_);
    std::vector<double> row_sum(std::size_t(h_), 0.0);
    ForEachRow(h_, [&](int y) {
      double s = 0;
      for (int x = 0; x < w_; ++x) s += weights[std::size_t(y) * w_ + x];
      row_sum[std::size_t(y)] = s;
    });
    double total = 0;
    for (double s : row_sum) total += s;
    uniform_ = !(total > 0);
    // Each row's probability: uniform fallback, rows in proportion to their solid angle.
    auto row_probability = [&](int y) {
      return uniform_ ? LatLongTexelSolidAngle(y, w_, h_) * w_ / (4 * kPi) : row_sum[std::size_t(y)] / total;
    };
    ForEachRow(h_, [&](int y) {
      float* cdf = conditional_.Entries(y);
      cdf[0] = 0.0f;
      double acc = 0;
      const double rs = row_sum[std::size_t(y)];
      for (int x = 0; x < w_; ++x) {
        acc += rs > 0 ? weights[std::size_t(y) * w_ + x] / rs : 1.0 / w_;
        cdf[x + 1] = float(acc);
      }
      cdf[w_] = 1.0f;
      const double p = row_probability(y);
      for (int x = 0; x < w_; ++x) {
        const double px = uniform_ || rs <= 0 ? 1.0 / w_ : weights[std::size_t(y) * w_ + x] / rs;
        texels_[std::size_t(y) * w_ + x] = EnvTexelOf(map, x, y, p * px);
      }
    });
    float* marginal = marginal_.Entries(0);
    marginal[0] = 0.0f;
    double acc = 0;
    for (int y = 0; y < h_; ++y) {
      acc += row_probability(y);
      marginal[y + 1] = float(acc);
    }
    marginal[h_] = 1.0f;
    conditional_.Index();
    marginal_.Index();
  }

  int width() const { return w_; }
  int height() const { return h_; }
  bool uniform() const { return uniform_; }

  // Two uniforms from rng (named, so their order is fixed).
  template <class Rng>
  EnvSample Draw(Rng&& rng) const {
    const float u1 = rng(), u2 = rng();
    return Sample(u1, u2);
  }

  // n <= kEnvBatch draws at once, the same as n Draw calls: the searches run in lockstep, one
  // level of all n at a time, so their loads (each a cache miss on a map whose light is spread)
  // are in flight together instead of one chain after another.
  template <class Rng>
  void DrawBatch(Rng&& rng, int n, EnvSample* out) const {
    Point2 p[kEnvBatch] = {};  // zeroed: GCC cannot see that n >= 1
    for (int k = 0; k < n; ++k) {
      p[k].u1 = rng();
      p[k].u2 = rng();
    }
    DrawPoints(p, n, out);
  }
  // The same from given points (u1 picks the row, u2 the column, as in Sample): a stratified set
  // stays stratified, row by row and within the texel. `rng` is not used (the alias table's is).
  template <class Rng>
  void DrawPoints(const Point2* points, int n, EnvSample* out, Rng&&) const {
    DrawPoints(points, n, out);
  }
  void DrawPoints(const Point2* points, int n, EnvSample* out) const {
    // Zeroed: GCC cannot see that n >= 1, and warned of reads of u1 and u2.
    float u1[kEnvBatch] = {}, u2[kEnvBatch] = {}, r1[kEnvBatch], r2[kEnvBatch];
    int rows[kEnvBatch], columns[kEnvBatch];
    const int marginal[kEnvBatch] = {};
    for (int k = 0; k < n; ++k) {
      u1[k] = points[k].u1;
      u2[k] = points[k].u2;
    }
    marginal_.Find(marginal, u1, n, rows, r1);
    conditional_.Find(rows, u2, n, columns, r2);
    // Each draw's texel record (its density; the caller reads its radiance next) is a cache miss
    // on a map whose light is spread: all n are requested before any is read, so the misses
    // overlap instead of each waiting behind the previous draw's direction (it was a third of
    // this function's time).
    std::size_t texel[kEnvBatch];
    for (int k = 0; k < n; ++k) {
      out[k].x = columns[k];
      out[k].y = rows[k];
      texel[k] = std::size_t(rows[k]) * w_ + columns[k];
      VBL_PREFETCH(&texels_[texel[k]]);
    }
    float u[kEnvBatch] = {}, v[kEnvBatch] = {};  // zeroed, as u1 and u2 above
    Vec3 dirs[kEnvBatch];
    for (int k = 0; k < n; ++k) {
      u[k] = (out[k].x + r2[k]) / w_;
      v[k] = (out[k].y + r1[k]) / h_;
    }
    LatLongToDirections(u, v, n, dirs);  // a vector at a time
    for (int k = 0; k < n; ++k) out[k].direction = dirs[k];
    for (int k = 0; k < n; ++k)
      out[k].pdf = EnvDirectionPdf(texels_[texel[k]].probability, w_, h_, out[k].direction);
  }

  // u1 picks the row, u2 the column; u1 and u2 are then reused for the point inside the texel.
  EnvSample Sample(float u1, float u2) const {
    const Point2 p{u1, u2, 0};
    EnvSample s;
    DrawPoints(&p, 1, &s);
    return s;
  }

  float Pdf(Vec3 d) const {
    return EnvDirectionPdf(texels_[EnvTexelIndex(d, w_, h_)].probability, w_, h_, Normalize(d));
  }
  // The same for a unit direction whose texel index is known (saves the lookup).
  float PdfAtTexel(std::size_t texel, Vec3 unit_d) const {
    return EnvDirectionPdf(texels_[texel].probability, w_, h_, unit_d);
  }

  double TexelProbability(int x, int y) const { return texels_[std::size_t(y) * w_ + x].probability; }
  const EnvTexel& Texel(std::size_t texel) const { return texels_[texel]; }
  // The texel weights of the last Build (EnvTexelWeights), for tables built beside these.
  const std::vector<double>& texel_weights() const { return weights_; }

 private:
  int w_ = 0, h_ = 0;
  bool uniform_ = true;
  CdfTable conditional_;  // a row's columns, one CDF per row
  CdfTable marginal_;     // the rows
  std::vector<EnvTexel> texels_;
  std::vector<double> weights_;  // scratch of Build, kept for the next frame
};

// Walker/Vose alias table over the texels. A slot holds what a draw needs (its threshold, its
// alias and both texels' probabilities) in 16 bytes, so a draw reads one cache line.
class EnvAliasSampler {
 public:
  EnvAliasSampler() = default;
  explicit EnvAliasSampler(ImageView<const float> map) { Build(map); }

  void Build(ImageView<const float> map) {
    w_ = map.width();
    h_ = map.height();
    EnvTexelWeights(map, &weights_);
    std::vector<double>& p = weights_;  // becomes each texel's probability
    const std::size_t n = p.size();
    double total = 0;
    for (double v : p) total += v;
    if (!(total > 0)) {
      for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) p[std::size_t(y) * w_ + x] = LatLongTexelSolidAngle(y, w_, h_);
      total = 4 * kPi;
    }
    slots_.resize(n);
    scaled_.resize(n);
    small_.clear();
    large_.clear();
    for (std::size_t i = 0; i < n; ++i) {
      p[i] /= total;
      scaled_[i] = p[i] * double(n);
      slots_[i] = {1.0f, std::uint32_t(i), 0, 0};
      (scaled_[i] < 1.0 ? small_ : large_).push_back(std::uint32_t(i));
    }
    while (!small_.empty() && !large_.empty()) {
      const std::uint32_t s = small_.back(), l = large_.back();
      small_.pop_back();
      slots_[s].threshold = float(scaled_[s]);
      slots_[s].alias = l;
      scaled_[l] -= 1.0 - scaled_[s];
      if (scaled_[l] < 1.0) {
        large_.pop_back();
        small_.push_back(l);
      }
    }
    // Slots left in either list by rounding keep their own texel (threshold 1).
    texels_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      slots_[i].probability = float(p[i]);
      slots_[i].alias_probability = float(p[slots_[i].alias]);
      texels_[i] = EnvTexelOf(map, int(i % std::size_t(w_)), int(i / std::size_t(w_)), p[i]);
    }
  }

  // The slot and its coin from one uniform of 48 bits (two of rng's 24-bit floats), then two for
  // the point inside the texel.
  template <class Rng>
  EnvSample Draw(Rng&& rng) const {
    const float hi = rng(), lo = rng(), u2 = rng(), u3 = rng();
    return Sample(double(hi) + double(lo) * (1.0 / 16777216.0), u2, u3);
  }

  template <class Rng>
  void DrawBatch(Rng&& rng, int n, EnvSample* out) const {
    for (int k = 0; k < n; ++k) out[k] = Draw(rng);
  }
  // From given points: the slot and coin from u1's 32 bits with rng's below them (a continuous
  // uniform), the point inside the texel from u2 and rng. An alias slot is not where its texel
  // is, so only the slot order is stratified (ALGORITHMS.md: alias tables lose stratification).
  template <class Rng>
  void DrawPoints(const Point2* points, int n, EnvSample* out, Rng&& rng) const {
    for (int k = 0; k < n; ++k) {
      const double u1 = (double(points[k].bits1) + double(rng())) * (1.0 / 4294967296.0);
      out[k] = Sample(u1, points[k].u2, rng());
    }
  }

  // u1 picks a slot and its coin; u2, u3 place the point inside the texel. u1 needs the slot's
  // bits and the coin's: a float's 24 would leave a 2^21-texel map 3 bits of coin (every
  // threshold rounded to 1/8) and give the slots of a map whose size is not a power of two
  // unequal shares of the floats; hence a double.
  EnvSample Sample(double u1, float u2, float u3) const {
    const std::size_t n = slots_.size();
    const double scaled = u1 * double(n);
    const std::size_t i = std::min(std::size_t(scaled), n - 1);
    const Slot& slot = slots_[i];
    const bool own = scaled - double(i) < double(slot.threshold);
    const std::size_t t = own ? i : slot.alias;
    EnvSample s;
    s.x = int(t % std::size_t(w_));
    s.y = int(t / std::size_t(w_));
    s.direction = LatLongToDirection((s.x + u2) / w_, (s.y + u3) / h_);
    s.pdf = EnvDirectionPdf(own ? slot.probability : slot.alias_probability, w_, h_, s.direction);
    return s;
  }

  float Pdf(Vec3 d) const {
    return EnvDirectionPdf(texels_[EnvTexelIndex(d, w_, h_)].probability, w_, h_, Normalize(d));
  }
  float PdfAtTexel(std::size_t texel, Vec3 unit_d) const {
    return EnvDirectionPdf(texels_[texel].probability, w_, h_, unit_d);
  }

  double TexelProbability(int x, int y) const { return texels_[std::size_t(y) * w_ + x].probability; }
  const EnvTexel& Texel(std::size_t texel) const { return texels_[texel]; }
  int width() const { return w_; }
  int height() const { return h_; }
  // The texels' probabilities of the last Build (proportional to EnvTexelWeights), for tables
  // built beside these.
  const std::vector<double>& texel_weights() const { return weights_; }

 private:
  struct Slot {
    float threshold;  // keep the slot's own texel when the coin is below it
    std::uint32_t alias;
    float probability, alias_probability;  // of the two texels (for the pdf)
  };
  int w_ = 0, h_ = 0;
  std::vector<Slot> slots_;
  std::vector<EnvTexel> texels_;  // for directions drawn otherwise
  // Scratch of Build, kept for the next frame.
  std::vector<double> weights_, scaled_;
  std::vector<std::uint32_t> small_, large_;
};

enum class EnvSamplerKind { kCdf, kAlias };

inline const char* EnvSamplerName(EnvSamplerKind k) { return k == EnvSamplerKind::kCdf ? "cdf" : "alias"; }

// Either table, by pointer (the owner keeps it alive); empty when neither is set. The branch on
// which one is the same for every sample of a frame, so it predicts perfectly.
class EnvSampling {
 public:
  EnvSampling() = default;
  EnvSampling(std::nullptr_t) {}
  EnvSampling(const EnvCdfSampler* cdf) : cdf_(cdf) {}
  EnvSampling(const EnvAliasSampler* alias) : alias_(alias) {}

  explicit operator bool() const { return cdf_ != nullptr || alias_ != nullptr; }
  EnvSamplerKind kind() const { return alias_ ? EnvSamplerKind::kAlias : EnvSamplerKind::kCdf; }

  template <class Rng>
  EnvSample Draw(Rng&& rng) const {
    return alias_ ? alias_->Draw(rng) : cdf_->Draw(rng);
  }
  template <class Rng>
  void DrawBatch(Rng&& rng, int n, EnvSample* out) const {
    alias_ ? alias_->DrawBatch(rng, n, out) : cdf_->DrawBatch(rng, n, out);
  }
  template <class Rng>
  void DrawPoints(const Point2* points, int n, EnvSample* out, Rng&& rng) const {
    alias_ ? alias_->DrawPoints(points, n, out, rng) : cdf_->DrawPoints(points, n, out);
  }
  float Pdf(Vec3 d) const { return alias_ ? alias_->Pdf(d) : cdf_->Pdf(d); }
  float PdfAtTexel(std::size_t texel, Vec3 unit_d) const {
    return alias_ ? alias_->PdfAtTexel(texel, unit_d) : cdf_->PdfAtTexel(texel, unit_d);
  }
  const EnvTexel& Texel(std::size_t texel) const { return alias_ ? alias_->Texel(texel) : cdf_->Texel(texel); }
  int width() const { return alias_ ? alias_->width() : cdf_ ? cdf_->width() : 0; }
  int height() const { return alias_ ? alias_->height() : cdf_ ? cdf_->height() : 0; }

 private:
  const EnvCdfSampler* cdf_ = nullptr;
  const EnvAliasSampler* alias_ = nullptr;
};

// The tables of one kind for a map, rebuilt when asked; sampling() hands them to the estimators.
class EnvTables {
 public:
  explicit EnvTables(EnvSamplerKind kind = EnvSamplerKind::kCdf) : kind_(kind) {}
  void Build(ImageView<const float> map) {
    if (kind_ == EnvSamplerKind::kCdf) {
      cdf_.Build(map);
    } else {
      alias_.Build(map);
    }
  }
  EnvSamplerKind kind() const { return kind_; }
  EnvSampling sampling() const { return kind_ == EnvSamplerKind::kCdf ? EnvSampling(&cdf_) : EnvSampling(&alias_); }
  // The map's texel weights as the last Build made them (or proportional to them).
  const std::vector<double>& texel_weights() const {
    return kind_ == EnvSamplerKind::kCdf ? cdf_.texel_weights() : alias_.texel_weights();
  }

 private:
  EnvSamplerKind kind_;
  EnvCdfSampler cdf_;
  EnvAliasSampler alias_;
};

}  // namespace vbl::render
