// The Ceres residual of the probe -> plate colour fit, one correspondence:
//   plate_c - ((M probe)_c + offset_c)^exponent_c,  c = R, G, B
// Parameter blocks: M (9, row-major), offset (3), exponent (3). Header-only so its own test can
// check the automatic Jacobian against finite differences.
#pragma once

#include <ceres/ceres.h>

namespace vbl::calibrate {

struct ColorResidual {
  ColorResidual(const double* probe, const double* plate)
      : p{probe[0], probe[1], probe[2]}, q{plate[0], plate[1], plate[2]} {}

  template <class T>
  bool operator()(const T* m, const T* offset, const T* exponent, T* residual) const {
    for (int c = 0; c < 3; ++c) {
      T v = m[3 * c] * T(p[0]) + m[3 * c + 1] * T(p[1]) + m[3 * c + 2] * T(p[2]) + offset[c];
      // A power of a non-positive value has no derivative: keep the base just above zero.
      if (v < T(1e-9)) v = T(1e-9);
      residual[c] = T(q[c]) - ceres::pow(v, exponent[c]);
    }
    return true;
  }

  static ceres::CostFunction* Create(const double* probe, const double* plate) {
    return new ceres::AutoDiffCostFunction<ColorResidual, 3, 9, 3, 3>(new ColorResidual(probe, plate));
  }

  double p[3], q[3];
};

// The matrix-only residual, plate_c - (M probe)_c: the common case, where the 6 constant offset
// and exponent parameters would only cost derivatives. Linear in M, so its Jacobian is written
// out (d r_c / d M_cj = -probe_j) instead of automatic: a third of the fit's time on 100k
// correspondences.
struct ColorMatrixResidual final : ceres::SizedCostFunction<3, 9> {
  ColorMatrixResidual(const double* probe, const double* plate)
      : p{probe[0], probe[1], probe[2]}, q{plate[0], plate[1], plate[2]} {}

  bool Evaluate(double const* const* parameters, double* residual, double** jacobians) const override {
    const double* m = parameters[0];
    for (int c = 0; c < 3; ++c) {
      residual[c] = q[c] - (m[3 * c] * p[0] + m[3 * c + 1] * p[1] + m[3 * c + 2] * p[2]);
    }
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      double* j = jacobians[0];  // 3 x 9, row-major
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 9; ++k) j[9 * c + k] = (k / 3 == c) ? -p[k % 3] : 0.0;
    }
    return true;
  }

  static ceres::CostFunction* Create(const double* probe, const double* plate) {
    return new ColorMatrixResidual(probe, plate);
  }

  double p[3], q[3];
};

}  // namespace vbl::calibrate
