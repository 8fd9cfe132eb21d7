// vbl-capture: record synchronised raw frames from the rig's sensors (Aravis cameras, replay),
// and merge recorded raw frames to HDR.
#include "capture/gige_serve.h"
#include "capture/merge.h"
#include "capture/recorder.h"
#include "core/cli.h"
#include "core/error.h"

#include <atomic>
#include <csignal>
#include <filesystem>

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Multi-sensor HDR video: record synchronised raw frames from the rig's sensors, and "
               "merge them into HDR probe frames (noise-aware maximum likelihood, or local polynomial).",
               "vbl-capture"};
  vbl::CommonOptions common;
  vbl::SetupTool(app, common,
                 {"vbl-capture merge --rig calib/rig.json --raw 'raw/{sensor}.####.exr' --output 'hdr/probe.####.exr'",
                  "vbl-capture merge --shot out/demo/shot   # raw/, calib/rig.json -> hdr/",
                  "vbl-capture merge --shot out/demo/shot --method lpa1 --output 'hdr_lpa1/probe.####.exr'",
                  "vbl-capture record --rig rig.json --out raw --groups 300       # sources from the rig file",
                  "vbl-capture record --rig replay_rig.json --out raw2 --full-speed",
                  "vbl-capture record --rig rig.json --out raw --compression none  # fast disk: least CPU a frame",
                  "vbl-capture serve-gige --raw 'shot/raw/sensor0.####.exr' --address 127.0.0.2 --serial GV02  # rehearse a rig"});
  app.require_subcommand(1);
  auto* merge = app.add_subcommand("merge", "raw frames of every sensor -> HDR (hdr/probe.####.exr)");
  vbl::capture::MergeOptions o;
  std::string shot;
  merge->add_option("--rig", o.rig, "rig calibration (vbl.rig/1)");
  merge->add_option("--raw", o.raw, "raw sequence pattern with {sensor}");
  merge->add_option("--output", o.output, "HDR sequence to write");
  merge->add_option("--shot", shot, "a vbl-fixture shot folder");
  merge->add_option("--method", o.method,
                    "ml: maximum likelihood, bilinear per colour plane (fast); lpa0 / lpa1: local polynomial "
                    "of order 0 / 1 over all sensors' samples (quality)")
      ->check(CLI::IsMember({"ml", "lpa0", "lpa1"}))->capture_default_str();
  vbl::AddFrameOptions(*merge, o.frames);
  vbl::AddOutputOptions(*merge, o.out);
  auto* record = app.add_subcommand("record", "acquire every sensor of the rig -> raw/<sensor>.####.exr");
  vbl::capture::RecordOptions r;
  bool full_speed = false;
  record->add_option("--rig", r.rig, "rig file with each sensor's acquisition (vbl.rig/1)")->required();
  record->add_option("--out", r.out, "folder for the raw frames and record.json")->required();
  record->add_option("--groups", r.groups, "synchronised frames to record (0: until the sources end)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  record->add_option("--seconds", r.seconds, "record for this long (0: no limit)")->check(CLI::NonNegativeNumber);
  record->add_option("--first-frame", r.first_frame, "frame number of the first file")->capture_default_str();
  record->add_option("--queue", r.queue_groups, "groups the write queue holds before frames are dropped")
      ->check(CLI::PositiveNumber)->capture_default_str();
  record->add_option("--writers", r.writers, "writer threads")->check(CLI::Range(1, 64))->capture_default_str();
  record->add_option("--compression", r.compression,
                     "raw frames' EXR compression, lossless: piz (smallest), none (fastest to write: for a fast disk), "
                     "rle, zips, zip, pxr24")
      ->capture_default_str();
  record->add_option("--tolerance-ms", r.tolerance_ms, "the most a group's timestamps may differ (0: unchecked)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  record->add_flag("--full-speed", full_speed, "replay sources as fast as they read (default: at the rig's fps)");
  auto* serve = app.add_subcommand("serve-gige",
                                   "serve one sensor's recorded raw frames as a GigE Vision camera (Aravis's simulated "
                                   "device), in a loop at the rate the client asks, until interrupted: rehearses a rig");
  vbl::capture::GigeServeOptions g;
  serve->add_option("--raw", g.raw, "the sensor's raw sequence, e.g. 'shot/raw/sensor0.####.exr'")->required();
  serve->add_option("--address", g.address, "address (or interface) to serve on, e.g. 127.0.0.2")->required();
  serve->add_option("--serial", g.serial, "the camera's serial: the rig names it aravis:Aravis-Fake-SERIAL")->required();
  return vbl::RunTool(app, common, argc, argv, [&] {
    if (*serve) {
      std::signal(SIGINT, OnSignal);
      std::signal(SIGTERM, OnSignal);
      std::fprintf(stderr, "vbl-capture serve-gige: pixel format %s (the rig's acquisition must ask for it)\n",
                   vbl::capture::ServedPixelFormat(g).c_str());
      vbl::capture::ServeGige(g, g_stop);
      return 0;
    }
    if (*record) {
      r.real_time = !full_speed;
      const vbl::capture::RecordResult res = vbl::capture::RunRecord(r);
      vbl::RunSummary s = res.summary;
      s.unit = "groups";
      std::fprintf(stderr, "vbl-capture record: %lld dropped (queue full), %zu incomplete, %zu sensor(s) lost\n",
                   static_cast<long long>(res.dropped), res.incomplete.size(), res.lost.size());
      s.Print("vbl-capture record");
      if (!res.lost.empty()) {
        vbl::Fail("lost {}; every frame recorded before is kept ({} groups in {})", res.lost.front(), res.summary.written, r.out);
      }
      return 0;
    }
    if (!shot.empty()) {
      if (o.rig.empty()) {
        o.rig = shot + "/calib/rig.json";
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
