// vbl-preprocess as a library: hdr/probe.####.exr -> env/env.####.exr.
//   1. stabilisation: find the ball in every frame (core/ball_finder.h), repair the track, write it;
//   2. mirror ball -> lat-long with tables built once (latlong_remap.h), at each frame's centre
//      (with a camera track, once per rotation of the rig);
//   3. blur the hidden region (hidden_region.h);
//   4. apply the colour transform (calib/color.json), once, recorded in the metadata.
// Frames whose recorded vbl:params and vbl:inputs match are skipped (--force redoes them).
#pragma once

#include <string>

#include "core/cli.h"
#include "core/track_options.h"
#include "core/progress.h"
#include "core/ball_finder.h"
#include "preprocess/hidden_region.h"

namespace vbl::preprocess {

struct PreprocessOptions {
  std::string input;        // probe sequence pattern (linear RGB mirror-ball frames)
  std::string output;       // lat-long sequence pattern
  std::string probe_file;   // calib/probe.json (vbl.probe/1)
  std::string color_file;   // calib/color.json (vbl.color/1); empty: no colour transform
  std::string track_file;   // where the ball track goes; empty: <output folder>/track.json
  // A moving rig: the plate camera's track and its calibration (calib/plate_camera.json). The
  // probe turns with the plate camera: probe_to_world(t) = plate_to_world(t) x probe_to_plate,
  // probe_to_plate = the calibrated plate pose^T x probe.json's probe_to_world, so the maps stay
  // fixed to the world. Each map records the rotation it used (vbl:probe_to_world).
  TrackOptions camera_track;
  std::string plate_camera;
  int width = 0, height = 0;  // 0: height = ball diameter (px), width = 2 x height
  bool stabilise = true;
  bool strict = false;        // a frame without the ball fails the run instead of holding
  int max_taps_per_axis = 8;
  TrackerOptions tracker;
  HiddenRegionOptions hidden;
  bool blur_hidden = true;
  // Decoded probe frames kept from tracking for resampling, up to this many MiB (0: every frame
  // is read twice): a 1024² float probe is 12 MiB, its second read ~40 ms.
  int probe_cache_mb = 1024;
  FrameOptions frames;
  OutputOptions out;
};

// Checks the options (files exist, sizes are sane); throws vbl::Error naming the option.
void ValidateOptions(const PreprocessOptions& options);

RunSummary RunPreprocess(const PreprocessOptions& options);

}  // namespace vbl::preprocess
