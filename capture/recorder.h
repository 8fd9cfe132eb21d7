// vbl-capture record as a library: every sensor of the rig acquired by its own thread, frames
// grouped across sensors (FrameSync), complete groups handed to writer threads through a bounded
// queue and written losslessly to <out>/<sensor>.####.exr (UINT, PIZ). Acquisition never waits on
// the disk: when the queue is full a group is dropped and counted. Incomplete groups (a sensor
// missing, a buffer with lost packets, timestamps apart) are counted and listed in record.json;
// their good frames are still written (a damaged buffer never is), so the merge, finding a
// sensor's frame missing, never merges them.
// A sensor that dies (control lost, a device gone, any error its source throws: a damaged replay
// frame, a failed dequeue) is torn down off its thread; the others keep streaming, every frame
// already grouped is kept, and the run reports the lost sensor (vbl-capture exits 1). A status line every few
// seconds: fps per sensor, drops, queue depth, % clipped and % below the noise floor. At the end
// <out>/record.json lists what was written, missing, dropped and lost.
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "capture/frame_sync.h"
#include "core/calibration_files.h"
#include "core/progress.h"

namespace vbl::capture {

struct RecordOptions {
  std::string rig;            // rig.json with each sensor's "acquisition"
  std::string out;            // folder for <sensor>.####.exr and record.json
  int groups = 0;             // synchronised frames to record; 0: until every source ends
  double seconds = 0;         // or for this long (0: no limit)
  int first_frame = 1;        // the first file's frame number
  int queue_groups = 32;      // the bounded queue, in groups
  int writers = 2;
  std::string compression = "piz";  // lossless only (core/exr_compression.h): none is the fastest to write
  bool real_time = true;      // replay at the rig's fps (false: as fast as it reads)
  double tolerance_ms = 0;    // timestamps of one group at most this far apart (0: unchecked)
  double status_every_s = 2;
  // The rig itself, instead of reading `rig` (vbl live passes the one it loaded, its sources set).
  std::optional<RigCalibration> rig_calibration;
  // Taps for vbl live's preview, called on the acquisition threads: each complete group once it
  // is queued for writing (a copy is the tap's to make; it must not block), and each sensor lost.
  std::function<void(const FrameGroup&)> on_group;
  std::function<void(int sensor, const std::string& why)> on_lost;
  // ... and each group counted incomplete or dropped (called under the grouping's lock: quick).
  std::function<void(std::int64_t group, const std::string& why)> on_incomplete;
  std::function<void(std::int64_t group)> on_dropped;
  // Stops the recording when it turns true (checked as the status line is).
  const std::atomic<bool>* cancel = nullptr;
};

struct RecordResult {
  RunSummary summary;                  // written = groups written; failed = incomplete groups (unit: groups)
  std::int64_t dropped = 0;            // complete groups the full queue refused
  std::vector<std::string> lost;       // "sensor2 (aravis:...): control lost ..."
  std::vector<std::pair<std::int64_t, std::string>> incomplete;  // group index, why
};

RecordResult RunRecord(const RecordOptions& options);

}  // namespace vbl::capture
