// Damaged EXR files are refused before they cost memory or time, and never read as good
// (core/exr_chunks.h, core/exr_checksum.h): headers that declare gigapixels over a file of a few
// kilobytes, offset tables of garbage, empty chunks, chunks too small for what they claim, and
// bits flipped inside a lossless chunk. And the other side: legit frames that compress as well as
// a codec can (constant images) still read, with every codec.
#include <gtest/gtest.h>

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfPreviewImageAttribute.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>

#include "core/error.h"
#include "core/exr_checksum.h"
#include "core/exr_chunks.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/info.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

namespace fs = std::filesystem;

// A file as OpenEXR writes it when no pixel is ever written: the header, then an offset table
// of zeros (one 8-byte entry per chunk). Returns the table's position.
std::uint64_t WriteHeaderOnly(const std::string& path, int w, int h, Imf::Compression c) {
  Imf::Header header(w, h);
  header.compression() = c;
  for (const char* name : {"B", "G", "R"}) header.channels().insert(name, Imf::Channel(Imf::HALF));
  std::int64_t chunks = 0;
  { Imf::OutputFile file(path.c_str(), header); }
  const int lines = c == Imf::NO_COMPRESSION || c == Imf::RLE_COMPRESSION || c == Imf::ZIPS_COMPRESSION ? 1
                    : c == Imf::ZIP_COMPRESSION || c == Imf::PXR24_COMPRESSION                         ? 16
                                                                                                         : 32;
  chunks = (h + lines - 1) / lines;
  return fs::file_size(path) - std::uint64_t(chunks) * 8;
}

void Patch(const std::string& path, std::uint64_t at, const void* bytes, std::size_t n) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(std::streamoff(at));
  f.write(static_cast<const char*>(bytes), std::streamsize(n));
}

void Append(const std::string& path, const void* bytes, std::size_t n) {
  std::ofstream(path, std::ios::app | std::ios::binary).write(static_cast<const char*>(bytes), std::streamsize(n));
}

// Overwrites the 4-byte size field of attribute `name` (of `type`) in the file at `path`.
void PatchAttributeSize(const std::string& path, const std::string& name, const std::string& type, std::int32_t size) {
  std::ifstream in(path, std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), {}};
  const std::string key = name + '\0' + type + '\0';
  const std::size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos) << name;
  Patch(path, at + key.size(), &size, 4);
}

// Flips the bits of `mask` in byte `at` of the file.
void FlipBits(const std::string& path, std::uint64_t at, char mask) {
  char byte = 0;
  std::ifstream(path, std::ios::binary).seekg(std::streamoff(at)).read(&byte, 1);
  byte = char(byte ^ mask);
  Patch(path, at, &byte, 1);
}

// An image of noisy radiance, seeded.
ImageF NoisyImage(int w, int h, unsigned seed) {
  ImageF img(w, h, 3);
  std::mt19937 rng(seed);
  std::lognormal_distribution<float> radiance(0.0f, 2.0f);
  for (float& v : img.pixels()) v = radiance(rng);
  return img;
}

long PeakRssKb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

// 26000 x 26000 x 3 half channels (just under the 2^31-sample cap) in a 7 KB file: refused from
// the offset table in milliseconds, without touching the 7.9 GB the pixels would take.
TEST(ExrDamage, AGigapixelHeaderOverAFewKilobytesIsRefusedBeforeAllocating) {
  test::ScratchDir dir;
  const std::string path = dir / "bomb.exr";
  WriteHeaderOnly(path, 26000, 26000, Imf::PIZ_COMPRESSION);
  ASSERT_LT(fs::file_size(path), 30000u);
  const long rss0 = PeakRssKb();
  const auto t0 = std::chrono::steady_clock::now();
  const std::string why = test::ErrorOf([&] { ReadExr(path); });
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_NE(why.find("bomb.exr: part 0: chunk 0 (lines from 0)"), std::string::npos) << why;
  EXPECT_LT(s, 1.0);
  EXPECT_LT(PeakRssKb() - rss0, 100 * 1024) << "KB of peak memory for a refused header";
}

// Found by fuzz/exr_fuzz: a string attribute whose size field claims 1.7 GB. OpenEXR's C++
// reader allocated it before reading (5 s, 1.7 GB for a 35 KB file) and OpenEXRCore let it pass;
// the header scan refuses it first.
TEST(ExrDamage, AnAttributeClaimingMoreThanTheFileIsRefusedBeforeAllocating) {
  test::ScratchDir dir;
  const std::string p = dir / "attr.exr";
  Metadata m;
  m.stage = "test";
  WriteExr(p, ImageF(16, 8, 3, 1.0f).view(), m);
  PatchAttributeSize(p, "vbl:stage", "string", 0x7fffffff);
  const long rss0 = PeakRssKb();
  for (const auto& read : std::vector<std::function<void()>>{[&] { ReadExrInfo(p); }, [&] { ReadExr(p); }}) {
    const std::string why = test::ErrorOf(read);
    EXPECT_NE(why.find("attribute 'vbl:stage' (string) claims 2147483647 bytes"), std::string::npos) << why;
  }
  EXPECT_LT(PeakRssKb() - rss0, 100 * 1024);
  // Found next: a fixed-size attribute whose size field says otherwise ('compression', 1 byte,
  // declared 65). OpenEXR's C++ reader reads its 1 byte, falls out of step with the file and
  // reads garbage as a string's size (1.9 GB for a 1.4 KB file).
  WriteExr(p, ImageF(16, 8, 3, 1.0f).view(), m);
  PatchAttributeSize(p, "compression", "compression", 65);
  EXPECT_NE(test::ErrorOf([&] { ReadExrInfo(p); }).find("attribute 'compression' (compression) is 65 bytes, its type has 1"),
            std::string::npos);
}

// Found by the campaign: values whose own lengths OpenEXR's C++ reader trusts — a preview's
// width and height (it allocates w x h pixels, then reads: 1.85 GB asked of a 31 KB file).
TEST(ExrDamage, APreviewLargerThanItsAttributeIsRefused) {
  test::ScratchDir dir;
  const std::string p = dir / "preview.exr";
  {
    Imf::Header header(8, 4);
    header.channels().insert("Y", Imf::Channel(Imf::HALF));
    header.insert("preview", Imf::PreviewImageAttribute(Imf::PreviewImage(4, 2)));
    Imf::OutputFile file(p.c_str(), header);
    std::vector<half> y(32, half(1.0f));
    Imf::FrameBuffer fb;
    fb.insert("Y", Imf::Slice(Imf::HALF, reinterpret_cast<char*>(y.data()), sizeof(half), sizeof(half) * 8));
    file.setFrameBuffer(fb);
    file.writePixels(4);
  }
  ASSERT_NO_THROW(ReadExr(p));
  std::ifstream in(p, std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), {}};
  const std::string key = std::string("preview") + '\0' + "preview" + '\0';
  const std::size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  const std::uint32_t width = 30000;
  Patch(p, at + key.size() + 4, &width, 4);  // after the size field: the preview's own width
  EXPECT_NE(test::ErrorOf([&] { ReadExrInfo(p); }).find("a 30000 x 2 preview needs 240008 bytes, the attribute has 40"),
            std::string::npos);
}

// Every EXR a fuzzing campaign found (fuzz/regressions/exr, fixed since) is refused in well under
// a second and 100 MB, by the header and info readers alike.
TEST(ExrDamage, EveryFuzzFindingIsRefusedQuickly) {
  const fs::path dir = fs::path(VBL_SOURCE_DIR) / "fuzz/regressions/exr";
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string p = entry.path().string();
    const long rss0 = PeakRssKb();
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_FALSE(test::ErrorOf([&] { ReadExrInfo(p); }).empty()) << p;
    EXPECT_FALSE(test::ErrorOf([&] { ReadExr(p); }).empty()) << p;
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0) << p;
    EXPECT_LT(PeakRssKb() - rss0, 100 * 1024) << p;
    ++files;
  }
  EXPECT_GE(files, 6);
}

// A real file with one line per chunk, then each kind of damage to its offset table or chunks.
class ChunkDamage : public ::testing::Test {
 protected:
  void SetUp() override {
    ImageF img(64, 8, 3, 0.25f);
    ExrWriteOptions o;
    o.compression = Imf::NO_COMPRESSION;
    WriteExr(good_, img.view(), {}, o);
    table_ = fs::file_size(good_) - (8 * 8 + 8 * (8 + 64 * 3 * 2));  // 8 entries, then 8 chunks: y, size, 384 bytes
    std::uint64_t first = 0;
    std::ifstream(good_, std::ios::binary).seekg(std::streamoff(table_)).read(reinterpret_cast<char*>(&first), 8);
    ASSERT_EQ(first, table_ + 64) << "the table sits where this test expects";
    ASSERT_NO_THROW(ReadExr(good_));
  }
  std::string Copy(const std::string& name) {
    const std::string p = dir_ / name;
    fs::copy_file(good_, p);
    return p;
  }
  test::ScratchDir dir_;
  std::string good_ = dir_ / "good.exr";
  std::uint64_t table_ = 0;
};

TEST_F(ChunkDamage, AGarbageOffsetIsRefused) {
  const std::string p = Copy("offsets.exr");
  const std::uint64_t garbage = 0x0123456789abcdefull;
  Patch(p, table_ + 3 * 8, &garbage, 8);
  const std::string why = test::ErrorOf([&] { ReadExr(p); });
  EXPECT_NE(why.find("offsets.exr: part 0: chunk 3 (lines from 3)"), std::string::npos) << why;
}

TEST_F(ChunkDamage, AnEmptyChunkIsRefusedNotReadAsZeros) {
  const std::string p = Copy("empty.exr");
  std::uint64_t offset = 0;
  std::ifstream(p, std::ios::binary).seekg(std::streamoff(table_ + 5 * 8)).read(reinterpret_cast<char*>(&offset), 8);
  const std::int32_t zero = 0;
  Patch(p, offset + 4, &zero, 4);  // the chunk's data size field
  const std::string why = test::ErrorOf([&] { ReadExr(p); });
  EXPECT_NE(why.find("empty.exr: part 0: chunk 5 (lines from 5): "), std::string::npos) << why;
  // Ours ("the chunk is empty") or OpenEXRCore's own ("Invalid packed size of 0").
  EXPECT_TRUE(why.find("empty") != std::string::npos || why.find("size of 0") != std::string::npos) << why;
}

TEST_F(ChunkDamage, ATruncatedFileIsRefused) {
  const std::string p = Copy("short.exr");
  fs::resize_file(p, fs::file_size(p) - 100);
  const std::string why = test::ErrorOf([&] { ReadExr(p); });
  EXPECT_NE(why.find("short.exr: part 0: chunk 7"), std::string::npos) << why;
}

// A 100-megapixel line stored in an 8-byte chunk: uncompressed it must be 600 MB; zipped, 8
// bytes cannot inflate to that. Refused without decoding.
TEST(ExrDamage, AChunkTooSmallForItsLineIsRefused) {
  test::ScratchDir dir;
  for (const Imf::Compression c : {Imf::NO_COMPRESSION, Imf::ZIPS_COMPRESSION}) {
    const std::string path = dir / (CompressionName(c) + ".exr");
    const std::uint64_t table = WriteHeaderOnly(path, 100000000, 1, c);
    const std::uint64_t chunk = fs::file_size(path);
    Patch(path, table, &chunk, 8);
    const std::int32_t leader[2] = {0, 8};
    Append(path, leader, sizeof leader);
    Append(path, "\x78\x9c\x03\x00\x00\x00\x00\x01", 8);
    const auto t0 = std::chrono::steady_clock::now();
    const std::string why = test::ErrorOf([&] { ReadExr(path); });
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
    EXPECT_NE(why.find(c == Imf::NO_COMPRESSION ? "uncompressed, but 8 bytes stored for 600000000 bytes"
                                                : "8 bytes cannot decode to the 600000000 bytes"),
              std::string::npos)
        << why;
  }
}

// A bit flipped in a PIZ chunk decodes without an error from OpenEXR, to garbage; the checksum
// written with the pixels refuses it. Flips at several places inside the chunk data.
TEST(ExrDamage, ABitFlippedInAPizChunkIsRefused) {
  test::ScratchDir dir;
  const ImageF img = NoisyImage(256, 128, 5);
  const std::string good = dir / "probe.exr";
  WriteExr(good, img.view(), {});
  ASSERT_NO_THROW(ReadExr(good));
  const std::uint64_t size = fs::file_size(good);
  int refused = 0, flips = 0;
  for (double at : {0.35, 0.5, 0.65, 0.8, 0.95}) {
    const std::string p = dir / ("flip" + std::to_string(flips++) + ".exr");
    fs::copy_file(good, p);
    const std::uint64_t pos = std::uint64_t(at * double(size));
    FlipBits(p, pos, 0x10);
    const std::string why = test::ErrorOf([&] { ReadExr(p); });
    refused += !why.empty();
    EXPECT_FALSE(why.empty()) << "a flip at byte " << pos << " of " << size << " read as good";
  }
  EXPECT_EQ(refused, flips);
}

// vbl info PATTERN checks every frame it lists: a bit flipped in frame 2 of 3 is that frame's
// problem (its checksum), named in its line, and the others read as intact.
TEST(ExrDamage, InfoOnAPatternNamesTheDamagedFrame) {
  test::ScratchDir dir;
  const ImageF img = NoisyImage(64, 32, 3);
  for (int f = 1; f <= 3; ++f) WriteExr(dir / ("s.000" + std::to_string(f) + ".exr"), img.view(), {});
  const std::string bad = dir / "s.0002.exr";
  FlipBits(bad, fs::file_size(bad) * 3 / 4, 0x04);
  char* text = nullptr;
  std::size_t size = 0;
  std::FILE* out = open_memstream(&text, &size);
  InfoOptions o;
  o.target = dir / "s.####.exr";
  const int problems = PrintInfo(o, out);
  std::fclose(out);
  const std::string printed(text, size);
  std::free(text);
  EXPECT_EQ(problems, 1) << printed;
  EXPECT_NE(printed.find("     2  UNREADABLE: "), std::string::npos) << printed;
  EXPECT_NE(printed.find("s.0002.exr: damaged: the decoded pixels do not match the checksum"), std::string::npos) << printed;
  EXPECT_NE(printed.find("     1  64 x 32 BGR half piz, checksum ok"), std::string::npos) << printed;
  EXPECT_NE(printed.find("     3  64 x 32 BGR half piz, checksum ok"), std::string::npos) << printed;
}

// Written by another tool (no checksum attribute): the structural checks still run, and a
// checksum that is not one is damage too.
TEST(ExrDamage, AMalformedChecksumIsDamageAndAStaleOneIsNotWritten) {
  test::ScratchDir dir;
  ImageF img(16, 8, 3, 1.0f);
  Metadata m;
  m.extra[kChecksumAttribute] = "xxh3-rows half R,G,B 0000000000000000";  // stale, from an input
  WriteExr(dir / "a.exr", img.view(), m);
  EXPECT_NO_THROW(ReadExr(dir / "a.exr"));  // the writer replaced it with the right one
  ExrWriteOptions lossy;
  lossy.compression = Imf::DWAA_COMPRESSION;
  WriteExr(dir / "b.exr", img.view(), m, lossy);
  for (const AttributeText& a : ReadExrInfo(dir / "b.exr").parts[0].attributes) EXPECT_NE(a.name, kChecksumAttribute);
  EXPECT_FALSE(ParsePixelChecksum("xxh3-rows half R,,B 0000000000000000"));
  EXPECT_FALSE(ParsePixelChecksum("xxh3-rows half R,G,B 00000000"));
  EXPECT_FALSE(ParsePixelChecksum("md5 half R 0000000000000000"));
  ASSERT_TRUE(ParsePixelChecksum("xxh3-rows uint Y 00000000000000ff"));
  EXPECT_EQ(ParsePixelChecksum("xxh3-rows uint Y 00000000000000ff")->hash, 255u);
}

// The legit extreme: constant frames, which each codec compresses as far as it can (measured:
// RLE 64x, ZIP ~970x, PIZ ~400x, PXR24 float ~1280x, DWAB float ~20000x), with chunks above the
// 64 KiB any chunk may decode to (8192 wide: one line of half is 48 KiB, of float 96 KiB) —
// every codec, HALF and FLOAT, zero and one.
TEST(ExrDamage, ConstantFramesOfEveryCodecStillRead) {
  test::ScratchDir dir;
  for (const std::string& name : CompressionNames()) {
    for (const float value : {0.0f, 1.0f}) {
      for (const ExrPixelType type : {ExrPixelType::kHalf, ExrPixelType::kFloat}) {
        ImageF img(8192, 64, 3, value);
        ExrWriteOptions o;
        o.compression = ParseCompression(name);
        o.pixel_type = type;
        const std::string p = dir / "c.exr";
        WriteExr(p, img.view(), {}, o);
        ExrImage back;
        ASSERT_NO_THROW(back = ReadExr(p)) << name << " " << value << " " << (type == ExrPixelType::kHalf ? "half" : "float");
        EXPECT_EQ(back.pixels(5000, 40, 1), value) << name;
      }
    }
  }
}

}  // namespace
}  // namespace vbl
