// Grouping the frames of several sensors into synchronised sets (one per trigger). Each sensor's
// frame ids are unwrapped (GigE Vision 1.x block ids, and Aravis's fake cameras, count
// 1..65535 and wrap to 1) and counted from that sensor's first frame, so group g holds every
// sensor's g-th trigger; timestamps must agree within a tolerance. A group is complete when every
// sensor delivered a complete buffer for it within the tolerance; it is released as soon as
// every sensor delivered it, or as incomplete once any sensor is `window` groups past it (a
// frame that never came). Incomplete groups are counted and named, never merged. A damaged
// buffer never anchors a sensor's count nor moves it on (its id may be garbage).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/raw_format.h"

namespace vbl::capture {

struct SensorFrame {
  int sensor = 0;
  std::uint64_t frame_id = 0;      // as the camera numbers it (wrapping)
  std::uint64_t timestamp_ns = 0;  // 0: unknown (no timestamp check)
  bool complete = true;            // false: the buffer lost packets or timed out
  ImageU32 pixels;
  RawFormat format;                // what the camera says of its CFA and bit depth (may be empty)
};

struct FrameGroup {
  std::int64_t index = 0;  // 0-based, from each sensor's first frame
  std::vector<SensorFrame> frames;  // by sensor; a missing one has empty pixels
  std::vector<bool> present;
  bool complete = false;
  std::string why;  // for an incomplete group: what was missing or late
};

class FrameSync {
 public:
  // `modulus`: ids run 1..modulus and wrap to 1 (0: 64-bit ids, no wrap).
  FrameSync(int sensors, std::uint64_t tolerance_ns, std::uint64_t modulus = 65535, int window = 8);

  // Adds a frame; returns the groups it finished, in index order.
  std::vector<FrameGroup> Push(SensorFrame frame);
  // A sensor that stopped (lost, end of stream): its pending groups no longer wait for it.
  std::vector<FrameGroup> EndOfStream(int sensor);
  // Every group still held, as incomplete where something is missing.
  std::vector<FrameGroup> Flush();

  // How many groups `sensor` is ahead of the slowest sensor still streaming (0 when it is the
  // slowest or has not started): a source the reader paces (replay) waits while this nears the
  // window, or its lead alone would release the others' groups as incomplete.
  std::int64_t Lead(int sensor) const;
  int window() const { return window_; }

  // The unwrapped id of a raw id from `sensor` (exposed for tests).
  std::int64_t Unwrap(int sensor, std::uint64_t raw);

 private:
  std::vector<FrameGroup> Release(bool all);
  FrameGroup Finish(FrameGroup g) const;

  int sensors_;
  std::uint64_t tolerance_ns_, modulus_;
  int window_;
  std::vector<bool> started_, ended_;
  std::vector<std::uint64_t> last_raw_;
  std::vector<std::int64_t> offset_, first_, newest_;
  std::map<std::int64_t, FrameGroup> pending_;
  std::int64_t next_release_ = 0;
};

}  // namespace vbl::capture
