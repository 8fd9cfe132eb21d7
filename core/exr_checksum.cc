#include "core/exr_checksum.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <tbb/parallel_for.h>
#include <xxhash.h>

#include <sstream>

namespace vbl {

std::uint64_t Hash64(const void* data, std::size_t bytes) { return XXH3_64bits(data, bytes); }

std::uint64_t HashRows(int rows, const std::function<std::uint64_t(int)>& row_hash) {
  std::vector<std::uint64_t> hashes(std::size_t(std::max(rows, 0)));
  tbb::parallel_for(0, rows, [&](int y) { hashes[std::size_t(y)] = row_hash(y); });
  return Hash64(hashes.data(), hashes.size() * sizeof(std::uint64_t));
}

std::string PixelChecksum::Text() const { return fmt::format("xxh3-rows {} {} {:016x}", type, fmt::join(channels, ","), hash); }

std::optional<PixelChecksum> ParsePixelChecksum(const std::string& text) {
  std::istringstream in(text);
  std::string kind, type, channels, hex, rest;
  if (!(in >> kind >> type >> channels >> hex) || (in >> rest) || kind != "xxh3-rows") return std::nullopt;
  if (type != "half" && type != "float" && type != "uint") return std::nullopt;
  if (hex.size() != 16 || hex.find_first_not_of("0123456789abcdef") != std::string::npos) return std::nullopt;
  PixelChecksum c;
  c.type = type;
  c.hash = std::stoull(hex, nullptr, 16);
  std::size_t start = 0;
  while (start <= channels.size()) {
    const std::size_t comma = channels.find(',', start);
    const std::string name = channels.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (name.empty()) return std::nullopt;
    c.channels.push_back(name);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return c;
}

}  // namespace vbl
