// Reading any image a user hands a stage: EXR through OpenEXR (core/exr_read.h), everything else
// (Radiance .hdr, PNG, TIFF, JPEG, ...) through OpenImageIO, as linear float. Writing PNG previews.
#pragma once

#include <string>
#include <vector>

#include "core/exr_read.h"
#include "core/image.h"

namespace vbl {

struct LoadedImage {
  ImageF pixels;  // float, 1/3/4 channels as stored
  std::vector<std::string> channels;
  std::string format;  // "openexr", "hdr", "png", ...
  std::int64_t nan_count = 0;
  std::int64_t inf_count = 0;
};

// True for OpenEXR files (by magic number; by extension when the file does not exist yet).
bool IsExrPath(const std::string& path);

// EXR -> ReadExr (sanitised); others -> OpenImageIO, sanitised too. UINT EXR data comes back as
// float here; use ReadExr for exact integers.
LoadedImage LoadImage(const std::string& path);

// An image's stored values: 8- and 16-bit files' in [0, 1] as coded (not linearised: a texture's
// material says what its values encode), float files' as stored; non-finite values are zeroed.
// From a file, or from an encoded file held in memory (a .glb's embedded image; `name`'s
// extension gives the format, and errors name it).
struct StoredImage {
  ImageF pixels;
  std::string format;
  int bits = 32;  // a sample's bits in the file
};
StoredImage LoadStoredImage(const std::string& path);
StoredImage LoadStoredImageFromMemory(const std::string& name, const std::string& bytes);

// 8-bit codes written as given (no transfer function: data textures, test images), atomically,
// in the format the extension names.
void WriteImage8(const std::string& path, int width, int height, int channels, const std::vector<unsigned char>& bytes);

// An 8-bit PNG (or any format OpenImageIO writes by extension) of a working-space image, values
// scaled by `exposure` and shown through the OCIO display and view (core/color_space.h: vbl's
// config's sRGB display, Standard view, unless --display / --view say otherwise); written
// atomically.
void WritePreview(const std::string& path, ImageView<const float> image, float exposure = 1.0f);
// The same codes in memory (row-major, interleaved; *channels: 1, 3 or 4 as the image's 1, 3, 4).
std::vector<unsigned char> DisplayCodes(ImageView<const float> image, float exposure, int* channels);

}  // namespace vbl
