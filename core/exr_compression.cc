#include "core/exr_compression.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <array>
#include <utility>

#include "core/error.h"

namespace vbl {
namespace {

constexpr std::array<std::pair<std::string_view, Imf::Compression>, 10> kNames = {{
    {"none", Imf::NO_COMPRESSION},
    {"rle", Imf::RLE_COMPRESSION},
    {"zips", Imf::ZIPS_COMPRESSION},
    {"zip", Imf::ZIP_COMPRESSION},
    {"piz", Imf::PIZ_COMPRESSION},
    {"pxr24", Imf::PXR24_COMPRESSION},
    {"b44", Imf::B44_COMPRESSION},
    {"b44a", Imf::B44A_COMPRESSION},
    {"dwaa", Imf::DWAA_COMPRESSION},
    {"dwab", Imf::DWAB_COMPRESSION},
}};

}  // namespace

Imf::Compression ParseCompression(std::string_view name) {
  for (const auto& [text, value] : kNames) {
    if (text == name) return value;
  }
  Fail("unknown compression '{}' (allowed: {})", name, fmt::join(CompressionNames(), ", "));
}

std::string CompressionName(Imf::Compression compression) {
  for (const auto& [text, value] : kNames) {
    if (value == compression) return std::string(text);
  }
  return fmt::format("compression#{}", int(compression));
}

std::vector<std::string> CompressionNames() {
  std::vector<std::string> names;
  for (const auto& entry : kNames) names.emplace_back(entry.first);
  return names;
}

bool IsLossyCompression(Imf::Compression compression) {
  return compression == Imf::B44_COMPRESSION || compression == Imf::B44A_COMPRESSION ||
         compression == Imf::DWAA_COMPRESSION || compression == Imf::DWAB_COMPRESSION;
}

std::vector<std::string> LosslessCompressionNames() {
  std::vector<std::string> names;
  for (const std::string& n : CompressionNames()) {
    if (!IsLossyCompression(ParseCompression(n))) names.push_back(n);
  }
  return names;
}

}  // namespace vbl
