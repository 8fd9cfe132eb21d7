// bench/exr_io: write and read throughput and file size of each EXR compression, for the frames
// vbl stages write (2048x1024 lat-long, 2336x1752 camera) in HALF RGB and FLOAT RGB, plus raw
// 12-bit UINT sensor frames; on 2 threads. OpenImageIO writing the same frame is the peer row.
// The chosen defaults (core/exr_compression.h) come from this table.
#include <Imath/half.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenImageIO/imageio.h>
#include <fmt/format.h>
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <filesystem>
#include <random>

#include "bench/common/bench_report.h"
#include "core/exr_read.h"
#include "core/exr_write.h"

namespace fs = std::filesystem;
using namespace vbl;

namespace {

// A camera-like HDR frame: a smooth sky gradient, textured ground, a sun 2^16 above the shadows
// and 1% photon-like noise — compresses like real footage, unlike constant or white noise.
ImageF SyntheticHdrFrame(int w, int h, unsigned seed) {
  ImageF img(w, h, 3);
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float v = float(y) / h, u = float(x) / w;
      float base = v < 0.5f ? 0.4f + 1.2f * (0.5f - v) : 0.05f + 0.1f * std::sin(40 * u) * std::sin(30 * v);
      const float du = u - 0.3f, dv = v - 0.25f;
      if (du * du + dv * dv < 1e-5f) base = 3000.0f;  // sun (FLOAT files keep it)
      for (int c = 0; c < 3; ++c) {
        const float tint = c == 0 ? 0.9f : (c == 1 ? 1.0f : 1.2f);
        const float m = base * tint;
        img(x, y, c) = std::max(0.0f, m + 0.01f * std::sqrt(m) * noise(rng));
      }
    }
  }
  return img;
}

ImageU32 SyntheticRawFrame(int w, int h, unsigned seed) {
  ImageU32 img(w, h, 1);
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float signal = 64 + 3000 * (0.5f + 0.5f * std::sin(x * 0.01f) * std::cos(y * 0.013f));
      const float v = signal + std::sqrt(signal) * noise(rng);
      img(x, y) = std::uint32_t(std::clamp(v, 0.0f, 4095.0f));
    }
  }
  return img;
}

double MaxRelativeError(const ImageF& ref, const ImageF& got, bool as_half) {
  double worst = 0;
  for (std::size_t i = 0; i < ref.pixels().size(); ++i) {
    const double r = as_half ? double(half(ref.pixels()[i])) : ref.pixels()[i];
    worst = std::max(worst, std::fabs(got.pixels()[i] - r) / std::max(std::fabs(r), 1e-2));
  }
  return worst;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"EXR write/read throughput and size for each compression"};
  int threads = 2, repeats = 2;
  std::string scratch = "out/bench/tmp-exr_io";
  bool quick = false;
  app.add_option("--threads", threads, "worker threads")->capture_default_str();
  app.add_option("--repeats", repeats, "best of N")->capture_default_str();
  app.add_option("--scratch", scratch, "folder for the files written")->capture_default_str();
  app.add_flag("--quick", quick, "one small size only (smoke test)");
  std::vector<int> extra_sizes;
  app.add_option("--square", extra_sizes, "also square frames of these sizes (e.g. 256 512 1024)");
  CLI11_PARSE(app, argc, argv);
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  Imf::setGlobalThreadCount(threads);
  fs::create_directories(scratch);

  bench::Report report("exr_io");
  struct Size {
    int w, h;
  };
  std::vector<Size> sizes = {{2048, 1024}, {2336, 1752}};
  std::string size_list;
  if (quick) sizes = {{256, 128}};
  for (int n : extra_sizes) sizes.insert(sizes.begin(), Size{n, n});
  const std::vector<std::string> codecs = CompressionNames();
  Metadata meta;
  meta.stage = "bench";

  for (const Size s : sizes) {
    const ImageF frame = SyntheticHdrFrame(s.w, s.h, 1);
    for (const bool as_float : {false, true}) {
      const double mb = double(s.w) * s.h * 3 * (as_float ? 4 : 2) / 1e6;
      for (const std::string& codec : codecs) {
        ExrWriteOptions o;
        o.compression = ParseCompression(codec);
        o.pixel_type = as_float ? ExrPixelType::kFloat : ExrPixelType::kHalf;
        const std::string path = scratch + "/f.exr";
        ImageF back;
        // A HALF run must not see the sun (it would be promoted); clamp a copy for it.
        ImageF src = frame;
        if (!as_float) {
          for (float& v : src.pixels()) v = std::min(v, 60000.0f);
        }
        const double tw = bench::BestSeconds(repeats, [&] { WriteExr(path, src.view(), meta, o); });
        const double tr = bench::BestSeconds(repeats, [&] { back = ReadExr(path).pixels; });
        const auto bytes = fs::file_size(path);
        report.Add("vbl-exr", false,
                   {{"size", fmt::format("{}x{}", s.w, s.h)},
                    {"type", as_float ? "float" : "half"},
                    {"compression", codec}},
                   tw + tr,
                   {{"write_s", tw},
                    {"read_s", tr},
                    {"write_mb_s", mb / tw},
                    {"read_mb_s", mb / tr},
                    {"bytes", bytes},
                    {"ratio", mb * 1e6 / double(bytes)},
                    {"max_rel_err", MaxRelativeError(src, back, !as_float)}});
      }
      // Peer: OpenImageIO writing the same frame with its PIZ codec.
      const std::string path = scratch + "/oiio.exr";
      const double tw = bench::BestSeconds(repeats, [&] {
        auto out = OIIO::ImageOutput::create(path);
        OIIO::ImageSpec spec(s.w, s.h, 3, as_float ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::HALF);
        spec.attribute("compression", "piz");
        spec.attribute("openexr:threads", threads);
        out->open(path, spec);
        out->write_image(OIIO::TypeDesc::FLOAT, frame.data());
        out->close();
      });
      report.Add("oiio-exr", true,
                 {{"size", fmt::format("{}x{}", s.w, s.h)},
                  {"type", as_float ? "float" : "half"},
                  {"compression", "piz"}},
                 tw, {{"write_s", tw}, {"write_mb_s", mb / tw}, {"bytes", fs::file_size(path)}});
    }
    // Raw sensor data: UINT, lossless codecs only.
    const ImageU32 raw = SyntheticRawFrame(s.w, s.h, 2);
    const double mb = double(s.w) * s.h * 4 / 1e6;
    for (const std::string& codec : codecs) {
      const auto c = ParseCompression(codec);
      if (IsLossyCompression(c)) continue;
      const std::string path = scratch + "/raw.exr";
      const double tw = bench::BestSeconds(repeats, [&] { WriteExrUint(path, raw.view(), meta, c); });
      ImageU32 back;
      const double tr = bench::BestSeconds(repeats, [&] { back = ReadExr(path).uint_pixels; });
      const bool exact = back.pixels() == raw.pixels();
      report.Add("vbl-exr-raw", false,
                 {{"size", fmt::format("{}x{}", s.w, s.h)}, {"type", "uint"}, {"compression", codec}},
                 tw + tr,
                 {{"write_s", tw},
                  {"read_s", tr},
                  {"write_mb_s", mb / tw},
                  {"read_mb_s", mb / tr},
                  {"bytes", fs::file_size(path)},
                  {"ratio", mb * 1e6 / double(fs::file_size(path))},
                  {"exact", exact}});
    }
  }
  report.Finish();
  fs::remove_all(scratch);
  return 0;
}
