// `vbl`: the front command. `vbl <stage> ...` runs vbl-<stage> from this executable's folder, so
// an installed toolkit is one command; `vbl info` is built in; `vbl help` lists what is
// installed; `vbl demo` runs the demo (scripts/demo builds first and then calls it).
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/cli.h"
#include "pipeline/demo.h"
#include "core/error.h"
#include "core/info.h"
#include "pipeline/shot_run.h"
#include "core/tool_paths.h"
#include "core/version.h"

namespace {

int Info(int argc, char** argv) {
  CLI::App app{"Describe an EXR (or other image) file, or a frame sequence.", "vbl info"};
  vbl::CommonOptions common;
  vbl::InfoOptions options;
  vbl::SetupTool(app, common,
                 {"vbl info hdr/probe.0001.exr",
                  "vbl info 'env/env.####.exr'            one line per frame, and the gaps",
                  "vbl info 'env/env.%04d.exr' --frames 1-100 --no-stats"});
  app.add_option("target", options.target, "file or sequence pattern (name.####.exr)")
      ->required();
  app.add_option("--frames", options.frames, "frames to check for a pattern (default: all)");
  bool no_stats = false;
  app.add_flag("--no-stats", no_stats, "do not read pixels for statistics");
  return vbl::RunTool(app, common, argc, argv, [&] {
    options.stats = !no_stats;
    const int problems = vbl::PrintInfo(options, stdout);
    return problems == 0 ? 0 : 1;
  });
}

int Help() {
  fmt::print("vbl {} — video based lighting\n\n", vbl::kVersion);
  fmt::print("usage: vbl <command> [options]   (vbl <command> --help for each)\n\n");
  fmt::print("  {:<12} {}\n", "info", "describe an EXR file or sequence");
  fmt::print("  {:<12} {}\n", "demo", "run every built stage on the synthetic demo shot");
  fmt::print("  {:<12} {}\n", "run", "run a take end to end from a shot file (vbl.shot/1)");
  for (const auto& stage : vbl::KnownStages()) {
    const auto path = vbl::StageExecutable(stage.name);
    fmt::print("  {:<12} {}{}\n", stage.name, stage.summary,
               path ? "" : "   (not built yet)");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  vbl::SetSelfPath(argv[0]);
  if (argc < 2) {
    Help();
    return 2;
  }
  const std::string command = argv[1];
  if (command == "help" || command == "--help" || command == "-h") return Help();
  if (command == "--version") {
    fmt::print("vbl {}\n", vbl::kVersion);
    return 0;
  }
  if (command == "info") return Info(argc - 1, argv + 1);
  if (command == "demo") return vbl::RunDemoCommand(argc - 1, argv + 1);
  if (command == "run") return vbl::RunShotCommand(argc - 1, argv + 1);
  const auto exe = vbl::StageExecutable(command);
  if (!exe) {
    std::fprintf(stderr, "vbl: unknown command '%s' (vbl help lists the commands)\n",
                 command.c_str());
    return 2;
  }
  std::vector<char*> args;
  std::string exe_str = exe->string();
  args.push_back(exe_str.data());
  for (int i = 2; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  execv(exe_str.c_str(), args.data());
  std::fprintf(stderr, "vbl: cannot run %s\n", exe_str.c_str());
  return 1;
}
