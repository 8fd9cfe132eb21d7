#include "core/exr_chunks.h"

#include <OpenEXR/openexr.h>
#include <fmt/format.h>

#include <filesystem>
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
