#include "capture/fake_camera_buffer.h"

#include <algorithm>

namespace vbl::capture {

void WriteRawToBuffer(ArvBuffer* buffer, std::size_t bytes, const ImageU32& img, ArvPixelFormat format) {
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  size_t size = 0;
  auto* data = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  if (!data || w <= 0 || h <= 0) return;
  if (size == 0) size = bytes;
  const int bpp = BytesPerPixel(format);
  const std::uint32_t top = bpp == 1 ? 0xffu : 0xffffu;
  for (int y = 0; y < h; ++y) {
    const std::size_t row = std::size_t(y) * std::size_t(w);
    if (size && (row + std::size_t(w)) * std::size_t(bpp) > size) return;
    for (int x = 0; x < w; ++x) {
      const std::uint32_t v = std::min(x < img.width() && y < img.height() ? img(x, y, 0) : 0u, top);
      if (bpp == 1) {
        data[row + std::size_t(x)] = std::uint8_t(v);
      } else {
        data[2 * (row + std::size_t(x))] = std::uint8_t(v & 0xff);
        data[2 * (row + std::size_t(x)) + 1] = std::uint8_t(v >> 8);
      }
    }
  }
}

}  // namespace vbl::capture
