// 3x3 matrices in double: rotations between frames (probe camera -> world) and homographies
// between sensors. Header-only, no exceptions, so CUDA code can include it.
#pragma once

#include <cmath>
#include <vector>

#include "core/math.h"

namespace vbl {

struct Mat3 {
  double m[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};

  VBL_HD static Mat3 Identity() { return Mat3{}; }
  VBL_HD static Mat3 FromRowMajor(const double* v) {
    Mat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r.m[i][j] = v[3 * i + j];
    return r;
  }
  VBL_HD double operator()(int i, int j) const { return m[i][j]; }
};

VBL_HD inline Mat3 operator*(const Mat3& a, const Mat3& b) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += a.m[i][k] * b.m[k][j];
      r.m[i][j] = s;
    }
  return r;
}

VBL_HD inline Vec3 operator*(const Mat3& a, Vec3 v) {
  return {float(a.m[0][0] * v.x + a.m[0][1] * v.y + a.m[0][2] * v.z),
          float(a.m[1][0] * v.x + a.m[1][1] * v.y + a.m[1][2] * v.z),
          float(a.m[2][0] * v.x + a.m[2][1] * v.y + a.m[2][2] * v.z)};
}

VBL_HD inline Mat3 Transpose(const Mat3& a) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[i][j] = a.m[j][i];
  return r;
}

VBL_HD inline double Determinant(const Mat3& a) {
  return a.m[0][0] * (a.m[1][1] * a.m[2][2] - a.m[1][2] * a.m[2][1]) -
         a.m[0][1] * (a.m[1][0] * a.m[2][2] - a.m[1][2] * a.m[2][0]) +
         a.m[0][2] * (a.m[1][0] * a.m[2][1] - a.m[1][1] * a.m[2][0]);
}

// Inverse by cofactors; the caller checks Determinant() for singular matrices.
VBL_HD inline Mat3 Inverse(const Mat3& a) {
  const double d = Determinant(a);
  const double inv = d != 0 ? 1.0 / d : 0.0;
  Mat3 r;
  r.m[0][0] = (a.m[1][1] * a.m[2][2] - a.m[1][2] * a.m[2][1]) * inv;
  r.m[0][1] = (a.m[0][2] * a.m[2][1] - a.m[0][1] * a.m[2][2]) * inv;
  r.m[0][2] = (a.m[0][1] * a.m[1][2] - a.m[0][2] * a.m[1][1]) * inv;
  r.m[1][0] = (a.m[1][2] * a.m[2][0] - a.m[1][0] * a.m[2][2]) * inv;
  r.m[1][1] = (a.m[0][0] * a.m[2][2] - a.m[0][2] * a.m[2][0]) * inv;
  r.m[1][2] = (a.m[0][2] * a.m[1][0] - a.m[0][0] * a.m[1][2]) * inv;
  r.m[2][0] = (a.m[1][0] * a.m[2][1] - a.m[1][1] * a.m[2][0]) * inv;
  r.m[2][1] = (a.m[0][1] * a.m[2][0] - a.m[0][0] * a.m[2][1]) * inv;
  r.m[2][2] = (a.m[0][0] * a.m[1][1] - a.m[0][1] * a.m[1][0]) * inv;
  return r;
}

// Rotations by an angle in radians about the world axes (right-handed).
VBL_HD inline Mat3 RotationX(double a) {
  Mat3 r;
  r.m[1][1] = std::cos(a); r.m[1][2] = -std::sin(a);
  r.m[2][1] = std::sin(a); r.m[2][2] = std::cos(a);
  return r;
}
VBL_HD inline Mat3 RotationY(double a) {
  Mat3 r;
  r.m[0][0] = std::cos(a); r.m[0][2] = std::sin(a);
  r.m[2][0] = -std::sin(a); r.m[2][2] = std::cos(a);
  return r;
}
VBL_HD inline Mat3 RotationZ(double a) {
  Mat3 r;
  r.m[0][0] = std::cos(a); r.m[0][1] = -std::sin(a);
  r.m[1][0] = std::sin(a); r.m[1][1] = std::cos(a);
  return r;
}

// A homography applied to an image point (x, y): (x', y') = (H [x y 1]^T) dehomogenised.
struct Point2 {
  double x = 0, y = 0;
};
VBL_HD inline Point2 ApplyHomography(const Mat3& h, double x, double y) {
  const double w = h.m[2][0] * x + h.m[2][1] * y + h.m[2][2];
  const double iw = w != 0 ? 1.0 / w : 0.0;
  return {(h.m[0][0] * x + h.m[0][1] * y + h.m[0][2]) * iw,
          (h.m[1][0] * x + h.m[1][1] * y + h.m[1][2]) * iw};
}

// The matrix row by row (the files' layout); FromRowMajor's inverse.
// The angle of a rotation matrix, in radians: atan2 of its sine (from the skew part) and cosine
// (from the trace), accurate for small angles where acos of the trace alone loses half the digits.
VBL_HD inline double RotationAngle(const Mat3& r) {
  const double c = (r.m[0][0] + r.m[1][1] + r.m[2][2] - 1) / 2;
  const double x = r.m[2][1] - r.m[1][2], y = r.m[0][2] - r.m[2][0], z = r.m[1][0] - r.m[0][1];
  return std::atan2(0.5 * std::sqrt(x * x + y * y + z * z), c);
}

inline std::vector<double> RowMajor(const Mat3& m) {
  std::vector<double> v;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) v.push_back(m.m[i][j]);
  return v;
}

}  // namespace vbl
