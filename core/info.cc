#include "core/info.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "core/error.h"
#include "core/exr_checksum.h"
#include "core/exr_chunks.h"
#include "core/exr_compression.h"
#include "core/exr_read.h"
#include "core/image_io.h"
#include "core/sanitize.h"
#include "core/sequence.h"

namespace vbl {
namespace {

const char* PixelTypeName(Imf::PixelType t) {
  switch (t) {
    case Imf::UINT: return "uint";
    case Imf::HALF: return "half";
    case Imf::FLOAT: return "float";
    default: return "?";
  }
}

std::string Window(const Imath::Box2i& b) {
  return fmt::format("{} x {} at ({}, {})", b.max.x - b.min.x + 1, b.max.y - b.min.y + 1, b.min.x,
                     b.min.y);
}

void PrintStats(std::FILE* out, const std::vector<std::string>& names, ImageView<const float> px) {
  for (int c = 0; c < px.channels(); ++c) {
    const ChannelStats s = ComputeChannelStats(px, c);
    fmt::print(out, "    {:<8} min {:<12.6g} max {:<12.6g} mean {:<12.6g} NaN {} Inf {}\n",
               names[c], s.min, s.max, s.mean, s.nan, s.inf);
  }
}

void PrintExrFile(const std::string& path, bool stats, std::FILE* out) {
  const ExrFileInfo info = ReadExrInfo(path);
  fmt::print(out, "{}: OpenEXR, {} part{}, {} bytes\n", path, info.parts.size(),
             info.parts.size() == 1 ? "" : "s", std::filesystem::file_size(path));
  for (const ExrPartInfo& p : info.parts) {
    fmt::print(out, "part {}{}{}: {}\n", p.index, p.name.empty() ? "" : " '" + p.name + "'",
               p.view.empty() ? "" : " (view " + p.view + ")", p.type);
    fmt::print(out, "  data window    {}\n", Window(p.data_window));
    fmt::print(out, "  display window {}{}\n", Window(p.display_window),
               p.data_window == p.display_window ? "" : "  (differs from the data window)");
    std::vector<std::string> ch;
    for (const auto& c : p.channels) {
      ch.push_back(c.x_sampling == 1 && c.y_sampling == 1
                       ? fmt::format("{} ({})", c.name, PixelTypeName(c.type))
                       : fmt::format("{} ({}, sampled {}x{})", c.name, PixelTypeName(c.type),
                                     c.x_sampling, c.y_sampling));
    }
    fmt::print(out, "  channels       {}\n", fmt::join(ch, ", "));
    fmt::print(out, "  compression    {}\n", CompressionName(p.compression));
    if (p.tiled) {
      fmt::print(out, "  tiles          {} x {}, {}\n", p.tile_width, p.tile_height, p.level_mode);
    } else {
      fmt::print(out, "  storage        scanlines\n");
    }
    if (!p.deep) {  // the structure, before anything is decoded (throws on damage)
      const ExrChunkSummary c = CheckExrChunks(path, p.index);
      fmt::print(out, "  chunks         {} ({} bytes stored for {} decoded)\n", c.chunks, c.packed_bytes, c.unpacked_bytes);
    }
    fmt::print(out, "  attributes\n");
    for (const auto& a : p.attributes) {
      std::string value = a.value;
      // Indent multi-line values (pretty-printed vbl:params).
      for (std::size_t i = 0; (i = value.find('\n', i)) != std::string::npos; i += 1) {
        value.insert(i + 1, "      ");
      }
      fmt::print(out, "    {} ({}): {}\n", a.name, a.type, value);
    }
    if (!stats) continue;
    if (p.deep) {
      fmt::print(out, "  statistics     not computed: deep data\n");
      continue;
    }
    ExrReadOptions ro;
    ro.part_index = p.index;
    ro.sanitize = false;
    const bool subsampled = std::any_of(p.channels.begin(), p.channels.end(), [](const auto& c) {
      return c.x_sampling != 1 || c.y_sampling != 1;
    });
    if (!subsampled) {
      for (const auto& c : p.channels) ro.channels.push_back(c.name);
    }
    const ExrImage img = ReadExr(path, ro);
    fmt::print(out, "  statistics{}\n", subsampled ? " (reconstructed RGB)" : "");
    if (img.is_uint) {
      ImageF f(img.uint_pixels.width(), img.uint_pixels.height(), img.uint_pixels.channels());
      std::copy(img.uint_pixels.pixels().begin(), img.uint_pixels.pixels().end(),
                f.pixels().begin());
      PrintStats(out, img.channels, f.view());
    } else {
      PrintStats(out, img.channels, img.pixels.view());
    }
  }
}

void PrintOtherFile(const std::string& path, bool stats, std::FILE* out) {
  const LoadedImage img = LoadImage(path);
  fmt::print(out, "{}: {}, {} x {}, channels {}\n", path, img.format, img.pixels.width(),
             img.pixels.height(), fmt::join(img.channels, ", "));
  if (img.nan_count + img.inf_count > 0) {
    fmt::print(out, "  {} NaN and {} Inf values (shown sanitised below)\n", img.nan_count,
               img.inf_count);
  }
  if (stats) {
    fmt::print(out, "  statistics (linear)\n");
    PrintStats(out, img.channels, img.pixels.view());
  }
}

// One line for a frame of a sequence, after checking it: every part's chunks, and the pixels
// against their checksum where the writer stored one (decoding them: a few ms a frame).
std::string FrameLine(const std::string& path) {
  const ExrFileInfo info = ReadExrInfo(path);
  bool verified = false;
  for (const ExrPartInfo& part : info.parts) {
    if (part.deep) continue;
    CheckExrChunks(path, part.index);
    const bool has_checksum = std::any_of(part.attributes.begin(), part.attributes.end(),
                                          [](const AttributeText& a) { return a.name == kChecksumAttribute; });
    if (has_checksum) {
      ExrReadOptions ro;
      ro.part_index = part.index;
      ro.sanitize = false;
      ReadExr(path, ro);  // throws on a mismatch
      verified = true;
    }
  }
  const ExrPartInfo& p = info.parts.front();
  std::vector<std::string> ch;
  for (const auto& c : p.channels) ch.push_back(c.name);
  std::string types;
  for (const auto& c : p.channels) {
    if (types.find(PixelTypeName(c.type)) == std::string::npos) {
      if (!types.empty()) types += '/';
      types += PixelTypeName(c.type);
    }
  }
  return fmt::format("{} x {} {} {} {}{}", p.width(), p.height(), fmt::join(ch, ""), types,
                     CompressionName(p.compression), verified ? ", checksum ok" : "");
}

}  // namespace

int PrintInfo(const InfoOptions& options, std::FILE* out) {
  const SequencePattern pattern = SequencePattern::Parse(options.target);
  if (!pattern.is_sequence()) {
    // Describe into memory first: a file that fails half-way prints only its error.
    char* text = nullptr;
    std::size_t size = 0;
    std::FILE* mem = open_memstream(&text, &size);
    if (!mem) Fail("cannot allocate the description buffer");
    try {
      if (IsExrPath(options.target)) {
        PrintExrFile(options.target, options.stats, mem);
      } else {
        PrintOtherFile(options.target, options.stats, mem);
      }
    } catch (...) {
      std::fclose(mem);
      std::free(text);
      throw;
    }
    std::fclose(mem);
    std::fwrite(text, 1, size, out);
    std::free(text);
    return 0;
  }
  const std::vector<int> on_disk = pattern.FramesOnDisk();
  std::vector<int> wanted;
  if (!options.frames.empty()) {
    wanted = ParseFrameRange(options.frames);
  } else if (!on_disk.empty()) {
    for (int f = on_disk.front(); f <= on_disk.back(); ++f) wanted.push_back(f);
  }
  fmt::print(out, "{}: {} frames on disk{}\n", pattern.text(), on_disk.size(),
             on_disk.empty() ? "" : " (" + FormatFrameRange(on_disk) + ")");
  int problems = 0;
  std::vector<int> missing;
  for (int f : wanted) {
    if (!std::binary_search(on_disk.begin(), on_disk.end(), f)) {
      missing.push_back(f);
      continue;
    }
    const std::string path = pattern.PathFor(f);
    try {
      fmt::print(out, "  {:>6}  {}\n", f, FrameLine(path));
    } catch (const Error& e) {
      ++problems;
      fmt::print(out, "  {:>6}  UNREADABLE: {}\n", f, e.what());
    }
  }
  if (!missing.empty()) {
    problems += int(missing.size());
    fmt::print(out, "missing frames: {}\n", FormatFrameRange(missing));
  }
  if (wanted.empty()) {
    ++problems;
    fmt::print(out, "no frames found\n");
  }
  return problems;
}

}  // namespace vbl
