// bench/pipeline: wall time per frame of every step of `vbl run` on the fixtures' demo shot, and
// of the whole run, so the slowest stage shows. Each step runs as the pipeline runs it (its own
// process, the shot on disk), with --force so nothing is skipped.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>

#include "bench/common/bench_report.h"
#include "core/config.h"
#include "pipeline/shot_run.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;
using namespace vbl;

int main(int argc, char** argv) {
  CLI::App app{"pipeline: wall time per frame of each stage of vbl run on the demo shot"};
  int frames = 20;
  std::string preset = "demo", scratch = "out/bench/tmp-pipeline";
  app.add_option("--frames", frames, "frames of the demo shot")->capture_default_str();
  app.add_option("--preset", preset, "fixture preset")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  SetSelfPath(argv[0]);
  const auto fixture = StageExecutable("fixture");
  if (!fixture) {
    fmt::print(stderr, "bench_pipeline: vbl-fixture is not built beside this program\n");
    return 1;
  }
  fs::remove_all(scratch);
  fs::create_directories(scratch);
  bench::Report report("pipeline");
  const nlohmann::json params = {{"preset", preset}, {"frames", frames}};
  auto t0 = std::chrono::steady_clock::now();
  if (RunProcess(*fixture, {"--preset", preset, "--set", fmt::format("frames={}", frames), "--out", scratch + "/shot"}, true) != 0) {
    fmt::print(stderr, "bench_pipeline: vbl-fixture failed\n");
    return 1;
  }
  const double fixture_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report.Add("fixture", false, params, fixture_s, {{"ms_per_frame", 1e3 * fixture_s / frames}});
  // The fixture's own shot file (what the rig owner knows, nothing under truth/), rendering a
  // grey sphere with MIS 4 + 4.
  nlohmann::json shot = ParseJsonFile(scratch + "/shot/shot.json");
  shot["folder"] = "shot";
  shot["render"] = {{"estimator", "mis"}, {"spp", 1}, {"args", {"--mis-brdf", "4", "--mis-light", "4"}}};
  std::ofstream(scratch + "/shot.json") << shot.dump(2);
  ShotRunOptions o;
  o.shot_file = scratch + "/shot.json";
  o.force = true;
  const ShotPlan plan = PlanShot(o);
  double total = 0;
  std::string slowest;
  double slowest_s = 0;
  for (const ShotStep& s : plan.steps) {
    t0 = std::chrono::steady_clock::now();
    const int rc = RunProcess(*StageExecutable(s.stage), s.args, true);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rc != 0) {
      fmt::print(stderr, "bench_pipeline: step {} failed with exit code {}\n", s.name, rc);
      return 1;
    }
    total += sec;
    if (sec > slowest_s) slowest_s = sec, slowest = s.name;
    report.Add(s.name, false, params, sec, {{"ms_per_frame", 1e3 * sec / frames}});
  }
  report.Add("vbl-run-total", false, params, total, {{"ms_per_frame", 1e3 * total / frames}, {"slowest_step", slowest}});
  report.Finish();
  fmt::print("slowest step: {} ({:.0f}% of the run)\n", slowest, 100 * slowest_s / total);
  return 0;
}
