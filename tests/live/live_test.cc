// vbl live (live/live_chain.h, live/monitor_server.h): the in-memory chain on a replayed take
// composes the frames as the offline stages do on the same frames (same estimator and seed);
// the monitor's JSON, images and token; a sensor lost mid-take is shown lost while the others
// stream on.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "capture/merge.h"
#include "core/exr_read.h"
#include "fixtures/fixture.h"
#include "fixtures/fixture_params.h"
#include "live/live_chain.h"
#include "live/monitor_server.h"
#include "preprocess/preprocess.h"
#include "render/render_sequence.h"
#include "tests/test_util.h"

namespace vbl::live {
namespace {

namespace fs = std::filesystem;

// A tiny take with its calibration in calib/ as `vbl run` leaves it. The test stands in the
// fixture's true calibration for the calibrate steps (both chains below read the same files).
std::string CalibratedTake(const test::ScratchDir& dir, int frames, const std::string& extra = "") {
  nlohmann::json j = fixtures::PresetJson("tiny");
  fixtures::ApplySetting(j, fmt::format("frames={}", frames));
  if (!extra.empty()) fixtures::ApplySetting(j, extra);
  const std::string shot = dir / "shot";
  fixtures::WriteShot(fixtures::Fixture(fixtures::FromJson(j, "test")), shot, {});
  for (const char* f : {"rig.json", "probe.json", "plate_camera.json", "color.json"})
    fs::copy_file(shot + "/truth/calib/" + f, shot + "/calib/" + f, fs::copy_options::overwrite_existing);
  std::ofstream(shot + "/calib/ground.json") << R"({"schema": "vbl.ground/1", "height_m": 0, "albedo": [0.35, 0.33, 0.3]})";
  return shot;
}

render::RenderOptions Mis44() {
  render::RenderOptions r;
  r.mis = {4, 4};
  r.seed = 5;
  return r;
}

// The chain on a replayed take, every frame through (the tests' mode), MIS 4 + 4.
LiveOptions ReplayOf(const std::string& shot, int preview_width = 160) {
  LiveOptions o;
  o.replay = shot;
  o.lossless = true;
  o.render = Mis44();
  o.preview_width = preview_width;
  return o;
}

// Every frame through the live chain (lossless) against merge -> preprocess -> render on disk
// (float maps): the same merge, track, remap, colour, estimator and seed, so the same composite
// — to the bit on this take, where the offline track's repair moves no centre. A difference
// would be the chain's own (a stage skipped, a frame mismatched), not noise.
TEST(LiveChain, ReplayComposesEveryFrameAsTheOfflineStagesDo) {
  test::ScratchDir dir;
  const std::string shot = CalibratedTake(dir, 3);
  const CameraCalibration camera = LoadCameraCalibration(shot + "/calib/plate_camera.json");
  LiveOptions o = ReplayOf(shot, camera.width);
  o.map_height = 0;        // vbl-preprocess's defaults
  o.edge_model = true;
  std::map<std::int64_t, ImageF> live;
  LiveChain chain(o);
  chain.Run([&](const ImageF& c, std::int64_t frame) { live[frame] = c; });
  ASSERT_EQ(live.size(), 3u);
  EXPECT_EQ(chain.stats().Json()["preview_drops"], 0);

  capture::MergeOptions mo;
  mo.rig = shot + "/calib/rig.json";
  mo.raw = shot + "/raw/{sensor}.####.exr";
  mo.output = dir / "hdr/probe.####.exr";
  capture::RunMerge(mo);
  preprocess::PreprocessOptions po;
  po.input = mo.output;
  po.output = dir / "env/env.####.exr";
  po.probe_file = shot + "/calib/probe.json";
  po.color_file = shot + "/calib/color.json";
  po.out.pixel_type = "float";
  preprocess::RunPreprocess(po);
  render::RenderSequenceOptions ro;
  ro.scene = render::ShotScene(shot);
  ro.env = po.output;
  ro.plate = shot + "/plate/plate.####.exr";
  ro.out = dir / "render";
  ro.render = Mis44();
  ro.previews = false;
  ro.output.pixel_type = "float";
  render::RenderSequence(ro);
  for (const auto& [frame, image] : live) {
    SCOPED_TRACE(frame);
    const ImageF offline = ReadExr(fmt::format("{}/comp.{:04d}.exr", ro.out, frame)).pixels;
    ASSERT_EQ(offline.width(), image.width());
    double a = 0, b = 0, diff = 0;
    for (std::size_t i = 0; i < image.pixels().size(); ++i) {
      a += image.pixels()[i];
      b += offline.pixels()[i];
      diff += std::fabs(image.pixels()[i] - offline.pixels()[i]);
    }
    EXPECT_NEAR(a / b, 1.0, 1e-6);
    EXPECT_LE(diff / b, 1e-6);
  }
}

// With --record the chain is vbl-capture record's recorder with the preview beside it: every
// raw frame written as it came (the same samples as the replayed files), none dropped, and the
// preview composes as without it.
TEST(LiveChain, RecordsEveryRawFrameWhilePreviewing) {
  test::ScratchDir dir;
  const std::string shot = CalibratedTake(dir, 3);
  LiveOptions o = ReplayOf(shot);
  o.record = dir / "recorded";
  LiveChain chain(o);
  int composites = 0;
  chain.Run([&](const ImageF&, std::int64_t) { ++composites; });
  EXPECT_EQ(composites, 3);
  EXPECT_EQ(chain.recorded(), 3);
  EXPECT_EQ(chain.record_drops(), 0);
  EXPECT_TRUE(fs::exists(dir / "recorded/record.json"));
  for (const char* sensor : {"sensor0", "sensor1", "sensor2"})
    for (int f = 1; f <= 3; ++f) {
      const ExrImage a = ReadExr(fmt::format("{}/raw/{}.{:04d}.exr", shot, sensor, f));
      const ExrImage b = ReadExr(fmt::format("{}/{}.{:04d}.exr", dir / "recorded", sensor, f));
      ASSERT_TRUE(b.is_uint) << sensor << f;
      EXPECT_EQ(a.uint_pixels.pixels(), b.uint_pixels.pixels()) << sensor << " " << f;
    }
}

TEST(MonitorServer, ServesStatsAndImagesAndEnforcesItsToken) {
  test::ScratchDir dir;
  const std::string shot = CalibratedTake(dir, 2);
  LiveOptions o = ReplayOf(shot);
  LiveChain chain(o);
  chain.Run();
  MonitorOptions mo;
  mo.port = 0;
  mo.token = "s3cret";
  MonitorServer server(chain, mo);
  const int port = server.Start();
  httplib::Client client("127.0.0.1", port);
  auto no_token = client.Get("/api/stats");
  ASSERT_TRUE(no_token);
  EXPECT_EQ(no_token->status, 401);
  EXPECT_EQ(client.Get("/composite.jpg")->status, 401);
  auto stats = client.Get("/api/stats?token=s3cret");
  ASSERT_TRUE(stats);
  ASSERT_EQ(stats->status, 200);
  const nlohmann::json j = nlohmann::json::parse(stats->body);
  EXPECT_EQ(j["composites"], 2);
  EXPECT_EQ(j["sensors"].size(), 3u);
  EXPECT_EQ(j["sensors"][0]["frames"], 2);
  EXPECT_FALSE(j["sensors"][0]["lost"].get<bool>());
  for (const char* k : {"fps", "latency_p50_ms", "latency_p95_ms", "preview_drops", "stages", "ball"}) EXPECT_TRUE(j.contains(k)) << k;
  httplib::Headers bearer = {{"Authorization", "Bearer s3cret"}};
  for (const char* path : {"/composite.jpg", "/probe.jpg", "/map.jpg"}) {
    auto r = client.Get(path, bearer);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path;
    EXPECT_EQ(r->body.substr(0, 2), std::string("\xFF\xD8")) << path;  // a JPEG
  }
  auto page = client.Get("/?token=s3cret");
  ASSERT_TRUE(page);
  EXPECT_NE(page->body.find("/api/stats"), std::string::npos);
  server.Stop();
  // Beyond loopback only with a token.
  MonitorOptions open;
  open.listen = "0.0.0.0";
  EXPECT_NE(test::ErrorOf([&] { MonitorServer s(chain, open); }).find("give --token"), std::string::npos);
}

// A sensor whose replay breaks mid-take (its frame 3 is damaged) is lost; the others stream on
// to the end, and the groups that sensor no longer completes are counted, not composed.
TEST(LiveChain, ALostSensorIsShownLostAndTheOthersGoOn) {
  test::ScratchDir dir;
  const std::string shot = CalibratedTake(dir, 5);
  std::ofstream(shot + "/raw/sensor1.0003.exr", std::ios::trunc) << "not an EXR any more";
  LiveOptions o = ReplayOf(shot);
  LiveChain chain(o);
  std::vector<std::int64_t> frames;
  chain.Run([&](const ImageF&, std::int64_t f) { frames.push_back(f); });
  const nlohmann::json j = chain.stats().Json();
  EXPECT_TRUE(j["sensors"][1]["lost"].get<bool>());
  EXPECT_NE(j["sensors"][1]["lost_reason"].get<std::string>().find("sensor1.0003.exr"), std::string::npos);
  EXPECT_EQ(j["sensors"][0]["frames"], 5);
  EXPECT_EQ(j["sensors"][2]["frames"], 5);
  EXPECT_EQ(frames, (std::vector<std::int64_t>{1, 2}));
  EXPECT_EQ(j["incomplete_groups"], 3);
}

}  // namespace
}  // namespace vbl::live
