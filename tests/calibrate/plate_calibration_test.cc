// vbl-calibrate plate and rig on a fixture shot: the lens, the pose on the ground chart and the
// rig's rotation against the fixture's answers; bad captures named.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "calibrate/chessboard.h"
#include "calibrate/plate_camera_fit.h"
#include "calibrate/rig_rotation.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/exr_write.h"
#include "core/math.h"
#include "fixtures/fixture.h"
#include "fixtures/environment.h"
#include "fixtures/plate_calibration.h"
#include "tests/test_util.h"

namespace fs = std::filesystem;

namespace vbl::calibrate {
namespace {

double AngleDeg(const Mat3& a, const Mat3& b) {
  const Mat3 r = Transpose(a) * b;
  return std::acos(std::clamp((r.m[0][0] + r.m[1][1] + r.m[2][2] - 1) / 2, -1.0, 1.0)) * 180 / kPi;
}

// A tiny shot with a 960x540 plate (the lens needs corners a few pixels apart to be measured to
// the demo's accuracy), two frames.
class PlateCalibration : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::ScratchDir("PlateCalibration");
    nlohmann::json j = fixtures::PresetJson("tiny");
    j["frames"] = 2;
    j["plate"]["width"] = 960;
    j["plate"]["height"] = 540;
    j["plate"]["principal_offset_px"] = {4.5, -3.0};
    j["plate"]["views"] = 10;
    fixtures::WriteShot(fixtures::Fixture(fixtures::FromJson(j, "test")), (*dir_) / "shot", {});
    answers_ = new nlohmann::json(ParseJsonFile((*dir_) / "shot/truth/answers.json"));
  }
  static void TearDownTestSuite() {
    delete answers_;
    delete dir_;
  }
  static PlateOptions Options() {
    PlateOptions o;
    o.views = (*dir_) / "shot/calib/plate/view.####.exr";
    o.ground = (*dir_) / "shot/calib/plate/ground.exr";
    o.view_cols = o.chart_cols = 7;
    o.view_rows = o.chart_rows = 4;
    o.chart_square_m = 0.4;
    return o;
  }
  static test::ScratchDir* dir_;
  static nlohmann::json* answers_;
};
test::ScratchDir* PlateCalibration::dir_ = nullptr;
nlohmann::json* PlateCalibration::answers_ = nullptr;

TEST_F(PlateCalibration, LensAndPoseMatchTheAnswers) {
  const nlohmann::json report = RunPlate(Options(), (*dir_) / "cam.json");
  const CameraCalibration c = LoadCameraCalibration((*dir_) / "cam.json");
  const auto& t = (*answers_)["plate"];
  // Targets of the demo's 1280x720 plate scaled by the width (corners are found to a fixed
  // fraction of a pixel): focal 0.1%, principal point 0.5 px -> 0.4 px... with 10 views of
  // 7x4 corners instead of 25 of 9x6, the standard deviations calibrateCamera reports are about
  // twice the demo's: the bounds are 4 of them.
  const auto sd = report["std_fx_fy_cx_cy_px"];
  EXPECT_NEAR(c.fx, t["intrinsics"]["fx"].get<double>(), 4 * sd[0].get<double>() + 1e-3 * c.fx);
  EXPECT_NEAR(c.cx, t["intrinsics"]["cx"].get<double>(), 4 * sd[2].get<double>() + 0.2);
  EXPECT_NEAR(c.cy, t["intrinsics"]["cy"].get<double>(), 4 * sd[3].get<double>() + 0.2);
  EXPECT_LT(report["reprojection_rms_px"].get<double>(), 0.3);
  const auto r = t["camera_to_world"].get<std::vector<double>>();
  EXPECT_LT(AngleDeg(Mat3::FromRowMajor(r.data()), c.camera_to_world), 0.15);
  const auto p = t["position_m"].get<std::vector<double>>();
  EXPECT_LT(std::hypot(c.position_m[0] - p[0], c.position_m[1] - p[1], c.position_m[2] - p[2]), 0.02);
}

TEST_F(PlateCalibration, AViewWithoutTheBoardIsNamedAndLeftOut) {
  const test::ScratchDir scratch;
  for (const auto& e : fs::directory_iterator((*dir_) / "shot/calib/plate")) fs::copy(e.path(), scratch.path() / e.path().filename());
  WriteExr(scratch / "view.0011.exr", ImageF(960, 540, 3, 0.3f).view(), {});
  PlateOptions o = Options();
  o.views = scratch / "view.####.exr";
  o.ground = scratch / "ground.exr";
  const nlohmann::json report = RunPlate(o, scratch / "cam.json");
  ASSERT_EQ(report["views_left_out"].size(), 1u);
  EXPECT_EQ(report["views_left_out"][0], scratch / "view.0011.exr");
  EXPECT_EQ(report["views_used"], 10);
  o.min_views = 11;
  const std::string e = test::ErrorOf([&] { RunPlate(o, scratch / "cam2.json"); });
  EXPECT_NE(e.find("found in 10 of 11 views; the lens needs at least 11"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(scratch / "cam2.json"));
  // The ground chart not seen: named, nothing written.
  fs::copy_file(scratch / "view.0011.exr", scratch / "ground.exr", fs::copy_options::overwrite_existing);
  o.min_views = 5;
  const std::string g = test::ErrorOf([&] { RunPlate(o, scratch / "cam3.json"); });
  EXPECT_NE(g.find("ground.exr: the ground chart (7x4 inner corners) was not found"), std::string::npos) << g;
  EXPECT_FALSE(fs::exists(scratch / "cam3.json"));
}

// A chart seen too near edge-on is refused, naming the file and the angle (the tiny chart is seen
// 70 deg from its normal; the bound is lowered to 60 to see the refusal), nothing written.
TEST_F(PlateCalibration, AnEdgeOnGroundChartIsRefused) {
  PlateOptions o = Options();
  o.max_viewing_angle_deg = 60;
  const std::string e = test::ErrorOf([&] { RunPlate(o, (*dir_) / "edge_on.json"); });
  EXPECT_NE(e.find("ground.exr: the ground chart is seen edge-on ("), std::string::npos) << e;
  EXPECT_NE(e.find("more than 60): its pose is ill-conditioned"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists((*dir_) / "edge_on.json"));
}

TEST(FitRotation, RecoversARotationFromNoisyDirections) {
  std::mt19937 rng(3);
  std::normal_distribution<double> z(0, 1);
  const Mat3 truth = RotationY(1.1) * RotationX(-0.3) * RotationZ(0.2);
  std::vector<Vec3> a, b;
  const double sigma = 1e-3;  // rad per direction
  for (int i = 0; i < 8; ++i) {
    const Vec3 d = Normalize(Vec3{float(z(rng)), float(z(rng)), float(z(rng))});
    a.push_back(d);
    b.push_back(Normalize(truth * d + Vec3{float(sigma * z(rng)), float(sigma * z(rng)), float(sigma * z(rng))}));
  }
  const Mat3 r = FitRotation(a, b, std::vector<double>(a.size(), 1.0));
  // The rotation's error from n pairs of noise sigma: about sigma * sqrt(3 / n) rad; 5 of it.
  EXPECT_LT(AngleDeg(truth, r), 5 * sigma * std::sqrt(3.0 / 8) * 180 / kPi);
  const std::vector<Vec3> same(3, Vec3{0, 0, 1});
  EXPECT_NE(test::ErrorOf([&] { FitRotation(same, same, {1, 1, 1}); }).find("along one line"), std::string::npos);
}

TEST_F(PlateCalibration, RigRotationFromTheLights) {
  const test::ScratchDir scratch;
  fs::copy_file((*dir_) / "shot/truth/calib/probe.json", scratch / "probe.json");
  RigRotationOptions o;
  o.lights = (*dir_) / "shot/calib/lights";
  o.rig = (*dir_) / "shot/truth/calib/rig.json";
  o.probe = scratch / "probe.json";
  o.camera = (*dir_) / "shot/truth/calib/plate_camera.json";
  const nlohmann::json report = RunRigRotation(o);
  const auto want = (*answers_)["rig"]["probe_to_plate"].get<std::vector<double>>();
  const auto got = report["probe_to_plate"].get<std::vector<double>>();
  // A 100 px ball: a light near its rim moves 3.6 deg per pixel; the lights' centroids hold to
  // a few hundredths of a pixel, the fit of 6 to a few tenths of a degree.
  EXPECT_LT(AngleDeg(Mat3::FromRowMajor(want.data()), Mat3::FromRowMajor(got.data())), 0.5);
  EXPECT_TRUE(report["lights_left_out"].empty());
  // probe_to_world follows: the plate's camera_to_world times the rotation.
  const ProbeCalibration p = LoadProbeCalibration(scratch / "probe.json");
  const ProbeCalibration t = LoadProbeCalibration((*dir_) / "shot/truth/calib/probe.json");
  EXPECT_LT(AngleDeg(t.probe_to_world, p.probe_to_world), 0.5);
  // A light the ball did not record is named and left out; fewer than 3 is an error.
  const test::ScratchDir lights("PlateCalibrationLights");
  for (const auto& e : fs::directory_iterator(o.lights))
    if (e.path().filename().string().rfind("plate.", 0) == 0 || e.path().filename().string().find(".0001.") == std::string::npos)
      fs::copy(e.path(), lights.path() / e.path().filename());
  fs::copy_file(o.lights + "/plate.0001.exr", lights / "plate.0001.exr", fs::copy_options::overwrite_existing);
  o.lights = lights.path().string();
  const nlohmann::json r2 = RunRigRotation(o);
  ASSERT_EQ(r2["lights_left_out"].size(), 1u);
  EXPECT_EQ(r2["lights_left_out"][0]["frame"], 1);
}

}  // namespace
}  // namespace vbl::calibrate

namespace vbl::calibrate {
namespace {

// The corners found in a rendered view land on the board's corners projected through the lens:
// no offset between the fixture's pixel convention and OpenCV's (a half-pixel slip would bias
// the principal point by as much), and little scatter.
TEST(PlateViews, DetectedCornersLandOnTheirProjections) {
  nlohmann::json j = fixtures::PresetJson("tiny");
  j["plate"]["width"] = 1280;
  j["plate"]["height"] = 720;
  j["plate"]["chart_cols"] = 9;
  j["plate"]["chart_rows"] = 6;
  const fixtures::FixtureParams p = fixtures::FromJson(j, "test");
  const fixtures::PlateCamera plate(p);
  CameraCalibration local = plate.camera();
  local.camera_to_world = Mat3();
  double sx = 0, sy = 0, ss = 0;
  int n = 0;
  for (int view = 0; view < 6; ++view) {
    const fixtures::BoardPose pose = fixtures::CheckerboardViewPose(p, plate, view);
    const ImageF img = fixtures::RenderCheckerboardView(p, plate, view);
    const auto found = DetectChessboard(GreyForDetection(img.pixels().data(), img.width(), img.height(), 3), 9, 6);
    ASSERT_TRUE(found) << "view " << view;
    for (const cv::Point2f& c : *found) {
      // The nearest projected corner (OpenCV may number from either end).
      double best = 1e9, bx = 0, by = 0;
      for (int r = 0; r < 6; ++r)
        for (int col = 0; col < 9; ++col) {
          const Vec3 q = pose.origin + pose.rotation * Vec3{float(col * 0.05), float(r * 0.05), 0};
          const Point2 px = local.ProjectCameraDirection(q);
          const double dx = c.x - (px.x - 0.5), dy = c.y - (px.y - 0.5);  // OpenCV's convention
          if (dx * dx + dy * dy < best) best = dx * dx + dy * dy, bx = dx, by = dy;
        }
      sx += bx;
      sy += by;
      ss += best;
      ++n;
    }
  }
  const double mx = sx / n, my = sy / n, rms = std::sqrt(ss / n);
  EXPECT_LT(std::fabs(mx), 0.02) << "mean offset x " << mx << " rms " << rms;
  EXPECT_LT(std::fabs(my), 0.02) << "mean offset y " << my << " rms " << rms;
  EXPECT_LT(rms, 0.1);
}

}  // namespace
}  // namespace vbl::calibrate

namespace vbl::calibrate {
namespace {

// The ground chart's corners, found in the tiny preset's 320x180 plate (squares 5-8 px tall at
// a grazing angle), against the true corners projected through the true lens: most within a
// tenth of a pixel, a few of the far ones misplaced by pixels (measured: 2 of 28, 3.5 and 5.6
// px) — what the pose fit's outlier rejection is for.
TEST(PlateViews, GroundChartCornersLandOnTheirProjections) {
  const fixtures::FixtureParams p = fixtures::FromJson(fixtures::PresetJson("tiny"), "test");
  const fixtures::PlateCamera plate(p);
  const fixtures::Environment env(p);
  const ImageF img = fixtures::RenderGroundChartView(plate, p, env.Frame(0).view());
  const fixtures::ChartPattern& chart = plate.ground_chart();
  const auto found = DetectChessboard(GreyForDetection(img.pixels().data(), img.width(), img.height(), 3), chart.cols, chart.rows);
  ASSERT_TRUE(found);
  const CameraCalibration& cam = plate.camera();
  const Vec3 eye{float(cam.position_m[0]), float(cam.position_m[1]), float(cam.position_m[2])};
  std::vector<double> err;
  for (const cv::Point2f& c : *found) {
    double best = 1e9;
    for (int r = 0; r < chart.rows; ++r)
      for (int col = 0; col < chart.cols; ++col) {
        const Vec3 w{float(col * chart.square), 0, float(r * chart.square)};
        const Point2 px = cam.ProjectCameraDirection(Transpose(cam.camera_to_world) * (w - eye));
        best = std::min(best, std::hypot(c.x - (px.x - 0.5), c.y - (px.y - 0.5)));
      }
    err.push_back(best);
  }
  std::sort(err.begin(), err.end());
  EXPECT_LT(err[err.size() / 2], 0.15);
  EXPECT_LT(err[err.size() * 8 / 10], 0.3);
  EXPECT_LE(std::count_if(err.begin(), err.end(), [](double e) { return e > 1; }), long(err.size() / 10));
}

}  // namespace
}  // namespace vbl::calibrate
