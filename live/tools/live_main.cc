// vbl-live: the on-set preview (live/live_chain.h) with its monitor page (live/monitor_server.h).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <ImfThreading.h>
#include <thread>
#include <filesystem>

#include "core/cli.h"
#include "core/error.h"
#include "core/exr_write.h"
#include "core/sequence.h"
#include "live/live_chain.h"
#include "live/monitor_server.h"

namespace {
vbl::live::LiveChain* running = nullptr;
std::atomic<bool> interrupted{false};
void OnSignal(int) {
  interrupted = true;
  if (running) running->Stop();
}
}  // namespace

int main(int argc, char** argv) {
  using namespace vbl;
  CLI::App app{"The on-set preview: the rig's cameras to the composite in memory, with a monitor page.", "vbl-live"};
  CommonOptions common;
  SetupTool(app, common,
            {"vbl-live --replay out/demo/shot                   # a recorded take at its frame rate; open http://127.0.0.1:8080/",
             "vbl-live --rig calib/rig.json --calib calib --plate 'plate/plate.####.exr'   # the rig's cameras",
             "vbl-live --replay shot --preview-width 320 --mis-brdf 2 --mis-light 2        # lighter, faster",
             "vbl-live --replay shot --listen 0.0.0.0 --token s3cret                       # reachable on the set's network",
             "vbl-live --replay shot --frames 24 --lossless --out live                     # every frame, composites written",
             "vbl-live --rig calib/rig.json --calib calib --record raw                      # record the take while previewing"});
  live::LiveOptions o;
  live::MonitorOptions monitor;
  bool no_monitor = false;
  std::string out;
  int spp = 1;
  o.render.mis = {4, 4};
  app.add_option("--replay", o.replay, "a recorded take (raw/, plate/, and calib/ as vbl run made it), replayed at the rig's rate");
  app.add_option("--rig", o.rig, "calib/rig.json with each sensor's acquisition (default: <calib>/rig.json)");
  app.add_option("--calib", o.calib, "the calibrations: probe.json, plate_camera.json, color.json, ground.json");
  app.add_option("--plate", o.plate, "the plate sequence to composite into (default with --replay: its plate/)");
  app.add_option("--scene", o.scene, "scene file (vbl.scene/1); default: a grey sphere on the calibrated ground");
  app.add_option("--fps", o.fps, "replay rate (default: the rig's)");
  app.add_option("--preview-width", o.preview_width, "the composite's width in pixels")->check(CLI::Range(16, 8192))->capture_default_str();
  app.add_option("--map-height", o.map_height, "the lat-long map's height (0: the ball's diameter, as vbl-preprocess)")
      ->check(CLI::Range(0, 8192))->capture_default_str();
  app.add_flag("--edge-model", o.edge_model, "refine the ball's track with the edge model (as vbl-preprocess; slower)");
  app.add_option("--mis-brdf", o.render.mis.bsdf, "BSDF samples per pixel (MIS)")->check(CLI::Range(0, 4096))->capture_default_str();
  app.add_option("--mis-light", o.render.mis.light, "map samples per pixel (MIS)")->check(CLI::Range(0, 4096))->capture_default_str();
  app.add_option("--spp", spp, "camera samples per pixel (a square)")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--seed", o.render.seed, "random seed")->capture_default_str();
  app.add_option("--frames", o.frames, "stop after this many composites (default: when the sources end)");
  app.add_option("--seconds", o.seconds, "stop after this long");
  app.add_flag("--lossless", o.lossless, "every frame through every stage, none dropped (tests, comparisons; not on set)");
  app.add_option("--out", out, "also write each composite to <out>/comp.####.exr");
  app.add_option("--record", o.record, "also record the raw frames to this folder, as vbl-capture record does (the preview drops frames, the recorder never)");
  app.add_option("--record-compression", o.record_compression,
                 "the recorded frames' EXR compression, lossless: piz (smallest), none (least CPU: for a fast disk), rle, zips, zip, pxr24")
      ->capture_default_str();
  app.add_option("--preview-nice", o.preview_nice,
                 "the preview's scheduling priority (nice): 10 lets the cameras and the recorder go first; 0: equal")
      ->check(CLI::Range(0, 19))->capture_default_str();
  app.add_option("--listen", monitor.listen, "the monitor's address (another than 127.0.0.1 needs --token)")->capture_default_str();
  app.add_option("--port", monitor.port, "the monitor's port (0: any free one)")->capture_default_str();
  app.add_option("--token", monitor.token, "required of every request to the monitor (?token=... or Authorization: Bearer ...)");
  app.add_flag("--no-monitor", no_monitor, "no monitor page");
  bool keep_serving = false;
  app.add_flag("--keep-serving", keep_serving, "after the take ends, keep the monitor serving its last frame until interrupted");
  return RunTool(app, common, argc, argv, [&] {
    // Every EXR a stage of the chain reads or writes is decoded on that stage's own thread: a
    // shared OpenEXR pool would run the preview's plate reads at the recorder's priority and
    // queue the sensors' replay behind them (42 of 60 groups incomplete; none without it).
    Imf::setGlobalThreadCount(0);
    const int n = int(std::lround(std::sqrt(double(spp))));
    if (n * n != spp) Fail("--spp {}: must be a square (1, 4, 9, ...)", spp);
    o.render.samples_per_axis = n;
    live::LiveChain chain(o);
    std::unique_ptr<live::MonitorServer> server;
    if (!no_monitor) {
      server = std::make_unique<live::MonitorServer>(chain, monitor);
      const int port = server->Start();
      fmt::print("vbl-live: monitor at http://{}:{}/{}\n", monitor.listen, port, monitor.token.empty() ? "" : "?token=" + monitor.token);
      std::fflush(stdout);
    }
    running = &chain;
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    if (!out.empty()) std::filesystem::create_directories(out);
    const auto t0 = std::chrono::steady_clock::now();
    std::int64_t written = 0;
    chain.Run([&](const ImageF& composite, std::int64_t frame) {
      if (out.empty()) return;
      Metadata m;
      m.stage = "live";
      WriteExr(fmt::format("{}/comp.{:04d}.exr", out, frame), composite.view(), m);
      ++written;
    });
    running = nullptr;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (keep_serving && server && !interrupted) {
      fmt::print("vbl-live: the take ended; the monitor keeps serving its last frame (Ctrl-C to stop)\n");
      std::fflush(stdout);
      while (!interrupted) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const nlohmann::json j = chain.stats().Json();
    int lost = 0;
    for (const auto& sensor : j["sensors"]) lost += sensor["lost"].get<bool>();
    fmt::print("vbl-live: {} composites in {:.1f} s ({:.1f} a second); latency median {:.0f} ms, p95 {:.0f} ms; "
               "{} preview drops, {} incomplete groups, {} sensor(s) lost{}{}\n",
               j["composites"].get<std::int64_t>(), s, double(j["composites"].get<std::int64_t>()) / std::max(s, 1e-9),
               j["latency_p50_ms"].get<double>(), j["latency_p95_ms"].get<double>(), j["preview_drops"].get<std::int64_t>(),
               j["incomplete_groups"].get<std::int64_t>(), lost, written ? fmt::format("; {} written to {}", written, out) : "",
               o.record.empty() ? "" : fmt::format("; recorded {} groups to {} ({} incomplete), {} record drops", chain.recorded(),
                                                   o.record, chain.record_incomplete(), chain.record_drops()));
    return lost > 0 || chain.record_drops() > 0 ? 1 : 0;
  });
}
