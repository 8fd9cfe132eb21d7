#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "calibrate/calibrate.h"
#include "calibrate/color_cost.h"
#include "calibrate/color_fit.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/envmap.h"
#include "fixtures/fixture.h"
#include "core/mirror_ball.h"
#include "fixtures/random.h"
#include "core/exr_write.h"
#include "tests/test_util.h"

namespace vbl::calibrate {
namespace {

using test::ErrorOf;

// The automatic Jacobian of the colour residual against central differences.
TEST(ColorResidual, JacobianMatchesFiniteDifferences) {
  const double probe[3] = {0.4, 0.7, 0.2}, plate[3] = {0.5, 0.6, 0.3};
  std::unique_ptr<ceres::CostFunction> cost(ColorResidual::Create(probe, plate));
  double m[9] = {0.9, 0.05, 0.02, 0.1, 0.8, 0.1, 0.03, 0.1, 0.85};
  double offset[3] = {0.01, 0.02, 0.0}, exponent[3] = {1.1, 0.9, 1.0};
  double* params[3] = {m, offset, exponent};
  double residual[3], jm[27], jo[9], je[9];
  double* jac[3] = {jm, jo, je};
  ASSERT_TRUE(cost->Evaluate(params, residual, jac));
  const int sizes[3] = {9, 3, 3};
  for (int b = 0; b < 3; ++b) {
    for (int i = 0; i < sizes[b]; ++i) {
      const double h = 1e-6, keep = params[b][i];
      double rp[3], rm[3];
      params[b][i] = keep + h;
      cost->Evaluate(params, rp, nullptr);
      params[b][i] = keep - h;
      cost->Evaluate(params, rm, nullptr);
      params[b][i] = keep;
      for (int r = 0; r < 3; ++r) {
        EXPECT_NEAR(jac[b][r * sizes[b] + i], (rp[r] - rm[r]) / (2 * h), 1e-6)
            << "block " << b << " param " << i << " residual " << r;
      }
    }
  }
}

std::vector<Correspondence> Synthetic(const double* m, int n, double outliers, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.02, 1.0);
  std::normal_distribution<double> z(0, 1);
  std::vector<Correspondence> out;
  for (int i = 0; i < n; ++i) {
    Correspondence c;
    for (double& v : c.probe) v = u(rng);
    for (int r = 0; r < 3; ++r) {
      c.plate[r] = m[3 * r] * c.probe[0] + m[3 * r + 1] * c.probe[1] + m[3 * r + 2] * c.probe[2];
      c.plate[r] *= 1 + noise * z(rng);
    }
    if (u(rng) < outliers + 0.02) {  // u starts at 0.02
      for (double& v : c.plate) v = 3 * u(rng);
    }
    out.push_back(c);
  }
  return out;
}

double MatrixError(const ColorTransform& t, const double* m) {
  double num = 0, den = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      num += std::pow(t.matrix.m[i][j] - m[3 * i + j], 2);
      den += m[3 * i + j] * m[3 * i + j];
    }
  return std::sqrt(num / den);
}

// ALGORITHMS.md §10: with 5% outliers least squares is biased, Cauchy recovers the matrix.
TEST(ColorFit, RobustFitRecoversTheMatrixDespiteOutliers) {
  const double m[9] = {0.99, 0.09, 0.02, 0.05, 0.85, 0.10, 0.02, 0.085, 0.75};
  const auto data = Synthetic(m, 20000, 0.05, 0.01, 3);
  ColorFitOptions o;
  ColorFitReport r;
  const double err_cauchy = MatrixError(FitColor(data, o, &r), m);
  const double err_ls = MatrixError(FitColorLeastSquares(data), m);
  EXPECT_LT(err_cauchy, 2e-3) << err_cauchy;
  EXPECT_GT(err_ls, 10 * err_cauchy) << "least squares should be biased: " << err_ls;
  EXPECT_LT(r.delta_e_median, 1.0);
  o.loss = RobustLoss::kNone;
  EXPECT_GT(MatrixError(FitColor(data, o, nullptr), m), 10 * err_cauchy) << "no loss = least squares";
}

TEST(ColorMatrixResidual, JacobianMatchesFiniteDifferences) {
  const double probe[3] = {0.4, 0.7, 0.2}, plate[3] = {0.5, 0.6, 0.3};
  std::unique_ptr<ceres::CostFunction> cost(ColorMatrixResidual::Create(probe, plate));
  double m[9] = {0.9, 0.05, 0.02, 0.1, 0.8, 0.1, 0.03, 0.1, 0.85};
  double* params[1] = {m};
  double residual[3], jm[27];
  double* jac[1] = {jm};
  ASSERT_TRUE(cost->Evaluate(params, residual, jac));
  for (int i = 0; i < 9; ++i) {
    const double h = 1e-6, keep = m[i];
    double rp[3], rm[3];
    m[i] = keep + h;
    cost->Evaluate(params, rp, nullptr);
    m[i] = keep - h;
    cost->Evaluate(params, rm, nullptr);
    m[i] = keep;
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(jm[r * 9 + i], (rp[r] - rm[r]) / (2 * h), 1e-6);
  }
}

TEST(ColorFit, OffsetAndExponentAreRecovered) {
  // plate = (M probe + o)^e with a known o and e.
  const double m[9] = {0.9, 0.05, 0.0, 0.05, 0.85, 0.05, 0.0, 0.1, 0.8};
  const double off[3] = {0.02, 0.01, 0.03}, ex[3] = {1.1, 1.0, 0.9};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  std::vector<Correspondence> data;
  for (int i = 0; i < 5000; ++i) {
    Correspondence c;
    for (double& v : c.probe) v = u(rng);
    for (int r = 0; r < 3; ++r) {
      c.plate[r] = std::pow(m[3 * r] * c.probe[0] + m[3 * r + 1] * c.probe[1] + m[3 * r + 2] * c.probe[2] + off[r], ex[r]);
    }
    data.push_back(c);
  }
  ColorFitOptions o;
  o.fit_offset = o.fit_exponent = true;
  const ColorTransform t = FitColor(data, o, nullptr);
  EXPECT_LT(MatrixError(t, m), 1e-3);
  for (int r = 0; r < 3; ++r) {
    EXPECT_NEAR(t.offset[r], off[r], 1e-3);
    EXPECT_NEAR(t.exponent[r], ex[r], 1e-3);
  }
}

TEST(ColorFit, RefusesTooFewOrGreyCorrespondences) {
  const double m[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  EXPECT_NE(ErrorOf([&] { FitColor(Synthetic(m, 20, 0, 0, 1), {}, nullptr); }).find("valid correspondences"),
            std::string::npos);
  auto grey = Synthetic(m, 1000, 0, 0, 2);
  for (auto& c : grey) c.probe[1] = c.probe[2] = c.probe[0];
  EXPECT_NE(ErrorOf([&] { FitColor(grey, {}, nullptr); }).find("near-singular (condition number"),
            std::string::npos);
}

// Sharma, Wu and Dalal's published test pairs.
// A world of faintly coloured tiles (4 degrees, sharp edges, +-10% per channel: a scene of few
// colours, like the demo's, condition number in the thousands) seen by a sharp plate camera
// (~0.03 deg per pixel) through a known matrix, and by a probe whose map is blurred (a 3-texel
// box) and noisy (3% per texel, the merge's level) at 0.35 deg per texel. Single rays compare
// the blurred, noisy map with the sharp plate and tilt the matrix; patches averaging both over
// the same directions recover it.
TEST(ColorFit, PatchesOfTheSameDirectionsSurviveABlurredNoisyMap) {
  const double m[9] = {0.9, 0.08, 0.02, 0.05, 0.85, 0.1, 0.02, 0.1, 0.88};
  auto world = [](const Vec3& d, double* rgb) {
    const LatLongUV uv = DirectionToLatLong(d);
    const std::uint32_t tile = std::uint32_t(std::floor(uv.u * 90)) * 131u + std::uint32_t(std::floor(uv.v * 45));
    const double base = 0.5 + 0.5 * uv.v;
    for (int i = 0; i < 3; ++i) {
      std::uint64_t z = std::uint64_t(tile) * 3 + std::uint64_t(i) + 0x9E3779B97F4A7C15ull;  // splitmix64
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      z ^= z >> 31;
      rgb[i] = base * (0.9 + 0.2 * double(z >> 11) / double(1ull << 53));
    }
  };
  const int w = 1024, h = 512;
  ImageF sharp(w, h, 3), env(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double rgb[3];
      world(LatLongPixelDirection(x, y, w, h), rgb);
      for (int c = 0; c < 3; ++c) sharp(x, y, c) = float(rgb[c]);
    }
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.03);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if (y + dy < 0 || y + dy >= h) continue;
            sum += sharp((x + dx + w) % w, y + dy, c);
            ++n;
          }
        env(x, y, c) = float(sum / n * (1 + noise(rng)));
      }
  CameraCalibration camera;
  camera.width = 1280;
  camera.height = 720;
  camera.fov_y_deg = 40;
  ImageF plate(camera.width, camera.height, 3);
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      double rgb[3];
      world(camera.PixelDirection(x + 0.5, y + 0.5), rgb);
      for (int i = 0; i < 3; ++i) plate(x, y, i) = float(m[3 * i] * rgb[0] + m[3 * i + 1] * rgb[1] + m[3 * i + 2] * rgb[2]);
    }
  // The camera looks along -Z, level: rays above the horizon, so the elevation cut keeps half.
  ColorFitOptions fit;
  CorrespondenceOptions patches, rays;
  rays.env_flat_deg = 0;
  rays.max_env_variation = 1e9;
  const double err_patches = MatrixError(FitColor(CollectCorrespondences(plate.view(), env.view(), camera, patches), fit, nullptr), m);
  const double err_rays = MatrixError(FitColor(CollectCorrespondences(plate.view(), env.view(), camera, rays), fit, nullptr), m);
  std::printf("matrix error: patches %.4f, single rays %.4f\n", err_patches, err_rays);
  EXPECT_LT(err_patches, 0.02);  // what is left: the noise the 25 samples still hold (errors in the variables)
  EXPECT_GT(err_rays, 3 * err_patches);
}

TEST(ColorFit, DeltaE2000MatchesPublishedPairs) {
  const double pairs[][7] = {{50, 2.6772, -79.7751, 50, 0, -82.7485, 2.0425},
                             {50, -1.3802, -84.2814, 50, 0, -82.7485, 1.0000},
                             {50, 2.5, 0, 50, 0, -2.5, 4.3065},
                             {60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644}};
  for (const auto& p : pairs) EXPECT_NEAR(DeltaE2000Lab(p, p + 3), p[6], 1e-4);
}

// The sensor, registration and probe modes on a tiny fixture against its answers.
// The ball's reflectance is given (the spec sheet's), as a user must.
ProbeOptions Reflectance07() {
  ProbeOptions o;
  o.reflectance = 0.7;
  return o;
}

class CalibrateTiny : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::ScratchDir("CalibrateTiny");
    nlohmann::json j = fixtures::PresetJson("tiny");
    fixtures::ApplySetting(j, "frames=1");
    // The colour fit needs sky: the tiny preset's plate looks 12 deg down (for its ground
    // chart) and sees 8 deg of it; 5 deg down, as the demo's, it sees 15.
    fixtures::ApplySetting(j, "plate.pitch_deg=-5");
    fixtures::WriteShot(fixtures::Fixture(fixtures::FromJson(j, "test")), (*dir_) / "shot", {});
    answers_ = new nlohmann::json(ParseJsonFile((*dir_) / "shot/truth/answers.json"));
  }
  static void TearDownTestSuite() {
    delete answers_;
    delete dir_;
  }
  static test::ScratchDir* dir_;
  static nlohmann::json* answers_;
};
test::ScratchDir* CalibrateTiny::dir_ = nullptr;
nlohmann::json* CalibrateTiny::answers_ = nullptr;

TEST_F(CalibrateTiny, SensorsRegisterProbe) {
  const auto cap = OpenCaptureFolder((*dir_) / "shot/calib");
  EXPECT_EQ(cap.sensors, 3);
  const std::string rig_path = (*dir_) / "rig.json";
  RunSensors(cap, rig_path);
  RunRegister(cap, rig_path, {});
  const RigCalibration rig = LoadRigCalibration(rig_path);
  const auto& truth = (*answers_)["sensors"];
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    const auto& s = rig.sensors[std::size_t(k)];
    const auto& t = truth[std::size_t(k)];
    EXPECT_NEAR(s.gain_dn_per_e / t["gain_dn_per_e"].get<double>(), 1.0, 0.02);
    EXPECT_NEAR(s.read_noise_e / t["read_noise_e"].get<double>(), 1.0, 0.02);
    EXPECT_NEAR(s.black_level_dn, t["black_level_dn"].get<double>(), 0.05);
    EXPECT_EQ(s.saturation_dn, t["saturation_dn"].get<double>());
    // On a 256-px fixture the gains are 0.1-0.7% off, and every ratio inherits its sensor's and
    // the reference's gain error: measured up to 0.77% over three seeds (the ratio fit's own
    // error is smaller, exposure_ratio_test.cc; the demo-size numbers are in bench/calibrate).
    EXPECT_NEAR(s.exposure_ratio / t["exposure_ratio"].get<double>(), 1.0, 0.015);
    // The homography against the truth, RMS over the image.
    const auto h = t["homography_to_reference"].get<std::vector<double>>();
    const Mat3 g = Mat3::FromRowMajor(h.data());
    double ss = 0;
    int n = 0;
    for (int y = 32; y < 256; y += 32)
      for (int x = 32; x < 256; x += 32) {
        const Point2 a = ApplyHomography(s.homography_to_reference, x, y), b = ApplyHomography(g, x, y);
        ss += std::pow(a.x - b.x, 2) + std::pow(a.y - b.y, 2);
        ++n;
      }
    // 16-px squares on a 256-px frame: 0.2 px here (demo size: ~0.05 px, bench/calibrate).
    EXPECT_LT(std::sqrt(ss / n), 0.2);
  }
  ProbeOptions po;
  po.yaw_deg = 90;
  po.reflectance = 0.7;
  RunProbe(cap, rig_path, (*dir_) / "probe.json", po);
  const ProbeCalibration probe = LoadProbeCalibration((*dir_) / "probe.json");
  const auto centre = (*answers_)["probe"]["reference_center_px"];
  // On a 100 px ball the edge fit's content bias is ~0.5 px (README); demo-size balls: ~0.3.
  EXPECT_NEAR(probe.ball.cx, centre[0].get<double>(), 0.7);
  EXPECT_NEAR(probe.ball.cy, centre[1].get<double>(), 0.7);
  EXPECT_NEAR(probe.ball.radius, (*answers_)["probe"]["radius_px"].get<double>(), 0.5);
}

TEST_F(CalibrateTiny, ColorFromTheTrueMapsAndThePlate) {
  // The map without colour: the truth itself (what preprocess writes with --no-color).
  ColorOptions o;
  o.env = (*dir_) / "shot/truth/env.####.exr";
  o.plate = (*dir_) / "shot/plate/plate.####.exr";
  o.camera = (*dir_) / "shot/truth/calib/plate_camera.json";
  o.correspondences.step_px = 1;
  const auto report = RunColor(o, (*dir_) / "color.json");
  const ColorTransform fit = LoadColorTransform((*dir_) / "color.json");
  const ColorTransform truth = LoadColorTransform((*dir_) / "shot/truth/calib/color.json");
  double m[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[3 * i + j] = truth.matrix.m[i][j];
  EXPECT_LT(MatrixError(fit, m), 0.03);
  EXPECT_LT(report["delta_e2000_median"].get<double>(), 1.0);
}

// A demo-size ball (440 px) in the reference sensor's raw mosaic, at three seeds: probe mode fits
// the edge model on the mosaic's green sites, within 0.15 px of the true centre and radius and
// at least twice as close as the rays' circle it starts from (measured: 0.09 against 0.26 px;
// at 360 px 0.22 against 0.31, at 280 px no gain, hence its 320 px threshold on a mosaic).
// RMS over three seeds of the probe mode's centre and radius, and of the rays' centre (the fit
// before the model), for a 440 px ball in a 1024 px frame lit by an `env_width` map.
struct ProbeErrors {
  double edge = 0, radius = 0, rays = 0;
};
ProbeErrors ProbeModeErrors(int env_width, int env_supersample) {
  double edge_sq = 0, rays_sq = 0, radius_sq = 0;
  for (int seed : {1, 2, 3}) {
    test::ScratchDir dir;
    nlohmann::json j = fixtures::PresetJson("tiny");
    for (const std::string set : {"probe.width=1024", "probe.height=1024", "probe.ball_radius_px=440"}) {
      fixtures::ApplySetting(j, set);
    }
    fixtures::ApplySetting(j, fmt::format("env.width={}", env_width));
    fixtures::ApplySetting(j, fmt::format("env.height={}", env_width / 2));
    fixtures::ApplySetting(j, fmt::format("env.supersample={}", env_supersample));
    fixtures::ApplySetting(j, "seed=" + std::to_string(seed));
    const fixtures::Fixture f(fixtures::FromJson(j, "test"));
    const MirrorBall truth = f.rig().BallAt(-1);
    const ImageF radiance = f.rig().SensorRadiance(0, truth, f.TruthEnv(0).view());
    std::filesystem::create_directories(dir / "calib/ball");
    WriteExrUint(dir / "calib/ball/sensor0.exr",
                 f.rig().Expose(0, radiance.view(), 1.0, fixtures::StreamKind::kBall, 0).view(), {});
    SaveRigCalibration(dir / "rig.json", fixtures::TrueRigCalibration(f));
    const CaptureFolder cap{dir / "calib", f.rig().sensor_count()};
    const nlohmann::json report = RunProbe(cap, dir / "rig.json", dir / "probe.json", Reflectance07());
    EXPECT_EQ(report["method"], "edge model, green sites");
    const ProbeCalibration p = LoadProbeCalibration(dir / "probe.json");
    edge_sq += std::pow(p.ball.cx - truth.cx, 2) + std::pow(p.ball.cy - truth.cy, 2);
    radius_sq += std::pow(p.ball.radius - truth.radius, 2);
    const auto c = report["rays_center_px"].get<std::vector<double>>();
    rays_sq += std::pow(c[0] - truth.cx, 2) + std::pow(c[1] - truth.cy, 2);
  }
  ProbeErrors e{std::sqrt(edge_sq / 3), std::sqrt(radius_sq / 3), std::sqrt(rays_sq / 3)};
  std::printf("%d px map: centre RMS edge model %.3f px, rays %.3f px; radius RMS %.3f px\n", env_width,
              e.edge, e.rays, e.radius);
  return e;
}

// A single ball frame beside a still sequence: calibrate cannot know which is this take's ball
// and says so; the fixture, writing a shot over one of the other layout, removes the stale file
// (this is how the demo's exposure ratio read 1.2% instead of 0.2%: a ball frame of an older
// shot was taken for the take's).
TEST(CalibrateProbe, BothBallLayoutsAreAnErrorAndTheFixtureRemovesTheStaleOne) {
  test::ScratchDir dir;
  const fixtures::Fixture f(fixtures::FromJson(fixtures::PresetJson("tiny"), "test"));
  fixtures::WriteShot(f, dir / "shot", {});
  const std::string single = dir / "shot/calib/ball/sensor0.exr";
  std::filesystem::copy_file(dir / "shot/calib/ball/sensor0.0001.exr", single);
  SaveRigCalibration(dir / "rig.json", fixtures::TrueRigCalibration(f));
  const CaptureFolder cap{dir / "shot/calib", f.rig().sensor_count()};
  EXPECT_NE(test::ErrorOf([&] { RunProbe(cap, dir / "rig.json", dir / "probe.json", Reflectance07()); }).find("which is the ball? remove one"),
            std::string::npos);
  fixtures::WriteShot(f, dir / "shot", {});
  EXPECT_FALSE(std::filesystem::exists(single));
  EXPECT_NO_THROW(RunProbe(cap, dir / "rig.json", dir / "probe.json", Reflectance07()));
}

TEST(CalibrateProbe, FitsALargeBallOnTheMosaicsGreenSites) {
  // One frame of the ball, the demo's map (512 x 256, supersampled): measured 0.03 / 0.02 px
  // (the rays 0.26).
  const ProbeErrors e = ProbeModeErrors(512, 3);
  EXPECT_LT(e.edge, 0.08);
  EXPECT_LT(e.radius, 0.08);
  EXPECT_LT(e.edge, 0.3 * e.rays);
}

TEST(CalibrateProbe, TheEdgeModelsWorstCaseStillBeatsTheRays) {
  // A coarse map (128 x 64, texels of 2.8 degrees) with its horizon through the hidden
  // direction: bilinear texels ramp the content over the rim's first 0.13 px and then bend,
  // which no smooth model of the inside follows (ball_edge_fit.h): measured 0.15 px centre,
  // 0.08 radius, where the rays are 0.26 px off.
  const ProbeErrors e = ProbeModeErrors(128, 4);
  EXPECT_LT(e.edge, 0.2);
  EXPECT_LT(e.radius, 0.15);
  EXPECT_LT(e.edge, 0.75 * e.rays);
}

TEST_F(CalibrateTiny, BadInputIsNamed) {
  EXPECT_NE(ErrorOf([] { OpenCaptureFolder("/nonexistent/calib"); }).find("no such capture folder"),
            std::string::npos);
  RegisterOptions wrong;
  wrong.cols = 12;  // the board has 9x6
  const auto cap = OpenCaptureFolder((*dir_) / "shot/calib");
  const std::string rig_path = (*dir_) / "rig_bad.json";
  RunSensors(cap, rig_path);
  EXPECT_NE(ErrorOf([&] { RunRegister(cap, rig_path, wrong); }).find("checkerboard of 12x6 inner corners not found"),
            std::string::npos);
}

}  // namespace
}  // namespace vbl::calibrate
