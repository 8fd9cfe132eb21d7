// vbl-capture merge as a library: synchronised raw frames of every sensor + the rig calibration
// -> hdr/probe.####.exr. A frame that any sensor lacks is an incomplete group: counted, reported
// and never merged. Up-to-date frames are skipped.
#pragma once

#include <string>

#include "core/cli.h"
#include "core/progress.h"

namespace vbl::capture {

struct MergeOptions {
  std::string rig;     // calib/rig.json
  std::string raw;     // pattern with {sensor} for the sensor id: raw/{sensor}.####.exr
  std::string output;  // hdr/probe.####.exr
  std::string method = "ml";  // ml | lpa0 | lpa1 (capture/hdr_merge.h)
  FrameOptions frames;
  OutputOptions out;
};

RunSummary RunMerge(const MergeOptions& options);

}  // namespace vbl::capture
