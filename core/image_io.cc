#include "core/image_io.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "core/atomic_file.h"
#include "core/color_space.h"
#include "core/error.h"
#include "core/oiio_module.h"
#include "core/sanitize.h"
#include "core/tool_paths.h"

namespace vbl {
namespace {

// libvbl_oiio.so, opened the first time an image other than EXR is read or a preview written
// (core/oiio_module.h): $VBL_OIIO_MODULE, else lib/ beside the executables' bin/ (the build
// tree's layout), else the executables' own folder.
struct OiioModule {
  OiioReadFn read = nullptr;
  OiioWrite8Fn write8 = nullptr;
  OiioReadMemoryFn read_memory = nullptr;
  std::string error;  // why it could not be opened (read and write8 are then null)
};

OiioModule OpenOiioModule() {
  std::vector<std::filesystem::path> candidates;
  if (const char* env = std::getenv("VBL_OIIO_MODULE"); env && *env) {
    candidates.push_back(env);
  } else {
    const std::filesystem::path bin = ToolFolder();
    candidates = {bin.parent_path() / "lib" / kOiioModuleFile, bin / kOiioModuleFile};
  }
  OiioModule m;
  for (const auto& path : candidates) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
      m.error += (m.error.empty() ? "" : ", ") + path.string() + " not found";
      continue;
    }
    void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      m.error += (m.error.empty() ? "" : ", ") + std::string(dlerror());
      continue;
    }
    m.read = reinterpret_cast<OiioReadFn>(dlsym(handle, "vbl_oiio_read"));
    m.write8 = reinterpret_cast<OiioWrite8Fn>(dlsym(handle, "vbl_oiio_write8"));
    m.read_memory = reinterpret_cast<OiioReadMemoryFn>(dlsym(handle, "vbl_oiio_read_memory"));
    if (m.read && m.write8 && m.read_memory) return m;  // kept open for the process's life
    m.error += (m.error.empty() ? "" : ", ") + path.string() + " lacks vbl_oiio_read/vbl_oiio_write8/vbl_oiio_read_memory";
    m.read = nullptr;
    m.write8 = nullptr;
    m.read_memory = nullptr;
  }
  return m;
}

const OiioModule& Oiio(const std::string& for_path) {
  static const OiioModule module = OpenOiioModule();  // thread-safe, once
  if (!module.read) {
    Fail("{}: images other than EXR go through OpenImageIO, whose module could not be opened: {}",
         for_path, module.error);
  }
  return module;
}

}  // namespace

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
  OiioImage image;
  std::string error;
  if (!Oiio(path).read(path.c_str(), kMaxImageSamples, &image, &error)) Fail("{}: {}", path, error);
  out.format = std::move(image.format);
  out.channels = std::move(image.channels);
  out.pixels = std::move(image.pixels);
  // 8/16-bit display formats are sRGB-encoded; stages work in linear light.
  if (image.display_encoded) {
    for (float& v : out.pixels.pixels()) {
      v = v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
    }
  }
  const SanitizeCounts counts = SanitizeToFiniteRange(out.pixels.view(), -1);
  out.nan_count = counts.nan;
  out.inf_count = counts.inf;
  return out;
}

StoredImage LoadStoredImage(const std::string& path) {
  StoredImage out;
  if (IsExrPath(path)) {
    LoadedImage exr = LoadImage(path);
    out.pixels = std::move(exr.pixels);
    out.format = exr.format;
    return out;
  }
  if (!std::filesystem::is_regular_file(path)) Fail("{}: no such file", path);
  OiioImage image;
  std::string error;
  if (!Oiio(path).read(path.c_str(), kMaxImageSamples, &image, &error)) Fail("{}: {}", path, error);
  out.pixels = std::move(image.pixels);
  out.format = std::move(image.format);
  out.bits = image.bits;
  SanitizeToFiniteRange(out.pixels.view(), -1);
  return out;
}

StoredImage LoadStoredImageFromMemory(const std::string& name, const std::string& bytes) {
  StoredImage out;
  OiioImage image;
  std::string error;
  if (!Oiio(name).read_memory(name.c_str(), bytes.data(), bytes.size(), kMaxImageSamples, &image, &error)) {
    Fail("{}: {}", name, error);
  }
  out.pixels = std::move(image.pixels);
  out.format = std::move(image.format);
  out.bits = image.bits;
  SanitizeToFiniteRange(out.pixels.view(), -1);
  return out;
}

std::vector<unsigned char> DisplayCodes(ImageView<const float> image, float exposure, int* channels) {
  const int w = image.width();
  const int h = image.height();
  const int nc = std::min(image.channels(), 4);
  const int out_c = nc == 1 ? 1 : (nc == 4 ? 4 : 3);
  // The working space's values x exposure through the OCIO display and view (the config's, or
  // --display / --view): display code values, clipped to [0, 1] and rounded to 8 bits.
  const ColorConfig& colour = ColorConfig::Current();
  const ColorConversion display = colour.ToDisplay(colour.working());
  ImageF rgb(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const float v = image.Pixel(x, y)[std::min(c, nc - 1)] * exposure;
        rgb(x, y, c) = std::isfinite(v) ? v : 0.0f;
      }
  display.Apply(rgb.view());
  std::vector<unsigned char> bytes(std::size_t(w) * h * out_c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < out_c; ++c) {
        float v = c == 3 ? image.Pixel(x, y)[3] : rgb(x, y, c);
        if (!std::isfinite(v)) v = 0.0f;
        bytes[(std::size_t(y) * w + x) * out_c + c] = static_cast<unsigned char>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
      }
  *channels = out_c;
  return bytes;
}

void WritePreview(const std::string& path, ImageView<const float> image, float exposure) {
  int channels = 0;
  const std::vector<unsigned char> bytes = DisplayCodes(image, exposure, &channels);
  WriteImage8(path, image.width(), image.height(), channels, bytes);
}

void WriteImage8(const std::string& path, int width, int height, int channels, const std::vector<unsigned char>& bytes) {
  if (bytes.size() != std::size_t(width) * std::size_t(height) * std::size_t(channels)) {
    Fail("{}: {} bytes for {}x{}x{} codes", path, bytes.size(), width, height, channels);
  }
  const OiioModule& oiio = Oiio(path);
  WriteAtomically(path, [&](const std::string& tmp) {
    std::string error;
    if (!oiio.write8(path.c_str(), tmp.c_str(), width, height, channels, bytes.data(), &error)) Fail("{}: {}", path, error);
  });
}

}  // namespace vbl
