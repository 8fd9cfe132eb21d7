// Progress for long work and the summary every tool prints at the end.
// On a terminal, Progress redraws one line (done/total, rate, ETA) at most 5 times a second; when
// stderr is a file or a pipe (a farm log) it writes a plain line every 10 s instead.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

#include "core/sanitize.h"

namespace vbl {

class Progress {
 public:
  Progress(std::string label, std::int64_t total, std::string unit = "frames");
  ~Progress();
  void Advance(std::int64_t n = 1);  // thread-safe
  void Finish();                     // final line; idempotent
  double seconds() const;

 private:
  void Print(bool final_line);
  std::string label_;
  std::string unit_;
  std::int64_t total_;
  std::atomic<std::int64_t> done_{0};
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_print_;
  std::mutex mutex_;
  bool tty_;
  bool finished_ = false;
};

// Counts of a run, printed as one summary line:
// "vbl-preprocess: 60 frames: 58 written, 2 skipped (up to date), 0 failed; input: 3 NaN/Inf
//  replaced (NaN 1, Inf 2); output: 0 replaced; 4.1 s". What the inputs held and what the writer
// had to replace are counted apart, so the line says what the input had.
struct RunSummary {
  std::int64_t written = 0;
  std::int64_t skipped = 0;  // up to date
  std::int64_t missing = 0;  // input frames skipped or held by --missing
  std::int64_t failed = 0;
  SanitizeCounts input_sanitized;   // non-finite samples the readers replaced in the inputs
  SanitizeCounts output_sanitized;  // non-finite values the writer replaced in the outputs
  std::string unit = "frames";  // what is counted: frames, files
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();

  std::string Line(const std::string& tool) const;
  void Print(const std::string& tool) const;  // to stderr
};

}  // namespace vbl
