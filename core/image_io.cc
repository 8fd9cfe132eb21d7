#include "core/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/sanitize.h"

namespace vbl {

bool IsExrPath(const std::string& path) {
  // The magic number decides when the file exists (damaged files often have no extension).
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    unsigned char magic[4] = {0, 0, 0, 0};
    const std::size_t n = std::fread(magic, 1, 4, f);
    std::fclose(f);
    if (n == 4) return magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 && magic[3] == 0x01;
  }
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".exr";
}

LoadedImage LoadImage(const std::string& path) {
  LoadedImage out;
  if (IsExrPath(path)) {
    ExrImage exr = ReadExr(path);
    out.channels = exr.channels;
    out.format = "openexr";
    out.nan_count = exr.nan_count;
    out.inf_count = exr.inf_count;
    if (exr.is_uint) {
      out.pixels = ImageF(exr.uint_pixels.width(), exr.uint_pixels.height(),
                          exr.uint_pixels.channels());
      std::transform(exr.uint_pixels.pixels().begin(), exr.uint_pixels.pixels().end(),
                     out.pixels.pixels().begin(), [](std::uint32_t v) { return float(v); });
    } else {
      out.pixels = std::move(exr.pixels);
    }
    return out;
  }
  if (!std::filesystem::is_regular_file(path)) Fail("{}: no such file", path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) Fail("{}: cannot open: {}", path, OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 ||
      std::int64_t(spec.width) * spec.height * spec.nchannels > kMaxImageSamples) {
    Fail("{}: unsupported image size {} x {} x {}", path, spec.width, spec.height,
         spec.nchannels);
  }
  out.format = in->format_name();
  for (int c = 0; c < spec.nchannels; ++c) out.channels.push_back(spec.channel_name(c));
  out.pixels = ImageF(spec.width, spec.height, spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, out.pixels.data())) {
    Fail("{}: cannot read pixels: {}", path, in->geterror());
  }
  in->close();
  // 8/16-bit display formats are sRGB-encoded; stages work in linear light.
  if (spec.format.basetype == OIIO::TypeDesc::UINT8 ||
      spec.format.basetype == OIIO::TypeDesc::UINT16) {
    for (float& v : out.pixels.pixels()) {
      v = v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
    }
  }
  const SanitizeCounts counts = SanitizeChannel(out.pixels.view(), -1, 65504.0f);
  out.nan_count = counts.nan;
  out.inf_count = counts.inf;
  return out;
}

void WritePreview(const std::string& path, ImageView<const float> image, float exposure) {
  const int w = image.width();
  const int h = image.height();
  const int nc = std::min(image.channels(), 4);
  const int out_c = nc == 1 ? 1 : (nc == 4 ? 4 : 3);
  std::vector<unsigned char> bytes(std::size_t(w) * h * out_c);
  for (int y = 0; y < h; ++y) {
    const float* row = image.Row(y);
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < out_c; ++c) {
        const float v = row[std::ptrdiff_t(x) * image.channels() + std::min(c, nc - 1)];
        float lin = (c == 3) ? v : v * exposure;
        if (!std::isfinite(lin)) lin = 0.0f;
        lin = std::clamp(lin, 0.0f, 1.0f);
        const float s = (c == 3) ? lin
                        : lin <= 0.0031308f ? 12.92f * lin
                                            : 1.055f * std::pow(lin, 1.0f / 2.4f) - 0.055f;
        bytes[(std::size_t(y) * w + x) * out_c + c] = static_cast<unsigned char>(s * 255.0f + 0.5f);
      }
    }
  }
  WriteAtomically(path, [&](const std::string& tmp) {
    auto out = OIIO::ImageOutput::create(path);
    if (!out) Fail("{}: no writer for this format: {}", path, OIIO::geterror());
    OIIO::ImageSpec spec(w, h, out_c, OIIO::TypeDesc::UINT8);
    if (!out->open(tmp, spec) || !out->write_image(OIIO::TypeDesc::UINT8, bytes.data()) ||
        !out->close()) {
      Fail("{}: cannot write: {}", path, out->geterror());
    }
  });
}

}  // namespace vbl
