#include <gtest/gtest.h>

#include <Imath/half.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "tests/raw_exr.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

ImageF RandomImage(int w, int h, int c, float scale, unsigned seed) {
  ImageF img(w, h, c);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, scale);
  for (float& v : img.pixels()) v = u(rng);
  return img;
}

Metadata TestMeta() {
  Metadata m;
  m.stage = "test";
  m.params = {{"gain", 2.0}, {"mode", "ml"}};
  m.inputs = {{"a.exr", "xxh3:0000000000000001"}};
  return m;
}

class CompressionRoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(CompressionRoundTrip, HalfFloatAndUintSurvive) {
  test::ScratchDir dir;
  const Imf::Compression comp = ParseCompression(GetParam());
  const bool lossy = IsLossyCompression(comp);
  const ImageF img = RandomImage(67, 33, 3, 10.0f, 7);  // odd sizes cross block edges

  // HALF: exact up to half rounding (2^-11 relative), or the codec's loss for lossy ones.
  ExrWriteOptions half_opts;
  half_opts.compression = comp;
  const auto report = WriteExr(dir / "h.exr", img.view(), TestMeta(), half_opts);
  EXPECT_FALSE(report.wrote_float);
  const ExrImage h = ReadExr(dir / "h.exr");
  ASSERT_EQ(h.pixels.width(), 67);
  ASSERT_EQ(h.pixels.height(), 33);
  ASSERT_EQ(h.channels, (std::vector<std::string>{"R", "G", "B"}));
  double max_rel = 0;
  for (std::size_t i = 0; i < img.pixels().size(); ++i) {
    const float want = float(half(img.pixels()[i]));
    if (!lossy) {
      ASSERT_EQ(h.pixels.pixels()[i], want) << "sample " << i;
    } else {
      max_rel = std::max(max_rel, double(std::fabs(h.pixels.pixels()[i] - want)) / (want + 1e-3));
    }
  }
  // Lossy codecs on uniform noise over [0, 10]: the RMS error against the value range, measured
  // 2.35% for B44 / B44A (6-bit steps within each 4x4 block) and 0.29% for DWAA / DWAB (their
  // default quality, 45); bounded at 1.5x those.
  const bool b44 = comp == Imf::B44_COMPRESSION || comp == Imf::B44A_COMPRESSION;
  const double lossy_rms_bound = (b44 ? 0.0235 : 0.0029) * 1.5 * 10.0;
  auto rms_error = [&](const ImageF& got) {
    double sq = 0;
    for (std::size_t i = 0; i < img.pixels().size(); ++i) {
      const double d = double(got.pixels()[i]) - double(img.pixels()[i]);
      sq += d * d;
    }
    return std::sqrt(sq / double(img.pixels().size()));
  };
  if (lossy) {
    EXPECT_LT(rms_error(h.pixels), lossy_rms_bound) << "max relative error " << max_rel;
    EXPECT_GT(rms_error(h.pixels), 0.0) << "a lossy codec that loses nothing: the test is not testing it";
  }

  // FLOAT: exact for lossless codecs (pxr24 keeps 24 bits: relative 2^-15).
  ExrWriteOptions float_opts = half_opts;
  float_opts.pixel_type = ExrPixelType::kFloat;
  EXPECT_TRUE(WriteExr(dir / "f.exr", img.view(), TestMeta(), float_opts).wrote_float);
  const ExrImage f = ReadExr(dir / "f.exr");
  EXPECT_EQ(f.part.channels[0].type, Imf::FLOAT);
  // B44 compresses HALF channels only: FLOAT ones are stored as they are. DWA loses as on HALF.
  if (lossy && !b44) {
    EXPECT_LT(rms_error(f.pixels), lossy_rms_bound);
  }
  for (std::size_t i = 0; i < img.pixels().size(); ++i) {
    const float a = f.pixels.pixels()[i], b = img.pixels()[i];
    if (comp == Imf::PXR24_COMPRESSION) {
      ASSERT_NEAR(a, b, std::fabs(b) * std::ldexp(1.0, -15));
    } else if (!lossy || b44) {
      ASSERT_EQ(a, b);
    }
  }

  // UINT (raw data): exact; lossy codecs refused.
  ImageU32 raw(61, 29, 1);
  std::mt19937 rng(3);
  for (auto& v : raw.pixels()) v = rng() & 0xFFFu;
  if (lossy) {
    EXPECT_THROW(WriteExrUint(dir / "u.exr", raw.view(), TestMeta(), comp), Error);
  } else {
    WriteExrUint(dir / "u.exr", raw.view(), TestMeta(), comp);
    const ExrImage u = ReadExr(dir / "u.exr");
    ASSERT_TRUE(u.is_uint);
    EXPECT_EQ(u.channels, std::vector<std::string>{"Y"});
    EXPECT_EQ(u.uint_pixels.pixels(), raw.pixels());
  }
}

INSTANTIATE_TEST_SUITE_P(AllCompressions, CompressionRoundTrip,
                         ::testing::Values("none", "rle", "zips", "zip", "piz", "pxr24", "b44",
                                           "b44a", "dwaa", "dwab"),
                         [](const auto& info) { return info.param; });

TEST(ExrWrite, RgbaAndSingleChannel) {
  test::ScratchDir dir;
  const ImageF rgba = RandomImage(16, 8, 4, 1.0f, 1);
  WriteExr(dir / "a.exr", rgba.view(), TestMeta());
  const ExrImage a = ReadExr(dir / "a.exr");
  EXPECT_EQ(a.channels, (std::vector<std::string>{"R", "G", "B", "A"}));
  const ImageF y = RandomImage(16, 8, 1, 1.0f, 2);
  WriteExr(dir / "y.exr", y.view(), TestMeta());
  const ExrImage b = ReadExr(dir / "y.exr");
  EXPECT_EQ(b.channels, std::vector<std::string>{"Y"});
  EXPECT_EQ(b.pixels.channels(), 1);
}

TEST(ExrWrite, HalfOverflowBecomesFloat) {
  test::ScratchDir dir;
  ImageF img(8, 4, 3, 1.0f);
  img(3, 2, 1) = 1.0e6f;  // a sun
  const auto report = WriteExr(dir / "sun.exr", img.view(), TestMeta());
  EXPECT_TRUE(report.wrote_float);
  const ExrImage r = ReadExr(dir / "sun.exr");
  EXPECT_EQ(r.part.channels[0].type, Imf::FLOAT);
  EXPECT_EQ(r.pixels(3, 2, 1), 1.0e6f);
  EXPECT_EQ(r.nan_count + r.inf_count, 0);

  // Exactly the half maximum still fits in HALF.
  img(3, 2, 1) = 65504.0f;
  EXPECT_FALSE(WriteExr(dir / "edge.exr", img.view(), TestMeta()).wrote_float);
  EXPECT_EQ(ReadExr(dir / "edge.exr").pixels(3, 2, 1), 65504.0f);

  // An explicit HALF request is promoted rather than writing Inf.
  img(3, 2, 1) = 70000.0f;
  ExrWriteOptions o;
  o.pixel_type = ExrPixelType::kHalf;
  const auto promoted = WriteExr(dir / "p.exr", img.view(), TestMeta(), o);
  EXPECT_TRUE(promoted.promoted_to_float);
  EXPECT_EQ(ReadExr(dir / "p.exr").pixels(3, 2, 1), 70000.0f);
}

TEST(ExrWrite, NanAndInfAreSanitisedAndCounted) {
  test::ScratchDir dir;
  ImageF img(8, 4, 3, 0.5f);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  img(0, 0, 0) = nan;
  img(1, 0, 0) = nan;
  img(2, 0, 1) = inf;
  img(3, 0, 2) = -inf;
  const auto report = WriteExr(dir / "bad.exr", img.view(), TestMeta());
  EXPECT_EQ(report.sanitized.nan, 2);
  EXPECT_EQ(report.sanitized.inf, 2);
  EXPECT_FALSE(report.wrote_float);
  ExrReadOptions raw;
  raw.sanitize = false;
  const ExrImage r = ReadExr(dir / "bad.exr", raw);
  EXPECT_EQ(r.nan_count + r.inf_count, 0) << "NaN/Inf reached the file";
  EXPECT_EQ(r.pixels(0, 0, 0), 0.0f);
  EXPECT_EQ(r.pixels(2, 0, 1), 65504.0f);
  EXPECT_EQ(r.pixels(3, 0, 2), -65504.0f);

  // With a sun in the frame, Inf becomes the frame's brightest finite value.
  img(5, 1, 0) = 2.0e5f;
  const auto sun = WriteExr(dir / "sun.exr", img.view(), TestMeta());
  EXPECT_TRUE(sun.wrote_float);
  EXPECT_EQ(ReadExr(dir / "sun.exr", raw).pixels(2, 0, 1), 2.0e5f);
}

TEST(ExrRead, SanitisesInputAndCounts) {
  VBL_REQUIRE_SHARED(path, "openexr/TestImages_BrightRingsNanInf.exr");
  ExrReadOptions raw;
  raw.sanitize = false;
  const ExrImage counted = ReadExr(path, raw);
  EXPECT_GT(counted.nan_count, 0);
  EXPECT_GT(counted.inf_count, 0);
  const ExrImage clean = ReadExr(path);
  EXPECT_EQ(clean.nan_count, counted.nan_count);
  EXPECT_EQ(clean.inf_count, counted.inf_count);
  for (float v : clean.pixels.pixels()) ASSERT_TRUE(std::isfinite(v));
}

// The input rule (core/sanitize.h): each non-finite sample becomes a value its channel already
// holds in that frame — NaN 0, +Inf the channel's largest finite value, -Inf its smallest (or 0).
TEST(ExrRead, NonFiniteInputBecomesAValueOfTheFramesOwnRange) {
  test::ScratchDir dir;
  ImageF img(8, 4, 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) img(x, y, 0) = 0.25f + x, img(x, y, 1) = -2.0f + y, img(x, y, 2) = 1.0f;
  const float inf = std::numeric_limits<float>::infinity();
  img(0, 0, 0) = inf;
  img(1, 0, 0) = -inf;
  img(2, 0, 1) = inf;
  img(3, 0, 1) = -inf;
  img(4, 0, 2) = std::numeric_limits<float>::quiet_NaN();
  test::WriteRawFloatExr(dir / "raw.exr", img);
  const ExrImage r = ReadExr(dir / "raw.exr");
  EXPECT_EQ(r.inf_count, 4);
  EXPECT_EQ(r.nan_count, 1);
  EXPECT_EQ(r.pixels(0, 0, 0), 7.25f);  // R's largest finite
  EXPECT_EQ(r.pixels(1, 0, 0), 0.0f);   // R has no negative value
  EXPECT_EQ(r.pixels(2, 0, 1), 1.0f);   // G's largest finite
  EXPECT_EQ(r.pixels(3, 0, 1), -2.0f);  // G's smallest
  EXPECT_EQ(r.pixels(4, 0, 2), 0.0f);
  ExrReadOptions count_only;
  count_only.sanitize = false;
  const ExrImage c = ReadExr(dir / "raw.exr", count_only);
  EXPECT_EQ(c.inf_count + c.nan_count, 5);
  EXPECT_TRUE(std::isinf(c.pixels(0, 0, 0)));
}

TEST(ExrWrite, MetadataRoundTrip) {
  test::ScratchDir dir;
  Metadata m = TestMeta();
  m.envmap = "latlong";
  m.frames_per_second = 25.0;
  m.timecode_frame = 3 * 25 + 7;
  m.capture_date = "2026:12:13 10:00:00";
  m.exposure_time_s = 0.01f;
  m.camera_serial_number = "SN-42";
  m.extra["vbl:sensor"] = "sensor2";
  const ImageF img = RandomImage(8, 4, 3, 1.0f, 5);
  WriteExr(dir / "m.exr", img.view(), m);
  Imf::InputFile file((dir / "m.exr").c_str());
  const Imf::Header& h = file.header();
  ASSERT_TRUE(Imf::hasEnvmap(h));
  EXPECT_EQ(Imf::envmap(h), Imf::ENVMAP_LATLONG);
  ASSERT_TRUE(Imf::hasChromaticities(h));
  EXPECT_NEAR(Imf::chromaticities(h).white.x, 0.3127f, 1e-4);
  EXPECT_EQ(Imf::framesPerSecond(h).n, 25);
  EXPECT_EQ(Imf::timeCode(h).seconds(), 3);
  EXPECT_EQ(Imf::timeCode(h).frame(), 7);
  EXPECT_EQ(Imf::capDate(h), "2026:12:13 10:00:00");
  EXPECT_FLOAT_EQ(Imf::expTime(h), 0.01f);
  EXPECT_EQ(FindStringAttribute(h, "cameraSerialNumber"), "SN-42");
  EXPECT_EQ(FindStringAttribute(h, "vbl:stage"), "test");
  EXPECT_EQ(FindStringAttribute(h, "vbl:sensor"), "sensor2");
  EXPECT_EQ(nlohmann::json::parse(*FindStringAttribute(h, "vbl:params")), m.params);
  EXPECT_EQ(nlohmann::json::parse(*FindStringAttribute(h, "vbl:inputs")), m.inputs);
  EXPECT_TRUE(FindStringAttribute(h, "vbl:version").has_value());
}

// A writer killed mid-write (kill -9) must leave nothing under the final name, and an existing
// file under that name untouched.
TEST(ExrWrite, KilledWriterLeavesNothingHalfWritten) {
  test::ScratchDir dir;
  const std::string target = dir / "frame.exr";
  const std::string before = dir / "kept.exr";
  const ImageF small = RandomImage(8, 8, 3, 1.0f, 9);
  WriteExr(before, small.view(), TestMeta());
  const auto kept_size = std::filesystem::file_size(before);

  for (int attempt = 0; attempt < 3; ++attempt) {
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      // A big, slow-to-compress frame, written over and over under both names.
      const ImageF big = RandomImage(2048, 2048, 3, 1000.0f, 11);
      ExrWriteOptions o;
      o.compression = Imf::ZIP_COMPRESSION;
      o.pixel_type = ExrPixelType::kFloat;
      for (;;) {
        WriteExr(target + ".never", big.view(), TestMeta(), o);
        WriteExr(before, big.view(), TestMeta(), o);
      }
    }
    usleep(useconds_t(150000 + 100000 * attempt));
    kill(child, SIGKILL);
    int status = 0;
    waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    // Either the old content or a complete new file, never a partial one.
    const ExrImage r = ReadExr(before);
    EXPECT_TRUE(r.pixels.width() == 8 || r.pixels.width() == 2048);
    if (std::filesystem::exists(target + ".never")) {
      EXPECT_NO_THROW(ReadExr(target + ".never"));
    }
  }
  // The stale temporaries of the dead writer are found and removed.
  int temporaries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    if (e.path().filename().string().find(".vbl-tmp-") != std::string::npos) ++temporaries;
  }
  EXPECT_EQ(RemoveStaleTemporaries(dir.path()), temporaries);
  (void)kept_size;
}

// A killed writer that nobody reaped yet (a zombie: containers whose init does not reap) has
// written its last byte: its temporary is stale. A live writer's is not.
TEST(AtomicFile, AZombieWritersTemporaryIsStaleALiveOnesIsNot) {
  test::ScratchDir dir;
  const pid_t zombie = fork();
  if (zombie == 0) _exit(0);
  usleep(100000);  // it has exited; not waited for, it stays a zombie
  const auto stale = dir / (".frame.vbl-tmp-" + std::to_string(zombie) + ".exr");
  const auto live = dir / (".frame.vbl-tmp-" + std::to_string(getppid()) + ".exr");
  std::ofstream(stale) << "x";
  std::ofstream(live) << "x";
  EXPECT_EQ(RemoveStaleTemporaries(dir.path()), 1);
  EXPECT_FALSE(std::filesystem::exists(stale));
  EXPECT_TRUE(std::filesystem::exists(live));
  int status = 0;
  waitpid(zombie, &status, 0);
}

TEST(ExrWrite, FailedWriteKeepsTheOldFile) {
  test::ScratchDir dir;
  const ImageF img = RandomImage(8, 8, 3, 1.0f, 9);
  WriteExr(dir / "x.exr", img.view(), TestMeta());
  // Three names for a four-channel image: refused before anything is written.
  const ImageF four = RandomImage(8, 8, 4, 1.0f, 9);
  EXPECT_THROW(WriteExr(dir / "x.exr", four.view(), TestMeta(), {}, {"R", "G", "B"}), Error);
  EXPECT_EQ(ReadExr(dir / "x.exr").channels.size(), 3u);
  EXPECT_THROW(WriteExr(dir / "empty.exr", ImageView<const float>(), TestMeta()), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "empty.exr"));
}

TEST(ExrRead, DataWindowDiffersFromDisplayWindow) {
  VBL_REQUIRE_SHARED(path, "openexr/DisplayWindow_t08.exr");
  const ExrImage img = ReadExr(path);
  EXPECT_EQ(img.pixels.width(), 400);
  EXPECT_EQ(img.pixels.height(), 300);
  EXPECT_EQ(img.part.data_window.min.x, 30);
  EXPECT_EQ(img.part.data_window.min.y, 40);
  EXPECT_EQ(img.part.display_window.max.x, 500);
  EXPECT_FALSE(img.part.data_window == img.part.display_window);
}

TEST(ExrRead, MultiPartByNameAndIndex) {
  VBL_REQUIRE_SHARED(path, "openexr/Beachball_multipart.0001.exr");
  ExrReadOptions by_name;
  by_name.part_name = "rgba_left";
  const ExrImage left = ReadExr(path, by_name);
  EXPECT_EQ(left.part.name, "rgba_left");
  EXPECT_EQ(left.channels.size(), 4u);
  ExrReadOptions by_index;
  by_index.part_index = left.part.index;
  EXPECT_EQ(ReadExr(path, by_index).pixels.pixels(), left.pixels.pixels());
  ExrReadOptions missing;
  missing.part_name = "nope";
  try {
    ReadExr(path, missing);
    FAIL() << "no error for a missing part";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rgba_left"), std::string::npos) << e.what();
  }
  ExrReadOptions out_of_range;
  out_of_range.part_index = 99;
  EXPECT_THROW(ReadExr(path, out_of_range), Error);
}

TEST(ExrRead, DeepIsRefusedClearly) {
  VBL_REQUIRE_SHARED(path, "openexr/v2_LowResLeftView_Trunks.exr");
  try {
    ReadExr(path);
    FAIL() << "deep data was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("deep"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(ReadExrInfo(path).parts[0].deep);
}

TEST(ExrRead, TiledMipMappedReadsLevelZero) {
  VBL_REQUIRE_SHARED(path, "envmaps/StageEnvLatLong.exr");
  const ExrImage img = ReadExr(path);
  EXPECT_EQ(img.pixels.width(), 1000);
  EXPECT_EQ(img.pixels.height(), 500);
  EXPECT_TRUE(img.part.tiled);
  EXPECT_EQ(img.part.level_mode, "mip-map");
}

TEST(ImageIo, RadianceHdrThroughOpenImageIO) {
  VBL_REQUIRE_SHARED(path, "envmaps/spot1Lux.hdr");
  const LoadedImage img = LoadImage(path);
  EXPECT_EQ(img.pixels.width(), 1024);
  EXPECT_EQ(img.pixels.height(), 512);
  // Exactly one non-zero texel, at (597, 213).
  int nonzero = 0;
  for (int y = 0; y < 512; ++y) {
    for (int x = 0; x < 1024; ++x) {
      if (img.pixels(x, y, 0) + img.pixels(x, y, 1) + img.pixels(x, y, 2) > 0) {
        ++nonzero;
        EXPECT_EQ(x, 597);
        EXPECT_EQ(y, 213);
      }
    }
  }
  EXPECT_EQ(nonzero, 1);
}

TEST(ImageIo, PreviewPngIsWritten) {
  test::ScratchDir dir;
  const ImageF img = RandomImage(32, 16, 3, 2.0f, 4);
  WritePreview(dir / "p.png", img.view());
  const LoadedImage back = LoadImage(dir / "p.png");
  EXPECT_EQ(back.pixels.width(), 32);
  EXPECT_EQ(back.format, "png");
}

TEST(ExrRead, MissingAndNonExrFilesAreClearErrors) {
  test::ScratchDir dir;
  EXPECT_THROW(ReadExr(dir / "absent.exr"), Error);
  std::ofstream(dir / "text.exr") << "not an exr";
  try {
    ReadExr(dir / "text.exr");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("text.exr"), std::string::npos);
  }
}

}  // namespace
}  // namespace vbl
