// An EXR written straight through OpenEXR, values as they are: what another tool (or a broken
// one) can hand a stage — NaN and Inf included, which vbl's own writer never writes.
#pragma once

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>

#include <filesystem>
#include <string>

#include "core/image.h"

namespace vbl::test {

// FLOAT R, G, B (3-channel images), uncompressed.
inline void WriteRawFloatExr(const std::string& path, const ImageF& img) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  Imf::Header header(img.width(), img.height());
  header.compression() = Imf::NO_COMPRESSION;
  Imf::FrameBuffer fb;
  const char* names[3] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c) {
    header.channels().insert(names[c], Imf::Channel(Imf::FLOAT));
    fb.insert(names[c], Imf::Slice(Imf::FLOAT, const_cast<char*>(reinterpret_cast<const char*>(img.data() + c)),
                                   sizeof(float) * 3, sizeof(float) * 3 * std::size_t(img.width())));
  }
  Imf::OutputFile file(path.c_str(), header);
  file.setFrameBuffer(fb);
  file.writePixels(img.height());
}

}  // namespace vbl::test
