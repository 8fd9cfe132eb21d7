// OpenCV's demosaicing code for one of our CFA names (core/bayer.h), for the peers that the
// benchmarks and tests run beside the project's own demosaicing.
//
// OpenCV names a Bayer layout by the second row's second and third sites, not by the top-left
// 2 x 2 cell as we (and the rig file, dcraw and V4L2) do: our RGGB is its "BG", BGGR its "RG",
// GRBG its "GB" and GBRG its "GR". Passing COLOR_BayerRG2RGB for an RGGB mosaic swaps red and
// blue, which is what made the OpenCV rows of bench_capture_merge wrong before this helper.
#pragma once

#include <opencv2/imgproc.hpp>

#include <string>

#include "core/bayer.h"
#include "core/error.h"

namespace vbl::bench {

// cv::cvtColor code that turns a one-channel mosaic with layout `cfa` into RGB (channel 0 red).
inline int OpenCvBayerToRgb(const std::string& cfa) {
  if (cfa == "RGGB") return cv::COLOR_BayerBG2RGB;
  if (cfa == "BGGR") return cv::COLOR_BayerRG2RGB;
  if (cfa == "GRBG") return cv::COLOR_BayerGB2RGB;
  if (cfa == "GBRG") return cv::COLOR_BayerGR2RGB;
  Fail("'{}' is not a Bayer pattern (RGGB, BGGR, GRBG, GBRG)", cfa);
}

}  // namespace vbl::bench
