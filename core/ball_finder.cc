#include "core/ball_finder.h"

#include <Eigen/Dense>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>

namespace vbl {
namespace {

float Luminance(ImageView<const float> img, double x, double y) {
  const double fx = std::clamp(x - 0.5, 0.0, double(img.width() - 1.001));
  const double fy = std::clamp(y - 0.5, 0.0, double(img.height() - 1.001));
  const int x0 = int(fx), y0 = int(fy);
  const double tx = fx - x0, ty = fy - y0;
  auto lum = [&](int xx, int yy) {
    const float* p = img.Pixel(xx, yy);
    return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
  };
  const double top = lum(x0, y0) + tx * (lum(x0 + 1, y0) - lum(x0, y0));
  const double bottom = lum(x0, y0 + 1) + tx * (lum(x0 + 1, y0 + 1) - lum(x0, y0 + 1));
  return float(top + ty * (bottom - top));
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

struct Circle {
  double cx, cy, r;
};

Circle AlgebraicFit(const std::vector<Point2>& pts) {
  // x^2 + y^2 + D x + E y + F = 0 in least squares (Kasa), centred for conditioning.
  double mx = 0, my = 0;
  for (const auto& p : pts) {
    mx += p.x;
    my += p.y;
  }
  mx /= pts.size();
  my /= pts.size();
  Eigen::MatrixXd a(pts.size(), 3);
  Eigen::VectorXd b(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double x = pts[i].x - mx, y = pts[i].y - my;
    a(i, 0) = x;
    a(i, 1) = y;
    a(i, 2) = 1;
    b(i) = -(x * x + y * y);
  }
  const Eigen::Vector3d s = a.colPivHouseholderQr().solve(b);
  const double cx = -s(0) / 2, cy = -s(1) / 2;
  return {cx + mx, cy + my, std::sqrt(std::max(0.0, cx * cx + cy * cy - s(2)))};
}

Circle GeometricFit(const std::vector<Point2>& pts, Circle c) {
  for (int it = 0; it < 10; ++it) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (const auto& p : pts) {
      const double dx = p.x - c.cx, dy = p.y - c.cy;
      const double d = std::hypot(dx, dy);
      if (d <= 0) continue;
      const Eigen::Vector3d j(-dx / d, -dy / d, -1.0);
      const double r = d - c.r;
      jtj += j * j.transpose();
      jtr += j * r;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    c.cx += step(0);
    c.cy += step(1);
    c.r += step(2);
    if (step.norm() < 1e-7) break;
  }
  return c;
}

// The edge along one ray's log-luminance profile (samples 1..n, `step` px apart, outward; the
// expected edge at sample `expected`) as the first departure from the background: scanning
// inward from outside, the silhouette is where the profile first leaves the level just outside
// it (1-3 px beyond) — past the ball the camera sees a smooth background, and at the rim the
// reflection starts at the reflectance times what is seen just past it, so the profile leaves
// that level there whatever the rim reflects beyond (trees, buildings, a sky gradient up to the
// silhouette): no flat inside is needed. The edge is where the profile crosses halfway to its
// value a pixel further in. A departure smaller than `tolerance` (in log-luminance) is not
// seen: a rim whose reflection happens to match the background shows no edge on that ray.
std::optional<double> EdgeByDeparture(const std::vector<double>& profile, int n, double step, double expected,
                                      double tolerance, double prior_px) {
  const int near = int(std::lround(1.0 / step)), far = int(std::lround(3.0 / step));
  // Scan inward from the outermost position with a background window, but not further than
  // 3 prior widths beyond the expected edge (a background can have texture of its own).
  const int start = std::min(n - far, int(std::lround(expected + 3 * prior_px / step)));
  std::vector<double> out;
  for (int k = start; k >= 2 + near; --k) {
    out.clear();
    for (int j = k + near; j <= std::min(n, k + far); ++j) out.push_back(profile[std::size_t(j)]);
    const double level_out = Median(out);
    if (std::fabs(profile[std::size_t(k)] - level_out) <= tolerance) continue;
    // Departed at k: the edge lies between k + near (background) and k.
    const double level_in = profile[std::size_t(k - near)];
    const double target = 0.5 * (level_out + level_in);
    for (int j = k + near; j > k - near; --j) {
      const double a = profile[std::size_t(j)], b = profile[std::size_t(j - 1)];
      if ((a - target) * (b - target) <= 0 && a != b) return j - (a - target) / (a - b);
    }
    return std::nullopt;
  }
  return std::nullopt;
}

// The first tracker's rule along one ray (profile indices as EdgeByDeparture): the strongest
// step, then the half-way crossing between the background beyond it and the ball 1.5 px
// inside, on rays whose inside is flat over 1.5 to 3 px.
std::optional<double> EdgeByFlatInside(const std::vector<double>& profile, int n, double step, const TrackerOptions& o) {
    int best = -1;
    double best_g = o.min_step * step * 2;  // central difference over two steps
    for (int i = 1; i <= n; ++i) {
      const double g = std::fabs(profile[std::size_t(i + 1)] - profile[std::size_t(i - 1)]);
      if (g > best_g) {
        best_g = g;
        best = i;
      }
    }
    if (best < 2 || best > n - 1) return std::nullopt;
    // The strongest step says roughly where the edge is; the edge itself is where the profile
    // crosses halfway between the background outside (its median beyond the step) and the ball
    // 1.5 px inside, scanning inward from the background: unlike the gradient's peak, this does
    // not move with the reflection's own gradient inside the rim. What remains is the rim's
    // crowded content within the last pixel, a bias of a few tenths of a pixel on a small ball
    // that is the same from frame to frame (see RelativeTrack).
    const int inside = std::max(0, best - int(1.5 / step));
    std::vector<double> outside;
    for (int i = best + int(1.5 / step); i <= n; ++i) outside.push_back(profile[std::size_t(i)]);
    if (outside.size() < 3 || inside < 1) return std::nullopt;
    const double level_out = Median(outside);
    const double level_in = profile[std::size_t(inside)];
    // Where the reflection still changes just inside the rim, the half-way point moves with it:
    // keep rays whose inside is flat over the last 1.5 to 3 px.
    const int deeper = std::max(0, best - int(3.0 / step));
    if (o.flat_inside > 0 && std::fabs(profile[std::size_t(deeper)] - level_in) > o.flat_inside) return std::nullopt;
    const double half = 0.5 * (level_out + level_in);
    int cross = -1;
    for (int i = best + int(1.5 / step); i > inside; --i) {
      const double a = profile[std::size_t(i)], b = profile[std::size_t(i - 1)];
      if ((a - half) * (b - half) <= 0 && a != b) {
        cross = i;
        break;
      }
    }
    if (cross < 0) return std::nullopt;
    const double pa = profile[std::size_t(cross)], pb = profile[std::size_t(cross - 1)];
    const double frac = (pa - half) / (pa - pb);  // from sample `cross` toward `cross - 1`
    return cross - frac;  // in profile indices
}

}  // namespace

BallFit FindBall(ImageView<const float> probe, const MirrorBall& initial,
                 const TrackerOptions& o) {
  BallFit fit;
  // The log floor: far below the image's typical level, so noise in the dark does not make edges.
  double mean = 0;
  int count = 0;
  for (int k = 0; k < 64; ++k) {
    const double a = 2 * kPi * k / 64;
    mean += Luminance(probe, initial.cx + 0.5 * initial.radius * std::cos(a),
                      initial.cy + 0.5 * initial.radius * std::sin(a));
    ++count;
  }
  const double floor = std::max(1e-12, 1e-4 * mean / count);
  const double step = 0.25;
  const int n = int(2 * o.search_px / step) + 1;
  std::vector<Point2> edges, departed;
  std::vector<double> profile(std::size_t(n) + 2);
  for (int k = 0; k < o.rays; ++k) {
    const double a = 2 * kPi * (k + 0.5) / o.rays;
    const double ux = std::cos(a), uy = std::sin(a);
    for (int i = -1; i <= n; ++i) {
      const double s = initial.radius - o.search_px + i * step;
      profile[std::size_t(i + 1)] =
          std::log(std::max(double(Luminance(probe, initial.cx + s * ux, initial.cy + s * uy)), floor));
    }
    // A flat inside gives the least biased edge; where the rim's reflection changes (real
    // rims), the first departure from the background.
    const std::optional<double> flat = EdgeByFlatInside(profile, n, step, o);
    const std::optional<double> e =
        flat ? flat : o.departure > 0 ? EdgeByDeparture(profile, n, step, 1 + o.search_px / step, o.departure, o.prior_px)
                                      : std::nullopt;
    if (!e) continue;
    const double s = initial.radius - o.search_px + (*e - 1) * step;
    (flat ? edges : departed).push_back({initial.cx + s * ux, initial.cy + s * uy});
  }
  // Where enough rays have a flat inside (the first tracker's rule holds), those alone: the
  // edge model keeps the annulus of the circle it starts from, and theirs is the least biased
  // (measured on the fixtures' yaw-90 sky: 0.082 px with the departures mixed in).
  std::vector<Point2> all = edges;
  all.insert(all.end(), departed.begin(), departed.end());
  if (edges.size() < std::size_t(std::max(8.0, o.min_fraction * o.rays))) edges.insert(edges.end(), departed.begin(), departed.end());
  if (edges.size() < std::size_t(std::max(8.0, o.min_fraction * o.rays))) {
    fit.why = fmt::format("only {} of {} rays found the ball's edge", edges.size(), o.rays);
    return fit;
  }
  Circle c = GeometricFit(edges, AlgebraicFit(edges));
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<double> res;
    for (const auto& p : edges) res.push_back(std::fabs(std::hypot(p.x - c.cx, p.y - c.cy) - c.r));
    const double sigma = std::max(0.05, 1.4826 * Median(res));
    std::vector<Point2> kept;
    for (std::size_t i = 0; i < edges.size(); ++i)
      if (res[i] <= 3 * sigma) kept.push_back(edges[i]);
    if (kept.size() < 8) break;
    edges.swap(kept);
    c = GeometricFit(edges, c);
  }
  double ss = 0;
  for (const auto& p : edges) {
    const double r = std::hypot(p.x - c.cx, p.y - c.cy) - c.r;
    ss += r * r;
  }
  fit.cx = c.cx;
  fit.cy = c.cy;
  fit.radius = c.r;
  fit.edge_points = int(edges.size());
  // The rays that found the ball's edge: by either rule, on the fitted circle (within 3 of its
  // residuals' sigmas, and a pixel: the departure rule's edges sit a few tenths off on a
  // textured rim, a wrong step pixels off).
  const double tol = std::max(1.0, 3 * std::sqrt(ss / edges.size()));
  for (const auto& p : all) fit.rays_found += std::fabs(std::hypot(p.x - c.cx, p.y - c.cy) - c.r) <= tol;
  fit.rms_px = std::sqrt(ss / edges.size());
  if (!(std::fabs(c.r - initial.radius) < o.search_px) ||
      std::hypot(c.cx - initial.cx, c.cy - initial.cy) > o.search_px) {
    fit.why = fmt::format("the fitted circle (centre {:.1f}, {:.1f}, radius {:.1f}) is too far from "
                          "the expected one", c.cx, c.cy, c.r);
    return fit;
  }
  if (o.edge_model && c.r >= o.edge_model_min_radius_px) {
    EdgeFitOptions eo;
    eo.demosaiced_cfa = o.demosaiced_cfa;
    const EdgeFit edge = FitBallEdge(probe, c.cx, c.cy, c.r, eo);
    if (edge.ok) {
      fit.cx = edge.cx;
      fit.cy = edge.cy;
      fit.radius = edge.radius;
      fit.edge_model = true;
      fit.rim_ratio = edge.rim_ratio;
    }
  }
  fit.found = true;
  return fit;
}

void RepairTrack(std::vector<TrackPoint>& track, int window, double outlier_px) {
  const int n = int(track.size());
  std::vector<bool> good(track.size());
  for (int i = 0; i < n; ++i) {
    good[std::size_t(i)] = track[std::size_t(i)].fit.found;
    if (good[std::size_t(i)]) {
      track[std::size_t(i)].cx = track[std::size_t(i)].fit.cx;
      track[std::size_t(i)].cy = track[std::size_t(i)].fit.cy;
      track[std::size_t(i)].status = "tracked";
    }
  }
  // Outliers against the median of the neighbours (the frame itself excluded).
  std::vector<bool> outlier(track.size(), false);
  for (int i = 0; i < n; ++i) {
    if (!good[std::size_t(i)]) continue;
    std::vector<double> xs, ys;
    for (int j = std::max(0, i - window); j <= std::min(n - 1, i + window); ++j) {
      if (j != i && good[std::size_t(j)]) {
        xs.push_back(track[std::size_t(j)].cx);
        ys.push_back(track[std::size_t(j)].cy);
      }
    }
    if (xs.size() < 2) continue;
    const double mx = Median(xs), my = Median(ys);
    const double d = std::hypot(track[std::size_t(i)].cx - mx, track[std::size_t(i)].cy - my);
    // Neighbours' own spread: the vibration between frames.
    std::vector<double> spread;
    for (std::size_t k = 0; k < xs.size(); ++k) spread.push_back(std::hypot(xs[k] - mx, ys[k] - my));
    if (d > std::max(outlier_px, 6 * 1.4826 * Median(spread))) outlier[std::size_t(i)] = true;
  }
  for (int i = 0; i < n; ++i) {
    if (outlier[std::size_t(i)]) good[std::size_t(i)] = false;
  }
  // Each bad frame: linear interpolation in the frame index between the nearest good frames on
  // either side within the window — exact for a ball drifting steadily, where the neighbours'
  // median (used before) lagged by a frame's motion — else held from the nearest good frame.
  for (int i = 0; i < n; ++i) {
    TrackPoint& t = track[std::size_t(i)];
    if (good[std::size_t(i)]) continue;
    int before = i - 1, after = i + 1;
    while (before >= 0 && !good[std::size_t(before)]) --before;
    while (after < n && !good[std::size_t(after)]) ++after;
    const bool has_before = before >= 0, has_after = after < n;
    if (has_before && has_after && i - before <= window && after - i <= window) {
      const double u = double(i - before) / double(after - before);
      const TrackPoint &a = track[std::size_t(before)], &b = track[std::size_t(after)];
      t.cx = a.cx + u * (b.cx - a.cx);
      t.cy = a.cy + u * (b.cy - a.cy);
      t.status = outlier[std::size_t(i)] ? "outlier" : "interpolated";
    } else if (has_before || has_after) {
      const int j = has_before && (!has_after || i - before <= after - i) ? before : after;
      t.cx = track[std::size_t(j)].cx;
      t.cy = track[std::size_t(j)].cy;
      t.status = outlier[std::size_t(i)] ? "outlier" : "held";
    } else {
      t.status = "held";
    }
  }
}

}  // namespace vbl
