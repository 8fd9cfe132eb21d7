// The plate camera's lens model (core/calibration_files.h): the first version's files mean the
// same camera as before, the distortion inverts, the file round-trips.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/calibration_files.h"
#include "core/math.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

CameraCalibration Lens() {
  CameraCalibration c;
  c.width = 1280;
  c.height = 720;
  c.fx = 989.1;
  c.fy = 990.3;
  c.cx = 646.0;
  c.cy = 351.5;
  const double k[5] = {-0.10, 0.04, 0.0006, -0.0004, 0.002};
  for (int i = 0; i < 5; ++i) c.distortion[i] = k[i];
  c.camera_to_world = RotationY(0.3) * RotationX(-0.1);
  return c;
}

// A file with only fov_y_deg is the centred pinhole: the direction through each pixel is the
// one the first version computed from tan(fov/2).
TEST(CameraModel, FirstVersionFilesKeepTheirPinhole) {
  CameraCalibration c;
  c.width = 640;
  c.height = 360;
  c.fov_y_deg = 37.5;
  const double t = std::tan(37.5 * kPi / 360);
  for (double px : {0.0, 17.25, 320.0, 639.5})
    for (double py : {0.0, 31.125, 180.0, 360.0}) {
      const Vec3 want = Normalize(Vec3{float((2 * px / 640 - 1) * t * 640 / 360), float((1 - 2 * py / 360) * t), -1.0f});
      const Vec3 got = c.PixelDirection(px, py);
      EXPECT_NEAR(Dot(want, got), 1.0, 1e-6) << px << "," << py;  // Vec3 is float
    }
}

// PixelDirection inverts the lens: projecting the direction lands on the pixel again, over the
// whole frame (the corners have the strongest distortion).
TEST(CameraModel, DistortionInvertsOverTheFrame) {
  CameraCalibration c = Lens();
  c.camera_to_world = Mat3();
  const PixelDirections dir(c);
  double worst = 0;
  for (double py = 0; py <= 720; py += 45)
    for (double px = 0; px <= 1280; px += 64) {
      const Point2 back = c.ProjectCameraDirection(dir(px, py));
      worst = std::max(worst, std::hypot(back.x - px, back.y - py));
    }
  // Float directions: 1e-7 rad is 1e-4 px at f = 1000.
  EXPECT_LT(worst, 2e-3);
}

TEST(CameraModel, FileRoundTripsTheLens) {
  const test::ScratchDir dir("CameraModel");
  const CameraCalibration c = Lens();
  SaveCameraCalibration(dir / "cam.json", c, {{"reprojection_rms_px", 0.06}});
  const CameraCalibration r = LoadCameraCalibration(dir / "cam.json");
  EXPECT_DOUBLE_EQ(r.fx, c.fx);
  EXPECT_DOUBLE_EQ(r.cy, c.cy);
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(r.distortion[i], c.distortion[i]);
  const Vec3 a = c.PixelDirection(10.5, 700.25), b = r.PixelDirection(10.5, 700.25);
  EXPECT_NEAR(Dot(a, b), 1.0, 1e-6);  // float directions
  // The first version's field rides along, from fy.
  EXPECT_NEAR(r.fov_y_deg, 2 * std::atan(360 / 990.3) * 180 / kPi, 1e-9);
}

TEST(CameraModel, BadLensFieldsAreNamed) {
  const test::ScratchDir dir("CameraModelBad");
  auto write = [&](const std::string& text) {
    std::ofstream(dir / "c.json") << text;
    return test::ErrorOf([&] { LoadCameraCalibration(dir / "c.json"); });
  };
  const std::string head = R"({"schema": "vbl.camera/1", "width": 64, "height": 32, "camera_to_world": [1,0,0,0,1,0,0,0,1], )";
  EXPECT_NE(write(head + R"("intrinsics": {"fx": 50, "fy": 50, "cx": 32, "cy": 16}, "distortion": [0.1, 0.2]})")
                .find("/distortion: expected [k1, k2, p1, p2, k3]"),
            std::string::npos);
  EXPECT_NE(write(head + R"("intrinsics": {"fx": -5, "fy": 50, "cx": 32, "cy": 16}})").find("/intrinsics/fx"),
            std::string::npos);
  EXPECT_NE(write(head + R"("fov_y_deg": 40, "distortion": [0, 0, 0, 0, 0]})").find("needs the intrinsics"),
            std::string::npos);
}

}  // namespace
}  // namespace vbl
