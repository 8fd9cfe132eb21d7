#include "core/exr_chunks.h"

#include <OpenEXR/openexr.h>
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <vector>
#include <string>

#include "core/error.h"
#include "core/exr_compression.h"

namespace vbl {
namespace {

// OpenEXRCore reports details through a callback; the last one is kept for the error line.
thread_local std::string g_last_message;
void KeepMessage(exr_const_context_t, exr_result_t, const char* message) { g_last_message = message ? message : ""; }

class ReadContext {
 public:
  explicit ReadContext(const std::string& path) {
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = &KeepMessage;
    init.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;  // messages go to KeepMessage, not stderr
    g_last_message.clear();
    if (exr_start_read(&ctx_, path.c_str(), &init) != EXR_ERR_SUCCESS) {
      Fail("{}: not a readable OpenEXR file: {}", path, g_last_message.empty() ? "bad header" : g_last_message);
    }
  }
  ~ReadContext() { exr_finish(&ctx_); }
  ReadContext(const ReadContext&) = delete;
  ReadContext& operator=(const ReadContext&) = delete;
  exr_context_t get() const { return ctx_; }

 private:
  exr_context_t ctx_ = nullptr;
};

// The header bytes, read as far as the scan needs (headers are small; a file is not read whole).
class HeaderBytes {
 public:
  HeaderBytes(const std::string& path, std::uint64_t size) : in_(path, std::ios::binary), size_(size) {}
  // True when byte i exists in the file.
  bool Has(std::uint64_t i) {
    if (i >= size_) return false;
    while (i >= bytes_.size()) {
      const std::size_t more = std::max<std::size_t>(bytes_.size(), 1 << 16);
      const std::size_t old = bytes_.size();
      bytes_.resize(std::min<std::uint64_t>(old + more, size_));
      in_.read(bytes_.data() + old, std::streamsize(bytes_.size() - old));
      if (!in_) return false;
    }
    return true;
  }
  char At(std::uint64_t i) const { return bytes_[i]; }

 private:
  std::ifstream in_;
  std::uint64_t size_;
  std::vector<char> bytes_;
};

// The size of the OpenEXR attribute types whose values have one (ImfStandardAttributes and the
// file layout); 0 for the variable ones (strings, channel lists, previews, opaque types).
int FixedAttributeSize(const std::string& type) {
  static const std::pair<const char*, int> kSizes[] = {
      {"box2i", 16}, {"box2f", 16}, {"compression", 1}, {"lineOrder", 1}, {"envmap", 1}, {"deepImageState", 1},
      {"int", 4}, {"float", 4}, {"double", 8}, {"rational", 8}, {"timecode", 8}, {"keycode", 28},
      {"v2i", 8}, {"v2f", 8}, {"v2d", 16}, {"v3i", 12}, {"v3f", 12}, {"v3d", 24}, {"m33f", 36}, {"m33d", 72},
      {"m44f", 64}, {"m44d", 128}, {"chromaticities", 32}, {"tiledesc", 9}};
  for (const auto& [name, size] : kSizes)
    if (type == name) return size;
  return 0;
}

std::uint32_t ReadU32(HeaderBytes& b, std::uint64_t at) {
  std::uint32_t v = 0;
  for (int k = 3; k >= 0; --k) v = v << 8 | std::uint8_t(b.At(at + std::uint64_t(k)));
  return v;
}

// The variable-size values whose own lengths OpenEXR's C++ reader trusts: a preview's width x
// height (it allocates w x h pixels, then reads: 1.85 GB asked of a 31 KB file the fuzzer
// found), a string vector's lengths and a channel list's entries must fill the declared size
// exactly (the reader reads by their structure, then goes on from where it stopped).
void CheckVariableValue(HeaderBytes& b, const std::string& path, int header, const std::string& name, const std::string& type,
                        std::uint64_t at, std::uint64_t n) {
  if (n > 0 && !b.Has(at + n - 1)) Fail("{}: not a readable OpenEXR file: attribute '{}' runs past the end", path, name);
  auto bad = [&](const std::string& why) {
    Fail("{}: not a readable OpenEXR file: header {} attribute '{}' ({}): {}", path, header, name, type, why);
  };
  if (type == "preview") {
    if (n < 8) bad("shorter than a preview's width and height");
    const std::uint64_t w = ReadU32(b, at), h = ReadU32(b, at + 4);
    if (8 + 4 * w * h != n) bad(fmt::format("a {} x {} preview needs {} bytes, the attribute has {}", w, h, 8 + 4 * w * h, n));
  } else if (type == "stringvector") {
    for (std::uint64_t i = 0; i < n;) {
      if (n - i < 4) bad("a string's length is cut off");
      const std::uint64_t len = ReadU32(b, at + i);
      if (len > n - i - 4) bad(fmt::format("a string of {} bytes in {} remaining", len, n - i - 4));
      i += 4 + len;
    }
  } else if (type == "chlist") {
    std::uint64_t i = 0;
    for (;;) {
      if (i >= n) bad("no terminating empty name");
      if (b.At(at + i) == 0) {
        // The reader stops at the terminator: bytes after it would be read as the next attribute.
        if (i + 1 != n) bad(fmt::format("the list ends at byte {} of its {}", i + 1, n));
        break;
      }
      while (i < n && b.At(at + i) != 0) ++i;  // the channel's name
      if (n - i < 1 + 16) bad("a channel's entry is cut off");
      i += 1 + 16;  // its type, pLinear, reserved, x and y sampling
    }
  }
}

// Walks the headers' attributes (name, type, 4-byte size, value; a 0 byte ends a header, and in
// a multi-part file an empty header ends the list) and refuses any whose size runs past the end
// of the file: OpenEXR's C++ reader allocates a string attribute's declared size before reading
// it (1.7 GB for a 35 KB file found by fuzz/exr_fuzz), and OpenEXRCore let that header pass.
void CheckAttributeSizes(const std::string& path, std::uint64_t file_size) {
  HeaderBytes b(path, file_size);
  if (!b.Has(7)) Fail("{}: not a readable OpenEXR file: {} bytes, shorter than the magic number and version", path, file_size);
  const std::uint32_t version = std::uint8_t(b.At(4)) | std::uint32_t(std::uint8_t(b.At(5))) << 8 |
                                std::uint32_t(std::uint8_t(b.At(6))) << 16 | std::uint32_t(std::uint8_t(b.At(7))) << 24;
  const bool multipart = version & 0x1000;
  std::uint64_t at = 8;
  auto text = [&](const char* what) {
    std::string t;
    for (;; ++at) {
      if (!b.Has(at)) Fail("{}: not a readable OpenEXR file: the header ends inside an attribute's {}", path, what);
      if (b.At(at) == 0) break;
      if (t.size() >= 255) Fail("{}: not a readable OpenEXR file: an attribute {} longer than 255 bytes", path, what);
      t += b.At(at);
    }
    ++at;
    return t;
  };
  for (int header = 0;; ++header) {
    if (!b.Has(at)) Fail("{}: not a readable OpenEXR file: the header list ends without its terminator", path);
    if (b.At(at) == 0) break;  // an empty header: the end of a multi-part list
    for (;;) {
      if (!b.Has(at)) Fail("{}: not a readable OpenEXR file: header {} runs past the end of the file", path, header);
      if (b.At(at) == 0) {
        ++at;
        break;
      }
      const std::string name = text("name"), type = text("type");
      if (!b.Has(at + 3)) Fail("{}: not a readable OpenEXR file: attribute '{}' has no size", path, name);
      std::int32_t n = 0;
      for (int k = 3; k >= 0; --k) n = std::int32_t(std::uint32_t(n) << 8 | std::uint8_t(b.At(at + std::uint64_t(k))));
      at += 4;
      // A fixed-size type's value is that size: OpenEXR's C++ reader reads the type's bytes
      // whatever the size field says, so a mismatch puts it out of step with the file (where
      // it then read garbage as a string's size: found by fuzz/exr_fuzz, 1.9 GB for 1.4 KB).
      if (const int want = FixedAttributeSize(type); want > 0 && n != want) {
        Fail("{}: not a readable OpenEXR file: header {} attribute '{}' ({}) is {} bytes, its type has {}", path, header,
             name, type, n, want);
      }
      if (n < 0 || std::uint64_t(n) > file_size - at) {
        Fail("{}: not a readable OpenEXR file: header {} attribute '{}' ({}) claims {} bytes, {} remain in the file", path,
             header, name, type, n, file_size - at);
      }
      CheckVariableValue(b, path, header, name, type, at, std::uint64_t(n));
      at += std::uint64_t(n);
    }
    if (!multipart) break;
  }
}

}  // namespace

// Worst-case expansion of stored bytes to decoded bytes, per codec:
//  - RLE: a run of 128 bytes is stored in 2 (64x).
//  - ZIP, ZIPS: deflate expands by at most 1032:1; PXR24 deflates 24-bit floats (x 4/3).
//  - PIZ: a Huffman-coded run of up to 256 16-bit values costs at least 9 bits (~455x).
//  - B44(A): 14 bytes (or 3 for a flat block) per 4 x 4 halfs of 32 bytes.
//  - DWAA, DWAB: DCT coefficients through Huffman and deflate: as ZIP on top of RLE.
// Each bound is doubled; a chunk may in any case decode to 64 KiB whatever its stored size.
double MaxExpansion(int compression) {
  switch (compression) {
    case EXR_COMPRESSION_NONE: return 1;
    case EXR_COMPRESSION_RLE: return 2 * 64;
    case EXR_COMPRESSION_ZIPS:
    case EXR_COMPRESSION_ZIP: return 2 * 1032;
    case EXR_COMPRESSION_PXR24: return 2 * 1032 * 4.0 / 3;
    case EXR_COMPRESSION_PIZ: return 2 * 456;
    case EXR_COMPRESSION_B44:
    case EXR_COMPRESSION_B44A: return 2 * 32.0 / 3;
    case EXR_COMPRESSION_DWAA:
    case EXR_COMPRESSION_DWAB: return 2 * 1032 * 64;
    default: return 2 * 1032 * 64;
  }
}

int CheckExrHeaders(const std::string& path) {
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) Fail("{}: cannot read: {}", path, ec.message());
  CheckAttributeSizes(path, file_size);
  const ReadContext ctx(path);
  int parts = 0;
  if (exr_get_count(ctx.get(), &parts) != EXR_ERR_SUCCESS || parts < 1) Fail("{}: no part in the file", path);
  // Every part's offset table is 8 bytes a chunk, in the file: a header declaring more chunks
  // than the file can list (a huge window of tiny tiles) is refused before a reader allocates
  // the table (OpenEXR's C++ reader allocated 1.7 GB for one such 35 KB file).
  std::uint64_t table_bytes = 0;
  for (int p = 0; p < parts; ++p) {
    int32_t chunks = 0;
    if (exr_get_chunk_count(ctx.get(), p, &chunks) != EXR_ERR_SUCCESS || chunks < 0) {
      Fail("{}: part {}: cannot count its chunks: {}", path, p, g_last_message);
    }
    table_bytes += 8 * std::uint64_t(chunks);
  }
  if (table_bytes > file_size) {
    Fail("{}: the headers declare {} chunks, whose offset tables alone need {} bytes; the file has {}", path,
         table_bytes / 8, table_bytes, file_size);
  }
  return parts;
}

ExrChunkSummary CheckExrChunks(const std::string& path, int part) {
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) Fail("{}: cannot read: {}", path, ec.message());
  const ReadContext ctx(path);
  exr_storage_t storage{};
  exr_compression_t compression{};
  exr_attr_box2i_t dw{};
  if (exr_get_storage(ctx.get(), part, &storage) != EXR_ERR_SUCCESS ||
      exr_get_compression(ctx.get(), part, &compression) != EXR_ERR_SUCCESS ||
      exr_get_data_window(ctx.get(), part, &dw) != EXR_ERR_SUCCESS) {
    Fail("{}: part {}: cannot read the part's header: {}", path, part, g_last_message);
  }
  ExrChunkSummary s;
  if (storage == EXR_STORAGE_DEEP_SCANLINE || storage == EXR_STORAGE_DEEP_TILED) return s;
  const double expansion = MaxExpansion(compression);
  constexpr std::uint64_t kFloorBytes = 64 << 10;

  auto check = [&](exr_result_t r, const exr_chunk_info_t& c, const std::string& where) {
    if (r != EXR_ERR_SUCCESS) {
      Fail("{}: part {}: {}: {} ({})", path, part, where, exr_get_error_code_as_string(r), g_last_message);
    }
    if (c.packed_size == 0) Fail("{}: part {}: {}: the chunk is empty (0 bytes)", path, part, where);
    if (c.data_offset > file_size || c.packed_size > file_size - c.data_offset) {
      Fail("{}: part {}: {}: {} bytes at offset {} run past the end of the file ({} bytes)", path, part, where,
           c.packed_size, c.data_offset, file_size);
    }
    // A stored chunk is never larger than its pixels (a codec that would grow them stores them raw).
    if (c.packed_size > c.unpacked_size) {
      Fail("{}: part {}: {}: {} bytes stored for {} bytes of pixels", path, part, where, c.packed_size, c.unpacked_size);
    }
    if (compression == EXR_COMPRESSION_NONE && c.packed_size != c.unpacked_size) {
      Fail("{}: part {}: {}: uncompressed, but {} bytes stored for {} bytes of pixels", path, part, where, c.packed_size,
           c.unpacked_size);
    }
    if (double(c.unpacked_size) > std::max(double(kFloorBytes), expansion * double(c.packed_size))) {
      Fail("{}: part {}: {}: {} bytes cannot decode to the {} bytes of pixels it claims ({} expands at most {:.0f}x)",
           path, part, where, c.packed_size, c.unpacked_size, CompressionName(Imf::Compression(compression)), expansion);
    }
    ++s.chunks;
    s.packed_bytes += c.packed_size;
    s.unpacked_bytes += c.unpacked_size;
  };

  if (storage == EXR_STORAGE_SCANLINE) {
    int32_t lines = 0;
    if (exr_get_scanlines_per_chunk(ctx.get(), part, &lines) != EXR_ERR_SUCCESS || lines <= 0) {
      Fail("{}: part {}: cannot tell the lines per chunk: {}", path, part, g_last_message);
    }
    for (std::int64_t y = dw.min.y; y <= dw.max.y; y += lines) {
      exr_chunk_info_t c{};
      const exr_result_t r = exr_read_scanline_chunk_info(ctx.get(), part, int(y), &c);
      check(r, c, fmt::format("chunk {} (lines from {})", s.chunks, y));
    }
  } else {
    uint32_t tx = 0, ty = 0;
    exr_tile_level_mode_t mode{};
    exr_tile_round_mode_t round{};
    int32_t w = 0, h = 0;
    if (exr_get_tile_descriptor(ctx.get(), part, &tx, &ty, &mode, &round) != EXR_ERR_SUCCESS || tx == 0 || ty == 0 ||
        exr_get_level_sizes(ctx.get(), part, 0, 0, &w, &h) != EXR_ERR_SUCCESS || w <= 0 || h <= 0) {
      Fail("{}: part {}: cannot read the tiling: {}", path, part, g_last_message);
    }
    const std::int64_t nx = (std::int64_t(w) + tx - 1) / tx, ny = (std::int64_t(h) + ty - 1) / ty;
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        exr_chunk_info_t c{};
        const exr_result_t r = exr_read_tile_chunk_info(ctx.get(), part, int(i), int(j), 0, 0, &c);
        check(r, c, fmt::format("tile ({}, {})", i, j));
      }
  }
  return s;
}

}  // namespace vbl
