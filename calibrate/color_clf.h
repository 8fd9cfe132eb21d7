// The colour fit as an OpenColorIO file: calib/color.clf (Academy / ASC Common LUT Format 3),
// the probe camera's native RGB to linear Rec.709 — the fit's matrix, offset and exponents, then
// the working space's own matrix to linear Rec.709 where the working space is another. vbl's OCIO
// config defines "vbl - camera native" through it (core/ocio/config.ocio, found by $VBL_CALIB),
// so a compositor given vbl's config reads the merged probe frames as vbl does.
#pragma once

#include <string>

#include "core/calibration_files.h"

namespace vbl::calibrate {

// Writes the file atomically; Error naming it when the working space is not linear.
void WriteColorClf(const std::string& path, const ColorTransform& fit);

}  // namespace vbl::calibrate
