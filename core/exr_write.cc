#include "core/exr_write.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <malloc.h>

#include <algorithm>
#include <cfloat>
#include <mutex>
#include <optional>
#include <cmath>

#include "core/atomic_file.h"
#include "core/exr_checksum.h"
#include "core/error.h"

namespace vbl {
namespace {

constexpr float kHalfMax = 65504.0f;

// OpenEXR's PIZ and ZIP coders allocate (and zero) buffers of 0.5-1 MiB per block. Above glibc's
// default mmap threshold each of those is a fresh mmap, so every block page-faults its buffer in
// again: writing a 256x256 PIZ frame spent 90% of its time in the kernel. Serving such buffers
// from the heap made small-frame writes ~5x faster (vbl-fixture --preset tiny: 3.2 s -> 0.6 s).
void KeepLargeBuffersOnTheHeap() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 64 << 20);
    mallopt(M_TRIM_THRESHOLD, 256 << 20);
  });
}

std::vector<std::string> DefaultChannelNames(int channels) {
  switch (channels) {
    case 1: return {"Y"};
    case 3: return {"R", "G", "B"};
    case 4: return {"R", "G", "B", "A"};
    default: {
      std::vector<std::string> names;
      for (int c = 0; c < channels; ++c) names.push_back(std::string("C").append(std::to_string(c)));
      return names;
    }
  }
}

struct Scan {
  float max_abs = 0;  // largest finite |v|
  SanitizeCounts bad;
};

Scan ScanImage(ImageView<const float> img) {
  return tbb::parallel_reduce(
      tbb::blocked_range<int>(0, img.height()), Scan{},
      [&](const tbb::blocked_range<int>& rows, Scan s) {
        const int n = img.width() * img.channels();
        for (int y = rows.begin(); y < rows.end(); ++y) {
          const float* row = img.Row(y);
          float m = s.max_abs;
          for (int i = 0; i < n; ++i) {
            const float a = std::fabs(row[i]);
            if (a <= FLT_MAX) {
              m = std::max(m, a);
            } else if (std::isnan(row[i])) {
              ++s.bad.nan;
            } else {
              ++s.bad.inf;
            }
          }
          s.max_abs = m;
        }
        return s;
      },
      [](Scan a, const Scan& b) {
        a.max_abs = std::max(a.max_abs, b.max_abs);
        a.bad += b.bad;
        return a;
      });
}

inline float Clean(float v, float limit) {
  if (std::isfinite(v)) return v;
  return std::isnan(v) ? 0.0f : (v > 0 ? limit : -limit);
}

Imf::Header MakeHeader(int width, int height, const Metadata& metadata,
                       Imf::Compression compression) {
  Imf::Header header(width, height);
  header.compression() = compression;
  AddMetadata(metadata, header);
  return header;
}

// The checksum attribute, or none: a stale one copied in with a stage's metadata is removed.
void SetChecksum(Imf::Header& header, const std::optional<PixelChecksum>& sum) {
  if (sum) {
    header.insert(kChecksumAttribute, Imf::StringAttribute(sum->Text()));
  } else if (header.find(kChecksumAttribute) != header.end()) {
    header.erase(kChecksumAttribute);
  }
}

void CheckNames(const std::string& path, const std::vector<std::string>& names, int channels) {
  if (int(names.size()) != channels) {
    Fail("{}: {} channel names given for an image of {} channels", path, names.size(), channels);
  }
}

}  // namespace

ExrWriteReport WriteExr(const std::string& path, ImageView<const float> image,
                        const Metadata& metadata, const ExrWriteOptions& options,
                        std::vector<std::string> channel_names) {
  if (image.empty()) Fail("{}: refusing to write an empty image", path);
  KeepLargeBuffersOnTheHeap();
  if (channel_names.empty()) channel_names = DefaultChannelNames(image.channels());
  CheckNames(path, channel_names, image.channels());

  const Scan scan = ScanImage(image);
  ExrWriteReport report;
  report.sanitized = scan.bad;
  const bool over_half = scan.max_abs > kHalfMax;
  report.wrote_float = options.pixel_type == ExrPixelType::kFloat || over_half;
  report.promoted_to_float = options.pixel_type == ExrPixelType::kHalf && over_half;
  const float limit = std::max(kHalfMax, scan.max_abs);

  const int w = image.width();
  const int h = image.height();
  const int nc = image.channels();
  Imf::Header header = MakeHeader(w, h, metadata, options.compression);
  const Imf::PixelType type = report.wrote_float ? Imf::FLOAT : Imf::HALF;
  for (const auto& name : channel_names) header.channels().insert(name, Imf::Channel(type));

  // HALF always converts into a buffer; FLOAT copies only when something must be sanitised.
  std::vector<half> halfs;
  std::vector<float> floats;
  Imf::FrameBuffer fb;
  if (!report.wrote_float) {
    halfs.resize(std::size_t(w) * h * nc);
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y) {
        const float* src = image.Row(y);
        half* dst = halfs.data() + std::size_t(y) * w * nc;
        for (int i = 0; i < w * nc; ++i) dst[i] = half(Clean(src[i], limit));
      }
    });
    for (int c = 0; c < nc; ++c) {
      fb.insert(channel_names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halfs.data() + c),
                                             sizeof(half) * nc, sizeof(half) * nc * w));
    }
  } else if (scan.bad.total() > 0 || image.row_stride() != std::ptrdiff_t(w) * nc) {
    floats.resize(std::size_t(w) * h * nc);
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y) {
        const float* src = image.Row(y);
        float* dst = floats.data() + std::size_t(y) * w * nc;
        for (int i = 0; i < w * nc; ++i) dst[i] = Clean(src[i], limit);
      }
    });
    for (int c = 0; c < nc; ++c) {
      fb.insert(channel_names[c],
                Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(floats.data() + c),
                           sizeof(float) * nc, sizeof(float) * nc * w));
    }
  } else {
    for (int c = 0; c < nc; ++c) {
      fb.insert(channel_names[c],
                Imf::Slice(Imf::FLOAT, const_cast<char*>(reinterpret_cast<const char*>(image.data() + c)),
                           sizeof(float) * nc, sizeof(float) * image.row_stride()));
    }
  }

  // The checksum of what is stored (core/exr_checksum.h), where the codec gives it back exactly.
  const bool exact = !IsLossyCompression(options.compression) &&
                     !(report.wrote_float && options.compression == Imf::PXR24_COMPRESSION);
  if (exact) {
    PixelChecksum sum{report.wrote_float ? "float" : "half", channel_names, 0};
    const std::size_t row = std::size_t(w) * nc;
    sum.hash = HashRows(h, [&](int y) {
      if (!report.wrote_float) return Hash64(halfs.data() + std::size_t(y) * row, row * sizeof(half));
      const float* r = floats.empty() ? image.Row(y) : floats.data() + std::size_t(y) * row;
      return Hash64(r, row * sizeof(float));
    });
    SetChecksum(header, sum);
  } else {
    SetChecksum(header, std::nullopt);
  }

  WriteAtomically(path, [&](const std::string& tmp) {
    try {
      Imf::OutputFile file(tmp.c_str(), header);
      file.setFrameBuffer(fb);
      file.writePixels(h);
    } catch (const std::exception& e) {
      Fail("{}: cannot write: {}", path, e.what());
    }
  });
  return report;
}

void WriteExrUint(const std::string& path, ImageView<const std::uint32_t> image,
                  const Metadata& metadata, Imf::Compression compression,
                  std::vector<std::string> channel_names, int threads) {
  if (image.empty()) Fail("{}: refusing to write an empty image", path);
  KeepLargeBuffersOnTheHeap();
  if (IsLossyCompression(compression)) {
    Fail("{}: compression '{}' is lossy; raw data must be written losslessly", path,
         CompressionName(compression));
  }
  if (channel_names.empty()) channel_names = DefaultChannelNames(image.channels());
  CheckNames(path, channel_names, image.channels());
  const int nc = image.channels();
  Imf::Header header = MakeHeader(image.width(), image.height(), metadata, compression);
  Imf::FrameBuffer fb;
  for (int c = 0; c < nc; ++c) {
    header.channels().insert(channel_names[c], Imf::Channel(Imf::UINT));
    fb.insert(channel_names[c],
              Imf::Slice(Imf::UINT,
                         const_cast<char*>(reinterpret_cast<const char*>(image.data() + c)),
                         sizeof(std::uint32_t) * nc, sizeof(std::uint32_t) * image.row_stride()));
  }
  PixelChecksum sum{"uint", channel_names, 0};
  sum.hash = HashRows(image.height(), [&](int y) {
    return Hash64(image.Row(y), std::size_t(image.width()) * nc * sizeof(std::uint32_t));
  });
  SetChecksum(header, sum);
  WriteAtomically(path, [&](const std::string& tmp) {
    try {
      Imf::OutputFile file(tmp.c_str(), header, threads < 0 ? Imf::globalThreadCount() : threads);
      file.setFrameBuffer(fb);
      file.writePixels(image.height());
    } catch (const std::exception& e) {
      Fail("{}: cannot write: {}", path, e.what());
    }
  });
}

}  // namespace vbl
