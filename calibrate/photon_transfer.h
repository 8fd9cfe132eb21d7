// Sensor noise calibration by photon transfer (EMVA 1288), from capped-lens (dark) frames and flat
// fields at several levels, two frames each:
//   black level b = mean of the dark frames;
//   temporal variance of a level = 1/2 Var(y_A - y_B) over its frame pair (fixed-pattern noise
//   cancels);
//   gain K (DN/e-) = slope of (var_y - var_dark) against (mean_y - b), by least squares over the
//   levels below saturation;
//   read noise (e-) = sqrt(var_dark - 1/12) / K (1/12: the quantisation's own variance).
// Saturation: the largest value that three or more pixels of a frame share exactly (a pile-up at the
// clip), over the flats and `extra` frames (the ball, which holds the sun); otherwise 2^bits - 1.
#pragma once

#include <string>
#include <vector>

#include "core/image.h"

namespace vbl::calibrate {

struct FramePair {
  ImageU32 a, b;
};

struct PhotonTransferLevel {
  double mean_dn = 0;      // over both frames
  double temporal_var = 0; // DN^2
  bool used = false;       // below saturation, in the fit
};

struct PhotonTransfer {
  double black_level_dn = 0;
  double dark_var = 0;
  double gain_dn_per_e = 0;
  double read_noise_e = 0;
  double saturation_dn = 0;
  double fit_rms = 0;  // relative residual of the variance line
  std::vector<PhotonTransferLevel> levels;
};

// Throws vbl::Error (naming `sensor`) for fewer than two usable levels, frames of different
// sizes or a non-positive slope.
PhotonTransfer FitPhotonTransfer(const std::string& sensor, const std::vector<ImageU32>& darks,
                                 const std::vector<FramePair>& flats,
                                 const std::vector<const ImageU32*>& extra, int bits);

}  // namespace vbl::calibrate
