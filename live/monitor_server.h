// The monitor page of vbl live, served by cpp-httplib on its own thread:
//   GET /               the page (live/monitor_page.h)
//   GET /api/stats      the statistics as JSON (live/live_stats.h; the README documents it)
//   GET /composite.jpg  the latest composite through the OCIO display
//   GET /probe.jpg      the merged probe with the tracked ball's outline
//   GET /map.jpg        the lat-long map in false colour: stops from 18% grey
// Bound to 127.0.0.1 by default; another address only with a token, which every request must
// then carry (?token=... or "Authorization: Bearer ..."), else 401.
#pragma once

#include <memory>
#include <string>

#include "live/live_chain.h"

namespace vbl::live {

struct MonitorOptions {
  std::string listen = "127.0.0.1";
  int port = 8080;  // 0: any free port
  std::string token;
};

class MonitorServer {
 public:
  // Error when the address is not loopback and there is no token.
  MonitorServer(LiveChain& chain, const MonitorOptions& options);
  ~MonitorServer();
  // Binds and serves on its own thread; returns the port. Error naming the address on failure.
  int Start();
  void Stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The images as the page serves them (JPEG bytes), for tests and the benchmark.
std::string CompositeJpeg(const LiveImages& images);
std::string ProbeJpeg(const LiveImages& images);
std::string MapJpeg(const LiveImages& images);

}  // namespace vbl::live
