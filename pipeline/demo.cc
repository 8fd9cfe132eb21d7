#include "pipeline/demo.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "core/cli.h"
#include "core/config.h"
#include "core/info.h"
#include "core/atomic_file.h"
#include "pipeline/demo_report.h"
#include "core/error.h"
#include "pipeline/shot_run.h"
#include "core/tool_paths.h"

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace vbl {
namespace {

// The demo's shot file: the fixture's own (the take as a rig records it, nothing under truth/),
// with the raw frames replayed through the recorder before the merge and a grey sphere
// rendered with MIS 4 + 4.
nlohmann::json DemoShotJson(const std::string& shot_dir) {
  nlohmann::json j = ParseJsonFile(shot_dir + "/shot.json");
  j["folder"] = "shot";
  j["capture"]["replay"] = true;
  const nlohmann::json scene = j["render"].value("scene", nlohmann::json());
  j["render"] = {{"estimator", "mis"}, {"spp", 1}, {"args", {"--mis-brdf", "4", "--mis-light", "4"}}};
  if (scene.is_string()) j["render"]["scene"] = "shot/" + scene.get<std::string>();  // the shot file is one folder up
  return j;
}

// Moves the shot's truth/ aside while the take runs (no stage may read it) and back after,
// however the run ends.
class TruthAside {
 public:
  explicit TruthAside(const fs::path& shot) : truth_(shot / "truth"), aside_(shot.parent_path() / ".truth-aside") {
    std::error_code ec;
    if (fs::exists(aside_) && !fs::exists(truth_)) fs::rename(aside_, truth_, ec);  // an interrupted run's
    fs::remove_all(aside_, ec);
    fs::rename(truth_, aside_);
  }
  ~TruthAside() {
    std::error_code ec;
    fs::rename(aside_, truth_, ec);
    if (ec) fmt::print(stderr, "demo: could not move {} back to {}: {}\n", aside_.string(), truth_.string(), ec.message());
  }
  TruthAside(const TruthAside&) = delete;
  TruthAside& operator=(const TruthAside&) = delete;

 private:
  fs::path truth_, aside_;
};

}  // namespace

int RunDemoCommand(int argc, char** argv) {
  CLI::App app{"Run every built stage of vbl on the synthetic demo shot.", "vbl demo"};
  CommonOptions common;
  std::string out = "out/demo";
  std::string preset = "demo";
  SetupTool(app, common, {"vbl demo", "vbl demo --out /tmp/vbl-demo"});
  app.add_option("--out", out, "folder for the demo shot and every stage's output")
      ->capture_default_str();
  app.add_option("--preset", preset, "fixture preset of the shot (tiny: a quick check; tiny-moving, demo-moving: a rig that dollies and pans)")
      ->check(CLI::IsMember({"tiny", "demo", "camera", "tiny-moving", "demo-moving"}))
      ->capture_default_str();
  bool no_report = false, check = false;
  app.add_flag("--no-report", no_report, "skip report.html");
  app.add_flag("--check", check, "exit 1 when the report misses a target (each missed one is named)");
  return RunTool(app, common, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    fs::create_directories(out);
    const auto fixture = StageExecutable("fixture");
    if (!fixture) Fail("vbl-fixture: not built; run scripts/build");
    fmt::print("demo: fixture    generate the synthetic {} shot\n", preset);
    std::fflush(stdout);
    if (const int rc = RunProcess(*fixture, {"--preset", preset, "--seed", "1", "--out", out + "/shot"}); rc != 0) {
      fmt::print(stderr, "demo: vbl-fixture failed with exit code {}\n", rc);
      return rc;
    }
    const std::string shot_file = out + "/shot.json";
    WriteTextAtomically(shot_file, DemoShotJson(out + "/shot").dump(2) + "\n");
    fmt::print("demo: running {} (the same as: vbl run {}), with shot/truth/ moved aside\n", shot_file, shot_file);
    ShotRunOptions run;
    run.shot_file = shot_file;
    {
      const TruthAside aside(fs::path(out) / "shot");
      if (const int rc = RunShot(PlanShot(run), run); rc != 0) return rc;
    }
    if (check && no_report) Fail("--check needs the report (drop --no-report)");
    DemoReport r;
    if (!no_report) r = WriteDemoReport(out);
    const std::string& report = r.path;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    fmt::print("demo: done in {:.1f} s; output in {}{}\n", seconds, fs::absolute(out).string(),
               report.empty() ? "" : "; report: " + fs::absolute(report).string());
    if (!report.empty()) fmt::print("demo: {} of {} targets met\n", r.targets - int(r.missed.size()), r.targets);
    for (const std::string& m : r.missed) fmt::print(stderr, "demo: target missed: {}\n", m);
    if (check && !r.missed.empty()) return 1;
    return 0;
  });
}

}  // namespace vbl
