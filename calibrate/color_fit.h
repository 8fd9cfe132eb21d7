// The probe -> plate colour transform (ALGORITHMS.md §10): corresponding pixels of the
// lat-long map (the part the plate camera sees, looked up along each plate pixel's ray) and the
// plate, a robust Ceres fit of a 3x3 matrix (optionally offset and exponent), and a report.
#pragma once

#include <string>
#include <vector>

#include "core/calibration_files.h"
#include "core/image.h"

namespace vbl::calibrate {

struct Correspondence {
  double probe[3];
  double plate[3];
};

struct CorrespondenceOptions {
  int step_px = 2;             // sample every step-th plate pixel
  double min_luminance = 0.01; // darker plate pixels are noise-dominated
  double clip_level = 0.95;    // fraction of the plate's maximum above which a pixel may be clipped
  double max_gradient = 0.25;  // relative change to neighbours (edges, misaligned structure)
  // Each correspondence averages the map and the plate over the same patch of directions,
  // env_flat_deg either side of the ray (5 x 5 samples; ~6 texels of a 2048-wide map, a few
  // probe pixels; 0: single rays), and is left out where the map's two sides
  // (left/right, top/bottom) differ by more than max_env_variation of its mean (color_fit.cc
  // PatchCorrespondence says why).
  double env_flat_deg = 1.0;
  double max_env_variation = 0.1;
  // Rays below this elevation are left out: near the camera the ground is local geometry, not
  // the distant environment the map holds (parallax), so it does not correspond.
  double min_elevation_deg = 2;
};

// Correspondences between one plate frame and the lat-long map of the same frame.
std::vector<Correspondence> CollectCorrespondences(ImageView<const float> plate,
                                                   ImageView<const float> env,
                                                   const CameraCalibration& camera,
                                                   const CorrespondenceOptions& options);

enum class RobustLoss { kNone, kHuber, kCauchy };
RobustLoss ParseLoss(const std::string& name);

struct ColorFitOptions {
  RobustLoss loss = RobustLoss::kCauchy;
  double loss_scale = 0.05;  // relative: residuals are scaled by the plate's mean level
  bool fit_offset = false;
  bool fit_exponent = false;
  int threads = 2;
  double holdout_fraction = 0.1;  // every n-th correspondence is kept out for the ΔE report
};

struct ColorFitReport {
  int correspondences = 0, held_out = 0;
  double rms_residual = 0;       // on the fitted set, plate units
  double median_residual = 0;
  double delta_e_median = 0, delta_e_p95 = 0;  // CIEDE2000 on the held-out set
  double condition_number = 0;   // of the probe colours' normal matrix
  double seconds = 0;
  std::string summary;           // Ceres' brief report
};

// Throws vbl::Error for too few correspondences (< 30) or a near-singular fit (condition
// number of the probe colours above 1e8: they do not span three colours).
ColorTransform FitColor(const std::vector<Correspondence>& data, const ColorFitOptions& options,
                        ColorFitReport* report);

// Closed-form least squares of the matrix alone (Eigen): the peer the robust fit is benchmarked
// against.
ColorTransform FitColorLeastSquares(const std::vector<Correspondence>& data);

// CIEDE2000 between two linear Rec.709 colours, both scaled so that `white` maps to Y = 1.
double DeltaE2000(const double* rgb_a, const double* rgb_b, double white);
// CIEDE2000 between two CIELAB colours (Sharma, Wu, Dalal 2005).
double DeltaE2000Lab(const double* lab_a, const double* lab_b);

}  // namespace vbl::calibrate
