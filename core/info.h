// `vbl info FILE|PATTERN`: what a file holds, for artists and TDs checking a sequence.
// A file: every part's size, windows, channels and types, compression, tiling and levels, every
// attribute (vbl:* JSON pretty-printed) and per-channel min/max/mean with NaN/Inf counts.
// A pattern: one line per frame on disk, each frame checked (its chunk table against the file,
// its pixels against their checksum where vbl wrote one), and the frames missing in the range.
#pragma once

#include <cstdio>
#include <string>

namespace vbl {

struct InfoOptions {
  std::string target;  // file or sequence pattern
  std::string frames;  // for patterns: the range to check (default: first..last on disk)
  bool stats = true;   // per-channel statistics (reads the pixels)
};

// Prints to `out`; returns the number of problems found (missing or unreadable frames).
// Throws vbl::Error for a single file that cannot be read.
int PrintInfo(const InfoOptions& options, std::FILE* out);

}  // namespace vbl
