// Reading OpenEXR files: headers for `vbl info`, pixels for the stages.
//
// Before decoding, the part's chunks are checked against what the file can hold
// (core/exr_chunks.h) and the caller's check_header runs; after it, the pixels are checked
// against the checksum vbl wrote with them, where there is one (core/exr_checksum.h). A damaged
// file is refused in milliseconds, never half-read or read as zeros.
//
// Handled: RGB, RGBA, single channel (Y, or any one channel); HALF, FLOAT and UINT; scanline and
// tiled (mip/rip-mapped input reads level 0); data window != display window (pixels cover the
// data window, both windows are reported); luminance-chroma (Y/RY/BY) files read as RGB;
// multi-part files by part name or index. Deep parts are refused with a clear message. Every
// failure is a vbl::Error naming the file; damaged files never crash the reader.
#pragma once

#include <OpenEXR/ImfCompression.h>
#include <OpenEXR/ImfPixelType.h>
#include <Imath/ImathBox.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/exr_metadata.h"
#include "core/image.h"

namespace vbl {

struct ExrChannelInfo {
  std::string name;
  Imf::PixelType type = Imf::HALF;
  int x_sampling = 1;
  int y_sampling = 1;
};

struct ExrPartInfo {
  int index = 0;
  std::string name;  // empty for single-part files without a name
  std::string view;
  std::string type;  // scanlineimage, tiledimage, deepscanline, deeptile
  Imath::Box2i data_window;
  Imath::Box2i display_window;
  std::vector<ExrChannelInfo> channels;
  Imf::Compression compression = Imf::NO_COMPRESSION;
  bool tiled = false;
  bool deep = false;
  int tile_width = 0;
  int tile_height = 0;
  std::string level_mode;  // "one level", "mip-map", "rip-map"
  std::vector<AttributeText> attributes;

  int width() const { return data_window.max.x - data_window.min.x + 1; }
  int height() const { return data_window.max.y - data_window.min.y + 1; }
  bool HasChannel(const std::string& channel) const;
};

struct ExrFileInfo {
  std::string path;
  std::vector<ExrPartInfo> parts;
};

// Headers only; cheap. Throws vbl::Error for files that are not readable EXR.
ExrFileInfo ReadExrInfo(const std::string& path);

struct ExrReadOptions {
  std::optional<std::string> part_name;  // choose a part by name...
  std::optional<int> part_index;         // ...or by index; default: the first part
  // Channels to read, in order. Empty: R,G,B(,A) when present, else Y/RY/BY as RGB, else Y, else
  // every channel of the part.
  std::vector<std::string> channels;
  // Replace non-finite samples by the input rule of core/sanitize.h (NaN -> 0, +-Inf -> the
  // channel's finite extremes in this frame), counting them. false: count only.
  bool sanitize = true;
  // Called with the chosen part's header before any pixel is decoded: a stage refuses a frame
  // of the wrong size or channels here (throwing vbl::Error), before it costs an allocation.
  std::function<void(const ExrPartInfo&)> check_header;
  // OpenEXR's decoding threads; -1: its global pool. A reader that is one of many threads of its
  // own (the recorder's replayed sensors) passes 0: four sensors queued behind a pool of two
  // threads fell out of step, the slowest to decode (the brightest) missing from its groups.
  int threads = -1;
};

struct ExrImage {
  ExrPartInfo part;
  std::vector<std::string> channels;  // names of the channels of `pixels` / `uint_pixels`
  bool is_uint = false;               // all chosen channels are UINT: read exactly, into uint_pixels
  ImageF pixels;                      // covers the data window
  ImageU32 uint_pixels;
  std::int64_t nan_count = 0;  // NaN / Inf found (and replaced, when sanitizing)
  std::int64_t inf_count = 0;
};

ExrImage ReadExr(const std::string& path, const ExrReadOptions& options = {});

// Largest image a reader accepts (pixels x channels), so a damaged header cannot make it allocate
// without bound: 2^31 samples (8 GiB of float).
inline constexpr std::int64_t kMaxImageSamples = std::int64_t(1) << 31;

}  // namespace vbl
