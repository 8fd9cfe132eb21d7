// `vbl run --slurm`: the steps as Slurm jobs and job arrays of frame chunks (pipeline/shot_run.h).
#include "pipeline/shot_run.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "core/atomic_file.h"
#include "core/cli.h"
#include "core/error.h"
#include "core/sequence.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;

namespace vbl {

namespace {

struct Phase {
  std::string first, last;           // steps
  bool per_frame = false;            // a job array over frame chunks
};

std::vector<Phase> SlurmPhases(const ShotPlan& plan) {
  std::vector<Phase> phases;
  for (const ShotStep& s : plan.steps) {
    const bool global = s.name == "record" || s.name == "calibrate" || s.name == "color";
    if (global || phases.empty() || !phases.back().per_frame) {
      phases.push_back({s.name, s.name, !global});
    } else {
      phases.back().last = s.name;
    }
  }
  return phases;
}

// The frames a farm run splits: the shot's or --frames, else what is on disk for the first
// frame stage's input.
std::vector<int> FarmFrames(const ShotPlan& plan) {
  if (!plan.frames.empty()) return ParseFrameRange(plan.frames);
  for (const char* pattern : {"/raw/sensor0.####.exr", "/hdr/probe.####.exr", "/env/env.####.exr"}) {
    const auto f = SequencePattern::Parse(plan.folder + pattern).FramesOnDisk();
    if (!f.empty()) return f;
  }
  Fail("{}: no frames on disk to split into farm tasks", plan.folder);
}

std::string ShellQuote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

}  // namespace

int RunShotOnSlurm(const ShotPlan& plan, const ShotRunOptions& o, const SlurmOptions& so) {
  const auto sbatch = FindOnPath("sbatch");
  if (!sbatch && !o.dry_run) Fail("--slurm: sbatch not found on PATH (Debian package slurm-client)");
  if (so.chunk < 1) Fail("--chunk {}: must be at least 1", so.chunk);
  const fs::path dir = fs::path(plan.folder) / ".vbl-run" / "slurm";
  if (!o.dry_run) fs::create_directories(dir);
  const std::string vbl = (ToolFolder() / "vbl").string();
  const std::string shot = fs::absolute(o.shot_file).string();
  const std::vector<int> frames = FarmFrames(plan);
  std::vector<std::string> chunks;
  for (std::size_t i = 0; i < frames.size(); i += std::size_t(so.chunk)) {
    chunks.push_back(FormatFrameRange(std::vector<int>(frames.begin() + long(i),
                                                       frames.begin() + long(std::min(frames.size(), i + std::size_t(so.chunk))))));
  }
  const auto start = std::chrono::steady_clock::now();
  int failed_phases = 0;
  for (const Phase& ph : SlurmPhases(plan)) {
    const std::string name = ph.first == ph.last ? ph.first : ph.first + ".." + ph.last;
    const int tasks = ph.per_frame ? int(chunks.size()) : 1;
    // The task script: its chunk by array index, the same shot file, its exit code recorded.
    std::string script = "#!/bin/sh\n# written by vbl run --slurm\ncase \"${SLURM_ARRAY_TASK_ID:-0}\" in\n";
    for (int t = 0; t < tasks; ++t) script += fmt::format("  {}) frames={} ;;\n", t, ph.per_frame ? chunks[std::size_t(t)] : "");
    script += "esac\n";
    script += fmt::format("{} run {} --from {} --to {}{}{}\n", ShellQuote(vbl), ShellQuote(shot), ph.first, ph.last,
                          ph.per_frame ? " --frames \"$frames\"" : "", o.force ? " --force" : "");
    script += fmt::format("rc=$?\necho $rc > {}/{}.\"${{SLURM_ARRAY_TASK_ID:-0}}\".rc\nexit $rc\n", ShellQuote(dir.string()), name);
    const fs::path script_path = dir / (name + ".sh");
    if (o.dry_run) {
      fmt::print("# {}\n{}", script_path.string(), script);
    } else {
      WriteTextAtomically(script_path, script);
      fs::permissions(script_path, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
    }
    std::vector<int> pending(static_cast<std::size_t>(tasks));
    for (int t = 0; t < tasks; ++t) pending[std::size_t(t)] = t;
    std::map<int, int> rc_of;
    std::map<int, int> attempts;
    for (int attempt = 0; attempt <= so.retries && !pending.empty(); ++attempt) {
      std::vector<std::string> args = {"--parsable", "--wait", "--job-name=vbl-" + name,
                                       "--output=" + (dir / (name + "-%a.log")).string(),
                                       "--chdir=" + fs::current_path().string(), "--array=" + fmt::format("{}", fmt::join(pending, ","))};
      if (!so.partition.empty()) args.push_back("--partition=" + so.partition);
      args.insert(args.end(), so.sbatch_args.begin(), so.sbatch_args.end());
      args.push_back(script_path.string());
      if (o.dry_run) {
        fmt::print("sbatch {}\n", fmt::join(args, " "));
        pending.clear();
        break;
      }
      for (int t : pending) fs::remove(dir / fmt::format("{}.{}.rc", name, t));
      fmt::print("slurm: {:<24} {} task(s){}\n", name, pending.size(), attempt ? fmt::format(" (retry {})", attempt) : "");
      std::fflush(stdout);
      RunProcess(*sbatch, args, true);  // its exit code says "some task failed": each task's own file says which
      std::vector<int> still;
      for (int t : pending) {
        ++attempts[t];
        int rc = -1;
        if (std::FILE* f = std::fopen((dir / fmt::format("{}.{}.rc", name, t)).c_str(), "r")) {
          if (std::fscanf(f, "%d", &rc) != 1) rc = -1;
          std::fclose(f);
        }
        rc_of[t] = rc;
        if (rc != 0) still.push_back(t);
      }
      pending = still;
    }
    if (o.dry_run) continue;
    for (int t = 0; t < tasks; ++t) {
      const int rc = rc_of[t];
      const std::string what = ph.per_frame ? "frames " + chunks[std::size_t(t)] : "whole shot";
      const std::string log = (dir / fmt::format("{}-{}.log", name, t)).string();
      if (rc == 0) {
        fmt::print("slurm: {:<24} task {:>3} ({}): ok{}\n", name, t, what, attempts[t] > 1 ? fmt::format(" after {} attempts", attempts[t]) : "");
      } else {
        fmt::print("slurm: {:<24} task {:>3} ({}): FAILED ({}), {} attempt(s); log {}\n", name, t, what,
                   rc < 0 ? std::string("no exit code: killed or never ran") : fmt::format("exit {}", rc), attempts[t], log);
      }
    }
    if (!pending.empty()) {
      ++failed_phases;
      fmt::print(stderr, "run: --slurm: {} task(s) of {} failed after {} retr{}; later steps not run\n", pending.size(), name,
                 so.retries, so.retries == 1 ? "y" : "ies");
      return 1;
    }
  }
  if (!o.dry_run) {
    fmt::print("run: --slurm: every task done in {:.1f} s ({} frame chunk(s) of up to {})\n",
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), chunks.size(), so.chunk);
  }
  return failed_phases ? 1 : 0;
}

}  // namespace vbl
