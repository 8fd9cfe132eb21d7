// A recorded sensor served as a GigE Vision camera: Aravis's simulated GigE device
// (ArvGvFakeCamera) on a network address, streaming the sensor's raw frames in a loop at the
// rate the client asks. It rehearses a rig without cameras — an operator tries vbl live or a
// recording against a take already on disk, over the same network path as the real rig — and
// it is how the tests and bench/live drive four cameras on loopback.
#pragma once

#include <atomic>
#include <string>

namespace vbl::capture {

struct GigeServeOptions {
  std::string raw;      // one sensor's raw sequence, e.g. shot/raw/sensor0.####.exr
  std::string address;  // the interface's address (or name), e.g. 127.0.0.2
  std::string serial;   // the camera's serial: clients open "aravis:Aravis-Fake-<serial>"
};

// The GenICam PixelFormat name of the recorded frames (BayerRG12, Mono16, ...), which the rig
// file's acquisition must ask for.
std::string ServedPixelFormat(const GigeServeOptions& options);

// Loads the frames and serves them until `stop` (polled every 100 ms). Throws Error naming the
// file, or the address when it cannot be bound.
void ServeGige(const GigeServeOptions& options, const std::atomic<bool>& stop);

}  // namespace vbl::capture
