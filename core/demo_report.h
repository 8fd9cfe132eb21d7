// The demo's report: <out>/report.html, self-contained but for the PNGs it puts in
// <out>/report/ — probe frames, lat-long maps beside the truth, composited frames, a contact
// sheet, per-frame error curves (inline SVG), the benchmarks' error-against-time plots (copied
// from out/bench/ where they were run), and a table of each stage's accuracy against the shot's
// truth/answers.json and truth/calib/.
#pragma once

#include <string>

namespace vbl {

// `out` holds shot/ (a vbl-fixture shot after `vbl run`); returns the report's path.
std::string WriteDemoReport(const std::string& out, const std::string& bench_folder = "out/bench");

}  // namespace vbl
