// The calibration files' physical ranges: a colour offset, a matrix entry or a homography entry
// of 1e308 was accepted and ran (every value clipped, frames merged, exit 0); an image size
// whose buffers cannot exist was accepted until the allocation. Each is refused, named.
#include <gtest/gtest.h>

#include <fstream>

#include "core/calibration_files.h"
#include "core/error.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

using test::ErrorOf;

std::string Write(const test::ScratchDir& dir, const std::string& name, const std::string& text) {
  std::ofstream(dir / name) << text;
  return dir / name;
}

TEST(CalibrationFiles, ColourFieldsHavePhysicalRanges) {
  test::ScratchDir dir;
  const std::string ok = R"({"schema": "vbl.color/1", "matrix": [2e-4, 0, 0, 0, 2e-4, 0, 0, 0, 2e-4], "offset": [0.01, 0, 0]})";
  EXPECT_NO_THROW(LoadColorTransform(Write(dir, "ok.json", ok)));
  EXPECT_NE(ErrorOf([&] {
              LoadColorTransform(Write(dir, "o.json", R"({"schema": "vbl.color/1", "matrix": [1, 0, 0, 0, 1, 0, 0, 0, 1], "offset": [1e308, 0, 0]})"));
            }).find("o.json: /offset: 1e+308 is out of range [-1000, 1000]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              LoadColorTransform(Write(dir, "m.json", R"({"schema": "vbl.color/1", "matrix": [1e308, 0, 0, 0, 1, 0, 0, 0, 1]})"));
            }).find("m.json: /matrix: entry [0][0] = 1e+308 is beyond 1e6"),
            std::string::npos);
}

TEST(CalibrationFiles, HomographiesHaveARigsRange) {
  test::ScratchDir dir;
  auto rig = [&](const std::string& h) {
    return Write(dir, "rig.json", R"({"schema": "vbl.rig/1", "sensors": [{"id": "s0", "homography_to_reference": )" + h + "}]}");
  };
  EXPECT_NO_THROW(LoadRigCalibration(rig("[1.001, 0.002, 3.5, -0.001, 0.999, -2.25, 1e-6, 0, 1]")));
  // The same homography scaled by 2 (homogeneous): the same registration.
  EXPECT_NEAR(LoadRigCalibration(rig("[2.002, 0.004, 7, -0.002, 1.998, -4.5, 2e-6, 0, 2]")).sensors[0].homography_to_reference.m[0][2],
              3.5, 1e-12);
  EXPECT_NE(ErrorOf([&] { LoadRigCalibration(rig("[1, 0, 1e308, 0, 1, 0, 0, 0, 1]")); })
                .find("/sensors/0/homography_to_reference: entry [0][2] = 1e+308 (h22 = 1): a shift (px) beyond 100000"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { LoadRigCalibration(rig("[1, 0, 0, 0, 1, 0, 0, 0, 0]")); }).find("entry [2][2] must not be 0"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { LoadRigCalibration(rig("[-1, 0, 0, 0, 1, 0, 0, 0, 1]")); }).find("folds or collapses"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { LoadRigCalibration(rig("[1, 0, 0, 0, 1, 0, 0.5, 0, 1]")); }).find("a perspective term (1/px)"),
            std::string::npos);
}

TEST(CalibrationFiles, ImageSizesAndPositionsAreBounded) {
  test::ScratchDir dir;
  const std::string camera = R"({"schema": "vbl.camera/1", "width": 65536, "height": 65536, "fov_y_deg": 40,
    "camera_to_world": [1, 0, 0, 0, 1, 0, 0, 0, 1]})";
  EXPECT_NE(ErrorOf([&] { LoadCameraCalibration(Write(dir, "c.json", camera)); })
                .find("c.json: /height: 65536x65536 is 4294967296 pixels, more than the 134217728 vbl accepts"),
            std::string::npos);
  const std::string far = R"({"schema": "vbl.camera/1", "width": 640, "height": 360, "fov_y_deg": 40,
    "camera_to_world": [1, 0, 0, 0, 1, 0, 0, 0, 1], "position_m": [0, 1e9, 0]})";
  EXPECT_NE(ErrorOf([&] { LoadCameraCalibration(Write(dir, "far.json", far)); }).find("/position_m: 1e+09 m is beyond 1000 km"),
            std::string::npos);
}

}  // namespace
}  // namespace vbl
