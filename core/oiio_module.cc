// libvbl_oiio.so: reading and writing images through OpenImageIO (core/oiio_module.h says why
// it is a module of its own).
#include "core/oiio_module.h"

#include <OpenImageIO/imageio.h>

#include <OpenImageIO/filesystem.h>

#include <cstdint>
#include <memory>

namespace {

bool ReadOpened(std::unique_ptr<OIIO::ImageInput> in, long long max_samples, vbl::OiioImage* out, std::string* error) {
  if (!in) {
    *error = "cannot open: " + OIIO::geterror();
    return false;
  }
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 ||
      std::int64_t(spec.width) * spec.height * spec.nchannels > max_samples) {
    *error = "unsupported image size " + std::to_string(spec.width) + " x " + std::to_string(spec.height) +
             " x " + std::to_string(spec.nchannels);
    return false;
  }
  out->format = in->format_name();
  out->channels.clear();
  for (int c = 0; c < spec.nchannels; ++c) out->channels.push_back(spec.channel_name(c));
  out->pixels = vbl::ImageF(spec.width, spec.height, spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, out->pixels.data())) {
    *error = "cannot read pixels: " + in->geterror();
    return false;
  }
  in->close();
  out->display_encoded =
      spec.format.basetype == OIIO::TypeDesc::UINT8 || spec.format.basetype == OIIO::TypeDesc::UINT16;
  out->bits = int(spec.format.size()) * 8;
  return true;
}

}  // namespace

extern "C" {

[[gnu::visibility("default")]] bool vbl_oiio_read(const char* path, long long max_samples,
                                                  vbl::OiioImage* out, std::string* error) {
  return ReadOpened(OIIO::ImageInput::open(path), max_samples, out, error);
}

[[gnu::visibility("default")]] bool vbl_oiio_read_memory(const char* name, const void* data, unsigned long long size,
                                                         long long max_samples, vbl::OiioImage* out,
                                                         std::string* error) {
  OIIO::Filesystem::IOMemReader reader(data, std::size_t(size));
  return ReadOpened(OIIO::ImageInput::open(name, nullptr, &reader), max_samples, out, error);
}

[[gnu::visibility("default")]] bool vbl_oiio_write8(const char* format_path, const char* file, int width,
                                                    int height, int channels, const unsigned char* bytes,
                                                    std::string* error) {
  auto out = OIIO::ImageOutput::create(format_path);
  if (!out) {
    *error = "no writer for this format: " + OIIO::geterror();
    return false;
  }
  const OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
  if (!out->open(file, spec) || !out->write_image(OIIO::TypeDesc::UINT8, bytes) || !out->close()) {
    *error = "cannot write: " + out->geterror();
    return false;
  }
  return true;
}

}  // extern "C"
