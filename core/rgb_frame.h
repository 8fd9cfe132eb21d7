// One RGB frame of an input sequence (a lat-long map, a plate), in any format vbl reads as
// `vbl info` does — EXR through OpenEXR, Radiance .hdr, PNG, JPEG, TIFF through OpenImageIO —
// converted to the working space from its colour space (core/color_space.h InputColorSpace),
// its NaN / Inf replaced, counted and checked (core/sanitize.h CheckInputFrame).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/exr_metadata.h"
#include "core/image.h"
#include "core/sanitize.h"

namespace vbl {

struct RgbFrame {
  ImageF pixels;  // 3 channels, working space
  SanitizeCounts replaced;
  std::vector<AttributeText> attributes;  // an EXR's header (for carrying the plate's metadata)
  std::string color_space;                // what it was converted from
};

// check(width, height, has_rgb) runs before the pixels are decoded where the format allows
// (EXR headers), else after; it throws to refuse the frame. given_space: an option naming the
// file's colour space, empty for its own or its format's. A file's own space that cannot be
// converted here ("vbl - camera native" without $VBL_CALIB's color.clf: the maps of a take not
// yet colour-calibrated) is taken as the working space, said once. convert = false keeps the
// values as they are (the colour fit's camera-native maps).
RgbFrame ReadRgbFrame(const std::string& path, int frame, const std::function<void(int, int, bool)>& check,
                      const std::string& given_space = "", bool convert = true);

}  // namespace vbl
