// EXR compression names as the command line spells them (the oiiotool spelling).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <OpenEXR/ImfCompression.h>

namespace vbl {

// The default for HALF/FLOAT RGB stage outputs, chosen from bench/exr_io (README, "EXR
// compression"): lossless, with the best write speed per byte saved on noisy HDR frames.
inline constexpr Imf::Compression kDefaultExrCompression = Imf::PIZ_COMPRESSION;
// Raw sensor data must stay lossless; same reasoning, measured on UINT frames.
inline constexpr Imf::Compression kDefaultRawCompression = Imf::PIZ_COMPRESSION;

// "none|zip|zips|piz|pxr24|b44|b44a|dwaa|dwab|rle" -> Imf::Compression; anything else throws
// vbl::Error listing the accepted names.
Imf::Compression ParseCompression(std::string_view name);
std::string CompressionName(Imf::Compression compression);
std::vector<std::string> CompressionNames();
// True where the compression loses information for HALF data (b44, b44a, dwaa, dwab).
bool IsLossyCompression(Imf::Compression compression);
// The names of the others (what raw sensor data may be written with).
std::vector<std::string> LosslessCompressionNames();

}  // namespace vbl
