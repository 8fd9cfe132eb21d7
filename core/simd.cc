#include "core/simd.h"

#include <fmt/ranges.h>

#include <algorithm>

#include "core/error.h"

namespace vbl {

std::vector<int> VectorWidths() {
  std::vector<int> widths = {1, 4};
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) widths.push_back(8);
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq") &&
      __builtin_cpu_supports("avx512bw")) {
    widths.push_back(16);
  }
  return widths;
}

int PickVectorWidth(int requested, const std::string& what) {
  const std::vector<int> widths = VectorWidths();
  if (requested == 0) return widths.back();
  if (std::find(widths.begin(), widths.end(), requested) == widths.end()) {
    Fail("{}: {} lanes is not one of this CPU's {}", what, requested, fmt::join(widths, ", "));
  }
  return requested;
}

}  // namespace vbl
