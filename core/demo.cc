#include "core/demo.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "core/cli.h"
#include "core/info.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;

namespace vbl {
namespace {

struct DemoStep {
  std::string stage;
  std::string what;
  std::vector<std::string> args;  // "{out}" is replaced by the demo folder
};

// The demo, in pipeline order. A stage issue adds its steps here as it lands.
std::vector<DemoStep> DemoSteps() {
  return {
      {"fixture", "generate the synthetic demo shot",
       {"--preset", "{preset}", "--seed", "1", "--out", "{out}/shot"}},
      {"calibrate", "calibrate sensors, registration and the ball",
       {"all", "--shot", "{out}/shot", "--yaw-deg", "90"}},
      {"capture", "merge the raw sensor frames to HDR with that calibration",
       {"merge", "--shot", "{out}/shot"}},
      {"preprocess", "mirror ball to lat-long, no colour yet (for the colour fit)",
       {"--shot", "{out}/shot", "--input", "{out}/shot/hdr/probe.####.exr", "--probe",
        "{out}/shot/calib/probe.json", "--no-color", "--output", "{out}/shot/env_nocolor/env.####.exr"}},
      {"calibrate", "fit the colour transform to the plate (Ceres)",
       {"color", "--env", "{out}/shot/env_nocolor/env.####.exr", "--plate",
        "{out}/shot/plate/plate.####.exr", "--camera", "{out}/shot/truth/calib/plate_camera.json",
        "--color", "{out}/shot/calib/color.json"}},
      {"preprocess", "mirror ball to colour-matched lat-long maps",
       {"--shot", "{out}/shot", "--input", "{out}/shot/hdr/probe.####.exr", "--probe",
        "{out}/shot/calib/probe.json", "--color", "{out}/shot/calib/color.json"}},
      {"render", "render a sphere lit by the maps and composite it into the plate",
       {"--shot", "{out}/shot", "--spp", "1", "--mis-brdf", "4", "--mis-light", "4"}},
  };
}

}  // namespace

int RunDemoCommand(int argc, char** argv) {
  CLI::App app{"Run every built stage of vbl on the synthetic demo shot.", "vbl demo"};
  CommonOptions common;
  std::string out = "out/demo";
  std::string preset = "demo";
  SetupTool(app, common, {"vbl demo", "vbl demo --out /tmp/vbl-demo"});
  app.add_option("--out", out, "folder for the demo shot and every stage's output")
      ->capture_default_str();
  app.add_option("--preset", preset, "fixture preset of the shot (tiny: a quick check)")
      ->check(CLI::IsMember({"tiny", "demo", "camera"}))
      ->capture_default_str();
  return RunTool(app, common, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    fs::create_directories(out);
    int ran = 0;
    std::vector<std::string> not_built;
    for (const DemoStep& step : DemoSteps()) {
      const auto exe = StageExecutable(step.stage);
      if (!exe) {
        fmt::print("demo: {:<10} not built yet ({})\n", step.stage, step.what);
        if (std::find(not_built.begin(), not_built.end(), step.stage) == not_built.end()) {
          not_built.push_back(step.stage);
        }
        continue;
      }
      std::vector<std::string> args;
      for (std::string a : step.args) {
        for (auto p = a.find("{out}"); p != std::string::npos; p = a.find("{out}")) a.replace(p, 5, out);
        if (a == "{preset}") a = preset;
        args.push_back(a);
      }
      fmt::print("demo: {:<10} {}\n", step.stage, step.what);
      std::fflush(stdout);
      const int rc = RunProcess(*exe, args);
      if (rc != 0) {
        fmt::print(stderr, "demo: vbl-{} failed with exit code {}\n", step.stage, rc);
        return rc;
      }
      ++ran;
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    fmt::print("demo: {} stage(s) ran, {} not built yet; {:.1f} s; output in {}\n", ran,
               not_built.size(), seconds, fs::absolute(out).string());
    return 0;
  });
}

}  // namespace vbl
