#include "calibrate/color_fit.h"

#include <Eigen/Dense>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "calibrate/color_cost.h"
#include "core/envmap.h"
#include "core/error.h"

namespace vbl::calibrate {
namespace {

double Luminance(double r, double g, double b) { return 0.2126 * r + 0.7152 * g + 0.0722 * b; }
double Luminance(const float* p) { return Luminance(p[0], p[1], p[2]); }

void ToLab(const double* rgb, double white, double* lab) {
  const double r = rgb[0] / white, g = rgb[1] / white, b = rgb[2] / white;
  const double x = 0.4124564 * r + 0.3575761 * g + 0.1804375 * b;
  const double y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  const double z = 0.0193339 * r + 0.1191920 * g + 0.9503041 * b;
  auto f = [](double t) { return t > 216.0 / 24389 ? std::cbrt(t) : (24389.0 / 27 * t + 16) / 116; };
  const double fx = f(x / 0.95047), fy = f(y), fz = f(z / 1.08883);
  lab[0] = 116 * fy - 16;
  lab[1] = 500 * (fx - fy);
  lab[2] = 200 * (fy - fz);
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Bilinear between pixel centres, clamped at the borders.
void PlateBilinear(ImageView<const float> img, double px, double py, float* out) {
  const double fx = std::clamp(px - 0.5, 0.0, img.width() - 1.0), fy = std::clamp(py - 0.5, 0.0, img.height() - 1.0);
  const int x0 = std::min(int(fx), img.width() - 2), y0 = std::min(int(fy), img.height() - 2);
  const float tx = float(fx - x0), ty = float(fy - y0);
  const float *p00 = img.Pixel(x0, y0), *p10 = img.Pixel(x0 + 1, y0), *p01 = img.Pixel(x0, y0 + 1),
              *p11 = img.Pixel(x0 + 1, y0 + 1);
  for (int c = 0; c < 3; ++c) {
    const float top = p00[c] + tx * (p10[c] - p00[c]), bottom = p01[c] + tx * (p11[c] - p01[c]);
    out[c] = top + ty * (bottom - top);
  }
}

// One correspondence from a patch of directions (5 x 5 plate positions `spacing` px apart
// around the plate pixel centre (px, py)): the map and the plate each averaged over the same
// directions. The plate resolves the world far more finely than the probe (~20 plate pixels per
// map texel here) and the probe's merge leaves a few % of noise per texel; one ray's value
// compares a blurred, noisy map with a sharp plate, and channel by channel that tilts the
// matrix (noise in the probe's colours is the errors-in-variables bias of least squares, the
// larger the fewer colours a scene has). Averages over the same directions stay a linear image
// of each other, whatever the structure, and hold 25x less noise. False where the patch leaves
// the plate or dips under min_elevation_deg, or where the map's two sides (left/right,
// top/bottom columns) differ by more than max_env_variation (an edge the probe's blur spills
// across).
bool PatchCorrespondence(ImageView<const float> plate, ImageView<const float> env, const CameraCalibration& camera,
                         const CorrespondenceOptions& o, double px, double py, double spacing, Correspondence* out) {
  constexpr int k = 2;
  if (px - k * spacing < 0.5 || py - k * spacing < 0.5 || px + k * spacing > plate.width() - 0.5 ||
      py + k * spacing > plate.height() - 0.5) {
    return false;
  }
  const double min_y = std::sin(o.min_elevation_deg * kPi / 180);
  double env_sum[3] = {0, 0, 0}, plate_sum[3] = {0, 0, 0}, left[3] = {0, 0, 0}, right[3] = {0, 0, 0},
         top[3] = {0, 0, 0}, bottom[3] = {0, 0, 0};
  for (int j = -k; j <= k; ++j)
    for (int i = -k; i <= k; ++i) {
      const double x = px + i * spacing, y = py + j * spacing;
      const Vec3 d = camera.PixelDirection(x, y);
      if (d.y < min_y) return false;
      float e[3], q[3];
      LatLongBilinear(env, d, e);
      PlateBilinear(plate, x, y, q);
      for (int c = 0; c < 3; ++c) {
        env_sum[c] += e[c];
        plate_sum[c] += q[c];
        if (i < 0) left[c] += e[c];
        if (i > 0) right[c] += e[c];
        if (j < 0) top[c] += e[c];
        if (j > 0) bottom[c] += e[c];
      }
    }
  constexpr double n = (2 * k + 1) * (2 * k + 1), half = k * (2 * k + 1);
  for (int c = 0; c < 3; ++c) {
    const double m = env_sum[c] / n;
    if (!(m > 0)) return false;
    if (std::fabs(left[c] - right[c]) / half > o.max_env_variation * m ||
        std::fabs(top[c] - bottom[c]) / half > o.max_env_variation * m) {
      return false;
    }
    out->probe[c] = m;
    out->plate[c] = plate_sum[c] / n;
  }
  return true;
}

}  // namespace

RobustLoss ParseLoss(const std::string& name) {
  if (name == "none") return RobustLoss::kNone;
  if (name == "huber") return RobustLoss::kHuber;
  if (name == "cauchy") return RobustLoss::kCauchy;
  Fail("unknown loss '{}' (allowed: none, huber, cauchy)", name);
}

std::vector<Correspondence> CollectCorrespondences(ImageView<const float> plate,
                                                   ImageView<const float> env,
                                                   const CameraCalibration& camera,
                                                   const CorrespondenceOptions& o) {
  if (plate.width() != camera.width || plate.height() != camera.height) {
    Fail("the plate is {}x{} but the camera calibration is for {}x{}", plate.width(),
         plate.height(), camera.width, camera.height);
  }
  double max_l = 0;
  for (int y = 0; y < plate.height(); ++y)
    for (int x = 0; x < plate.width(); ++x) max_l = std::max(max_l, Luminance(plate.Pixel(x, y)));
  // The patch's spacing on the plate: env_flat_deg / 2 between samples.
  const double spacing = o.env_flat_deg / 2 / (camera.fov_y_deg / camera.height);
  std::vector<Correspondence> out;
  for (int y = 1; y + 1 < plate.height(); y += o.step_px) {
    for (int x = 1; x + 1 < plate.width(); x += o.step_px) {
      const float* q = plate.Pixel(x, y);
      const double l = Luminance(q);
      if (l < o.min_luminance || l > o.clip_level * max_l) continue;
      bool edge = false;
      for (auto [dx, dy] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
        if (std::fabs(Luminance(plate.Pixel(x + dx, y + dy)) - l) > o.max_gradient * l) edge = true;
      }
      if (edge) continue;
      Correspondence c;
      if (!PatchCorrespondence(plate, env, camera, o, x + 0.5, y + 0.5, spacing, &c)) continue;
      if (!(Luminance(c.probe[0], c.probe[1], c.probe[2]) > 0)) continue;
      out.push_back(c);
    }
  }
  return out;
}

ColorTransform FitColorLeastSquares(const std::vector<Correspondence>& data) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero(), atb = Eigen::Matrix3d::Zero();
  for (const auto& c : data) {
    const Eigen::Vector3d p(c.probe[0], c.probe[1], c.probe[2]);
    const Eigen::Vector3d q(c.plate[0], c.plate[1], c.plate[2]);
    ata += p * p.transpose();
    atb += p * q.transpose();
  }
  const Eigen::Matrix3d mt = ata.ldlt().solve(atb);  // rows of M^T
  ColorTransform t;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t.matrix.m[i][j] = mt(j, i);
  return t;
}

ColorTransform FitColor(const std::vector<Correspondence>& all, const ColorFitOptions& o,
                        ColorFitReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<Correspondence> fit, held;
  const int every = o.holdout_fraction > 0 ? std::max(2, int(std::lround(1.0 / o.holdout_fraction))) : 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    (every > 0 && i % every == 0 ? held : fit).push_back(all[i]);
  }
  if (fit.size() < 30) {
    Fail("colour fit: only {} valid correspondences (need at least 30); the plate camera may not see "
         "the mapped part of the environment", fit.size());
  }
  // Conditioning: the probe colours must span three dimensions.
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  double mean_plate = 0;
  for (const auto& c : fit) {
    const Eigen::Vector3d p(c.probe[0], c.probe[1], c.probe[2]);
    ata += p * p.transpose();
    mean_plate += (c.plate[0] + c.plate[1] + c.plate[2]) / 3;
  }
  mean_plate /= fit.size();
  // ata is symmetric positive semi-definite: its eigenvalues (ascending) are its singular values.
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(ata, Eigen::EigenvaluesOnly).eigenvalues();
  const double cond = ev(2) / std::max(ev(0), 1e-300);
  if (!(cond < 1e8)) {
    Fail("colour fit: the probe colours are near-singular (condition number {:.3g}): the plate "
         "sees too few distinct colours to fit a 3x3 matrix", cond);
  }
  // Start from least squares over the correspondences within 3 median residuals of a first
  // least-squares fit: the outliers pull that first fit (6.6% off with 5% outliers), the trimmed
  // one starts the robust loss near its optimum (Ceres then stops after 3 iterations; 100k
  // synthetic correspondences with a Cauchy loss: 0.27-0.36 s -> 0.17-0.24 s on this noisy
  // machine, the same answer).
  ColorTransform start = FitColorLeastSquares(fit);
  {
    std::vector<double> r(fit.size());
    for (std::size_t i = 0; i < fit.size(); ++i) {
      float p[3] = {float(fit[i].probe[0]), float(fit[i].probe[1]), float(fit[i].probe[2])};
      start.Apply(p);
      r[i] = std::hypot(fit[i].plate[0] - p[0], fit[i].plate[1] - p[1], fit[i].plate[2] - p[2]);
    }
    const double limit = 3 * Median(r);
    std::vector<Correspondence> trimmed;
    trimmed.reserve(fit.size());
    for (std::size_t i = 0; i < fit.size(); ++i)
      if (r[i] <= limit) trimmed.push_back(fit[i]);
    if (trimmed.size() >= 30) start = FitColorLeastSquares(trimmed);
  }
  double m[9], offset[3] = {0, 0, 0}, exponent[3] = {1, 1, 1};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[3 * i + j] = start.matrix.m[i][j];
  // One loss shared by every residual block (the problem does not own it): 100k allocations
  // less.
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  const double scale = o.loss_scale * mean_plate;
  std::unique_ptr<ceres::LossFunction> shared_loss;
  if (o.loss == RobustLoss::kHuber) shared_loss = std::make_unique<ceres::HuberLoss>(scale);
  if (o.loss == RobustLoss::kCauchy) shared_loss = std::make_unique<ceres::CauchyLoss>(scale);
  ceres::LossFunction* loss = shared_loss.get();
  for (const auto& c : fit) {
    if (o.fit_offset || o.fit_exponent) {
      problem.AddResidualBlock(ColorResidual::Create(c.probe, c.plate), loss, m, offset, exponent);
    } else {
      problem.AddResidualBlock(ColorMatrixResidual::Create(c.probe, c.plate), loss, m);
    }
  }
  const bool full = o.fit_offset || o.fit_exponent;
  if (full && !o.fit_offset) problem.SetParameterBlockConstant(offset);
  if (full && !o.fit_exponent) {
    problem.SetParameterBlockConstant(exponent);
  } else if (full) {
    for (int c = 0; c < 3; ++c) {
      problem.SetParameterLowerBound(exponent, c, 0.2);
      problem.SetParameterUpperBound(exponent, c, 5.0);
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.num_threads = o.threads;
  so.max_num_iterations = 100;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) Fail("colour fit: Ceres found no usable solution: {}", summary.BriefReport());

  ColorTransform t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) t.matrix.m[i][j] = m[3 * i + j];
    t.offset[i] = offset[i];
    t.exponent[i] = exponent[i];
  }
  if (report) {
    std::vector<double> res;
    double ss = 0;
    for (const auto& c : fit) {
      float p[3] = {float(c.probe[0]), float(c.probe[1]), float(c.probe[2])};
      t.Apply(p);
      double r2 = 0;
      for (int k = 0; k < 3; ++k) r2 += std::pow(c.plate[k] - p[k], 2);
      ss += r2;
      res.push_back(std::sqrt(r2 / 3));
    }
    // White for ΔE: the brightest held-out plate luminance (the 99th percentile).
    std::vector<double> lum;
    for (const auto& c : held) lum.push_back(0.2126 * c.plate[0] + 0.7152 * c.plate[1] + 0.0722 * c.plate[2]);
    std::sort(lum.begin(), lum.end());
    const double white = lum.empty() ? 1.0 : std::max(1e-9, lum[lum.size() * 99 / 100]);
    std::vector<double> de;
    for (const auto& c : held) {
      float p[3] = {float(c.probe[0]), float(c.probe[1]), float(c.probe[2])};
      t.Apply(p);
      const double pd[3] = {p[0], p[1], p[2]};
      de.push_back(DeltaE2000(pd, c.plate, white));
    }
    std::sort(de.begin(), de.end());
    report->correspondences = int(fit.size());
    report->held_out = int(held.size());
    report->rms_residual = std::sqrt(ss / (3.0 * fit.size()));
    report->median_residual = Median(res);
    report->delta_e_median = de.empty() ? 0 : de[de.size() / 2];
    report->delta_e_p95 = de.empty() ? 0 : de[de.size() * 95 / 100];
    report->condition_number = cond;
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    report->summary = summary.BriefReport();
  }
  return t;
}

double DeltaE2000(const double* a, const double* b, double white) {
  double l1[3], l2[3];
  ToLab(a, white, l1);
  ToLab(b, white, l2);
  return DeltaE2000Lab(l1, l2);
}

double DeltaE2000Lab(const double* l1, const double* l2) {
  const double c1 = std::hypot(l1[1], l1[2]), c2 = std::hypot(l2[1], l2[2]);
  const double cm = 0.5 * (c1 + c2);
  const double g = 0.5 * (1 - std::sqrt(std::pow(cm, 7) / (std::pow(cm, 7) + std::pow(25.0, 7))));
  const double a1 = (1 + g) * l1[1], a2 = (1 + g) * l2[1];
  const double cp1 = std::hypot(a1, l1[2]), cp2 = std::hypot(a2, l2[2]);
  auto hue = [](double bb, double aa) {
    if (aa == 0 && bb == 0) return 0.0;
    double h = std::atan2(bb, aa) * 180 / kPi;
    return h < 0 ? h + 360 : h;
  };
  const double h1 = hue(l1[2], a1), h2 = hue(l2[2], a2);
  const double dl = l2[0] - l1[0], dc = cp2 - cp1;
  double dh = 0;
  if (cp1 * cp2 != 0) {
    dh = h2 - h1;
    if (dh > 180) dh -= 360;
    if (dh < -180) dh += 360;
  }
  const double dhh = 2 * std::sqrt(cp1 * cp2) * std::sin(dh * kPi / 360);
  const double lm = 0.5 * (l1[0] + l2[0]), cpm = 0.5 * (cp1 + cp2);
  double hm = h1 + h2;
  if (cp1 * cp2 != 0) {
    if (std::fabs(h1 - h2) <= 180) hm = 0.5 * (h1 + h2);
    else hm = (h1 + h2 < 360) ? 0.5 * (h1 + h2 + 360) : 0.5 * (h1 + h2 - 360);
  }
  const double t = 1 - 0.17 * std::cos((hm - 30) * kPi / 180) + 0.24 * std::cos(2 * hm * kPi / 180) +
                   0.32 * std::cos((3 * hm + 6) * kPi / 180) - 0.20 * std::cos((4 * hm - 63) * kPi / 180);
  const double dtheta = 30 * std::exp(-std::pow((hm - 275) / 25, 2));
  const double rc = 2 * std::sqrt(std::pow(cpm, 7) / (std::pow(cpm, 7) + std::pow(25.0, 7)));
  const double sl = 1 + 0.015 * std::pow(lm - 50, 2) / std::sqrt(20 + std::pow(lm - 50, 2));
  const double sc = 1 + 0.045 * cpm, sh = 1 + 0.015 * cpm * t;
  const double rt = -std::sin(2 * dtheta * kPi / 180) * rc;
  return std::sqrt(std::pow(dl / sl, 2) + std::pow(dc / sc, 2) + std::pow(dhh / sh, 2) +
                   rt * (dc / sc) * (dhh / sh));
}

}  // namespace vbl::calibrate
