#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "core/camera_track.h"
#include "core/error.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

using test::ErrorOf;

TEST(CameraTrack, NukeOrderZxyTurnsZFirstThenXThenY) {
  const double deg[3] = {-12, 30, 5};
  const Mat3 expected = RotationY(30 * kPi / 180) * RotationX(-12 * kPi / 180) * RotationZ(5 * kPi / 180);
  EXPECT_LT(test::MaxAbsDiff(EulerToMatrix(deg, RotationOrder::kZXY), expected), 1e-12);
  // XYZ (Houdini's and Maya's default): X first.
  const Mat3 xyz = RotationZ(5 * kPi / 180) * RotationY(30 * kPi / 180) * RotationX(-12 * kPi / 180);
  EXPECT_LT(test::MaxAbsDiff(EulerToMatrix(deg, RotationOrder::kXYZ), xyz), 1e-12);
}

TEST(CameraTrack, EulerAnglesRoundTripInEveryOrder) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> any(-179, 179), middle(-85, 85);
  for (const char* name : {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"}) {
    SCOPED_TRACE(name);
    const RotationOrder order = ParseRotationOrder(name);
    EXPECT_STREQ(RotationOrderName(order), name);
    for (int k = 0; k < 200; ++k) {
      double deg[3] = {any(rng), any(rng), any(rng)};
      const std::string s(name);
      deg[s[1] - 'X'] = middle(rng);  // the middle axis away from gimbal lock: the angles are unique
      const Mat3 r = EulerToMatrix(deg, order);
      double back[3];
      MatrixToEuler(r, order, back);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(back[i], deg[i], 1e-8);
    }
    // At gimbal lock the angles are not unique, but the rotation comes back.
    double lock[3] = {20, 20, 20};
    lock[std::string(name)[1] - 'X'] = 90;
    double back[3];
    MatrixToEuler(EulerToMatrix(lock, order), order, back);
    EXPECT_LT(test::MaxAbsDiff(EulerToMatrix(back, order), EulerToMatrix(lock, order)), 1e-9);
  }
  EXPECT_NE(ErrorOf([] { ParseRotationOrder("XYX"); }).find("unknown rotation order 'XYX'"), std::string::npos);
}

TEST(CameraTrack, ChanFilesReadWithCommentsFieldOfViewAndClearErrors) {
  const CameraTrack t = ParseChan("# tracker export\n1 0 1.5 0 -10 20 0\n\n2 0.1 1.5 0 -10 21 0 38.5  # zoom\n", "shot.chan",
                                  RotationOrder::kZXY);
  ASSERT_EQ(t.frames.size(), 2u);
  EXPECT_DOUBLE_EQ(t.At(2).position_m[0], 0.1);
  EXPECT_DOUBLE_EQ(t.At(2).vfov_deg, 38.5);
  EXPECT_EQ(t.At(1).vfov_deg, 0);
  EXPECT_NE(ErrorOf([&] { t.At(7); }).find("shot.chan: no camera for frame 7 (the track has frames 1-2, 2 in all)"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseChan("1 0 0 0 0 0\n", "a.chan", RotationOrder::kZXY); }).find("a.chan: line 1: 6 columns"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseChan("1 0 0 0 0 0 0\n1 0 0 0 0 0 0\n", "a.chan", RotationOrder::kZXY); })
                .find("a.chan: line 2: frame 1 is given twice"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseChan("1 0 0 nan 0 0 0\n", "a.chan", RotationOrder::kZXY); }).find("line 1: 'nan' is not a finite number"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseChan("1.5 0 0 0 0 0 0\n", "a.chan", RotationOrder::kZXY); }).find("frame 1.5 is not a whole number"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseChan("1 0 0 0 0 0 0 200\n", "a.chan", RotationOrder::kZXY); }).find("field of view 200"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseChan("# nothing\n", "a.chan", RotationOrder::kZXY); }).find("the channel file has no frames"),
            std::string::npos);
}

TEST(CameraTrack, ChanTextRoundTrips) {
  CameraTrack t;
  for (int f = 1; f <= 4; ++f) {
    CameraPose p;
    const double deg[3] = {-12.0 + f, 20.0 + 3 * f, 0.5 * f};
    p.camera_to_world = EulerToMatrix(deg, RotationOrder::kZXY);
    p.position_m[0] = 0.25 * f;
    p.position_m[1] = 1.5;
    p.vfov_deg = f == 4 ? 35 : 0;
    t.frames.emplace(f, p);
  }
  for (RotationOrder order : {RotationOrder::kZXY, RotationOrder::kXYZ}) {
    const CameraTrack back = ParseChan(ChanText(t, order), "round trip", order);
    ASSERT_EQ(back.frames.size(), 4u);
    for (const auto& [f, p] : t.frames) {
      EXPECT_LT(test::MaxAbsDiff(back.At(f).camera_to_world, p.camera_to_world), 1e-8);
      EXPECT_NEAR(back.At(f).position_m[0], p.position_m[0], 1e-9);
      EXPECT_EQ(back.At(f).vfov_deg, p.vfov_deg);
    }
  }
}

TEST(CameraTrack, AFieldOfViewInTheTrackZoomsTheLens) {
  CameraCalibration lens;
  lens.width = 320;
  lens.height = 180;
  lens.fx = lens.fy = 250;
  lens.cx = 160.5;
  lens.cy = 89;
  lens.distortion[0] = -0.1;
  CameraPose pose;
  pose.position_m[2] = 3;
  const CameraCalibration same = CameraAtPose(lens, pose);
  EXPECT_EQ(same.fy, 250);
  EXPECT_EQ(same.position_m[2], 3);
  pose.vfov_deg = 2 * std::atan(90.0 / 500) * 180 / kPi;  // twice the focal length
  const CameraCalibration zoomed = CameraAtPose(lens, pose);
  EXPECT_NEAR(zoomed.fy, 500, 1e-9);
  EXPECT_NEAR(zoomed.fx, 500, 1e-9);
  EXPECT_EQ(zoomed.cx, 160.5);
  EXPECT_EQ(zoomed.distortion[0], -0.1);
}

TEST(CameraTrack, FilesAreReadByExtensionAndDamagedOnesNamed) {
  test::ScratchDir dir;
  EXPECT_NE(ErrorOf([&] { LoadCameraTrack(dir / "none.chan", {}); }).find("none.chan: no such camera track"), std::string::npos);
  std::ofstream(dir / "a.chan") << "3 1 2 3 0 90 0\n";
  EXPECT_NEAR(LoadCameraTrack(dir / "a.chan", {}).At(3).position_m[2], 3, 1e-12);
  std::ofstream(dir / "broken.gltf") << "{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [";
  TrackReadOptions o;
  o.fps = 24;
  const std::string e = ErrorOf([&] { LoadCameraTrack(dir / "broken.gltf", o); });
  EXPECT_NE(e.find("broken.gltf: "), std::string::npos) << e;
  EXPECT_NE(ErrorOf([&] { LoadCameraTrack(dir / "broken.gltf", {}); }).find("needs the plate's frame rate"), std::string::npos);
  // A glTF file without a camera.
  std::ofstream(dir / "empty.gltf") << R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"name": "n"}]})";
  EXPECT_NE(ErrorOf([&] { LoadCameraTrack(dir / "empty.gltf", o); }).find("empty.gltf: the file holds no camera"), std::string::npos);
}

}  // namespace
}  // namespace vbl
