// bench/live: vbl live's whole chain on 2 cores — four sensors at 1024² (12-bit) replayed at
// 30 frames/s with the recorder on (--record), composited at 640×360 with MIS 4 + 4 — its
// composites a second, end-to-end latency (median, 95th percentile), the recorder's drops and the
// preview's, and each stage's share of a frame; beside the offline pipeline's time a frame on
// the same frames (merge, preprocess, render through EXR files, `bench/run pipeline`'s way).
// Two sources: the take replayed from its files ("source": "replay"), and four GigE Vision
// cameras on loopback serving it (`vbl-capture serve-gige`, "source": "gige"), for which the
// program re-runs itself in a private network namespace (root; without one that row is left
// out, and says so). The take is a vbl-fixture shot with the fixture's own calibration
// (performance does not depend on it; no colour fit: the same work either way). Writes
// out/bench/live.json.
#include <fmt/format.h>
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>

#include "bench/common/bench_report.h"
#include "bench/live_gige_rig.h"
#include "capture/merge.h"
#include "capture/recorder.h"
#include "core/calibration_files.h"
#include "fixtures/fixture.h"
#include "fixtures/fixture_params.h"
#include "live/live_chain.h"
#include "preprocess/preprocess.h"
#include "render/render_sequence.h"

namespace fs = std::filesystem;
using namespace vbl;

namespace {

struct Take {
  std::string shot;
  int frames, width, threads;
  std::string compression;  // the recorder's
};

// The recorder alone on the same sources for as long: what the cameras and the writers leave
// of the 2 cores, and the frame rate the sensors reach without a preview beside them.
void MeasureRecordOnly(const Take& take, const std::string& source, const RigCalibration& rig, const std::string& scratch,
                       bench::Report& report) {
  capture::RecordOptions ro;
  ro.rig_calibration = rig;
  ro.out = scratch + "/record-only-" + source;
  ro.compression = take.compression;
  ro.status_every_s = 1e9;
  if (source == "replay") {
    ro.groups = take.frames;
  } else {
    ro.seconds = std::max(4.0, take.frames / 30.0);
  }
  fs::remove_all(ro.out);
  const auto t0 = std::chrono::steady_clock::now();
  const capture::RecordResult r = capture::RunRecord(ro);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double groups = double(r.summary.written + r.summary.failed + r.dropped);
  report.Add("record-only", false,
             {{"source", source}, {"sensors", 4}, {"sensor_size", "1024x1024"}, {"camera_fps", 30},
              {"compression", take.compression}, {"threads", take.threads}},
             seconds / std::max(1.0, groups),
             {{"group_fps", groups / seconds}, {"written", r.summary.written}, {"incomplete_groups", r.summary.failed},
              {"record_drops", r.dropped}});
  fmt::print("record only ({}, {}): {:.1f} groups/s reached of 30; {} written, {} incomplete, {} dropped\n", source,
             take.compression, groups / seconds, r.summary.written, r.summary.failed, r.dropped);
}

// The chain's options for `source` ("replay": the take's files; "gige": the cameras serving it,
// at o.rig), with or without the recorder.
live::LiveOptions LiveOptionsFor(const Take& take, const std::string& source, bool record, const std::string& scratch) {
  live::LiveOptions o;
  if (source == "replay") {
    o.replay = take.shot;
  } else {
    o.rig = scratch + "/rig_gige.json";
    o.calib = take.shot + "/calib";
    o.plate = take.shot + "/plate/plate.####.exr";
    o.seconds = std::max(4.0, take.frames / 30.0);  // about the take once (the cameras loop it)
  }
  o.record_compression = take.compression;
  o.preview_width = take.width;
  o.render.mis = {4, 4};
  if (record) {
    o.record = scratch + "/recorded-" + source;
    fs::remove_all(o.record);
  }
  return o;
}

// One run of the chain: its row.
void MeasureLive(const Take& take, const std::string& source, bool record, const std::string& scratch, bench::Report& report) {
  const live::LiveOptions o = LiveOptionsFor(take, source, record, scratch);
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
                            {"record_incomplete_groups", chain.record_incomplete()},
                            {"preview_drops", s["preview_drops"]},
                            {"incomplete_groups", s["incomplete_groups"]},
                            {"composites", s["composites"]}};
  nlohmann::json sensor_fps = nlohmann::json::array();
  for (const auto& sensor : s["sensors"]) sensor_fps.push_back(double(sensor["frames"].get<std::int64_t>()) / seconds);
  metrics["sensor_fps"] = sensor_fps;
  for (const auto& [stage, v] : s["stages"].items()) {
    metrics["stage_ms_" + stage] = v["ms"];
    metrics["stage_share_" + stage] = v["share"];
  }
  const nlohmann::json params = {{"source", source}, {"sensors", 4}, {"sensor_size", "1024x1024"}, {"bits", 12},
                                 {"camera_fps", 30}, {"preview", fmt::format("{}x360", take.width)}, {"estimator", "mis 4+4"},
                                 {"record", record}, {"record_compression", take.compression}, {"threads", take.threads}};
  report.Add("vbl-live", false, params, seconds / std::max<std::int64_t>(1, s["composites"].get<std::int64_t>()), metrics);
  fmt::print("vbl live ({}, {}): {:.1f} composites/s, latency median {:.0f} ms, p95 {:.0f} ms; {} groups recorded ({} incomplete), "
             "{} record drops, {} preview drops, {} incomplete groups; sensors at {:.1f} frames/s\n",
             source, record ? "recording" : "not recording", fps, s["latency_p50_ms"].get<double>(), s["latency_p95_ms"].get<double>(), chain.recorded(),
             chain.record_incomplete(), chain.record_drops(), s["preview_drops"].get<std::int64_t>(), s["incomplete_groups"].get<std::int64_t>(),
             sensor_fps.empty() ? 0.0 : sensor_fps[0].get<double>());
  for (const auto& [stage, v] : s["stages"].items())
    fmt::print("  {:<8} {:6.1f} ms a frame ({:.0f}%)\n", stage, v["ms"].get<double>(), 100 * v["share"].get<double>());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"live: vbl live's chain on four 1024² sensors at 30 frames/s (replayed, and GigE cameras on loopback), recording"};
  int threads = 2, frames = 90, width = 640;
  std::string scratch = "out/bench/tmp-live", source = "both", compression = "piz";
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--frames", frames, "frames of the take (at 30 a second)")->capture_default_str();
  app.add_option("--preview-width", width)->capture_default_str();
  app.add_option("--source", source, "replay, gige or both")->check(CLI::IsMember({"replay", "gige", "both"}))->capture_default_str();
  app.add_option("--record-compression", compression, "the recorder's (lossless) EXR compression")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  const bool gige = source != "replay" && bench::EnterNetworkNamespace(argc, argv);
  if (source != "replay" && !gige) fmt::print("no network namespace here (unshare --net needs root): no GigE row\n");
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  bench::Report report("live");

  // The take: four sensors of 1024², a 400 px ball, a 640×360 plate; 30 frames/s.
  nlohmann::json j = fixtures::PresetJson("tiny");
  for (const std::string& s : {fmt::format("frames={}", frames), std::string("probe.width=1024"), std::string("probe.height=1024"),
                               std::string("probe.ball_radius_px=400"), std::string("probe.supersample=1"),
                               std::string("sensors.count=4"), std::string("plate.width=640"), std::string("plate.height=360")})
    fixtures::ApplySetting(j, s);
  const std::string shot = scratch + "/shot", made = scratch + "/take.json";
  // The take of an earlier run with the same settings is used again (writing it takes a minute).
  std::string previous;
  if (std::ifstream in(made); in) std::getline(in, previous);
  if (previous != j.dump() || !fs::exists(shot + "/calib/rig.json")) {
    fs::remove_all(shot);
    const fixtures::Fixture fx(fixtures::FromJson(j, "bench"));
    fmt::print("writing the take ({} frames of 4 x 1024² sensors) ...\n", frames);
    fixtures::WriteShot(fx, shot, {});
    std::ofstream(made) << j.dump() << "\n";
  }
  for (const char* f : {"rig.json", "probe.json", "plate_camera.json"})
    fs::copy_file(shot + "/truth/calib/" + f, shot + "/calib/" + f, fs::copy_options::overwrite_existing);
  fs::remove(shot + "/calib/color.json");
  std::ofstream(shot + "/calib/ground.json") << R"({"schema": "vbl.ground/1", "height_m": 0, "albedo": [0.35, 0.33, 0.3]})";

  const Take take{shot, frames, width, threads, compression};
  for (const std::string src : {"replay", "gige"}) {
    if (src == "replay" ? source == "gige" : !gige) continue;
    RigCalibration sources = LoadRigCalibration(shot + "/calib/rig.json");
    std::unique_ptr<bench::GigeRig> cameras;
    if (src == "replay") {
      for (SensorCalibration& s : sources.sensors) s.acquisition.source = "replay:" + shot + "/raw/" + s.id + ".####.exr";
    } else {
      cameras = std::make_unique<bench::GigeRig>(shot, scratch + "/rig_gige.json");
      sources = LoadRigCalibration(scratch + "/rig_gige.json");
    }
    MeasureRecordOnly(take, src, sources, scratch, report);
    MeasureLive(take, src, true, scratch, report);
    MeasureLive(take, src, false, scratch, report);
  }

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
