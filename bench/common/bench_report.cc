#include "bench/common/bench_report.h"

#include <fmt/format.h>

#include <ctime>
#include <fstream>
#include <thread>

#include "core/atomic_file.h"

namespace vbl::bench {

Report::Report(std::string name) : name_(std::move(name)) {}

void Report::Add(const std::string& method, bool peer, nlohmann::json params, double seconds,
                 nlohmann::json metrics) {
  rows_.push_back({{"method", method},
                   {"peer", peer},
                   {"params", std::move(params)},
                   {"seconds", seconds},
                   {"metrics", std::move(metrics)}});
}

std::string Report::Finish(const std::string& out_folder) const {
  const nlohmann::json doc = {{"bench", name_},
                              {"date", IsoDateNow()},
                              {"machine", MachineDescription()},
                              {"rows", rows_}};
  const std::string path = out_folder + "/" + name_ + ".json";
  WriteTextAtomically(path, doc.dump(2) + "\n");
  fmt::print("\n{} — {} rows, written to {}\n", name_, rows_.size(), path);
  for (const auto& r : rows_) {
    std::string params, metrics;
    for (auto it = r["params"].begin(); it != r["params"].end(); ++it) {
      params += fmt::format("{}={} ", it.key(), it.value().is_string() ? it.value().get<std::string>()
                                                                      : it.value().dump());
    }
    for (auto it = r["metrics"].begin(); it != r["metrics"].end(); ++it) {
      metrics += it.value().is_number_float()
                     ? fmt::format("{}={:.4g} ", it.key(), it.value().get<double>())
                     : fmt::format("{}={} ", it.key(), it.value().dump());
    }
    fmt::print("  {:<22}{:<5} {:<44} {:>9.4f} s  {}\n", r["method"].get<std::string>(),
               r["peer"].get<bool>() ? "peer" : "", params, r["seconds"].get<double>(), metrics);
  }
  return path;
}

std::string IsoDateNow() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string MachineDescription() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line, model = "unknown CPU";
  while (std::getline(cpuinfo, line)) {
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  }
  return fmt::format("{}, {} cores", model, std::thread::hardware_concurrency());
}

}  // namespace vbl::bench
