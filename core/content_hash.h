// Content hashes of input files, for vbl:inputs and the up-to-date check. XXH3-64 (libxxhash):
// ~30 GB/s, so hashing a frame's inputs costs far less than reading them.
#pragma once

#include <string>
#include <string_view>

namespace vbl {

// "xxh3:<16 hex digits>" of the file's bytes. Throws vbl::Error if it cannot be read.
std::string HashFile(const std::string& path);
// The same for bytes in memory (options, calibration JSON).
std::string HashBytes(std::string_view bytes);

}  // namespace vbl
