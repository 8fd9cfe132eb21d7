// The demo's report: <out>/report.html, self-contained but for the PNGs it puts in
// <out>/report/ — probe frames, lat-long maps beside the truth, composited frames, a contact
// sheet, per-frame error curves (inline SVG), the benchmarks' error-against-time plots (copied
// from out/bench/ where they were run), and a table of each stage's accuracy against the shot's
// truth/answers.json and truth/calib/, each row with its target (a missed one in red).
//
// Targets are the demo preset's (1024^2 probe, 1280x720 plate) scaled by the square root of the
// ratio of pixel counts for smaller presets: each measured error is a mean over pixels, so its
// noise grows as 1/sqrt(pixels). The render rows compare the run's composite with a reference
// render of the true maps (in the plate's colours) at one frame, and with a render of those maps
// at the run's own settings: the chain's error is met when it is at most twice the run's own
// Monte Carlo noise.
#pragma once

#include <string>
#include <vector>

namespace vbl {

struct DemoReport {
  std::string path;                // report.html
  int targets = 0;                 // rows with a target
  std::vector<std::string> missed; // "stage: quantity: value > target", one per missed row
};

// `out` holds shot/ (a vbl-fixture shot after `vbl run`) and shot.json.
DemoReport WriteDemoReport(const std::string& out, const std::string& bench_folder = "out/bench");

}  // namespace vbl
