#include "core/raw_format.h"

#include <algorithm>

#include "core/bayer.h"
#include "core/error.h"

namespace vbl {

RawFormat RawFormatOf(const ExrPartInfo& part, const std::string& path) {
  RawFormat f;
  for (const AttributeText& a : part.attributes) {
    if (a.name == "vbl:cfa") {
      const auto& known = BayerPatterns();
      if (std::find(known.begin(), known.end(), a.value) == known.end()) Fail("{}: vbl:cfa \"{}\" is not a Bayer pattern", path, a.value);
      f.cfa = a.value;
    } else if (a.name == "vbl:bits") {
      int bits = 0;
      try {
        bits = std::stoi(a.value);
      } catch (const std::exception&) {
      }
      if (bits < 8 || bits > 32) Fail("{}: vbl:bits \"{}\" is not a bit depth (8 to 32)", path, a.value);
      f.bits = bits;
    }
  }
  return f;
}

void CheckRawFormat(const RawFormat& frame, const RigCalibration& rig, const std::string& path, int frame_number,
                    const std::string& rig_file) {
  if (!frame.cfa.empty() && frame.cfa != rig.cfa) {
    Fail("{}: frame {}: the frame's CFA is {} (vbl:cfa) but {} says {}", path, frame_number, frame.cfa, rig_file, rig.cfa);
  }
  if (frame.bits != 0 && frame.bits != rig.bits) {
    Fail("{}: frame {}: the frame is {}-bit (vbl:bits) but {} says {}", path, frame_number, frame.bits, rig_file, rig.bits);
  }
}

}  // namespace vbl
