#include "core/progress.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>

namespace vbl {

Progress::Progress(std::string label, std::int64_t total, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total),
      start_(std::chrono::steady_clock::now()), last_print_(start_),
      tty_(isatty(fileno(stderr)) != 0) {}

Progress::~Progress() { Finish(); }

double Progress::seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Advance(std::int64_t n) {
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  std::unique_lock lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_) return;
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since >= (tty_ ? 0.2 : 10.0)) {
    last_print_ = now;
    Print(false);
  }
}

void Progress::Finish() {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (tty_) Print(true);
}

void Progress::Print(bool final_line) {
  const std::int64_t done = done_.load();
  const double t = seconds();
  const double rate = t > 0 ? done / t : 0.0;
  std::string eta;
  if (!final_line && rate > 0 && total_ > done) eta = fmt::format(", ETA {:.0f} s", (total_ - done) / rate);
  const std::string line = fmt::format("{}: {}/{} {} ({:.1f}%), {:.2f} {}/s{}", label_, done,
                                       total_, unit_, total_ > 0 ? 100.0 * done / total_ : 100.0,
                                       rate, unit_, eta);
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), final_line ? "\n" : "");
    std::fflush(stderr);
  } else {
    spdlog::info("{}", line);
  }
}

std::string RunSummary::Line(const std::string& tool) const {
  const double t =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::string s = fmt::format("{}: {} {}: {} written, {} skipped (up to date), {} failed", tool,
                              written + skipped + failed, unit, written, skipped, failed);
  if (missing > 0) s += fmt::format(", {} missing inputs", missing);
  s += fmt::format("; input: {} NaN/Inf replaced (NaN {}, Inf {}); output: {} replaced (NaN {}, Inf {}); {:.2f} s",
                   input_sanitized.total(), input_sanitized.nan, input_sanitized.inf, output_sanitized.total(),
                   output_sanitized.nan, output_sanitized.inf, t);
  return s;
}

void RunSummary::Print(const std::string& tool) const {
  std::fprintf(stderr, "%s\n", Line(tool).c_str());
}

}  // namespace vbl
