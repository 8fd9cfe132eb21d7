// A panning rig: the probe turns with the plate camera, and vbl-preprocess given the camera's
// track keeps the maps fixed to the world (issue 28).
#include <gtest/gtest.h>

#include <sstream>

#include "core/calibration_files.h"
#include "core/exr_read.h"
#include "fixtures/fixture.h"
#include "preprocess/hidden_region.h"
#include "preprocess/latlong_error.h"
#include "preprocess/latlong_remap.h"
#include "preprocess/preprocess.h"
#include "tests/test_util.h"

namespace vbl::preprocess {
namespace {

Mat3 RecordedRotation(const std::string& path) {
  for (const ExrPartInfo& part : ReadExrInfo(path).parts)
    for (const AttributeText& a : part.attributes)
      if (a.name == "vbl:probe_to_world") {
        std::istringstream in(a.value);
        double v[9];
        for (double& x : v) in >> x;
        return Mat3::FromRowMajor(v);
      }
  ADD_FAILURE() << path << ": no vbl:probe_to_world";
  return {};
}

TEST(MovingMaps, APanningRigsMapsStayFixedToTheWorld) {
  test::ScratchDir dir;
  nlohmann::json j = fixtures::PresetJson("tiny-moving");
  for (const char* s : {"probe.width=512", "probe.height=512", "probe.ball_radius_px=200", "env.width=256",
                        "env.height=128", "calib.flat_levels=2", "calib.dark_frames=2", "calib.checker_square_px=30",
                        "probe.vibration_step_px=0"})
    fixtures::ApplySetting(j, s);
  const fixtures::Fixture f(fixtures::FromJson(j, "test"));
  fixtures::WriteShot(f, dir / "shot", {});
  PreprocessOptions o;
  o.input = dir / "shot/truth/probe.####.exr";
  o.probe_file = dir / "shot/truth/calib/probe.json";
  o.output = dir / "tracked/env.####.exr";
  o.width = 512;
  o.height = 256;
  o.camera_track.path = dir / "shot/truth/track/plate.chan";
  o.plate_camera = dir / "shot/truth/calib/plate_camera.json";
  o.stabilise = false;  // the ball does not move: only the rotation is under test
  EXPECT_EQ(RunPreprocess(o).written, f.frame_count());
  PreprocessOptions still = o;
  still.camera_track.path.clear();
  still.output = dir / "still/env.####.exr";
  RunPreprocess(still);
  const ProbeCalibration cal = LoadProbeCalibration(o.probe_file);
  std::vector<double> tracked, untracked;
  for (int t = 0; t < f.frame_count(); ++t) {
    const std::string name = fmt::format("/env.{:04d}.exr", f.params().frame_number(t));
    ProbeCalibration at = cal;
    at.probe_to_world = f.rig().ProbeToWorldAt(t);
    // The rotation used is the rig's at that frame, and recorded in the map.
    const Mat3 used = RecordedRotation(dir / ("tracked" + name));
    EXPECT_LT(RotationAngle(Transpose(used) * at.probe_to_world), 1e-6) << "frame " << t;
    tracked.push_back(CompareToTruth(ReadExr(dir / ("tracked" + name)).pixels, f.TruthEnv(t), at, 0.6).rel_err);
    untracked.push_back(CompareToTruth(ReadExr(dir / ("still" + name)).pixels, f.TruthEnv(t), at, 0.6).rel_err);
    // The same as a still rig turned to this frame's pose: the remap and blur at that rotation.
    const ImageF map = ReadExr(dir / ("tracked" + name)).pixels;
    ImageF expected(512, 256, 3);
    const MirrorBall ball = f.rig().BallAt(t);
    LatLongRemap(at, 512, 256).Apply(ReadExr(dir / ("shot/truth/probe" + name.substr(4))).pixels.view(), ball.cx,
                                     ball.cy, expected.view());
    BlurHiddenRegion(expected.view(), at, {});
    double worst = 0;
    for (std::size_t i = 0; i < map.pixels().size(); ++i)
      worst = std::max(worst, std::fabs(double(map.pixels()[i]) - expected.pixels()[i]) / (1e-3 + std::fabs(expected.pixels()[i])));
    EXPECT_LT(worst, 2e-3) << "frame " << t;  // the maps are half floats
  }
  // Every frame about as close to the truth as the first (where the rig has not turned yet; the
  // sun crossing the ball's rim doubles the error of one frame: 0.134 against 0.064); without
  // the track the last frame's map is turned 15 degrees and far off (50).
  for (std::size_t t = 1; t < tracked.size(); ++t) EXPECT_LT(tracked[t], 2.5 * tracked[0]) << "frame " << t;
  EXPECT_NEAR(untracked[0], tracked[0], 1e-9);
  EXPECT_GT(untracked.back(), 3 * tracked.back()) << untracked.back() << " vs " << tracked.back();
  // A track that lacks a frame of the take is refused before any map is written.
  PreprocessOptions short_track = o;
  short_track.output = dir / "short/env.####.exr";
  std::ofstream(dir / "short.chan") << "1 0 1.5 0 -12 20 0\n";
  short_track.camera_track.path = dir / "short.chan";
  EXPECT_NE(test::ErrorOf([&] { RunPreprocess(short_track); }).find("short.chan: no camera for frame 2"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "short/env.0001.exr"));
  PreprocessOptions no_camera = o;
  no_camera.plate_camera.clear();
  EXPECT_NE(test::ErrorOf([&] { RunPreprocess(no_camera); }).find("--camera-track needs --plate-camera"), std::string::npos);
}

}  // namespace
}  // namespace vbl::preprocess
