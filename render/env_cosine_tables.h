// Map draws for a shading point's normal: radiance x a bound of the cosine (ALGORITHMS.md §2's
// tables, made aware of the horizon).
//
// Why: the map's own tables draw in proportion to radiance alone, so a point that faces away from
// the sun still spends its draws on it: they fall below its horizon and count 0. On the sunlit
// sphere (bench/render, pedestrian_overpass) 58% of the map draws were such, and the pixels on
// the shadowed side (a sixth of the sphere's) made three quarters of its relative error. Here
// the normals are binned (a cube map of kBinsPerFace^2 cells a face), the map into blocks of
// B x B texels (B = 8 up to 1024 texels wide, more for wider maps: ~128 x 64 blocks of ~2.8
// degrees), and bin k draws block B in proportion to
//   W_B U_k(B),   W_B = the block's share of the map's weights (luminance x solid angle),
//   U_k(B) = cos(max(0, angle(axis_k, centre_B) - radius_k - radius_B)), 0 past 90 degrees,
// then a row of the block and a texel of the row in proportion to their weights, then a point
// inside the texel, uniformly.
// U_k(B) bounds n . w for every normal n of the bin and direction w of the block (the triangle
// inequality on the sphere: angle(n, w) >= angle(axis, centre) - angle(n, axis) - angle(w,
// centre)), so the density is > 0 wherever a normal of the bin sees light: the estimates stay
// unbiased for any normal, and the draws' weights, cos / U <= 1, stay bounded. A bin whose
// bound sees no light at all (U W = 0 for every block) has no draws: its normals see no light.
// A texel's density is its probability in the map's own tables times U_k(B) / sum_B' P(B') U_k(B')
// (P: the blocks' probabilities there), for a draw and for a direction drawn otherwise alike
// (MIS's BSDF samples): one read of the bin's bounds beside the texel record the estimators read
// anyway.
// Sizes: 150 bins x ~8192 blocks (5 MB of CDFs; the blocks' row and texel CDFs a float a texel);
// the bounds (5 MB) depend only on the map's size and are computed once for it.
// Header-only, no exceptions or allocation in the draws, so a GPU back end can share them.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/envmap.h"
#include "core/image.h"
#include "core/math.h"
#include "render/batch_math.h"
#include "render/cdf_search.h"
#include "render/envmap_sampling.h"
#include "render/sample_points.h"

namespace vbl::render {

// Unit directions binned by a cube map: face f (+x, -x, +y, -y, +z, -z), then an F x F grid of
// the face's gnomonic coordinates (s, t) in [-1, 1]. A cell's edges are great-circle arcs, so it
// is a convex spherical quadrilateral: its farthest point from its axis is a corner.
class NormalBins {
 public:
  explicit NormalBins(int per_face) : f_(std::max(per_face, 1)) {}
  int count() const { return 6 * f_ * f_; }

  // The bin of n (any length; a zero or non-finite n gets bin 0, whose bound it does not need:
  // its cosines are 0 or NaN either way).
  VBL_HD int Bin(Vec3 n) const {
    const float ax = std::fabs(n.x), ay = std::fabs(n.y), az = std::fabs(n.z);
    int face;
    float major, s, t;
    if (ax >= ay && ax >= az) {
      face = n.x >= 0 ? 0 : 1;
      major = ax, s = n.y, t = n.z;
    } else if (ay >= az) {
      face = n.y >= 0 ? 2 : 3;
      major = ay, s = n.z, t = n.x;
    } else {
      face = n.z >= 0 ? 4 : 5;
      major = az, s = n.x, t = n.y;
    }
    if (!(major > 0) || !(major < INFINITY)) return 0;
    return (face * f_ + Cell(t / major)) * f_ + Cell(s / major);
  }

  // A point of face `face` at gnomonic (s, t), not normalised (Bin's inverse).
  static Vec3 FacePoint(int face, double s, double t) {
    const float sign = face % 2 == 0 ? 1.0f : -1.0f;
    switch (face / 2) {
      case 0: return {sign, float(s), float(t)};
      case 1: return {float(t), sign, float(s)};
      default: return {float(s), float(t), sign};
    }
  }
  // Bin k's centre direction and the largest angle (radians) from it to a point of the cell.
  Vec3 Axis(int k) const {
    const int face = k / (f_ * f_), j = (k / f_) % f_, i = k % f_;
    return Normalize(FacePoint(face, Edge(i) + 1.0 / f_, Edge(j) + 1.0 / f_));
  }
  double Radius(int k) const {
    const int face = k / (f_ * f_), j = (k / f_) % f_, i = k % f_;
    const Vec3 a = Axis(k);
    double r = 0;
    for (int c = 0; c < 4; ++c) {
      const Vec3 corner = Normalize(FacePoint(face, Edge(i + c % 2), Edge(j + c / 2)));
      r = std::max(r, std::acos(std::clamp(double(Dot(a, corner)), -1.0, 1.0)));
    }
    return r;
  }

 private:
  VBL_HD int Cell(float s) const {
    const float c = (s + 1.0f) * 0.5f * float(f_);  // a NaN s gives cell 0
    return c >= 0 ? std::min(int(c), f_ - 1) : 0;
  }
  double Edge(int i) const { return -1.0 + 2.0 * i / f_; }
  int f_;
};

class EnvCosineTables {
 public:
  // A block is B x B texels, B a power of two from 8 to kMaxBlockSide chosen by the map's width
  // (BlockSideFor): about 128 x 64 blocks, ~2.8 degrees each, whatever the map's size, so that
  // the bins' tables (and their build) stay ~1.2 M entries.
  static constexpr int kMaxBlockSide = 64;
  static int BlockSideFor(int width) {
    return int(std::clamp(std::bit_ceil(unsigned(std::max(1, (width + 127) / 128))), 8u, unsigned(kMaxBlockSide)));
  }
  static constexpr int kBinsPerFace = 5;  // odd: a face's centre (the ground's normal, +y) is a cell's axis
  // Added to every radius (radians): the float rounding of normals and directions is far below it.
  static constexpr double kRadiusMargin = 1e-3;

  EnvCosineTables() : bins_(kBinsPerFace) {}
  explicit EnvCosineTables(ImageView<const float> map, const std::vector<double>* weights = nullptr)
      : EnvCosineTables() {
    Build(map, weights);
  }

  // The tables of `map` (w x h); the bounds are computed again only when the size changes.
  // `weights`, where given, are the map's texel weights as its own tables computed them
  // (EnvCdfSampler::texel_weights(): luminance x sin theta, or anything proportional), saving
  // that pass; else they are computed here.
  void Build(ImageView<const float> map, const std::vector<double>* weights = nullptr) {
    if (map.width() != w_ || map.height() != h_) Resize(map.width(), map.height());
    if (!weights || weights->size() != std::size_t(w_) * h_) {
      EnvTexelWeights(map, &weights_);
      weights = &weights_;
    }
    double total = BuildBlocks(*weights);
    // An all-black map: draws uniform over the sphere's solid angle (nothing they find is lit).
    if (!(total > 0)) {
      weights_.resize(std::size_t(w_) * h_);
      for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) weights_[std::size_t(y) * w_ + x] = LatLongTexelSolidAngle(y, w_, h_);
      total = BuildBlocks(weights_);
    }
    // Each bin's CDF over the blocks: weight x bound, normalised; an empty bin gets a uniform
    // CDF (valid for the search) and is marked: it has no draws. The prefix sum runs in double
    // and is scaled to 1 after (a division per block was half of this loop's time).
    tbb::parallel_for(tbb::blocked_range<int>(0, bins_.count(), 4), [&](const tbb::blocked_range<int>& r) {
      for (int k = r.begin(); k < r.end(); ++k) {
        const float* u = &bound_[std::size_t(k) * nb_];
        float* e = cdf_.Entries(k);
        e[0] = 0.0f;
        double acc = 0;
        for (int b = 0; b < nb_; ++b) {
          acc += block_weight_[std::size_t(b)] * u[b];
          e[b + 1] = float(acc);
        }
        const double z = acc;
        // The map's tables' block probabilities are block_weight / total, so a texel's density
        // here is its probability there x U / (z / total); 0 marks a bin with no draws.
        inv_z_[std::size_t(k)] = z > 0 ? total / z : 0.0;
        if (z > 0) {
          const float scale = float(1.0 / z);
          for (int b = 1; b < nb_; ++b) e[b] *= scale;
        } else {
          for (int b = 1; b < nb_; ++b) e[b] = float(double(b) / nb_);
        }
        e[nb_] = 1.0f;
      }
    });
    cdf_.Index();
  }

  int width() const { return w_; }
  int height() const { return h_; }
  const NormalBins& bins() const { return bins_; }
  VBL_HD int Bin(Vec3 normal) const { return bins_.Bin(normal); }
  // Whether bin k has draws (some block's light within its normals' reach).
  bool HasDraws(int k) const { return inv_z_[std::size_t(k)] > 0; }
  // The bound U_k(B) of block B's cosines for bin k's normals.
  float Bound(int k, int block) const { return bound_[std::size_t(k) * nb_ + std::size_t(block)]; }
  int BlockOf(int x, int y) const { return (y / bs_) * bw_ + x / bs_; }
  int block_side() const { return bs_; }
  int blocks() const { return nb_; }

  // n <= kEnvBatch draws for bin k's normals from the points (u1 picks the block, u2 the row in
  // it and its remainder the texel in the row; the last remainders place the point in the
  // texel): a stratified set stays stratified along the blocks' order and down their rows.
  // `sampler` is the map's own tables (EnvCdfSampler, EnvAliasSampler or EnvSampling: the
  // texels' probabilities; their records are read here, so a caller reading the radiance next
  // finds them in cache). An empty bin's draws have density 0 (not draws of anything: skip them).
  template <class Sampler>
  void DrawPoints(int k, const Sampler& sampler, const Point2* points, int n, EnvSample* out) const {
    int which[kEnvBatch] = {}, block[kEnvBatch];  // zeroed: GCC cannot see that n >= 1
    float u1[kEnvBatch] = {}, u2[kEnvBatch] = {}, r1[kEnvBatch], r2[kEnvBatch];
    for (int i = 0; i < n; ++i) {
      which[i] = k;
      u1[i] = points[i].u1;
      u2[i] = points[i].u2;
    }
    cdf_.Find(which, u1, n, block, r1);
    for (int i = 0; i < n; ++i) VBL_PREFETCH(RowEnds(block[i]));
    float u[kEnvBatch] = {}, v[kEnvBatch] = {};  // zeroed: GCC cannot see that n >= 1
    std::size_t texel[kEnvBatch];
    int row[kEnvBatch];
    // The row in the block (its ends: the last existing row's is 1 > u2), then its texel.
    for (int i = 0; i < n; ++i) {
      row[i] = (block[i] / bw_) * bs_ + FindStep(RowEnds(block[i]), u2[i], &r2[i]);
      VBL_PREFETCH(ColumnEnds(row[i], block[i] % bw_));
    }
    for (int i = 0; i < n; ++i) {
      float r3;
      const int bx = block[i] % bw_;
      out[i].x = bx * bs_ + FindStep(ColumnEnds(row[i], bx), r2[i], &r3);
      out[i].y = row[i];
      texel[i] = std::size_t(out[i].y) * std::size_t(w_) + std::size_t(out[i].x);
      VBL_PREFETCH(&sampler.Texel(texel[i]));
      u[i] = (out[i].x + r1[i]) / w_;
      v[i] = (out[i].y + r3) / h_;
    }
    Vec3 dirs[kEnvBatch];
    LatLongToDirections(u, v, n, dirs);
    for (int i = 0; i < n; ++i) {
      out[i].direction = dirs[i];
      out[i].pdf = PdfAtTexel(k, texel[i], sampler.Texel(texel[i]).probability, dirs[i]);
    }
  }

  // Bin k's density (solid angle) toward the unit direction d in texel (x, y) = texel % w,
  // texel / w, whose probability in the map's own tables is texel_probability; 0 for an empty bin.
  float PdfAtTexel(int k, std::size_t texel, float texel_probability, Vec3 unit_d) const {
    return EnvDirectionPdf(TexelProbability(k, texel, texel_probability), w_, h_, unit_d);
  }
  // Bin k's probability of drawing the texel, from its probability in the map's own tables.
  double TexelProbability(int k, std::size_t texel, float texel_probability) const {
    return double(texel_probability) * double(*BoundAddress(k, texel)) * inv_z_[std::size_t(k)];
  }
  template <class Sampler>
  float Pdf(int k, const Sampler& sampler, Vec3 d) const {
    const std::size_t texel = EnvTexelIndex(d, w_, h_);
    return PdfAtTexel(k, texel, sampler.Texel(texel).probability, Normalize(d));
  }
  // Where PdfAtTexel reads bin k's bound for the texel's block (to prefetch it).
  const float* BoundAddress(int k, std::size_t texel) const {
    const int x = int(texel % std::size_t(w_)), y = int(texel / std::size_t(w_));
    return &bound_[std::size_t(k) * nb_ + std::size_t(BlockOf(x, y))];
  }

 private:
  // Block b's CDF over its rows, and row y's over its texels in block column bx: bs_ ends each
  // (the step after the last existing one is 1: never at or below a u < 1).
  float* RowEnds(int b) { return &row_ends_[std::size_t(b) * bs_]; }
  const float* RowEnds(int b) const { return &row_ends_[std::size_t(b) * bs_]; }
  float* ColumnEnds(int y, int bx) { return &column_ends_[(std::size_t(y) * bw_ + std::size_t(bx)) * bs_]; }
  const float* ColumnEnds(int y, int bx) const {
    return &column_ends_[(std::size_t(y) * bw_ + std::size_t(bx)) * bs_];
  }
  // The step of ends[0 .. bs) holding u in [0, 1) (the first end past u: ends are
  // non-decreasing and the last is 1) and u's place inside it in *remainder.
  int FindStep(const float* ends, float u, float* remainder) const {
    int l = 0;
    for (int j = 0; j < bs_ - 1; ++j) l += ends[j] <= u;
    const float lo = l > 0 ? ends[l - 1] : 0.0f, width = ends[l] - lo;
    *remainder = width > 0 ? std::clamp((u - lo) / width, 0.0f, 0.99999994f) : 0.5f;
    return l;
  }

  // A block's centre direction and its radius: the largest angle to its corners (its edges are
  // meridians and parallels; along either the angle from the centre grows toward the ends, so
  // the corners are the farthest points).
  void BlockCone(int bx, int by, Vec3* centre, double* radius) const {
    const double u0 = double(bx * bs_) / w_, u1 = double(std::min(w_, (bx + 1) * bs_)) / w_;
    const double v0 = double(by * bs_) / h_, v1 = double(std::min(h_, (by + 1) * bs_)) / h_;
    *centre = LatLongToDirection(float(0.5 * (u0 + u1)), float(0.5 * (v0 + v1)));
    double r = 0;
    for (int c = 0; c < 4; ++c) {
      const Vec3 corner = LatLongToDirection(float(c % 2 ? u1 : u0), float(c / 2 ? v1 : v0));
      r = std::max(r, std::acos(std::clamp(double(Dot(*centre, corner)), -1.0, 1.0)));
    }
    *radius = r;
  }

  // Each block's weight, its CDF over its rows and each row's over its texels, from the texel
  // weights (a block past the map's edge has its missing rows and texels at zero width, a block
  // or row without weight a uniform CDF); returns the weights' total.
  double BuildBlocks(const std::vector<double>& weights) {
    ForEachRow(bh_, [&](int by) {
      const int y0 = by * bs_, ny = std::min(bs_, h_ - y0);
      for (int bx = 0; bx < bw_; ++bx) {
        const int x0 = bx * bs_, nx = std::min(bs_, w_ - x0);
        double row_sum[kMaxBlockSide];
        for (int ly = 0; ly < ny; ++ly) {
          const double* wr = &weights[std::size_t(y0 + ly) * w_ + x0];
          row_sum[ly] = WriteEnds(wr, nx, ColumnEnds(y0 + ly, bx));  // the row's texels
        }
        const int b = by * bw_ + bx;
        block_weight_[std::size_t(b)] = WriteEnds(row_sum, ny, RowEnds(b));  // the block's rows
      }
    });
    double total = 0;
    for (double v : block_weight_) total += v;
    return total;
  }

  // The normalised CDF of n weights as bs_ ends (uniform where they sum to 0; ends past the n-th
  // are 1); returns their sum.
  double WriteEnds(const double* w, int n, float* ends) const {
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += w[i];
    const double inv = sum > 0 ? 1.0 / sum : 0.0, uniform = sum > 0 ? 0.0 : 1.0 / n;
    double acc = 0;
    for (int i = 0; i < n; ++i) {
      acc += w[i] * inv + uniform;
      ends[i] = float(acc);
    }
    for (int i = n - 1; i < bs_; ++i) ends[i] = 1.0f;
    return sum;
  }

  void Resize(int w, int h) {
    w_ = std::max(w, 1);
    h_ = std::max(h, 1);
    bs_ = BlockSideFor(w_);
    bw_ = (w_ + bs_ - 1) / bs_;
    bh_ = (h_ + bs_ - 1) / bs_;
    nb_ = bw_ * bh_;
    const int k_count = bins_.count();
    block_weight_.assign(std::size_t(nb_), 0.0);
    row_ends_.assign(std::size_t(nb_) * bs_, 1.0f);
    column_ends_.assign(std::size_t(h_) * bw_ * bs_, 1.0f);
    inv_z_.assign(std::size_t(k_count), 0.0);
    cdf_.Resize(nb_, k_count);
    std::vector<Vec3> centre(static_cast<std::size_t>(nb_));
    std::vector<double> radius(static_cast<std::size_t>(nb_));
    for (int b = 0; b < nb_; ++b) BlockCone(b % bw_, b / bw_, &centre[std::size_t(b)], &radius[std::size_t(b)]);
    bound_.resize(std::size_t(k_count) * nb_);
    tbb::parallel_for(tbb::blocked_range<int>(0, k_count, 2), [&](const tbb::blocked_range<int>& r) {
      for (int k = r.begin(); k < r.end(); ++k) {
        const Vec3 axis = bins_.Axis(k);
        const double bin_radius = bins_.Radius(k) + kRadiusMargin;
        for (int b = 0; b < nb_; ++b) {
          const double between = std::acos(std::clamp(double(Dot(axis, centre[std::size_t(b)])), -1.0, 1.0));
          const double closest = between - bin_radius - radius[std::size_t(b)] - kRadiusMargin;
          bound_[std::size_t(k) * nb_ + std::size_t(b)] =
              closest <= 0 ? 1.0f : closest >= kPi / 2 ? 0.0f : float(std::cos(closest));
        }
      }
    });
  }

  NormalBins bins_;
  int w_ = 0, h_ = 0, bs_ = 8, bw_ = 0, bh_ = 0, nb_ = 0;
  std::vector<float> bound_;          // U_k(B) at k * blocks + B
  CdfTable cdf_;                      // bin k's CDF over the blocks
  std::vector<float> row_ends_;       // RowEnds
  std::vector<float> column_ends_;    // ColumnEnds
  std::vector<double> inv_z_;         // bin k: the map tables' total over its bounded total (0: empty)
  // Scratch of Build, kept for the next frame.
  std::vector<double> weights_, block_weight_;
};

}  // namespace vbl::render
