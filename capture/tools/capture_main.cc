// vbl-capture: today the merge (recorded raw frames -> HDR); recording from cameras comes later.
#include "capture/merge.h"
#include "core/cli.h"
#include "core/error.h"

#include <filesystem>

int main(int argc, char** argv) {
  CLI::App app{"Multi-sensor HDR video: merge synchronised raw frames into HDR probe frames "
               "(noise-aware maximum likelihood, order 0).",
               "vbl-capture"};
  vbl::CommonOptions common;
  vbl::SetupTool(app, common,
                 {"vbl-capture merge --rig calib/rig.json --raw 'raw/{sensor}.####.exr' --output 'hdr/probe.####.exr'",
                  "vbl-capture merge --shot out/demo/shot   # raw/, calib/rig.json (else truth/calib) -> hdr/"});
  app.require_subcommand(1);
  auto* merge = app.add_subcommand("merge", "raw frames of every sensor -> HDR (hdr/probe.####.exr)");
  vbl::capture::MergeOptions o;
  std::string shot;
  merge->add_option("--rig", o.rig, "rig calibration (vbl.rig/1)");
  merge->add_option("--raw", o.raw, "raw sequence pattern with {sensor}");
  merge->add_option("--output", o.output, "HDR sequence to write");
  merge->add_option("--shot", shot, "a vbl-fixture shot folder");
  vbl::AddFrameOptions(*merge, o.frames);
  vbl::AddOutputOptions(*merge, o.out);
  return vbl::RunTool(app, common, argc, argv, [&] {
    if (!shot.empty()) {
      if (o.rig.empty()) {
        o.rig = std::filesystem::exists(shot + "/calib/rig.json") ? shot + "/calib/rig.json" : shot + "/truth/calib/rig.json";
      }
      if (o.raw.empty()) o.raw = shot + "/raw/{sensor}.####.exr";
      if (o.output.empty()) o.output = shot + "/hdr/probe.####.exr";
    }
    if (o.rig.empty() || o.raw.empty() || o.output.empty()) vbl::Fail("merge needs --rig, --raw and --output (or --shot)");
    const vbl::RunSummary s = vbl::capture::RunMerge(o);
    s.Print("vbl-capture merge");
    return 0;
  });
}
