// The four Bayer colour-filter layouts, named by their top-left 2 x 2 cell read row by row
// ("RGGB": red at (0, 0), greens at (1, 0) and (0, 1), blue at (1, 1)). One list for every
// reader of a `cfa` field: the rig file, fixture parameters, the merge and the edge model.
#pragma once

#include <string>
#include <vector>

namespace vbl {

inline const std::vector<std::string>& BayerPatterns() {
  static const std::vector<std::string> patterns = {"RGGB", "BGGR", "GRBG", "GBRG"};
  return patterns;
}

inline bool IsBayerPattern(const std::string& cfa) {
  for (const std::string& p : BayerPatterns())
    if (cfa == p) return true;
  return false;
}

// The colour (0 red, 1 green, 2 blue) of site (x, y) of a valid pattern; x, y >= 0.
inline int BayerChannel(const std::string& cfa, int x, int y) {
  const char c = cfa[std::size_t(((y & 1) << 1) | (x & 1))];
  return c == 'R' ? 0 : c == 'G' ? 1 : 2;
}

}  // namespace vbl
