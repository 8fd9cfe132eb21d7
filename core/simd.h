// Which vector widths of the kernels compiled once per width (core/simd_lanes.inc) this CPU
// runs, and picking one.
#pragma once

#include <string>
#include <vector>

namespace vbl {

// 1 (scalar) and 4 (SSE2, every x86-64) first, then 8 with AVX2 + FMA, 16 with AVX-512
// (F, VL, DQ, BW).
std::vector<int> VectorWidths();

// `requested` resolved: 0 the widest this CPU runs; otherwise one of VectorWidths(), or a
// vbl::Error naming `what` and the widths there are.
int PickVectorWidth(int requested, const std::string& what);

}  // namespace vbl
