// The report every benchmark in bench/ writes: out/bench/<name>.json as
//   {"bench": NAME, "date": ISO8601, "machine": ..., "rows": [{"method", "peer", "params",
//    "seconds", "metrics"}]}
// and a readable table on stdout, so time and error sit side by side.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <string>
#include <vector>

namespace vbl::bench {

class Report {
 public:
  explicit Report(std::string name);
  void Add(const std::string& method, bool peer, nlohmann::json params, double seconds,
           nlohmann::json metrics);
  // Writes out/bench/<name>.json (atomically) and prints the table; returns the path.
  std::string Finish(const std::string& out_folder = "out/bench") const;

 private:
  std::string name_;
  std::vector<nlohmann::json> rows_;
};

// Wall time of f() in seconds: the best of `repeats` runs (the least disturbed on a noisy box).
template <class F>
double BestSeconds(int repeats, F&& f) {
  double best = 1e300;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::min(best, s);
  }
  return best;
}

// "2026-12-13T16:40:00Z"
std::string IsoDateNow();
// "model name" of the CPU and the core count, for the README's "measured on" line.
std::string MachineDescription();

}  // namespace vbl::bench
