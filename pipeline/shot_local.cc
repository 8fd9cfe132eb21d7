// `vbl run` on this machine: each step's stage as a child process, in order; a calibration step
// skipped while its record under .vbl-run/ matches (pipeline/shot_run.h).
#include "pipeline/shot_run.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "core/atomic_file.h"
#include "core/config.h"
#include "core/content_hash.h"
#include "core/error.h"
#include "core/sequence.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;

namespace vbl {

namespace {

// Writes a generated file unless it already holds `text` (its hash, and so the step's record,
// stays the same).
void WriteGenerated(const fs::path& path, const std::string& text) {
  if (fs::exists(path)) {
    std::ifstream in(path, std::ios::binary);
    const std::string old((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (old == text) return;
  }
  fs::create_directories(path.parent_path());
  WriteTextAtomically(path, text);
}

// The record of a finished calibration step: the hashes of its inputs, its arguments and the
// hashes of what it wrote.
nlohmann::json StepRecord(const ShotStep& s) {
  nlohmann::json in = nlohmann::json::object(), out = nlohmann::json::object();
  for (const auto& f : s.inputs) in[f] = HashFile(f);
  for (const auto& text : s.input_sequences) {
    const SequencePattern seq = SequencePattern::Parse(text);
    for (int frame : seq.FramesOnDisk()) in[seq.PathFor(frame)] = HashFile(seq.PathFor(frame));
  }
  for (const auto& f : s.outputs) out[f] = fs::exists(f) ? HashFile(f) : "";
  return {{"args", s.args}, {"inputs", in}, {"outputs", out}};
}

fs::path RecordPath(const ShotPlan& plan, const ShotStep& s) { return fs::path(plan.folder) / ".vbl-run" / (s.name + ".json"); }

bool StepUpToDate(const ShotPlan& plan, const ShotStep& s) {
  if (s.outputs.empty()) return false;
  const fs::path rec = RecordPath(plan, s);
  if (!fs::exists(rec)) return false;
  try {
    return ParseJsonFile(rec.string()) == StepRecord(s);
  } catch (const Error&) {
    return false;  // an unreadable record: redo the step
  }
}

}  // namespace

int RunShot(const ShotPlan& plan, const ShotRunOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  int ran = 0, skipped = 0;
  std::vector<std::pair<std::string, double>> times;
  for (const ShotStep& s : plan.steps) {
    const auto exe = StageExecutable(s.stage);
    if (o.dry_run) {
      fmt::print("vbl-{} {}\n", s.stage, fmt::join(s.args, " "));
      continue;
    }
    for (const auto& [path, text] : s.generated) WriteGenerated(path, text);
    if (!o.force && StepUpToDate(plan, s)) {
      fmt::print("run: {:<16} up to date (inputs, arguments and outputs unchanged)\n", s.name);
      ++skipped;
      continue;
    }
    fmt::print("run: {:<16} {}\n", s.name, s.what);
    std::fflush(stdout);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = RunProcess(*exe, s.args);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    times.emplace_back(s.name, sec);
    if (rc != 0) {
      fmt::print(stderr, "run: step {} (vbl-{}) failed with exit code {}; later steps not run\n", s.name, s.stage, rc);
      return rc;
    }
    if (!s.outputs.empty()) {
      const fs::path rec = RecordPath(plan, s);
      fs::create_directories(rec.parent_path());
      WriteTextAtomically(rec, StepRecord(s).dump(2) + "\n");
    }
    ++ran;
  }
  if (o.dry_run) return 0;
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::string per_step;
  for (const auto& [name, sec] : times) per_step += fmt::format(" {} {:.1f} s;", name, sec);
  fmt::print("run: {} step(s) ran, {} up to date, {:.1f} s;{}\n", ran, skipped, total, per_step);
  return 0;
}

}  // namespace vbl
