// The interface of libvbl_oiio.so, the one piece of vbl that links OpenImageIO.
//
// OpenImageIO brings ~260 shared libraries with it (GDAL, DCMTK, libheif, FFmpeg, ...): linked
// into an executable they cost ~0.4 s at every start, in every stage and every test case, though
// only images other than EXR need them. So OpenImageIO sits in a module that core/image_io.cc
// opens on first use (dlopen), beside the executables (build/lib next to build/bin). Both sides
// are built together by the same compiler, so C++ types cross; the names have C linkage for
// dlsym.
#pragma once

#include <string>
#include <vector>

#include "core/image.h"

namespace vbl {

struct OiioImage {
  ImageF pixels;  // float, channels as stored
  std::vector<std::string> channels;
  std::string format;            // OpenImageIO's format name: "hdr", "png", ...
  bool display_encoded = false;  // 8- or 16-bit samples: sRGB-encoded, to be linearised
  int bits = 32;                 // bits a sample in the file (8, 16, 32; 16 also for half)
};

}  // namespace vbl

extern "C" {
// Reads the whole image at `path` into *out (at most max_samples pixels x channels). False with
// *error set (naming no path: the caller does) when it cannot.
bool vbl_oiio_read(const char* path, long long max_samples, vbl::OiioImage* out, std::string* error);
// The same from an encoded file held in memory (a .glb's embedded image); `name`'s extension
// tells the format.
bool vbl_oiio_read_memory(const char* name, const void* data, unsigned long long size, long long max_samples,
                          vbl::OiioImage* out, std::string* error);
// Writes 8-bit interleaved pixels to `file` in the format `format_path`'s extension names.
bool vbl_oiio_write8(const char* format_path, const char* file, int width, int height, int channels,
                     const unsigned char* bytes, std::string* error);
}

// The names dlsym looks up, and their types.
namespace vbl {
using OiioReadFn = decltype(&vbl_oiio_read);
using OiioWrite8Fn = decltype(&vbl_oiio_write8);
using OiioReadMemoryFn = decltype(&vbl_oiio_read_memory);
inline constexpr const char* kOiioModuleFile = "libvbl_oiio.so";
}  // namespace vbl
