// vbl live: the whole chain in memory while the take runs — the rig's sources (the recorder's:
// Aravis cameras, V4L2, a replay of recorded raw frames), frame grouping across sensors, the
// noise-aware HDR merge with the rig calibration, ball tracking and the lat-long remap with the
// probe calibration and the colour fit, and the renderer (MIS by default) compositing the scene
// into the plate. Each stage runs on its own thread, with one-slot hand-offs between them where
// the newest frame wins (live/handoff.h): a stage slower than the cameras drops frames (counted)
// and never slows the ones before it. The stage libraries stay independent of each other; this
// is the one place that links them all.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "core/image.h"
#include "live/live_stats.h"
#include "render/cpu/render_frame.h"

namespace vbl::live {

struct LiveOptions {
  // A recorded take laid out as vbl-fixture writes one (raw/<sensor>.####.exr, plate/, calib/
  // with the calibrations `vbl run` made: rig.json, probe.json, plate_camera.json, color.json,
  // ground.json), replayed at the rig's frame rate.
  std::string replay;
  // Otherwise the rig's own sources: calib/rig.json's "acquisition" per sensor, the other
  // calibrations from `calib` and the plate (a sequence, or none: the object over black).
  std::string rig, calib, plate;
  std::string scene;        // a scene file; empty: a grey sphere on the calibrated ground
  double fps = 0;           // replay rate; 0: the rig's
  int preview_width = 640;  // the composite's width (the plate camera's aspect)
  int map_height = 256;     // the lat-long map's height; 0: the ball's diameter (as vbl-preprocess)
  // The ball's edge model (core/ball_edge_fit.h) refines the ray fit on large balls: 0.1 px
  // better, and most of a frame's time on a 1024² probe; off by default on set.
  bool edge_model = false;
  render::RenderOptions render;
  int frames = 0;           // stop after this many composites; 0: until the sources end
  double seconds = 0;       // or after this long
  // Every frame through every stage (each hand-off waits instead of dropping): for tests and
  // for comparing with the offline pipeline, never on set.
  bool lossless = false;
  // Also record the raw frames here, exactly as vbl-capture record does (it is its recorder,
  // capture/recorder.h): the preview takes a copy of each group the recorder queued, and drops
  // frames rather than ever making the recorder drop one.
  std::string record;
  std::string record_compression = "piz";  // the raw frames' (lossless; none: least CPU, most disk)
  // The preview's threads' nice value: 10 lets the cameras and the writers run first on a
  // machine they fill; 0 shares it equally (live/preview_arena.h).
  int preview_nice = 10;
};

// The latest images, for the monitor page (display-referred elsewhere).
struct LiveImages {
  ImageF probe, map, composite;  // working-space floats
  double ball_cx = 0, ball_cy = 0, ball_radius = 0;
  std::int64_t frame = 0;
};

class LiveChain {
 public:
  explicit LiveChain(const LiveOptions& options);
  ~LiveChain();

  // Runs until the sources end, `frames` composites, `seconds`, or Stop(). Calls `on_composite`
  // (from the render thread) with each composite and its frame number.
  void Run(const std::function<void(const ImageF& composite, std::int64_t frame)>& on_composite = {});
  void Stop() { stop_ = true; }

  LiveStats& stats() { return *stats_; }
  // With `record`: groups the recorder's writers could not keep up with (0 on a healthy rig).
  std::int64_t record_drops() const { return record_drops_; }
  std::int64_t recorded() const { return recorded_; }
  std::int64_t record_incomplete() const { return record_incomplete_; }  // groups missing a sensor's frame
  // A copy of the latest images (thread-safe).
  LiveImages Images() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<LiveStats> stats_;
  std::atomic<bool> stop_{false};
  std::int64_t record_drops_ = 0, recorded_ = 0, record_incomplete_ = 0;
};

}  // namespace vbl::live
