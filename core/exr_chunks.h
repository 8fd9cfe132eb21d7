// What an EXR file can hold, checked before anything is decoded: every chunk of a part's offset
// table points inside the file, holds the lines (or tile) it should, is not empty, and is not
// smaller than its compression can make the pixels it claims. A header of a few hundred bytes
// that declares gigapixels, a garbage offset table, a chunk of size 0 or a 100-megapixel line
// stored in 8 bytes is refused here, in milliseconds, instead of costing gigabytes in the
// decoder or reading as zeros (OpenEXR's C++ reader rebuilds a broken offset table by scanning
// and fills what it cannot find with zeros, so it cannot be relied on to say a file is damaged).
//
// Reads only the offset table and each chunk's few-byte leader, through OpenEXRCore (the C API
// of OpenEXR 3.1) with its chunk-table reconstruction turned off.
#pragma once

#include <cstdint>
#include <string>

namespace vbl {

struct ExrChunkSummary {
  std::int64_t chunks = 0;
  std::uint64_t packed_bytes = 0;    // as stored
  std::uint64_t unpacked_bytes = 0;  // what decoding them produces (the file's own sample types)
};

// Parses every header of the file with OpenEXRCore, whose parser bounds what a header may make
// it allocate; returns the part count. OpenEXR's C++ reader, given first a damaged header found
// by fuzz/exr_fuzz, spent 5 s and 1.7 GB before its own error, so this runs before it.
int CheckExrHeaders(const std::string& path);

// Throws vbl::Error "<path>: part P: chunk C (...): <what is wrong>". Scanline and tiled parts
// (tiled: level 0, the one the reader decodes); deep parts are the reader's to refuse.
ExrChunkSummary CheckExrChunks(const std::string& path, int part);

// The most a lossless or lossy EXR codec can expand stored bytes by (a constant image being the
// worst case), with a margin; from bench-free arithmetic on each codec's format (see the .cc).
double MaxExpansion(int exr_compression);

}  // namespace vbl
