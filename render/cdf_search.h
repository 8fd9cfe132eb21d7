// Tabulated CDFs inverted many draws at a time, in few dependent cache misses.
//
// A binary search of a 1024-step row reads ~7 cache lines one after another (every level from
// the first to the one whose half-width is a line, each waiting on the last), and on a map whose
// light is spread over many rows most of them miss: that chain was half of a MIS frame's map
// draws (perf, vbl-render 640x360). Here each CDF is a two-level 16-ary tree of cache lines:
// the ends of its 16 blocks (b = ceil(n / 16) steps) in one aligned line, the ends of each
// block's 16 sub-blocks (ceil(b / 16) steps) in another; a draw counts the ends at or below u in
// the first (16 compares, no dependent loads), then in its block's line, then the few entries
// of its sub-block — three dependent lines for n up to 4096 (for n = 1024: 64-step blocks,
// 4-step sub-blocks; past 4096 the sub-block spans more than a line, still exact). The result is exactly the binary search's (the last entry <= u), so a
// stratified set of u stays stratified.
// Header-only, no exceptions or allocation in the search, so a CUDA build can share it.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <vector>

#include "core/math.h"

namespace vbl::render {

// The most draws one Find call makes.
inline constexpr int kCdfBatch = 16;

class CdfTable {
 public:
  // `count` CDFs of n steps each. Write each one's n + 1 entries (0 first, 1 last, non-decreasing)
  // through Entries(i), then call Index().
  void Resize(int n, int count) {
    n_ = std::max(n, 1);
    count_ = std::max(count, 0);
    block_ = (n_ + kEnds - 1) / kEnds;
    sub_ = (block_ + kEnds - 1) / kEnds;
    // 16 blocks and the sub-block reads' overhang past the last block's end (see Find), in lines.
    lines_per_cdf_ = (kEnds * block_ + kEnds) / kEnds;
    entries_.resize(std::size_t(lines_per_cdf_) * count_);
    blocks_.resize(std::size_t(count_));
    subs_.resize(std::size_t(count_) * kEnds);
  }
  int steps() const { return n_; }
  int count() const { return count_; }
  float* Entries(int i) { return entries_[std::size_t(i) * lines_per_cdf_].at; }
  const float* Entries(int i) const { return entries_[std::size_t(i) * lines_per_cdf_].at; }

  // Pads each CDF past its n steps with ones (never at or below a u < 1) and writes its index
  // lines: the ends of its 16 blocks, and of each block's 16 sub-blocks (clipped to the block).
  void Index() {
    for (int i = 0; i < count_; ++i) {
      float* e = Entries(i);
      std::fill(e + n_ + 1, e + kEnds * lines_per_cdf_, 1.0f);
      for (int j = 0; j < kEnds; ++j) {
        blocks_[std::size_t(i)].at[j] = e[(j + 1) * block_];
        Line& sub = subs_[std::size_t(i) * kEnds + std::size_t(j)];
        for (int k = 0; k < kEnds; ++k) sub.at[k] = e[j * block_ + std::min((k + 1) * sub_, block_)];
      }
    }
  }

  // For k < m: the step of CDF which[k] holding u[k] in [0, 1) (the last entry <= u, clamped to
  // the n steps) in step[k], and u's position inside that step, in [0, 1), in remainder[k]. A
  // zero-width step is never returned for a u inside the CDF's range.
  void Find(const int* which, const float* u, int m, int* step, float* remainder) const {
    int at[kCdfBatch];
    const Line* sub[kCdfBatch];
    for (int k = 0; k < m; ++k) VBL_PREFETCH(&blocks_[std::size_t(which[k])]);
    // The block: entries [B, B + block) with e[B] <= u < e[B + block].
    for (int k = 0; k < m; ++k) {
      const int c = CountEnds(blocks_[std::size_t(which[k])], u[k]);
      at[k] = c * block_;
      sub[k] = &subs_[std::size_t(which[k]) * kEnds + std::size_t(c)];
      VBL_PREFETCH(sub[k]);
    }
    // The sub-block inside it: [S, S + sub) with e[S] <= u (its end is at or past u's step).
    for (int k = 0; k < m; ++k) {
      at[k] += CountEnds(*sub[k], u[k]) * sub_;
      VBL_PREFETCH(Entries(which[k]) + at[k]);
    }
    // The step inside the sub-block: its entries after the first that are <= u. Entries past the
    // block's end are >= it, so > u, and the padding keeps the read inside the CDF's lines.
    for (int k = 0; k < m; ++k) {
      const float* e = Entries(which[k]);
      int c = 0;  // not clamped like an index line's count: a sub-block has more than 16 steps past n = 4096
      for (int j = 1; j < sub_; ++j) c += e[at[k] + j] <= u[k];
      const int i = std::min(at[k] + c, n_ - 1);
      const float width = e[i + 1] - e[i];
      remainder[k] = width > 0 ? std::clamp((u[k] - e[i]) / width, 0.0f, 0.99999994f) : 0.5f;
      step[k] = i;
    }
  }

 private:
  static constexpr int kEnds = 16;  // an index line: 16 floats, one cache line
  struct alignas(64) Line {
    float at[kEnds];
  };
  // How many of an index line's ends are <= u: at most 15 (16 only for a u >= 1, outside the
  // contract, and clamped so that the next read stays inside the CDF).
  static int CountEnds(const Line& line, float u) {
#if defined(__GNUC__) && !defined(__CUDACC__)
    // Four 4-wide compares (each true lane is -1) summed, then across the lanes: 11 instructions
    // where the scalar loop was 32 in one serial chain of carries (3 of every 4 draws' lines).
    typedef float Float4 __attribute__((vector_size(16)));
    typedef int Int4 __attribute__((vector_size(16)));
    Float4 v[4];
    std::memcpy(v, line.at, sizeof v);
    const Float4 uu = {u, u, u, u};
    const Int4 sum = (v[0] <= uu) + (v[1] <= uu) + (v[2] <= uu) + (v[3] <= uu);
    const int c = -(sum[0] + sum[1] + sum[2] + sum[3]);
#else
    int c = 0;
    for (int j = 0; j < kEnds; ++j) c += line.at[j] <= u;
#endif
    return std::min(c, kEnds - 1);
  }
  int n_ = 1, count_ = 0, block_ = 1, sub_ = 1, lines_per_cdf_ = 1;
  std::vector<Line> entries_;  // each CDF starts on a line
  std::vector<Line> blocks_;   // CDF i's 16 block ends
  std::vector<Line> subs_;     // CDF i's block j's 16 sub-block ends, at i * 16 + j
};

}  // namespace vbl::render
