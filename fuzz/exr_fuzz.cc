// libFuzzer target: the EXR reader as the stages and `vbl info` use it. Headers of every part,
// the chunk-table check, and the decode with a stage's size check (at most 2^20 samples, as a
// stage that knows its frame size refuses anything else before decoding). Anything but a
// vbl::Error (a crash, a sanitizer report, an allocation past libFuzzer's limit, a hang) is a bug.
#include <OpenEXR/ImfThreading.h>
#include <tbb/global_control.h>

#include <cstddef>
#include <cstdint>
#include <memory>

#include "core/error.h"
#include "core/exr_chunks.h"
#include "core/exr_read.h"
#include "fuzz/fuzz_input_file.h"

// One thread: on inputs of a few KiB, handing chunks to OpenEXR's and TBB's pools cost more than
// the decoding (8-40 inputs a second with them).
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  Imf::setGlobalThreadCount(0);
  static auto one = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = vbl::fuzz::WriteInput(data, size, ".exr");
  try {
    const vbl::ExrFileInfo info = vbl::ReadExrInfo(path);
    for (const vbl::ExrPartInfo& part : info.parts) {
      try {
        if (!part.deep) vbl::CheckExrChunks(path, part.index);
        vbl::ExrReadOptions o;
        o.part_index = part.index;
        o.check_header = [](const vbl::ExrPartInfo& p) {
          if (std::int64_t(p.width()) * p.height() * std::int64_t(p.channels.size()) > (1 << 20)) vbl::Fail("too large");
        };
        vbl::ReadExr(path, o);
      } catch (const vbl::Error&) {
      }
    }
  } catch (const vbl::Error&) {
  }
  return 0;
}
