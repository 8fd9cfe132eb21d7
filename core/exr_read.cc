#include "core/exr_read.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputPart.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfRgbaFile.h>
#include <OpenEXR/ImfTileDescription.h>
#include <OpenEXR/ImfThreading.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <filesystem>
#include <memory>

#include "core/error.h"
#include "core/exr_checksum.h"
#include "core/exr_chunks.h"
#include "core/sanitize.h"

namespace vbl {
namespace {

ExrPartInfo DescribePart(const Imf::Header& h, int index) {
  ExrPartInfo p;
  p.index = index;
  if (h.hasName()) p.name = h.name();
  if (h.hasView()) p.view = h.view();
  p.type = h.hasType() ? h.type() : std::string(Imf::SCANLINEIMAGE);
  p.deep = Imf::isDeepData(p.type);
  p.data_window = h.dataWindow();
  p.display_window = h.displayWindow();
  p.compression = h.compression();
  for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
    p.channels.push_back({it.name(), it.channel().type, it.channel().xSampling,
                          it.channel().ySampling});
  }
  p.tiled = h.hasTileDescription();
  if (p.tiled) {
    const Imf::TileDescription& td = h.tileDescription();
    p.tile_width = int(td.xSize);
    p.tile_height = int(td.ySize);
    p.level_mode = td.mode == Imf::ONE_LEVEL      ? "one level"
                   : td.mode == Imf::MIPMAP_LEVELS ? "mip-map"
                                                   : "rip-map";
  } else {
    p.level_mode = "one level";
  }
  p.attributes = DescribeAttributes(h);
  return p;
}

void CheckSize(const std::string& path, const ExrPartInfo& p, int channels) {
  const std::int64_t w = std::int64_t(p.data_window.max.x) - p.data_window.min.x + 1;
  const std::int64_t h = std::int64_t(p.data_window.max.y) - p.data_window.min.y + 1;
  if (w <= 0 || h <= 0) Fail("{}: empty or inverted data window ({} x {})", path, w, h);
  if (w * h * std::max(channels, 1) > kMaxImageSamples) {
    Fail("{}: data window {} x {} x {} channels is larger than vbl accepts ({} samples)", path, w,
         h, channels, kMaxImageSamples);
  }
}

std::vector<std::string> ChooseChannels(const ExrPartInfo& p, bool* luminance_chroma) {
  *luminance_chroma = false;
  if (p.HasChannel("R") && p.HasChannel("G") && p.HasChannel("B")) {
    std::vector<std::string> c = {"R", "G", "B"};
    if (p.HasChannel("A")) c.push_back("A");
    return c;
  }
  if (p.HasChannel("Y") && p.HasChannel("RY") && p.HasChannel("BY")) {
    *luminance_chroma = true;
    std::vector<std::string> c = {"R", "G", "B"};
    if (p.HasChannel("A")) c.push_back("A");
    return c;
  }
  if (p.HasChannel("Y")) return {"Y"};
  std::vector<std::string> all;
  for (const auto& c : p.channels) all.push_back(c.name);
  return all;
}

// The pixels against the checksum their writer stored, where the file has one and these are the
// channels it covers. A mismatch is damage that decoding did not notice (a flipped bit in a
// lossless chunk): an error.
void VerifyChecksum(const std::string& path, const ExrImage& img, const std::vector<const ExrChannelInfo*>& found) {
  const AttributeText* attr = nullptr;
  for (const AttributeText& a : img.part.attributes)
    if (a.name == kChecksumAttribute) attr = &a;
  if (!attr) return;
  const std::optional<PixelChecksum> want = ParsePixelChecksum(attr->value);
  if (!want) Fail("{}: damaged: the {} attribute '{}' is not a checksum", path, kChecksumAttribute, attr->value);
  if (want->channels != img.channels) return;  // a subset or another order: not what it covers
  const Imf::PixelType type = want->type == "half" ? Imf::HALF : want->type == "float" ? Imf::FLOAT : Imf::UINT;
  for (const ExrChannelInfo* c : found)
    if (c->type != type) Fail("{}: damaged: channel '{}' is not {} as its checksum says", path, c->name, want->type);
  const int w = img.part.width(), nc = int(img.channels.size());
  const std::size_t row = std::size_t(w) * std::size_t(nc);
  const std::uint64_t got = HashRows(img.part.height(), [&](int y) {
    if (type == Imf::UINT) return Hash64(img.uint_pixels.data() + y * row, row * sizeof(std::uint32_t));
    const float* r = img.pixels.data() + y * row;
    if (type == Imf::FLOAT) return Hash64(r, row * sizeof(float));
    std::vector<half> h(row);  // floats decoded from half convert back exactly
    for (std::size_t i = 0; i < row; ++i) h[i] = half(r[i]);
    return Hash64(h.data(), row * sizeof(half));
  });
  if (got != want->hash) {
    Fail("{}: damaged: the decoded pixels do not match the checksum written with them ({})", path, kChecksumAttribute);
  }
}

// Luminance-chroma files: OpenEXR's RGBA interface reconstructs RGB from Y/RY/BY (it only opens
// single-part files).
void ReadLuminanceChroma(const std::string& path, ExrImage& img) {
  Imf::RgbaInputFile file(path.c_str(), Imf::globalThreadCount());
  const Imath::Box2i dw = file.dataWindow();
  const int w = dw.max.x - dw.min.x + 1;
  const int h = dw.max.y - dw.min.y + 1;
  std::vector<Imf::Rgba> rgba(std::size_t(w) * h);
  file.setFrameBuffer(rgba.data() - dw.min.x - std::ptrdiff_t(dw.min.y) * w, 1, w);
  file.readPixels(dw.min.y, dw.max.y);
  const int nc = int(img.channels.size());
  img.pixels = ImageF(w, h, nc);
  for (std::size_t i = 0; i < rgba.size(); ++i) {
    float* px = img.pixels.data() + i * nc;
    px[0] = rgba[i].r;
    px[1] = rgba[i].g;
    px[2] = rgba[i].b;
    if (nc == 4) px[3] = rgba[i].a;
  }
}

}  // namespace

bool ExrPartInfo::HasChannel(const std::string& channel) const {
  return std::any_of(channels.begin(), channels.end(),
                     [&](const ExrChannelInfo& c) { return c.name == channel; });
}

ExrFileInfo ReadExrInfo(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) Fail("{}: no such file", path);
  ExrFileInfo info;
  info.path = path;
  CheckExrHeaders(path);  // bounded: before OpenEXR's C++ reader sees the file
  try {
    Imf::MultiPartInputFile file(path.c_str(), Imf::globalThreadCount());
    for (int i = 0; i < file.parts(); ++i) info.parts.push_back(DescribePart(file.header(i), i));
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    Fail("{}: not a readable OpenEXR file: {}", path, e.what());
  }
  return info;
}

ExrImage ReadExr(const std::string& path, const ExrReadOptions& options) {
  if (!std::filesystem::is_regular_file(path)) Fail("{}: no such file", path);
  ExrImage img;
  CheckExrHeaders(path);  // bounded: before OpenEXR's C++ reader sees the file
  try {
    Imf::MultiPartInputFile file(path.c_str(), options.threads < 0 ? Imf::globalThreadCount() : options.threads);
    int index = 0;
    if (options.part_name) {
      index = -1;
      std::vector<std::string> names;
      for (int i = 0; i < file.parts(); ++i) {
        const Imf::Header& h = file.header(i);
        names.push_back(h.hasName() ? h.name() : fmt::format("#{}", i));
        if (h.hasName() && h.name() == *options.part_name) index = i;
      }
      if (index < 0) {
        Fail("{}: no part named '{}' (parts: {})", path, *options.part_name, fmt::join(names, ", "));
      }
    } else if (options.part_index) {
      index = *options.part_index;
      if (index < 0 || index >= file.parts()) {
        Fail("{}: part index {} out of range (the file has {} parts)", path, index, file.parts());
      }
    }
    img.part = DescribePart(file.header(index), index);
    const ExrPartInfo& p = img.part;
    if (p.deep) {
      Fail("{}: part {} ('{}') holds deep data, which vbl does not read", path, index, p.name);
    }
    bool luminance_chroma = false;
    img.channels = options.channels.empty() ? ChooseChannels(p, &luminance_chroma)
                                            : options.channels;
    if (img.channels.empty()) Fail("{}: part {} has no channels", path, index);
    CheckSize(path, p, int(img.channels.size()));
    if (options.check_header) options.check_header(p);
    CheckExrChunks(path, index);

    if (luminance_chroma) {
      if (file.parts() != 1) {
        Fail("{}: luminance-chroma data in a multi-part file is not supported", path);
      }
      ReadLuminanceChroma(path, img);
    } else {
      // Look the requested channels up; all UINT means an exact integer read.
      std::vector<const ExrChannelInfo*> found;
      for (const auto& name : img.channels) {
        auto it = std::find_if(p.channels.begin(), p.channels.end(),
                               [&](const ExrChannelInfo& c) { return c.name == name; });
        if (it == p.channels.end()) {
          std::vector<std::string> have;
          for (const auto& c : p.channels) have.push_back(c.name);
          Fail("{}: no channel '{}' (channels: {})", path, name, fmt::join(have, ", "));
        }
        if (it->x_sampling != 1 || it->y_sampling != 1) {
          Fail("{}: channel '{}' is subsampled ({}x{}), which vbl does not read", path, name,
               it->x_sampling, it->y_sampling);
        }
        found.push_back(&*it);
      }
      img.is_uint = std::all_of(found.begin(), found.end(),
                                [](const ExrChannelInfo* c) { return c->type == Imf::UINT; });
      const int w = p.width();
      const int h = p.height();
      const int nc = int(img.channels.size());
      Imf::FrameBuffer fb;
      if (img.is_uint) {
        img.uint_pixels = ImageU32(w, h, nc);
        for (int c = 0; c < nc; ++c) {
          fb.insert(img.channels[c],
                    Imf::Slice::Make(Imf::UINT, img.uint_pixels.data() + c, p.data_window,
                                     sizeof(std::uint32_t) * nc, sizeof(std::uint32_t) * nc * w));
        }
      } else {
        img.pixels = ImageF(w, h, nc);
        for (int c = 0; c < nc; ++c) {
          fb.insert(img.channels[c],
                    Imf::Slice::Make(Imf::FLOAT, img.pixels.data() + c, p.data_window,
                                     sizeof(float) * nc, sizeof(float) * nc * w));
        }
      }
      Imf::InputPart part(file, index);
      part.setFrameBuffer(fb);
      part.readPixels(p.data_window.min.y, p.data_window.max.y);
      VerifyChecksum(path, img, found);
    }
    // Sanitise (or only count) by the input rule of core/sanitize.h.
    if (!img.is_uint) {
      const SanitizeCounts counts =
          options.sanitize ? SanitizeToFiniteRange(img.pixels.view(), -1) : CountNonFinite(img.pixels.view(), -1);
      img.nan_count = counts.nan;
      img.inf_count = counts.inf;
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    Fail("{}: cannot read pixels: {}", path, e.what());
  }
  return img;
}

}  // namespace vbl
