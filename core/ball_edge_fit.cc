#include "core/ball_edge_fit.h"

#include <Eigen/Dense>
#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "core/bayer.h"
#include "core/math.h"

namespace vbl {
namespace {

// What a box pixel sees of a straight edge at signed distance e (positive: the pixel's centre is
// inside) with unit normal (nx, ny): the fraction outside, the fraction inside, and the integrals
// of sqrt(depth) and of depth over the inside part. Projected on the normal, the unit square's area is a
// trapezoid density of half-widths a >= b (the sum of two uniform densities), so all four are
// closed-form integrals of a piecewise-linear density.
struct BoxTerms {
  double outside, inside, sqrt_depth, depth;
};

[[gnu::always_inline]] inline BoxTerms IntegrateBox(double e, double nx, double ny) {
  const double ax = 0.5 * std::fabs(nx), ay = 0.5 * std::fabs(ny);
  const double a = std::max(ax, ay), b = std::min(ax, ay);
  struct Piece {
    double t0, t1, alpha, beta;  // density alpha + beta t on [t0, t1]
  };
  Piece pieces[3];
  int n = 0;
  if (b < 1e-9) {
    pieces[n++] = {-a, a, 0.5 / a, 0};
  } else {
    const double k = 0.25 / (a * b);
    pieces[n++] = {-(a + b), -(a - b), (a + b) * k, k};
    pieces[n++] = {-(a - b), a - b, 0.5 / a, 0};
    pieces[n++] = {a - b, a + b, (a + b) * k, -k};
  }
  double inside = 0, sq = 0, lin = 0;
  for (int i = 0; i < n; ++i) {
    const Piece& p = pieces[i];
    if (e <= p.t0) break;
    const double hi = std::min(p.t1, e);
    inside += p.alpha * (hi - p.t0) + 0.5 * p.beta * (hi * hi - p.t0 * p.t0);
    // With depth s = e - t the density is (alpha + beta e) - beta s.
    const double s1 = e - p.t0, s0 = e - hi;
    const double r1 = std::sqrt(s1), r0 = std::sqrt(s0);
    const double c = p.alpha + p.beta * e;
    sq += c * (2.0 / 3.0) * (s1 * r1 - s0 * r0) - p.beta * 0.4 * (s1 * s1 * r1 - s0 * s0 * r0);
    lin += c * 0.5 * (s1 * s1 - s0 * s0) - p.beta * (1.0 / 3.0) * (s1 * s1 * s1 - s0 * s0 * s0);
  }
  inside = std::clamp(inside, 0.0, 1.0);
  return {1.0 - inside, inside, sq, lin};
}

struct EdgePixel {
  double x, y;   // pixel centre
  double value;  // luminance
  int sector;
  int phase;     // 0..3: (y % 2) * 2 + x % 2, for the demosaic's taps
};

// The luminance of a bilinearly demosaiced Bayer image at a pixel of each CFA phase, as weights
// on the mosaic's samples in the 3 x 3 neighbourhood (index (dy + 1) * 3 + dx + 1): each colour
// plane is its own sample where the pixel has it, else the mean of its two or four nearest.
using DemosaicTaps = std::array<std::array<double, 9>, 4>;
DemosaicTaps LuminanceTaps(const std::string& cfa) {
  DemosaicTaps taps{};
  const double lum[3] = {0.2126, 0.7152, 0.0722};
  for (int phase = 0; phase < 4; ++phase) {
    const int x = phase & 1, y = phase >> 1;
    for (int c = 0; c < 3; ++c) {
      // The nearest ring holding colour c: the pixel itself, its edge neighbours, or its corners.
      std::vector<int> ring;
      for (int pass = 0; pass < 3 && ring.empty(); ++pass)
        for (int j = -1; j <= 1; ++j)
          for (int i = -1; i <= 1; ++i) {
            const int dist = std::abs(i) + std::abs(j);
            const bool in_pass = pass == 0 ? dist == 0 : pass == 1 ? dist == 1 : dist == 2;
            if (in_pass && BayerChannel(cfa, x + i + 2, y + j + 2) == c) ring.push_back((j + 1) * 3 + i + 1);
          }
      for (int k : ring) taps[std::size_t(phase)][std::size_t(k)] += lum[c] / double(ring.size());
    }
  }
  return taps;
}

// The geometry a residual evaluation is at, and how pixels are modelled.
struct EdgeGeometry {
  double cx, cy, r, rho;
  bool curvature;
  const DemosaicTaps* demosaic;  // null: box pixels
};

// Each pixel's row of the per-sector linear problem: the coefficients of the sector's outside
// level o_j, its k_j (sqrt depth) and m_j (depth). Compiled for AVX2 + FMA and AVX-512 as well,
// chosen at load time (double-precision scalar code: FMA and the VEX encoding).
[[gnu::target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")]] void DesignRows(
    const EdgeGeometry& g, const EdgePixel* pixels, std::size_t count, std::array<double, 3>* design) {
  for (std::size_t i = 0; i < count; ++i) {
    const EdgePixel& p = pixels[i];
    const double dx = p.x - g.cx, dy = p.y - g.cy;
    const double d = std::max(1e-9, std::sqrt(dx * dx + dy * dy));  // (hypot's overflow care: not needed here)
    if (g.demosaic == nullptr) {
      const BoxTerms t = IntegrateBox(g.r - d, dx / d, dy / d);
      design[i] = {t.outside + g.rho * t.inside, t.sqrt_depth, g.curvature ? t.depth : 0.0};
      continue;
    }
    // The demosaic's taps: the mosaic's box samples in the 3 x 3 neighbourhood (the edge
    // treated as straight across it, with the pixel's normal).
    std::array<double, 3> row{0, 0, 0};
    const auto& w = (*g.demosaic)[std::size_t(p.phase)];
    for (int k = 0; k < 9; ++k) {
      if (w[std::size_t(k)] == 0) continue;
      const double tx = dx + (k % 3 - 1), ty = dy + (k / 3 - 1);
      const double e = g.r - (tx * dx + ty * dy) / d;  // signed distance along the normal
      const BoxTerms t = IntegrateBox(e, dx / d, dy / d);
      row[0] += w[std::size_t(k)] * (t.outside + g.rho * t.inside);
      row[1] += w[std::size_t(k)] * t.sqrt_depth;
      row[2] += w[std::size_t(k)] * (g.curvature ? t.depth : 0.0);
    }
    design[i] = row;
  }
}

class EdgeProblem {
 public:
  EdgeProblem(ImageView<const float> img, double cx, double cy, double r, const EdgeFitOptions& o) {
    curvature_ = o.curvature;
    demosaiced_ = !o.demosaiced_cfa.empty();
    if (demosaiced_) demosaic_ = LuminanceTaps(o.demosaiced_cfa);
    sectors_ = o.sectors > 0 ? o.sectors : std::clamp(int(2 * kPi * r / 24), 16, 128);
    // A demosaic blurs the rim's first pixel into the next: one pixel deeper.
    const double inner = o.inner_px > 0 ? o.inner_px
                                        : std::clamp(0.01 * r, 1.5, 5.0) + (o.demosaiced_cfa.empty() ? 0 : 1);
    const double lo = std::max(0.0, r - inner), hi = r + o.outer_px;
    const int x0 = std::max(0, int(std::floor(cx - hi))), x1 = std::min(img.width() - 1, int(std::ceil(cx + hi)));
    const int y0 = std::max(0, int(std::floor(cy - hi))), y1 = std::min(img.height() - 1, int(std::ceil(cy + hi)));
    auto take = [&](int x, int y) {
      if (o.green_parity >= 0 && ((x + y) & 1) != o.green_parity) return;
      const double px = x + 0.5, py = y + 0.5;
      const double d = std::hypot(px - cx, py - cy);
      if (d < lo || d > hi) return;
      const float* p = img.Pixel(x, y);
      const double v = img.channels() >= 3 ? 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2] : p[0];
      if (!std::isfinite(v)) return;
      const double angle = std::atan2(py - cy, px - cx) + kPi;
      const int s = std::clamp(int(angle / (2 * kPi) * sectors_), 0, sectors_ - 1);
      pixels_.push_back({px, py, v, s, ((y & 1) << 1) | (x & 1)});
    };
    // Only the annulus: on row y its pixels lie in two spans (one where the row passes above or
    // below the hole), found from the circle's equation with a pixel of margin; `take` keeps
    // the exact test. Visiting the whole bounding square cost a hypot for each of ~4 r^2
    // pixels, most of this constructor, for the ~2 pi r (hi - lo) it keeps.
    for (int y = y0; y <= y1; ++y) {
      const double dy = y + 0.5 - cy;
      if (std::fabs(dy) > hi + 1) continue;
      const double outer = std::sqrt(std::max(0.0, hi * hi - dy * dy)) + 1;
      const double inner_w = dy * dy < lo * lo ? std::sqrt(lo * lo - dy * dy) - 1 : -1.0;
      const int a0 = std::max(x0, int(std::floor(cx - 0.5 - outer))), a1 = std::min(x1, int(std::ceil(cx - 0.5 + outer)));
      if (inner_w <= 0) {
        for (int x = a0; x <= a1; ++x) take(x, y);
        continue;
      }
      const int h0 = int(std::ceil(cx - 0.5 - inner_w)), h1 = int(std::floor(cx - 0.5 + inner_w));  // inside the hole
      for (int x = a0; x <= std::min(a1, h0 - 1); ++x) take(x, y);
      for (int x = std::max(a0, h1 + 1); x <= a1; ++x) take(x, y);
    }
    // Each sector's residuals are relative to its own level, so a bright sector (the sun near
    // the rim) does not outweigh the rest.
    std::vector<std::vector<double>> values(static_cast<std::size_t>(sectors_));
    for (const EdgePixel& p : pixels_) values[std::size_t(p.sector)].push_back(p.value);
    inv_scale_.assign(std::size_t(sectors_), 0.0);
    std::vector<double> all;
    for (auto& v : values) {
      if (v.empty()) continue;
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      all.push_back(v[v.size() / 2]);
    }
    std::sort(all.begin(), all.end());
    const double floor = all.empty() ? 1.0 : std::max(1e-30, 1e-3 * all[all.size() / 2]);
    for (int s = 0; s < sectors_; ++s) {
      const auto& v = values[std::size_t(s)];
      // A sector with too few pixels (the ball runs off the image there) is left out.
      if (v.size() >= 8) inv_scale_[std::size_t(s)] = 1.0 / std::max(floor, v[v.size() / 2]);
    }
    design_.resize(pixels_.size());
  }

  int pixels() const { return int(pixels_.size()); }

  // Residuals of the geometry g = (cx, cy, r, rho), the per-sector linear unknowns solved.
  void Residuals(const Eigen::Vector4d& g, Eigen::VectorXd& res) {
    const double cx = g(0), cy = g(1), r = g(2), rho = g(3);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels_.size(), 1024),
                      [&](const tbb::blocked_range<std::size_t>& range) {
      const EdgeGeometry geometry{cx, cy, r, rho, curvature_, demosaiced_ ? &demosaic_ : nullptr};
      DesignRows(geometry, pixels_.data() + range.begin(), range.size(), design_.data() + range.begin());
    });
    std::vector<Eigen::Matrix3d> ata(std::size_t(sectors_), Eigen::Matrix3d::Zero());
    std::vector<Eigen::Vector3d> atb(std::size_t(sectors_), Eigen::Vector3d::Zero());
    for (std::size_t i = 0; i < pixels_.size(); ++i) {
      const std::size_t s = std::size_t(pixels_[i].sector);
      const double w = inv_scale_[s];
      const Eigen::Vector3d row(design_[i][0] * w, design_[i][1] * w, design_[i][2] * w);
      ata[s] += row * row.transpose();
      atb[s] += row * (pixels_[i].value * w);
    }
    std::vector<Eigen::Vector3d> theta(static_cast<std::size_t>(sectors_));
    for (std::size_t s = 0; s < std::size_t(sectors_); ++s) {
      const double ridge = 1e-12 * (ata[s].trace() + 1e-300);
      if (!curvature_) ata[s](2, 2) = 1;  // m_j = 0
      theta[s] = (ata[s] + ridge * Eigen::Matrix3d::Identity()).ldlt().solve(atb[s]);
    }
    res.resize(Eigen::Index(pixels_.size()));
    for (std::size_t i = 0; i < pixels_.size(); ++i) {
      const std::size_t s = std::size_t(pixels_[i].sector);
      const double w = inv_scale_[s];
      res(Eigen::Index(i)) = w * (pixels_[i].value - design_[i][0] * theta[s](0) - design_[i][1] * theta[s](1) - design_[i][2] * theta[s](2));
    }
  }

 private:
  int sectors_ = 16;
  bool curvature_ = true;
  bool demosaiced_ = false;
  DemosaicTaps demosaic_{};
  std::vector<EdgePixel> pixels_;
  std::vector<double> inv_scale_;
  std::vector<std::array<double, 3>> design_;  // per pixel: the coefficients of o_j and k_j
};

}  // namespace

EdgeFit FitBallEdge(ImageView<const float> image, double cx, double cy, double radius,
                    const EdgeFitOptions& o) {
  EdgeFit fit;
  if (!o.demosaiced_cfa.empty() && !IsBayerPattern(o.demosaiced_cfa)) {
    fit.why = fmt::format("'{}' is not a Bayer pattern (RGGB, BGGR, GRBG, GBRG)", o.demosaiced_cfa);
    return fit;
  }
  EdgeProblem problem(image, cx, cy, radius, o);
  fit.pixels = problem.pixels();
  if (fit.pixels < 64) {
    fit.why = fmt::format("only {} pixels around the ball's edge", fit.pixels);
    return fit;
  }
  Eigen::Vector4d g(cx, cy, radius, 0.7);
  Eigen::VectorXd res, trial, plus;
  problem.Residuals(g, res);
  double cost = res.squaredNorm();
  // Finite-difference steps: a hundredth of a pixel, and of the rim ratio.
  const Eigen::Vector4d h(0.01, 0.01, 0.01, 0.01);
  double lambda = 1e-3;
  for (int it = 0; it < o.iterations; ++it) {
    // Forward differences: the model is smooth in all four unknowns (exact box integrals).
    Eigen::MatrixXd jac(res.size(), 4);
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector4d gp = g;
      gp(k) += h(k);
      problem.Residuals(gp, plus);
      jac.col(k) = (plus - res) / h(k);
    }
    const Eigen::Matrix4d jtj = jac.transpose() * jac;
    const Eigen::Vector4d jtr = jac.transpose() * res;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(jtj);
    if (!(eig.eigenvalues()(0) > 1e-12 * eig.eigenvalues()(3))) {
      fit.why = fmt::format("the edge does not fix the circle (condition number {:.2g})",
                            eig.eigenvalues()(3) / std::max(eig.eigenvalues()(0), 1e-300));
      return fit;
    }
    bool improved = false;
    Eigen::Vector4d step = Eigen::Vector4d::Zero();
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Eigen::Matrix4d a = jtj;
      a.diagonal() *= 1 + lambda;
      step = a.ldlt().solve(-jtr);
      const Eigen::Vector4d next = g + step;
      if (!(next(2) > 0 && next(3) > 0 && next(3) < 4)) {
        lambda *= 10;
        continue;
      }
      problem.Residuals(next, trial);
      const double c = trial.squaredNorm();
      if (c < cost) {
        g = next;
        res.swap(trial);
        cost = c;
        lambda = std::max(1e-7, lambda * 0.3);
        improved = true;
      } else {
        lambda *= 10;
      }
    }
    if (!improved || step.head<3>().norm() < 1e-3) break;
  }
  fit.cx = g(0);
  fit.cy = g(1);
  fit.radius = g(2);
  fit.rim_ratio = g(3);
  fit.rms = std::sqrt(cost / double(res.size()));
  if (std::hypot(fit.cx - cx, fit.cy - cy) > 2 || std::fabs(fit.radius - radius) > 2) {
    fit.why = fmt::format("the edge model moved the circle by more than 2 px (centre {:.2f}, {:.2f}, "
                          "radius {:.2f})", fit.cx, fit.cy, fit.radius);
    return fit;
  }
  fit.ok = true;
  return fit;
}

}  // namespace vbl
