// How far a recovered lat-long map is from the truth: what the tests and bench/preprocess report.
// Errors are solid-angle weighted and measured at the truth's resolution (the map is box-averaged
// down to it first), leaving out:
//  - the hidden cone (texels closer than `exclude_rad` to the axis behind the ball);
//  - texels within 2 of a light above 10 (the sky is ~1) (the sun, the lights): resampling a near-delta source
//    spreads it over its neighbours, which per-texel errors exaggerate (its energy is compared
//    separately, SourceEnergyRatio);
//  - the polar caps (|y| > 0.985): the fixtures' world is the truth map's bilinear interpolant,
//    singular at the poles.
#pragma once

#include "core/calibration_files.h"
#include "core/image.h"

namespace vbl::preprocess {

struct LatLongError {
  double rmse = 0;     // sqrt(sum w d^2 / sum w)
  double rel_err = 0;  // sqrt(sum w d^2 / sum w t^2)
};

// `map` may be any integer multiple of the truth's size.
LatLongError CompareToTruth(const ImageF& map, const ImageF& truth, const ProbeCalibration& cal,
                            double exclude_rad);

// Solid-angle weighted box average of a lat-long map by an integer factor.
ImageF DownsampleLatLong(const ImageF& map, int factor);

// Integral (green channel) of `map` over the cap of `radius_rad` around `direction`, over the
// same integral of `truth`.
double SourceEnergyRatio(const ImageF& map, const ImageF& truth, Vec3 direction, double radius_rad);

}  // namespace vbl::preprocess
