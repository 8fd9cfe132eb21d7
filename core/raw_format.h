// What a raw frame says of its own format: the CFA pattern (vbl:cfa, "RGGB") and the bit depth
// (vbl:bits), as vbl-fixture writes them and a camera's PixelFormat gives them (BayerRG12 ->
// RGGB, 12 bits). The rig file must agree with its frames: a frame that disagrees is refused
// with a line naming both, never read with the rig's guess.
#pragma once

#include <string>

#include "core/calibration_files.h"
#include "core/exr_read.h"

namespace vbl {

struct RawFormat {
  std::string cfa;  // empty: the frame does not say
  int bits = 0;     // 0: the frame does not say
};

// From the part's vbl:cfa and vbl:bits; a value there that is not a CFA pattern or a bit depth
// (8 to 32) is an error naming `path`.
RawFormat RawFormatOf(const ExrPartInfo& part, const std::string& path);

// From a GenICam pixel format name (PFNC: "BayerRG12" -> RGGB, 12 bits; "BayerGB10p" -> GBRG,
// 10; "Mono16" -> no CFA, 16); an unknown name says nothing.
RawFormat RawFormatOfPixelFormat(const std::string& name);

// Throws when `frame` states a CFA or bit depth other than the rig file's.
void CheckRawFormat(const RawFormat& frame, const RigCalibration& rig, const std::string& path, int frame_number,
                    const std::string& rig_file);

}  // namespace vbl
