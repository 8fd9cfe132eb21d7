#include "core/rgb_frame.h"

#include <spdlog/spdlog.h>

#include <mutex>

#include "core/color_space.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/image_io.h"

namespace vbl {

RgbFrame ReadRgbFrame(const std::string& path, int frame, const std::function<void(int, int, bool)>& check,
                      const std::string& given_space, bool convert) {
  RgbFrame out;
  ImageF pixels;
  if (IsExrPath(path)) {
    ExrReadOptions read;
    read.check_header = [&](const ExrPartInfo& p) { check(p.width(), p.height(), p.HasChannel("R") && p.HasChannel("G") && p.HasChannel("B")); };
    ExrImage exr = ReadExr(path, read);
    out.replaced = {exr.nan_count, exr.inf_count};
    pixels = std::move(exr.pixels);
    std::string file_space;
    for (const AttributeText& a : exr.part.attributes)
      if (a.name == "oiio:ColorSpace") file_space = a.value;
    out.color_space = InputColorSpace(given_space, true, file_space);
    out.attributes = std::move(exr.part.attributes);
  } else if (given_space.empty()) {
    LoadedImage img = LoadImage(path);  // 8- and 16-bit files sRGB-decoded: linear Rec.709
    check(img.pixels.width(), img.pixels.height(), img.pixels.channels() >= 3);
    out.replaced = {img.nan_count, img.inf_count};
    pixels = std::move(img.pixels);
    out.color_space = InputColorSpace("", false, "");
  } else {
    StoredImage img = LoadStoredImage(path);  // the values as coded: the given space decodes them
    check(img.pixels.width(), img.pixels.height(), img.pixels.channels() >= 3);
    pixels = std::move(img.pixels);
    out.color_space = InputColorSpace(given_space, false, "");
  }
  CheckInputFrame(path, frame, out.replaced, std::int64_t(pixels.pixels().size()));
  if (pixels.channels() == 3) {
    out.pixels = std::move(pixels);
  } else {
    out.pixels = ImageF(pixels.width(), pixels.height(), 3);
    for (int y = 0; y < pixels.height(); ++y)
      for (int x = 0; x < pixels.width(); ++x)
        for (int c = 0; c < 3; ++c) out.pixels(x, y, c) = pixels(x, y, c);
  }
  if (!convert) return out;
  const ColorConfig& colour = ColorConfig::Current();
  ColorConversion to_working;
  try {
    to_working = colour.Conversion(out.color_space, colour.working());
  } catch (const Error& e) {
    if (!given_space.empty()) throw;
    static std::once_flag said;
    std::call_once(said, [&] {
      spdlog::warn("{}: its colour space '{}' cannot be converted here ({}); taken as the working space '{}'", path,
                   out.color_space, e.what(), colour.working());
    });
  }
  to_working.Apply(out.pixels.view());
  return out;
}

}  // namespace vbl
