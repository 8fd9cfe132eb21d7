// Mirror-ball geometry (ALGORITHMS.md §9), the one implementation fixtures and preprocess share.
//
// Image: x right, y down, pixel centres at integer + 0.5; the ball's centre (cx, cy) and radius r
// in pixels. Probe camera frame: +x right, +y up, +z toward the camera; the ball's centre is the
// origin and its radius 1. The rig pose (probe.json) rotates probe-frame directions into the world.
//
// Orthographic camera: unit-disc coordinates (x, y) = ((px - cx)/r, -(py - cy)/r), normal
// n = (x, y, sqrt(1 - x^2 - y^2)), reflected direction r = (2x n_z, 2y n_z, 2n_z^2 - 1); inverse
// (x, y) = (r_x, r_y) / sqrt(2 (1 + r_z)). The disc centre reflects +z (toward the camera), the
// rim reflects -z (the hidden direction behind the ball).
// Perspective camera at distance d (in ball radii) on the +z axis: each pixel's ray from the
// pinhole is intersected with the sphere and reflected; the focal length makes the ball's
// silhouette a circle of radius r: f = r sqrt(d^2 - 1).
#pragma once

#include <cmath>

#include "core/mat3.h"
#include "core/math.h"

namespace vbl {

struct MirrorBall {
  double cx = 0, cy = 0;  // centre in pixels
  double radius = 1;      // silhouette radius in pixels
  double distance = 0;    // camera distance in ball radii; 0 = orthographic

  bool orthographic() const { return distance <= 0; }
};

struct BallRay {
  bool on_ball = false;  // false: the pixel sees past the ball (direction = the camera ray)
  Vec3 direction;        // unit, probe frame
};

// The direction pixel position (px, py) sees, in the probe frame.
VBL_HD inline BallRay TraceBall(const MirrorBall& ball, double px, double py) {
  BallRay out;
  if (ball.orthographic()) {
    const double x = (px - ball.cx) / ball.radius;
    const double y = -(py - ball.cy) / ball.radius;
    const double rr = x * x + y * y;
    if (rr >= 1.0) {
      out.direction = {0, 0, -1};
      return out;
    }
    const double nz = std::sqrt(1.0 - rr);
    out.on_ball = true;
    out.direction = {float(2 * x * nz), float(2 * y * nz), float(2 * nz * nz - 1)};
    return out;
  }
  const double d = ball.distance;
  const double f = ball.radius * std::sqrt(d * d - 1.0);
  double vx = (px - ball.cx) / f, vy = -(py - ball.cy) / f, vz = -1.0;
  const double len = std::sqrt(vx * vx + vy * vy + vz * vz);
  vx /= len; vy /= len; vz /= len;
  // Ray o + t v with o = (0, 0, d) against the unit sphere.
  const double b = d * vz;
  const double disc = b * b - (d * d - 1.0);
  if (disc < 0) {
    out.direction = {float(vx), float(vy), float(vz)};
    return out;
  }
  const double t = -b - std::sqrt(disc);
  const double nx = t * vx, ny = t * vy, nz = d + t * vz;  // hit point = normal
  const double dn = vx * nx + vy * ny + vz * nz;
  out.on_ball = true;
  out.direction = {float(vx - 2 * dn * nx), float(vy - 2 * dn * ny), float(vz - 2 * dn * nz)};
  return out;
}

// Orthographic inverse: the pixel position on the ball that reflects probe-frame direction r
// (unit). Directions at r = -z map to the rim.
VBL_HD inline Point2 OrthographicBallPixel(const MirrorBall& ball, Vec3 r) {
  const double s = std::sqrt(std::fmax(2.0 * (1.0 + r.z), 1e-300));
  return {ball.cx + ball.radius * r.x / s, ball.cy - ball.radius * r.y / s};
}

// Perspective inverse: the pixel position that reflects probe-frame direction r (unit). The
// normal lies in the plane of the camera axis and r; its angle gamma from +z is found by
// bisection (the reflected angle grows monotonically with gamma up to the silhouette,
// cos(gamma_max) = 1/d). Directions the camera cannot see map to the silhouette.
VBL_HD inline Point2 PerspectiveBallPixel(const MirrorBall& ball, Vec3 r) {
  const double d = ball.distance;
  const double rho = std::acos(std::fmin(1.0, std::fmax(-1.0, double(r.z))));
  const double rxy = std::sqrt(double(r.x) * r.x + double(r.y) * r.y);
  const double cphi = rxy > 0 ? r.x / rxy : 1.0, sphi = rxy > 0 ? r.y / rxy : 0.0;
  double lo = 0, hi = std::acos(1.0 / d);
  for (int i = 0; i < 48; ++i) {
    const double g = 0.5 * (lo + hi);
    // Normal n = (sin g, 0, cos g) in the (rho) plane; view v from the camera (0, 0, d) to n.
    const double nx = std::sin(g), nz = std::cos(g);
    double vx = nx, vz = nz - d;
    const double vl = std::sqrt(vx * vx + vz * vz);
    vx /= vl; vz /= vl;
    const double dn = vx * nx + vz * nz;
    const double rz = vz - 2 * dn * nz;  // reflected direction's z
    const double angle = std::acos(std::fmin(1.0, std::fmax(-1.0, rz)));
    if (angle < rho) lo = g; else hi = g;
  }
  const double g = 0.5 * (lo + hi);
  const double nx = std::sin(g), nz = std::cos(g);
  const double f = ball.radius * std::sqrt(d * d - 1.0);
  const double x = f * nx / (d - nz);
  return {ball.cx + x * cphi, ball.cy - x * sphi};
}

// The pixel position reflecting r, for either camera model.
VBL_HD inline Point2 BallPixel(const MirrorBall& ball, Vec3 r) {
  return ball.orthographic() ? OrthographicBallPixel(ball, r) : PerspectiveBallPixel(ball, r);
}

// Half-angle of the cone around -z (behind the ball) that a camera at `distance` radii cannot
// see: arcsin(1/d); 0 for the orthographic model (only the exact -z direction is lost).
inline double HiddenConeHalfAngle(double distance) {
  return distance > 1 ? std::asin(1.0 / distance) : 0.0;
}

}  // namespace vbl
