// A checksum of the pixels vbl writes, stored with them (the `vbl:checksum` attribute) and
// checked when they are read back: OpenEXR's lossless codecs carry no checksum of their own, so
// a bit flipped in a PIZ chunk decodes to plausible-looking garbage (values of 1e37 in a probe)
// without any error. Files from other tools have no such attribute and get only the structural
// checks (core/exr_chunks.h); lossy codecs (B44, DWA) do not round-trip, so none is written.
//
// Value: "xxh3-rows <type> <channels> <16 hex digits>", e.g. "xxh3-rows half R,G,B 0123...":
// XXH3-64 of the array of each row's XXH3-64, a row being its samples in the file's sample type
// (half, float or uint32), channels interleaved in the listed order. Rows hash in parallel.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace vbl {

inline constexpr const char* kChecksumAttribute = "vbl:checksum";

// XXH3-64 of `bytes` bytes.
std::uint64_t Hash64(const void* data, std::size_t bytes);
// The row tree: row_hash(y) for y in [0, rows), combined in order.
std::uint64_t HashRows(int rows, const std::function<std::uint64_t(int)>& row_hash);

struct PixelChecksum {
  std::string type;  // half, float, uint
  std::vector<std::string> channels;
  std::uint64_t hash = 0;
  std::string Text() const;
};
// nullopt where the text is not a checksum of this form.
std::optional<PixelChecksum> ParsePixelChecksum(const std::string& text);

}  // namespace vbl
