// Writing a raw frame into a buffer of Aravis's simulated camera: what the in-process fake camera
// (tests) and the GigE Vision fake camera serving a recorded take (vbl-capture serve-gige) show.
#pragma once

#include <arv.h>

#include "core/image.h"

namespace vbl::capture {

// Bytes a pixel of the integer formats recorded here take (8-bit: 1, 10- to 16-bit: 2).
inline int BytesPerPixel(ArvPixelFormat f) { return ARV_PIXEL_FORMAT_BIT_PER_PIXEL(f) <= 8 ? 1 : 2; }

// The buffer's image (its own width and height; `bytes`: its capacity, 0 when Aravis does not
// say, as with a custom fill pattern) from `img`, little endian; pixels outside `img` are 0.
void WriteRawToBuffer(ArvBuffer* buffer, std::size_t bytes, const ImageU32& img, ArvPixelFormat format);

}  // namespace vbl::capture
