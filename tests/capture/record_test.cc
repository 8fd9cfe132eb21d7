// Recording: grouping frames across sensors (wrap-around, missing and incomplete frames,
// timestamps apart), replay of recorded raw frames, and Aravis's in-process fake camera fed the
// fixtures' sensor images — the real camera protocol, checked pixel for pixel.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "capture/frame_source.h"
#include "capture/frame_sync.h"
#include "capture/recorder.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/exr_read.h"
#include "core/raw_format.h"
#include "fixtures/fixture.h"
#include "fixtures/fixture_params.h"
#include "tests/test_util.h"

namespace vbl::capture {
namespace {

SensorFrame Frame(int sensor, std::uint64_t id, std::uint64_t t_ns = 0, bool complete = true) {
  SensorFrame f;
  f.sensor = sensor;
  f.frame_id = id;
  f.timestamp_ns = t_ns;
  f.complete = complete;
  f.pixels = ImageU32(2, 2, 1, std::uint32_t(id));
  return f;
}

TEST(FrameSync, UnwrapsIdsPast65535) {
  FrameSync sync(1, 0);
  EXPECT_EQ(sync.Unwrap(0, 65533), 65533);
  EXPECT_EQ(sync.Unwrap(0, 65534), 65534);
  EXPECT_EQ(sync.Unwrap(0, 65535), 65535);
  EXPECT_EQ(sync.Unwrap(0, 1), 65536);  // the fake cameras wrap 65535 -> 1
  EXPECT_EQ(sync.Unwrap(0, 2), 65537);
  EXPECT_EQ(sync.Unwrap(0, 65535), 65535);  // a late frame from before the wrap
  EXPECT_EQ(sync.Unwrap(0, 3), 65538);
}

TEST(FrameSync, GroupsAcrossTheWrapAndFlagsWhatIsMissing) {
  FrameSync sync(2, 1000000, 65535, 3);
  std::vector<FrameGroup> out;
  auto push = [&](SensorFrame f) {
    for (auto& g : sync.Push(std::move(f))) out.push_back(std::move(g));
  };
  // Sensor 0 counts from 65534, sensor 1 from 100: their first frames are one trigger.
  push(Frame(0, 65534, 1000));
  push(Frame(1, 100, 1100));
  push(Frame(0, 65535, 2000));
  push(Frame(1, 101, 2050));
  push(Frame(0, 1, 3000));                // wrapped
  push(Frame(1, 102, 3000, false));       // lost packets
  push(Frame(0, 2, 4000));
  push(Frame(1, 103, 4000 + 5000000));    // 5 ms late
  push(Frame(0, 3, 5000));                // sensor 1 never sends its 5th frame
  push(Frame(0, 4, 6000));
  push(Frame(1, 105, 6000));
  push(Frame(0, 5, 7000));
  push(Frame(0, 6, 8000));
  push(Frame(0, 7, 9000));                // sensor 0 is now 3 groups past group 4
  ASSERT_GE(out.size(), 5u);
  EXPECT_TRUE(out[0].complete);
  EXPECT_TRUE(out[1].complete);
  EXPECT_FALSE(out[2].complete);
  EXPECT_NE(out[2].why.find("sensor 1: incomplete buffer"), std::string::npos);
  EXPECT_FALSE(out[3].complete);
  EXPECT_NE(out[3].why.find("timestamps"), std::string::npos);
  EXPECT_EQ(out[4].index, 4);
  EXPECT_FALSE(out[4].complete);
  EXPECT_NE(out[4].why.find("no frame from sensor 1"), std::string::npos);
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].index, std::int64_t(i));
  // What is left comes out with Flush, in order: groups 6 to 8 lack sensor 1.
  for (auto& g : sync.Flush()) out.push_back(std::move(g));
  ASSERT_EQ(out.size(), 9u);
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].index, std::int64_t(i));
  EXPECT_TRUE(out[5].complete) << out[5].why;  // both sensors, after the missing one
  EXPECT_FALSE(out[6].complete);
  EXPECT_FALSE(out[7].complete);
  EXPECT_FALSE(out[8].complete);
}

TEST(FrameSync, ADamagedBufferNeverAnchorsOrJumpsTheCount) {
  FrameSync sync(2, 0, 65535, 4);
  EXPECT_TRUE(sync.Push(Frame(1, 0, 0, false)).empty());  // first buffer damaged, id unknown: ignored
  EXPECT_TRUE(sync.Push(Frame(0, 500)).empty());
  const auto a = sync.Push(Frame(1, 900));  // the anchor comes from the first good buffer
  ASSERT_EQ(a.size(), 1u);
  EXPECT_TRUE(a[0].complete);
  EXPECT_TRUE(sync.Push(Frame(1, 60000, 0, false)).empty());  // a garbage id far ahead: no jump
  EXPECT_TRUE(sync.Push(Frame(0, 501)).empty());
  const auto b = sync.Push(Frame(1, 901, 0, false));  // damaged, in reach: marks group 1
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].index, 1);
  EXPECT_FALSE(b[0].complete);
}

TEST(FrameSync, LeadIsCountedFromTheSlowestStreamingSensor) {
  FrameSync sync(3, 0, 65535, 8);
  for (int i = 1; i <= 5; ++i) sync.Push(Frame(0, std::uint64_t(i)));
  for (int i = 1; i <= 2; ++i) sync.Push(Frame(1, std::uint64_t(i)));
  sync.Push(Frame(2, 1));
  EXPECT_EQ(sync.Lead(0), 4);
  EXPECT_EQ(sync.Lead(1), 1);
  EXPECT_EQ(sync.Lead(2), 0);
  sync.EndOfStream(2);  // a finished sensor no longer holds the others back
  EXPECT_EQ(sync.Lead(0), 3);
}

TEST(FrameSync, AStoppedSensorReleasesItsGroups) {
  FrameSync sync(2, 0);
  EXPECT_TRUE(sync.Push(Frame(0, 1)).empty());  // waits for sensor 1
  const auto out = sync.EndOfStream(1);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].complete);
}

// A tiny fixture shot and a rig whose sensors replay its raw frames.
struct ReplayRig {
  test::ScratchDir dir;
  std::string rig_path;
  int sensors = 0;
  explicit ReplayRig(int frames = 4, double fps = 0) {
    nlohmann::json j = fixtures::PresetJson("tiny");
    fixtures::ApplySetting(j, "frames=" + std::to_string(frames));
    fixtures::WriteShot(fixtures::Fixture(fixtures::FromJson(j, "test")), dir / "shot", {});
    RigCalibration rig = LoadRigCalibration(dir / "shot/truth/calib/rig.json");
    sensors = int(rig.sensors.size());
    for (auto& s : rig.sensors) s.acquisition.source = "replay:" + (dir / ("shot/raw/" + s.id + ".####.exr"));
    if (fps > 0) rig.fps = fps;
    rig_path = dir / "rig.json";
    SaveRigCalibration(rig_path, rig);
  }
  // Recording this rig into raw/, as fast as the replay goes.
  RecordOptions Options() const {
    RecordOptions o;
    o.rig = rig_path;
    o.out = dir / "raw";
    o.real_time = false;
    return o;
  }
};

TEST(Record, ReplayWritesEveryGroupLosslessly) {
  ReplayRig r;
  RecordOptions o = r.Options();
  const RecordResult res = RunRecord(o);
  EXPECT_EQ(res.summary.written, 4);
  EXPECT_EQ(res.dropped, 0);
  EXPECT_TRUE(res.incomplete.empty());
  EXPECT_TRUE(res.lost.empty());
  for (int k = 0; k < r.sensors; ++k)
    for (int f = 1; f <= 4; ++f) {
      const std::string name = "sensor" + std::to_string(k) + "." + std::string(f < 10 ? "000" : "00") + std::to_string(f) + ".exr";
      const ExrImage a = ReadExr(r.dir / ("shot/raw/" + name)), b = ReadExr(r.dir / ("raw/" + name));
      ASSERT_TRUE(b.is_uint) << name;
      EXPECT_EQ(a.uint_pixels.pixels(), b.uint_pixels.pixels()) << name;
      // The replayed frame's CFA and bit depth are passed on, for the merge to check.
      const RawFormat fa = RawFormatOf(a.part, name), fb = RawFormatOf(b.part, name);
      EXPECT_EQ(fb.cfa, "RGGB") << name;
      EXPECT_EQ(fb.bits, fa.bits) << name;
    }
  EXPECT_TRUE(std::filesystem::exists(r.dir / "raw/record.json"));
}

// --compression: none writes uncompressed EXRs (the same pixels), and record.json says so; a
// lossy codec is refused before anything is written.
TEST(Record, CompressionIsLosslessAndRecorded) {
  ReplayRig r;
  RecordOptions o = r.Options();
  o.compression = "none";
  ASSERT_EQ(RunRecord(o).summary.written, 4);
  const std::string name = "sensor1.0003.exr";
  EXPECT_EQ(ReadExrInfo(r.dir / ("raw/" + name)).parts.at(0).compression, Imf::NO_COMPRESSION);
  EXPECT_EQ(ReadExr(r.dir / ("raw/" + name)).uint_pixels.pixels(), ReadExr(r.dir / ("shot/raw/" + name)).uint_pixels.pixels());
  EXPECT_EQ(ParseJsonFile(r.dir / "raw/record.json")["compression"], "none");
  RecordOptions lossy = r.Options();
  lossy.out = r.dir / "raw_lossy";
  lossy.compression = "dwaa";
  EXPECT_NE(test::ErrorOf([&] { RunRecord(lossy); }).find("--compression dwaa is lossy"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(lossy.out));
}

// More frames than the grouping window, read as fast as they go: the readers are paced to each
// other, so no sensor's lead releases the others' groups as incomplete.
TEST(Record, AFullSpeedReplayLongerThanTheWindowStaysInStep) {
  ReplayRig r(24);
  RecordOptions o = r.Options();
  const RecordResult res = RunRecord(o);
  EXPECT_EQ(res.summary.written, 24);
  EXPECT_TRUE(res.incomplete.empty()) << res.incomplete.front().second;
}

// A real-time replay rehearses the cameras: at 2000 fps one writer behind a queue of one group
// cannot keep up (it compresses three frames per group while each reader decompresses one), so
// groups are dropped — and every group is written, counted as dropped, or reported incomplete
// (a reader the machine's load keeps late), never silently lost.
// The whole replay lasts 12 ms: on a loaded machine (CTest runs cases side by side) a reader
// descheduled for that long leaves every group incomplete and none dropped (seen once in CI:
// 0 written, 0 dropped, 24 incomplete), so the rehearsal gets up to three attempts; every attempt
// must still account for each group.
TEST(Record, AQueueOfOneDropsAndCountsWhatItCannotHold) {
  ReplayRig r(24, 2000);
  RecordOptions o = r.Options();
  o.real_time = true;
  o.queue_groups = 1;
  o.writers = 1;
  RecordResult res;
  for (int attempt = 0; attempt < 3; ++attempt) {
    o.out = r.dir / ("raw" + std::to_string(attempt));
    res = RunRecord(o);
    ASSERT_EQ(res.summary.written + res.dropped + std::int64_t(res.incomplete.size()), 24) << "attempt " << attempt;
    if (res.dropped > 0 && res.summary.written >= 1) break;
  }
  EXPECT_GT(res.dropped, 0);
  EXPECT_GE(res.summary.written, 1);
}

// At full speed the same queue of one loses nothing: the replay waits for the writer.
TEST(Record, AFullSpeedReplayWaitsForTheWriters) {
  ReplayRig r(8);
  RecordOptions o = r.Options();
  o.queue_groups = 1;
  o.writers = 1;
  const RecordResult res = RunRecord(o);
  EXPECT_EQ(res.dropped, 0);
  EXPECT_EQ(res.summary.written, 8);
}

// A damaged frame in one sensor's replay is that sensor's loss: named with the file, its earlier
// frames kept, the other sensors recorded to the end — never std::terminate with the queue lost.
TEST(Record, ADamagedReplayFrameLosesOneSensorAndKeepsTheRest) {
  ReplayRig r(4);
  const std::filesystem::path bad = r.dir / "shot/raw/sensor1.0003.exr";
  std::filesystem::resize_file(bad, 200);  // a truncated file: the header survives, the pixels do not
  const RecordResult res = RunRecord(r.Options());
  ASSERT_EQ(res.lost.size(), 1u);
  EXPECT_NE(res.lost[0].find("sensor1 (replay:"), std::string::npos) << res.lost[0];
  EXPECT_NE(res.lost[0].find("sensor1.0003.exr"), std::string::npos) << res.lost[0];
  EXPECT_EQ(res.summary.written, 2);
  EXPECT_EQ(res.incomplete.size(), 2u);
  for (int k = 0; k < r.sensors; ++k)
    for (int f = 1; f <= 4; ++f) {
      const std::string name = "sensor" + std::to_string(k) + ".000" + std::to_string(f) + ".exr";
      EXPECT_EQ(std::filesystem::exists(r.dir / ("raw/" + name)), k != 1 || f < 3) << name;
    }
  EXPECT_EQ(ParseJsonFile(r.dir / "raw/record.json")["lost"].size(), 1u);
}

TEST(Record, BadSourcesAreNamed) {
  test::ScratchDir dir;
  RigCalibration rig;
  SensorCalibration s;
  s.id = "sensor0";
  s.acquisition.source = "v4l2:/dev/video9";
  rig.sensors.push_back(s);
  SaveRigCalibration(dir / "rig.json", rig);
  RecordOptions o;
  o.rig = dir / "rig.json";
  o.out = dir / "raw";
  EXPECT_NE(test::ErrorOf([&] { RunRecord(o); }).find("sensor 0 (sensor0): v4l2:/dev/video9"), std::string::npos);
  rig.sensors[0].acquisition.source = "aravis:NoSuchCamera";
  SaveRigCalibration(dir / "rig.json", rig);
  EXPECT_NE(test::ErrorOf([&] { RunRecord(o); }).find("aravis:NoSuchCamera: cannot open the camera"), std::string::npos);
  std::ofstream(dir / "bad.json") << R"({"schema": "vbl.rig/1", "sensors": [{"id": "s0", "acquisition": {"source": "usb:1"}}]})";
  o.rig = dir / "bad.json";
  EXPECT_NE(test::ErrorOf([&] { RunRecord(o); }).find("/sensors/0/acquisition/source"), std::string::npos);
  // The GigE packet size: kept through a save, refused below the IP minimum.
  rig.sensors[0].acquisition.packet_size = 9000;
  SaveRigCalibration(dir / "rig.json", rig);
  EXPECT_EQ(LoadRigCalibration(dir / "rig.json").sensors[0].acquisition.packet_size, 9000);
  std::ofstream(dir / "bad.json") << R"({"schema": "vbl.rig/1", "sensors": [{"id": "s0", "acquisition": {"source": "aravis:x", "packet_size": 100}}]})";
  EXPECT_NE(test::ErrorOf([&] { LoadRigCalibration(dir / "bad.json"); }).find("packet_size"), std::string::npos);
}

// The real camera protocol: Aravis's in-process fake camera (the "Fake" interface), fed the
// fixture's sensor-0 frames through its fill pattern, recorded as Mono16 and compared exactly.
TEST(Record, AravisFakeCameraFramesArriveIntact) {
  test::ScratchDir dir;
  nlohmann::json j = fixtures::PresetJson("tiny");
  fixtures::ApplySetting(j, "frames=4");
  const fixtures::Fixture fx(fixtures::FromJson(j, "test"));
  std::vector<ImageU32> images;
  for (int t = 0; t < 4; ++t) images.push_back(fx.SensorFrame(0, t));
  SetFakeCameraFill([&](std::uint64_t n) { return images[std::size_t(n % images.size())]; });
  RigCalibration rig;
  SensorCalibration s;
  s.id = "sensor0";
  s.saturation_dn = 4095;
  s.acquisition.source = "aravis:Fake_1";
  s.acquisition.pixel_format = "Mono16";
  s.acquisition.roi[2] = images[0].width();
  s.acquisition.roi[3] = images[0].height();
  rig.sensors.push_back(s);
  rig.fps = 30;
  SaveRigCalibration(dir / "rig.json", rig);
  RecordOptions o;
  o.rig = dir / "rig.json";
  o.out = dir / "raw";
  o.groups = 6;
  const RecordResult res = RunRecord(o);
  SetFakeCameraFill({});
  EXPECT_TRUE(res.lost.empty());
  ASSERT_EQ(res.summary.written + res.dropped + std::int64_t(res.incomplete.size()), 6);
  EXPECT_GE(res.summary.written, 5);
  // Every written frame is one of the fixture's images, in order (the fill counts the frames
  // the camera produced, so the first recorded one may be any of them).
  int matched = 0, phase = -1;
  for (int f = 1; f <= 6; ++f) {
    const std::string path = (dir / "raw") + "/sensor0.000" + std::to_string(f) + ".exr";
    if (!std::filesystem::exists(path)) continue;
    const ExrImage e = ReadExr(path);
    // The camera's PixelFormat (Mono16: no mosaic named, 16 bits) goes to the frame's metadata.
    const RawFormat format = RawFormatOf(e.part, path);
    EXPECT_EQ(format.cfa, "") << path;
    EXPECT_EQ(format.bits, 16) << path;
    ASSERT_EQ(e.uint_pixels.width(), images[0].width());
    int which = -1;
    for (int t = 0; t < 4; ++t)
      if (e.uint_pixels.pixels() == images[std::size_t(t)].pixels()) which = t;
    ASSERT_GE(which, 0) << "frame " << f << " is not a fixture image";
    if (phase < 0) phase = (which - (f - 1) % 4 + 4) % 4;
    EXPECT_EQ(which, (phase + f - 1) % 4) << "frame " << f << " out of order";
    ++matched;
  }
  EXPECT_GE(matched, 5);
}

}  // namespace
}  // namespace vbl::capture
