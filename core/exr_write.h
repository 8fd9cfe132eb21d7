// Writing OpenEXR files the way every stage must (PIPELINE.md):
//  - atomically: a temporary name in the same folder, then rename (core/atomic_file.h);
//  - HALF by default, FLOAT automatically when any finite |value| exceeds 65504 (suns do);
//  - never NaN or Inf: NaN -> 0, +-Inf -> +-(largest finite value of the frame, at least 65504),
//    counted in the report;
//  - with vbl's metadata (core/exr_metadata.h).
// Worker threads are OpenEXR's global pool, set from --threads (core/cli.h).
#pragma once

#include <OpenEXR/ImfCompression.h>

#include <cstdint>
#include <string>
#include <vector>

#include "core/exr_compression.h"
#include "core/exr_metadata.h"
#include "core/image.h"
#include "core/sanitize.h"

namespace vbl {

enum class ExrPixelType { kAuto, kHalf, kFloat };

struct ExrWriteOptions {
  Imf::Compression compression = kDefaultExrCompression;
  // kAuto: HALF unless a value exceeds the half range. kHalf is still promoted to FLOAT rather
  // than writing Inf (and says so in the report).
  ExrPixelType pixel_type = ExrPixelType::kAuto;
};

struct ExrWriteReport {
  SanitizeCounts sanitized;
  bool wrote_float = false;
  bool promoted_to_float = false;  // HALF was asked for but values exceeded 65504
};

// Channel names default to R,G,B(,A) for 3/4 channels and Y for one.
ExrWriteReport WriteExr(const std::string& path, ImageView<const float> image,
                        const Metadata& metadata, const ExrWriteOptions& options = {},
                        std::vector<std::string> channel_names = {});

// Single- or multi-channel UINT (raw sensor data), lossless: lossy compressions are refused.
// `threads`: OpenEXR's compression threads; -1: its global pool (a writer that is one of many
// threads of its own passes 0, and compresses on its own thread).
void WriteExrUint(const std::string& path, ImageView<const std::uint32_t> image,
                  const Metadata& metadata, Imf::Compression compression = kDefaultRawCompression,
                  std::vector<std::string> channel_names = {}, int threads = -1);

}  // namespace vbl
