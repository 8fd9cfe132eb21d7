// bench/live: vbl live's whole chain on 2 cores — four sensors at 1024² (12-bit) replayed at
// 30 frames/s with the recorder on (--record), composited at 640×360 with MIS 4 + 4 — its
// composites a second, end-to-end latency (median, 95th percentile), the recorder's drops and the
// preview's, and each stage's share of a frame; beside the offline pipeline's time a frame on
// the same frames (merge, preprocess, render through EXR files, `bench/run pipeline`'s way).
// The take is a vbl-fixture shot with the fixture's own calibration (performance does not
// depend on it; no colour fit: the same work either way). Writes out/bench/live.json; its row
// with method vbl-live has "source": "replay" in params. (The fake GigE cameras' row, "source":
// "gige", needs the network namespaces of tests/e2e/gige_loopback.sh: not yet here.)
#include <fmt/format.h>
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>

#include "bench/common/bench_report.h"
#include "capture/merge.h"
#include "fixtures/fixture.h"
#include "fixtures/fixture_params.h"
#include "live/live_chain.h"
#include "preprocess/preprocess.h"
#include "render/render_sequence.h"

namespace fs = std::filesystem;
using namespace vbl;

int main(int argc, char** argv) {
  CLI::App app{"live: vbl live's chain on four replayed 1024² sensors at 30 frames/s, recording"};
  int threads = 2, frames = 90, width = 640;
  std::string scratch = "out/bench/tmp-live";
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--frames", frames, "frames of the take (at 30 a second)")->capture_default_str();
  app.add_option("--preview-width", width)->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  bench::Report report("live");

  // The take: four sensors of 1024², a 400 px ball, a 640×360 plate; 30 frames/s.
  nlohmann::json j = fixtures::PresetJson("tiny");
  for (const std::string& s : {fmt::format("frames={}", frames), std::string("probe.width=1024"), std::string("probe.height=1024"),
                               std::string("probe.ball_radius_px=400"), std::string("probe.supersample=1"),
                               std::string("sensors.count=4"), std::string("plate.width=640"), std::string("plate.height=360")})
    fixtures::ApplySetting(j, s);
  const std::string shot = scratch + "/shot";
  const fixtures::Fixture fx(fixtures::FromJson(j, "bench"));
  fmt::print("writing the take ({} frames of 4 x 1024² sensors) ...\n", frames);
  fixtures::WriteShot(fx, shot, {});
  for (const char* f : {"rig.json", "probe.json", "plate_camera.json"})
    fs::copy_file(shot + "/truth/calib/" + f, shot + "/calib/" + f, fs::copy_options::overwrite_existing);
  fs::remove(shot + "/calib/color.json");
  std::ofstream(shot + "/calib/ground.json") << R"({"schema": "vbl.ground/1", "height_m": 0, "albedo": [0.35, 0.33, 0.3]})";

  live::LiveOptions o;
  o.replay = shot;
  o.preview_width = width;
  o.render.mis = {4, 4};
  o.record = scratch + "/recorded";
  fs::remove_all(o.record);
  live::LiveChain chain(o);
  const auto t0 = std::chrono::steady_clock::now();
  chain.Run();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const nlohmann::json s = chain.stats().Json();
  const double fps = double(s["composites"].get<std::int64_t>()) / seconds;
  nlohmann::json metrics = {{"fps", fps},
                            {"latency_p50_ms", s["latency_p50_ms"]},
                            {"latency_p95_ms", s["latency_p95_ms"]},
                            {"record_drops", chain.record_drops()},
                            {"recorded_groups", chain.recorded()},
                            {"preview_drops", s["preview_drops"]},
                            {"composites", s["composites"]}};
  for (const auto& [stage, v] : s["stages"].items()) {
    metrics["stage_ms_" + stage] = v["ms"];
    metrics["stage_share_" + stage] = v["share"];
  }
  const nlohmann::json params = {{"source", "replay"}, {"sensors", 4}, {"sensor_size", "1024x1024"}, {"bits", 12},
                                 {"camera_fps", 30}, {"preview", fmt::format("{}x360", width)}, {"estimator", "mis 4+4"},
                                 {"record", true}, {"threads", threads}};
  report.Add("vbl-live", false, params, seconds / std::max<std::int64_t>(1, s["composites"].get<std::int64_t>()), metrics);
  fmt::print("vbl live: {:.1f} composites/s, latency median {:.0f} ms, p95 {:.0f} ms; {} of {} groups recorded, {} record drops, "
             "{} preview drops\n",
             fps, s["latency_p50_ms"].get<double>(), s["latency_p95_ms"].get<double>(), chain.recorded(), frames,
             chain.record_drops(), s["preview_drops"].get<std::int64_t>());
  for (const auto& [stage, v] : s["stages"].items())
    fmt::print("  {:<8} {:6.1f} ms a frame ({:.0f}%)\n", stage, v["ms"].get<double>(), 100 * v["share"].get<double>());

  // The offline stages on the same frames, through EXR files.
  fs::remove_all(scratch + "/offline");
  const auto t1 = std::chrono::steady_clock::now();
  capture::MergeOptions mo;
  mo.rig = shot + "/calib/rig.json";
  mo.raw = shot + "/raw/{sensor}.####.exr";
  mo.output = scratch + "/offline/hdr/probe.####.exr";
  mo.out.force = true;
  capture::RunMerge(mo);
  preprocess::PreprocessOptions po;
  po.input = mo.output;
  po.output = scratch + "/offline/env/env.####.exr";
  po.probe_file = shot + "/calib/probe.json";
  po.out.force = true;
  preprocess::RunPreprocess(po);
  render::RenderSequenceOptions ro;
  ro.scene = render::ShotScene(shot);
  ro.env = po.output;
  ro.plate = shot + "/plate/plate.####.exr";
  ro.out = scratch + "/offline/render";
  ro.render.mis = {4, 4};
  ro.previews = false;
  ro.output.force = true;
  render::RenderSequence(ro);
  const double offline = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() / frames;
  report.Add("offline-stages", true, {{"source", "files"}, {"sensors", 4}, {"sensor_size", "1024x1024"}, {"estimator", "mis 4+4"},
                                      {"threads", threads}},
             offline, {{"seconds_per_frame", offline}, {"fps", 1 / offline}});
  fmt::print("offline merge + preprocess + render on the same frames: {:.3f} s a frame ({:.1f} frames/s)\n", offline, 1 / offline);
  report.Finish();
  return 0;
}
