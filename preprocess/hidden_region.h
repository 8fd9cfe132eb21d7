// The part of a lat-long map the mirror ball cannot show well: the cone behind the ball (the rim,
// where directions crowd into less than a pixel) and, optionally, the camera and operator
// reflected at the ball's centre. Those directions get a blur that grows smoothly toward the
// cone's axis, so the map stays plausible there instead of showing streaks.
//
// Cone half-angle by default: arcsin(1/d) for a camera at d ball radii (the geometric blind
// spot), plus sqrt(8/r) for a ball of r pixels (directions closer than that to the back reach
// the image as a ring under one pixel wide). Blur: a pyramid of the map, 2x box per level; at
// angle a from the axis the level is max_level inside the cone and falls to 0 across a blend
// band of blend_deg with a smoothstep; levels are read bilinearly (wrapping in longitude) and
// blended between levels.
#pragma once

#include "core/calibration_files.h"
#include "core/image.h"
#include "core/mat3.h"

namespace vbl::preprocess {

struct HiddenRegionOptions {
  double cone_deg = -1;       // < 0: from the geometry (above)
  double blend_deg = -1;      // < 0: the cone's own size
  int max_level = 6;          // 2^6 = 64x downsampled inside the cone
  double camera_mask_deg = 0; // > 0: also blur this cone around the camera direction
};

// The cone half-angle (degrees) the defaults give for a calibration.
double DefaultHiddenConeDeg(const ProbeCalibration& calibration);

// Blurs `env` (a lat-long map, 3 channels) in place; returns the number of texels changed.
long BlurHiddenRegion(ImageView<float> env, const ProbeCalibration& calibration,
                      const HiddenRegionOptions& options);

// The angle (radians) of a world direction from the hidden axis (behind the ball).
double AngleFromHiddenAxis(const ProbeCalibration& calibration, Vec3 world_direction);

}  // namespace vbl::preprocess
