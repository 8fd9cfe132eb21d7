// Where a sensor's frames come from when recording: a camera through Aravis (GigE Vision / USB3
// Vision, and Aravis's simulated cameras), or a replay of recorded raw frames. One source per
// sensor, each read by its own acquisition thread; a source that dies (a lost camera) says so and
// the others keep streaming.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "capture/frame_sync.h"
#include "core/calibration_files.h"

namespace vbl::capture {

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Starts streaming (cameras: acquisition on).
  virtual void Start() = 0;
  // The next frame, waiting up to timeout_ms: true with a frame; false on a timeout (`ended()`
  // and `lost()` tell a finished or dead source from a slow one).
  virtual bool Next(SensorFrame* frame, int timeout_ms) = 0;
  // Stops streaming; may block (a dead camera's registers time out), so the recorder calls it
  // off the acquisition threads.
  virtual void Stop() = 0;
  virtual bool ended() const { return false; }
  // True for sources read as fast as asked (a full-speed replay): the recorder paces them to
  // the other sensors and the writers.
  virtual bool paced_by_reader() const { return false; }
  // True for sources that decode recorded frames (replays, at any rate): a camera delivers on
  // its clock, but a replayed sensor whose frames take longest to decode (the brightest) would
  // fall behind the others and out of its groups, so the reader holds each within the sync
  // window of the slowest.
  virtual bool held_in_step() const { return false; }
  virtual bool lost() const { return false; }
  virtual std::string lost_reason() const { return {}; }
  virtual std::string description() const = 0;
};

// The source named by a sensor's acquisition settings (sensor index k of the rig); throws Error
// naming the sensor and the source when it cannot be opened.
std::unique_ptr<FrameSource> OpenSource(const RigCalibration& rig, int k, bool replay_at_recorded_rate);

// Replay of raw/<sensor>.####.exr (UINT): frame ids are the frame numbers, timestamps frame / fps.
std::unique_ptr<FrameSource> OpenReplaySource(const std::string& pattern, int sensor, double fps, bool real_time);

// For tests and demos: what Aravis's in-process fake camera ("Fake" interface) shows, as a
// function of the frame count — the fixtures' sensor images, so a recording can be checked
// pixel for pixel. Set before the camera opens; empty: Aravis's own pattern.
using FakeCameraFill = std::function<ImageU32(std::uint64_t frame_count)>;
void SetFakeCameraFill(FakeCameraFill fill);

}  // namespace vbl::capture
