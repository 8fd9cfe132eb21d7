#include "core/raw_format.h"

#include <algorithm>
#include <cctype>
#include <utility>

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

RawFormat RawFormatOfPixelFormat(const std::string& name) {
  RawFormat f;
  static const std::pair<const char*, const char*> kBayer[] = {{"BayerRG", "RGGB"}, {"BayerGR", "GRBG"}, {"BayerGB", "GBRG"}, {"BayerBG", "BGGR"}};
  std::string rest;
  for (const auto& [prefix, cfa] : kBayer) {
    if (name.rfind(prefix, 0) == 0) {
      f.cfa = cfa;
      rest = name.substr(std::string(prefix).size());
    }
  }
  if (f.cfa.empty()) {
    if (name.rfind("Mono", 0) != 0) return {};
    rest = name.substr(4);
  }
  std::size_t digits = 0;
  while (digits < rest.size() && std::isdigit(static_cast<unsigned char>(rest[digits]))) ++digits;
  const int bits = digits > 0 && digits <= 2 ? std::stoi(rest.substr(0, digits)) : 0;
  f.bits = bits >= 8 && bits <= 32 ? bits : 0;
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
