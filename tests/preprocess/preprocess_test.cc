#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "bench/common/opencv_bayer.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/envmap.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "fixtures/fixture.h"
#include "core/ball_edge_fit.h"
#include "core/ball_finder.h"
#include "preprocess/hidden_region.h"
#include "preprocess/latlong_error.h"
#include "preprocess/latlong_remap.h"
#include "preprocess/preprocess.h"
#include "tests/raw_exr.h"
#include "tests/test_util.h"

namespace vbl::preprocess {
namespace {

using fixtures::Fixture;
using fixtures::FixtureParams;

FixtureParams Params(std::vector<std::string> settings) {
  nlohmann::json j = fixtures::PresetJson("tiny");
  for (const auto& s : settings) fixtures::ApplySetting(j, s);
  return fixtures::FromJson(j, "test");
}

ProbeCalibration TrueCalibration(const Fixture& f) {
  ProbeCalibration c;
  c.width = f.params().probe.width;
  c.height = f.params().probe.height;
  c.ball = f.rig().BallAt(-1);
  c.probe_to_world = f.rig().ProbeToWorld();
  c.reflectance = f.params().probe.reflectance;
  return c;
}

using test::ErrorOf;

double RelativeError(const ImageF& out, const ImageF& truth, const ProbeCalibration& cal,
                     double exclude_rad) {
  return CompareToTruth(out, truth, cal, exclude_rad).rel_err;
}

TEST(LatLongRemap, ConstantEnvironmentStaysConstant) {
  for (const char* camera : {"orthographic", "perspective"}) {
    SCOPED_TRACE(camera);
    const Fixture f(Params({std::string("probe.camera=") + camera}));
    const ProbeCalibration cal = TrueCalibration(f);
    const ImageF env(64, 32, 3, 3.0f);
    const ImageF probe = f.rig().SensorRadiance(0, cal.ball, env.view());
    const LatLongRemap remap(cal, 256, 128);
    ImageF out(256, 128, 3);
    remap.Apply(probe.view(), cal.ball.cx, cal.ball.cy, out.view());
    for (float v : out.pixels()) ASSERT_NEAR(v, 3.0f, 1e-4);
    EXPECT_GT(remap.stats().mean_taps, 1.0);
  }
}

// On a real map (edges anywhere, not on texel boundaries as in the procedural sky), resampled to
// a map coarser than the ball, so every texel covers several ball pixels: the Jacobian filter
// averages the footprint, plain bilinear lookups on exact tables (cv::remap's method)
// point-sample it and alias. The truth at that size is the box average of the fine truth.
TEST(LatLongRemap, RecoversARealMapBetterThanBilinear) {
  VBL_REQUIRE_SHARED(map, "envmaps/royal_esplanade_1k.hdr");
  for (const char* camera : {"orthographic", "perspective"}) {
    SCOPED_TRACE(camera);
    const Fixture f(Params({std::string("probe.camera=") + camera, "probe.width=512",
                            "probe.height=512", "probe.ball_radius_px=200", "env.width=256",
                            "env.height=128", "env.source=" + map}));
    const ProbeCalibration cal = TrueCalibration(f);
    const ImageF truth = f.TruthEnv(0);
    const ImageF probe = f.rig().SensorRadiance(0, cal.ball, truth.view());
    const double cone = 2 * DefaultHiddenConeDeg(cal) * kPi / 180;
    const ImageF coarse_truth = DownsampleLatLong(truth, 4);
    const LatLongRemap remap(cal, 64, 32), bilinear(cal, 64, 32, 1);
    ImageF out(64, 32, 3), out_bilinear(64, 32, 3);
    remap.Apply(probe.view(), cal.ball.cx, cal.ball.cy, out.view());
    bilinear.Apply(probe.view(), cal.ball.cx, cal.ball.cy, out_bilinear.view());
    const double err = RelativeError(out, coarse_truth, cal, cone);
    const double err_bilinear = RelativeError(out_bilinear, coarse_truth, cal, cone);
    EXPECT_LT(err, 0.7 * err_bilinear) << err << " vs bilinear " << err_bilinear;
    std::printf("%s: relative error %.4f, bilinear %.4f\n", camera, err, err_bilinear);
  }
}

TEST(LatLongRemap, RecoversTheProceduralTruthAndTheSunsEnergy) {
  for (const char* camera : {"orthographic", "perspective"}) {
    SCOPED_TRACE(camera);
    const Fixture f(Params({std::string("probe.camera=") + camera, "probe.width=512",
                            "probe.height=512", "probe.ball_radius_px=200", "env.width=128",
                            "env.height=64"}));
    const ProbeCalibration cal = TrueCalibration(f);
    const ImageF truth = f.TruthEnv(0);
    const ImageF probe = f.rig().SensorRadiance(0, cal.ball, truth.view());
    const LatLongRemap remap(cal, 512, 256);
    ImageF out(512, 256, 3);
    remap.Apply(probe.view(), cal.ball.cx, cal.ball.cy, out.view());
    const double cone = DefaultHiddenConeDeg(cal) * kPi / 180;
    // Resampled twice (truth -> ball -> lat-long) on a truth full of sharp edges.
    EXPECT_LT(RelativeError(out, truth, cal, 2 * cone), 0.10);
    // The sun's energy (its neighbourhood's integral) survives the resampling.
    EXPECT_NEAR(SourceEnergyRatio(out, truth, f.environment().sun_direction(), 0.15), 1.0, 0.05);
  }
}

// Bilinear interpolation reproduces a linear ramp exactly, so on a ramp probe every texel of a
// one-tap filter must read the ramp at its exact centre (CentreCoordinates, in double): the
// table's fixed-point taps and centre are each rounded to half a unit, 2^-shift px, so
// |error| <= (|a| + |b|) 2^-shift / 2 per term, 2^-6 px here for a 480 px ball. Checked for the
// fast path (every tap inside the image) and, with the ball moved to the frame's corner, the
// clamped one, on texels whose centre stays a pixel inside the frame.
TEST(LatLongRemap, FixedPointTapsReadARampAtTheExactCentre) {
  const Fixture f(Params({"probe.width=1024", "probe.height=1024", "probe.ball_radius_px=480"}));
  const ProbeCalibration cal = TrueCalibration(f);
  const LatLongRemap remap(cal, 512, 256, /*max_taps_per_axis=*/1);
  const double a = 0.011, b = -0.007, c0 = 30.0;  // per pixel (times the channel number); > 0
  ImageF probe(1024, 1024, 3);
  for (int y = 0; y < 1024; ++y)
    for (int x = 0; x < 1024; ++x)
      for (int c = 0; c < 3; ++c) probe(x, y, c) = float((c + 1) * (a * x + b * y) + c0);
  const double unit = 1.0 / 64;
  for (const auto& [cx, cy] : {std::pair{cal.ball.cx + 0.3, cal.ball.cy - 0.2}, std::pair{40.7, 500.1}}) {
    SCOPED_TRACE(testing::Message() << "centre " << cx << ", " << cy);
    ImageF out(512, 256, 3);
    remap.Apply(probe.view(), cx, cy, out.view());
    std::vector<float> mx, my;
    remap.CentreCoordinates(cx, cy, mx, my);
    int checked = 0;
    double worst = 0;
    for (int y = 0; y < 256; ++y)
      for (int x = 0; x < 512; ++x) {
        const double px = mx[std::size_t(y) * 512 + x], py = my[std::size_t(y) * 512 + x];
        if (px < 1 || py < 1 || px > 1022 || py > 1022) continue;
        for (int c = 0; c < 3; ++c) {
          const double want = ((c + 1) * (a * px + b * py) + c0) / cal.reflectance;
          const double bound = (c + 1) * (std::abs(a) + std::abs(b)) * unit / cal.reflectance + 1e-6 * want;
          worst = std::max(worst, std::abs(out(x, y, c) - want) / bound);
        }
        ++checked;
      }
    EXPECT_GT(checked, 512 * 256 / 4);
    EXPECT_LE(worst, 1.0) << "worst error in units of the rounding bound";
  }
}

TEST(LatLongRemap, OneHotTexelLandsOnItself) {
  const Fixture f(Params({"probe.background_radiance=0", "probe.supersample=4"}));
  const ProbeCalibration cal = TrueCalibration(f);
  for (auto [tx, ty] : {std::pair{20, 20}, std::pair{70, 40}, std::pair{100, 25}}) {
    ImageF env(128, 64, 3, 0.0f);
    for (int c = 0; c < 3; ++c) env(tx, ty, c) = 1.0f;
    if (AngleFromHiddenAxis(cal, LatLongPixelDirection(tx, ty, 128, 64)) < 1.2) continue;
    const ImageF probe = f.rig().SensorRadiance(0, cal.ball, env.view());
    const LatLongRemap remap(cal, 128, 64);
    ImageF out(128, 64, 3);
    remap.Apply(probe.view(), cal.ball.cx, cal.ball.cy, out.view());
    int bx = 0, by = 0;
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 128; ++x)
        if (out(x, y, 0) > out(bx, by, 0)) {
          bx = x;
          by = y;
        }
    EXPECT_EQ(bx, tx);
    EXPECT_EQ(by, ty);
  }
}

TEST(BallTracker, FindsTheVibratingBallSubPixel) {
  const Fixture f(Params({"frames=6", "probe.width=1024", "probe.height=1024",
                          "probe.ball_radius_px=440", "env.width=256", "env.height=128",
                          "probe.vibration_step_px=2", "probe.supersample=1"}));
  const ProbeCalibration cal = TrueCalibration(f);
  double ss = 0;
  for (int t = 0; t < 6; ++t) {
    const ImageF truth = f.TruthEnv(t);
    const MirrorBall ball = f.rig().BallAt(t);
    const ImageF probe = f.rig().SensorRadiance(0, ball, truth.view());
    const BallFit fit = FindBall(probe.view(), cal.ball);
    ASSERT_TRUE(fit.found) << fit.why;
    ss += std::pow(fit.cx - ball.cx, 2) + std::pow(fit.cy - ball.cy, 2);
    EXPECT_NEAR(fit.radius, ball.radius, 0.3);
  }
  const double rms = std::sqrt(ss / 6);
  EXPECT_LT(rms, 0.2) << "centre RMS " << rms;
}

// The edge model's own oracle: an image drawn from the model itself (outside 1, inside
// 0.6 + 0.5 sqrt(depth), each pixel integrated 32 x 32) has no content the model lacks, so the
// fit must land on the circle to a few thousandths of a pixel (what is left is the quadrature
// of the drawing), from a start 0.8 px away.
TEST(BallEdgeModel, RecoversACircleDrawnFromTheModel) {
  const double cx = 300.37, cy = 290.81, r = 270.2;
  ImageF img(600, 600, 3);
  const int n = 32;
  for (int y = 0; y < 600; ++y)
    for (int x = 0; x < 600; ++x) {
      const double d0 = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
      double v = 0;
      if (std::fabs(d0 - r) > 1.5) {
        v = d0 > r ? 1.0 : 0.6 + 0.5 * std::sqrt(r - d0);
      } else {
        for (int j = 0; j < n; ++j)
          for (int i = 0; i < n; ++i) {
            const double d = std::hypot(x + (i + 0.5) / n - cx, y + (j + 0.5) / n - cy);
            v += d > r ? 1.0 : 0.6 + 0.5 * std::sqrt(r - d);
          }
        v /= n * n;
      }
      for (int c = 0; c < 3; ++c) img(x, y, c) = float(v);
    }
  const EdgeFit fit = FitBallEdge(img.view(), cx + 0.5, cy - 0.6, r + 0.4);
  ASSERT_TRUE(fit.ok) << fit.why;
  EXPECT_NEAR(fit.cx, cx, 0.005);
  EXPECT_NEAR(fit.cy, cy, 0.005);
  EXPECT_NEAR(fit.radius, r, 0.005);
  EXPECT_NEAR(fit.rim_ratio, 0.6, 0.01);
}

// On rendered probes (the rim reflecting the fixture's sky, sun and lights), orthographic and
// perspective, the hidden direction along the view axis or across it: the edge model is within
// 0.08 px (centre RMS) and 0.05 px (radius) where the rays' circle is off by 0.13-0.3 px
// (measured 0.017-0.063 and 0.004-0.023; without the content's curvature term m_j the radius
// was 0.03-0.06 off).
// The model's pixels are the annulus lo <= |p - c| <= hi exactly: it walks two spans a row found
// from the circle's equation, which must lose no pixel of the brute-force scan over the whole
// square (sub-pixel centres, a ball running off the image, green sites only).
TEST(BallEdgeModel, UsesEveryPixelOfTheAnnulus) {
  ImageF img(160, 120, 1);
  for (float& v : img.pixels()) v = 1.0f;
  struct Case {
    double cx, cy, r;
    int parity;
  };
  for (const Case c : {Case{80.3, 60.7, 40.2, -1}, Case{79.5, 59.5, 12.0, -1}, Case{150.2, 20.4, 35.6, -1},
                       Case{81.1, 58.9, 47.3, 0}, Case{80.0, 60.0, 3.0, -1}}) {
    EdgeFitOptions o;
    o.inner_px = 2.25;
    o.outer_px = 2.5;
    o.iterations = 0;
    o.green_parity = c.parity;
    const double lo = std::max(0.0, c.r - o.inner_px), hi = c.r + o.outer_px;
    int expected = 0;
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) {
        if (c.parity >= 0 && ((x + y) & 1) != c.parity) continue;
        const double d = std::hypot(x + 0.5 - c.cx, y + 0.5 - c.cy);
        expected += d >= lo && d <= hi;
      }
    EXPECT_EQ(FitBallEdge(img.view(), c.cx, c.cy, c.r, o).pixels, expected) << c.cx << ", " << c.cy << ", r " << c.r;
  }
}

TEST(BallEdgeModel, FindsRenderedBallsToATenthOfAPixel) {
  for (const char* setting : {"probe.yaw_deg=90", "probe.yaw_deg=0", "probe.camera=perspective"}) {
    SCOPED_TRACE(setting);
    const Fixture f(Params({"frames=3", "probe.width=1024", "probe.height=1024",
                            "probe.ball_radius_px=440", "env.width=256", "env.height=128",
                            "probe.vibration_step_px=1.5", "calib.checker_square_px=50", setting}));
    double ss = 0, rr = 0, ss_rays = 0;
    for (int t = 0; t < 3; ++t) {
      const MirrorBall ball = f.rig().BallAt(t);
      const ImageF probe = f.rig().SensorRadiance(0, ball, f.TruthEnv(t).view());
      const BallFit fit = FindBall(probe.view(), f.rig().BallAt(-1));
      ASSERT_TRUE(fit.found && fit.edge_model) << fit.why;
      ss += std::pow(fit.cx - ball.cx, 2) + std::pow(fit.cy - ball.cy, 2);
      rr += std::pow(fit.radius - ball.radius, 2);
      TrackerOptions rays_only;
      rays_only.edge_model = false;
      const BallFit rays = FindBall(probe.view(), f.rig().BallAt(-1), rays_only);
      ss_rays += std::pow(rays.cx - ball.cx, 2) + std::pow(rays.cy - ball.cy, 2);
    }
    const double centre = std::sqrt(ss / 3), radius = std::sqrt(rr / 3), centre_rays = std::sqrt(ss_rays / 3);
    std::printf("%s: centre RMS %.3f px (rays %.3f), radius RMS %.3f px\n", setting, centre, centre_rays, radius);
    EXPECT_LT(centre, 0.08);
    EXPECT_LT(radius, 0.05);
    EXPECT_LT(centre, centre_rays);
  }
}

// The rendered ball as a merge would give it: an RGGB mosaic of it (16 bits, the 99th
// percentile at 20000, the sun clipped), demosaiced by OpenCV's bilinear Bayer conversion — an
// implementation independent of the edge model's own account of the demosaic.
ImageF MosaicAndDemosaic(const ImageF& rgb) {
  const int w = rgb.width(), h = rgb.height();
  std::vector<float> sorted(rgb.pixels());
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 99 / 100, sorted.end());
  const float scale = 20000.0f / std::max(sorted[sorted.size() * 99 / 100], 1e-30f);
  cv::Mat mosaic(h, w, CV_16U);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int c = (y & 1) == 0 ? ((x & 1) == 0 ? 0 : 1) : ((x & 1) == 0 ? 1 : 2);  // RGGB
      mosaic.at<std::uint16_t>(y, x) = std::uint16_t(std::min(65535L, std::lround(scale * rgb(x, y, c))));
    }
  cv::Mat demosaiced;
  cv::cvtColor(mosaic, demosaiced, bench::OpenCvBayerToRgb("RGGB"));
  ImageF out(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) out(x, y, c) = float(demosaiced.at<cv::Vec3w>(y, x)[c]) / scale;
  return out;
}

// Demosaicing blurs the edge by a pixel or two; the box-pixel model reads that as a bigger,
// shifted ball (the demo's merged frames: 0.15-0.3 px); the model of the demosaic's taps
// does not.
TEST(BallEdgeModel, ModelsABilinearDemosaic) {
  const Fixture f(Params({"frames=3", "probe.width=1024", "probe.height=1024", "probe.ball_radius_px=440",
                          "env.width=512", "env.height=256", "env.supersample=3", "probe.vibration_step_px=1.5",
                          "calib.checker_square_px=50"}));
  double ss = 0, rr = 0, ss_plain = 0, rr_plain = 0;
  for (int t = 0; t < 3; ++t) {
    const MirrorBall ball = f.rig().BallAt(t);
    const ImageF probe = MosaicAndDemosaic(f.rig().SensorRadiance(0, ball, f.TruthEnv(t).view()));
    TrackerOptions demosaiced;
    demosaiced.demosaiced_cfa = "RGGB";
    const BallFit fit = FindBall(probe.view(), f.rig().BallAt(-1), demosaiced);
    ASSERT_TRUE(fit.found && fit.edge_model) << fit.why;
    ss += std::pow(fit.cx - ball.cx, 2) + std::pow(fit.cy - ball.cy, 2);
    rr += std::pow(fit.radius - ball.radius, 2);
    const BallFit plain = FindBall(probe.view(), f.rig().BallAt(-1));
    ss_plain += std::pow(plain.cx - ball.cx, 2) + std::pow(plain.cy - ball.cy, 2);
    rr_plain += std::pow(plain.radius - ball.radius, 2);
  }
  const double centre = std::sqrt(ss / 3), radius = std::sqrt(rr / 3);
  const double centre_plain = std::sqrt(ss_plain / 3), radius_plain = std::sqrt(rr_plain / 3);
  std::printf("demosaiced: centre RMS %.3f px, radius %.3f (box-pixel model: %.3f, %.3f)\n", centre, radius,
              centre_plain, radius_plain);
  // Measured 0.012 px centre, 0.065 radius (the box-pixel model 0.19, 0.33). The radius keeps
  // a bias of its own (the tracker uses the centre; the radius is calibrate's).
  EXPECT_LT(centre, 0.04);
  EXPECT_LT(radius, 0.1);
  EXPECT_LT(centre, 0.3 * centre_plain);
  EXPECT_LT(radius, 0.5 * radius_plain);
  // A pattern that is not Bayer is refused, not guessed.
  EdgeFitOptions bad;
  bad.demosaiced_cfa = "RGBW";
  const ImageF flat(256, 256, 3, 1.0f);
  const EdgeFit refused = FitBallEdge(flat.view(), 128, 128, 80, bad);
  EXPECT_FALSE(refused.ok);
  EXPECT_NE(refused.why.find("Bayer"), std::string::npos) << refused.why;
}

TEST(BallTracker, NoBallIsReportedNotGuessed) {
  const ImageF flat(256, 256, 3, 1.0f);
  MirrorBall b;
  b.cx = b.cy = 128;
  b.radius = 100;
  const BallFit fit = FindBall(flat.view(), b);
  EXPECT_FALSE(fit.found);
  EXPECT_NE(fit.why.find("rays"), std::string::npos) << fit.why;
}

// An oracle that shares no geometry code with the stage or the fixtures: the probe is computed
// here from first principles (an orthographic view of a mirror sphere: image x right, y down, the
// camera along +z; normal n on the disc, reflection r = 2 (n.v) n - v with v = +z) of an analytic
// world, and each lat-long texel's direction is written out from OpenEXR's envmap convention
// (centre +Z, +Y at the top, the left edge at longitude +pi turning toward -X). The stage's map
// must match the world outside the hidden cone; a flipped axis or a mirrored longitude fails.
TEST(LatLongRemap, MatchesAProbeComputedFromFirstPrinciples) {
  auto world = [](double x, double y, double z) {  // smooth, and different along every axis and sign
    return std::array<double, 3>{1.0 + 0.8 * x, 1.0 + 0.5 * y + 0.3 * z, 1.0 - 0.6 * z + 0.2 * x * y};
  };
  const int size = 512;
  const double cx = 256, cy = 256, radius = 240;
  ImageF probe(size, size, 3, 0.0f);
  const int ss = 4;  // supersampled, so each pixel holds its footprint's mean as a camera records
  for (int py = 0; py < size; ++py)
    for (int px = 0; px < size; ++px) {
      std::array<double, 3> sum{0, 0, 0};
      int n = 0;
      for (int j = 0; j < ss; ++j)
        for (int i = 0; i < ss; ++i) {
          const double u = (px + (i + 0.5) / ss - cx) / radius, v = -(py + (j + 0.5) / ss - cy) / radius;  // y up
          const double rr = u * u + v * v;
          if (rr >= 1) continue;
          const double nz = std::sqrt(1 - rr);
          const auto l = world(2 * nz * u, 2 * nz * v, 2 * nz * nz - 1);
          for (int c = 0; c < 3; ++c) sum[std::size_t(c)] += l[std::size_t(c)];
          ++n;
        }
      for (int c = 0; c < 3; ++c) probe(px, py, c) = n ? float(sum[std::size_t(c)] / (ss * ss)) : 0.0f;
    }
  ProbeCalibration cal;
  cal.width = cal.height = size;
  cal.ball.cx = cx;
  cal.ball.cy = cy;
  cal.ball.radius = radius;
  cal.reflectance = 1;
  const int w = 256, h = 128;
  const LatLongRemap remap(cal, w, h);
  ImageF env(w, h, 3);
  remap.Apply(probe.view(), cx, cy, env.view());
  double worst = 0;
  int compared = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double lat = kPi / 2 - kPi * (y + 0.5) / h, lon = kPi - 2 * kPi * (x + 0.5) / w;
      const double dx = std::sin(lon) * std::cos(lat), dy = std::sin(lat), dz = std::cos(lon) * std::cos(lat);
      if (dz < -std::cos(40 * kPi / 180)) continue;  // within 40 degrees of -Z, behind the ball
      const auto want = world(dx, dy, dz);
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::fabs(env(x, y, c) - want[std::size_t(c)]) / want[std::size_t(c)]);
      ++compared;
    }
  EXPECT_GT(compared, w * h * 3 / 4);
  EXPECT_LT(worst, 0.02) << "worst relative texel error against the analytic world";
}

TEST(BallTracker, RepairReplacesOutliersAndMisses) {
  std::vector<TrackPoint> track(7);
  for (int i = 0; i < 7; ++i) {
    track[i].frame = i + 1;
    track[i].fit.found = true;
    track[i].fit.cx = 100 + 0.1 * i;
    track[i].fit.cy = 50;
  }
  track[3].fit.cx = 120;        // a wild fit
  track[5].fit.found = false;  // a miss
  RepairTrack(track);
  // On a linear track the repairs are exact (±0.21 px, two frames' motion, as this once allowed,
  // would pass a repair that held the previous frame).
  EXPECT_EQ(track[3].status, "outlier");
  EXPECT_NEAR(track[3].cx, 100.3, 1e-9);
  EXPECT_EQ(track[5].status, "interpolated");
  EXPECT_NEAR(track[5].cx, 100.5, 1e-9);
  EXPECT_EQ(track[0].status, "tracked");
  EXPECT_DOUBLE_EQ(track[0].cx, 100.0);
}

TEST(HiddenRegion, BlursOnlyNearTheHiddenAxis) {
  const Fixture f(Params({}));
  const ProbeCalibration cal = TrueCalibration(f);
  ImageF env = f.TruthEnv(0);
  const ImageF before = env;
  HiddenRegionOptions o;
  o.cone_deg = 10;
  o.blend_deg = 10;
  const long changed = BlurHiddenRegion(env.view(), cal, o);
  EXPECT_GT(changed, 0);
  // Outside cone + blend: untouched. Inside the cone: level 6 of a box pyramid (64 texels a side,
  // most of a hemisphere at this size) — every value within the map's own range (box means
  // cannot leave it; a blur that overshot, or wrote garbage, would) and smoother than before.
  double lo = INFINITY, hi = -INFINITY;
  double sum_b = 0, sum_a = 0, sq_b = 0, sq_a = 0, w = 0;
  for (const float v : before.pixels()) lo = std::min(lo, double(v)), hi = std::max(hi, double(v));
  for (int y = 0; y < env.height(); ++y)
    for (int x = 0; x < env.width(); ++x) {
      const double a = AngleFromHiddenAxis(cal, LatLongPixelDirection(x, y, env.width(), env.height()));
      for (int c = 0; c < 3; ++c) {
        ASSERT_TRUE(std::isfinite(env(x, y, c)));
        if (a > 20.5 * kPi / 180) {
          ASSERT_EQ(env(x, y, c), before(x, y, c)) << x << "," << y;
        }
      }
      if (a < 10 * kPi / 180) {
        ASSERT_GE(env(x, y, 1), lo * (1 - 1e-5)) << x << "," << y;
        ASSERT_LE(env(x, y, 1), hi * (1 + 1e-5)) << x << "," << y;
        const double dw = LatLongTexelSolidAngle(y, env.width(), env.height());
        sum_b += dw * before(x, y, 1), sum_a += dw * env(x, y, 1);
        sq_b += dw * before(x, y, 1) * before(x, y, 1), sq_a += dw * env(x, y, 1) * env(x, y, 1);
        w += dw;
      }
    }
  ASSERT_GT(w, 0);
  const double mean_b = sum_b / w, mean_a = sum_a / w;  // (sum over the cone of the green channel)
  EXPECT_LT(sq_a / w - mean_a * mean_a, sq_b / w - mean_b * mean_b) << "the cone is no smoother than before";
}

// The whole stage through its library entry point: files in, files out, skipping, stabilising.
class PreprocessRun : public ::testing::Test {
 protected:
  void SetUp() override {
    params_ = Params({"frames=3", "probe.width=512", "probe.height=512",
                      "probe.ball_radius_px=200", "probe.vibration_step_px=1.5",
                      "calib.flat_levels=2", "calib.dark_frames=2", "calib.checker_square_px=30"});
    fixtures::WriteShot(Fixture(params_), dir_ / "shot", {});
    o_.input = dir_ / "shot/truth/probe.####.exr";
    o_.probe_file = dir_ / "shot/truth/calib/probe.json";
    o_.output = dir_ / "env/env.####.exr";
    o_.width = 512;
    o_.height = 256;
  }
  test::ScratchDir dir_;
  FixtureParams params_;
  PreprocessOptions o_;
};

// Frames kept decoded from tracking (all, one of three, none) resample to the same maps as
// frames read again.
TEST_F(PreprocessRun, KeptProbeFramesGiveTheSameMaps) {
  std::vector<std::vector<float>> maps[3];
  const int budgets[3] = {0, 4, 1024};  // MiB: a 512² float probe is 3 MiB
  for (int b = 0; b < 3; ++b) {
    PreprocessOptions o = o_;
    o.probe_cache_mb = budgets[b];
    o.output = dir_ / ("env" + std::to_string(b) + "/env.####.exr");
    EXPECT_EQ(RunPreprocess(o).written, 3);
    for (int t = 1; t <= 3; ++t) {
      maps[b].push_back(ReadExr(dir_ / ("env" + std::to_string(b) + "/env.000" + std::to_string(t) + ".exr")).pixels.pixels());
    }
  }
  for (int t = 0; t < 3; ++t) {
    EXPECT_EQ(maps[0][std::size_t(t)], maps[1][std::size_t(t)]) << "frame " << t + 1;
    EXPECT_EQ(maps[0][std::size_t(t)], maps[2][std::size_t(t)]) << "frame " << t + 1;
  }
}

TEST_F(PreprocessRun, StabilisedMapsMatchTheTruthAndReruunsSkip) {
  const RunSummary s = RunPreprocess(o_);
  EXPECT_EQ(s.written, 3);
  const ProbeCalibration cal = LoadProbeCalibration(o_.probe_file);
  const Fixture f(params_);
  double err_stabilised = 0;
  for (int t = 0; t < 3; ++t) {
    const ExrImage out = ReadExr(dir_ / ("env/env.000" + std::to_string(t + 1) + ".exr"));
    EXPECT_EQ(out.pixels.width(), 512);
    err_stabilised += RelativeError(out.pixels, f.TruthEnv(t), cal, 0.6);
  }
  // The same with the centres known exactly: stabilisation costs at most 10% more error.
  double err_true = 0;
  const LatLongRemap remap(cal, 512, 256);
  for (int t = 0; t < 3; ++t) {
    const ExrImage probe = ReadExr(dir_ / ("shot/truth/probe.000" + std::to_string(t + 1) + ".exr"));
    ImageF env(512, 256, 3);
    const MirrorBall b = f.rig().BallAt(t);
    remap.Apply(probe.pixels.view(), b.cx, b.cy, env.view());
    BlurHiddenRegion(env.view(), cal, {});
    err_true += RelativeError(env, f.TruthEnv(t), cal, 0.6);
  }
  EXPECT_LT(err_stabilised, 1.10 * err_true) << err_stabilised / 3 << " vs " << err_true / 3;
  // Without stabilisation the vibration shows.
  PreprocessOptions fixed = o_;
  fixed.stabilise = false;
  fixed.output = dir_ / "fixed/env.####.exr";
  RunPreprocess(fixed);
  double err_fixed = 0;
  for (int t = 0; t < 3; ++t) {
    err_fixed += RelativeError(ReadExr(dir_ / ("fixed/env.000" + std::to_string(t + 1) + ".exr")).pixels,
                               f.TruthEnv(t), cal, 0.6);
  }
  EXPECT_GT(err_fixed, err_stabilised);
  // A rerun writes nothing; --force rewrites.
  EXPECT_EQ(RunPreprocess(o_).skipped, 3);
  o_.out.force = true;
  EXPECT_EQ(RunPreprocess(o_).written, 3);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "env/track.json"));
}

// A rerun takes the fits of frames it tracked before from track.json (same frame content, same
// calibration, same tracker); a changed frame or other tracker options track again. Seen
// through a fit edited in the file: reused, the edit reaches the centre used.
TEST_F(PreprocessRun, RerunsReuseTheFitsOfUnchangedFrames) {
  const std::string track_path = dir_ / "env/track.json";
  // A run without stabilisation tracks nothing, so leaves nothing to reuse.
  PreprocessOptions fixed = o_;
  fixed.stabilise = false;
  RunPreprocess(fixed);
  for (const auto& f : ParseJsonFile(track_path)["frames"]) EXPECT_FALSE(f.contains("input"));
  RunPreprocess(o_);
  const nlohmann::json first = ParseJsonFile(track_path);
  ASSERT_EQ(first["frames"].size(), 3u);
  for (const auto& f : first["frames"]) {
    EXPECT_TRUE(f.contains("input"));
    EXPECT_EQ(f["status"], "tracked");
  }
  const double cx1 = first["frames"][1]["center_px"][0].get<double>();
  auto edit_fit = [&](double dx) {
    nlohmann::json j = ParseJsonFile(track_path);
    for (auto& f : j["frames"]) {
      f["fit"]["center_px"][0] = f["fit"]["center_px"][0].get<double>() + dx;
    }
    std::ofstream(track_path) << j.dump(2);
  };
  auto center_used = [&](int i) { return ParseJsonFile(track_path)["frames"][i]["center_px"][0].get<double>(); };
  edit_fit(0.25);
  o_.output = dir_ / "env/env.####.exr";
  RunPreprocess(o_);  // the maps move with the centre: rewritten
  EXPECT_NEAR(center_used(1), cx1 + 0.25, 1e-9) << "the cached fit should have been used";
  // Frame 2 changed on disk: tracked again, the others still from the file.
  const std::string frame2 = dir_ / "shot/truth/probe.0002.exr";
  ExrImage probe = ReadExr(frame2);
  probe.pixels(0, 0, 0) += 1e-3f;  // a corner far from the ball: the same fit, another hash
  WriteExr(frame2, probe.pixels.view(), Metadata{});
  RunPreprocess(o_);
  // The repair interpolates frame 1 between its neighbours (one edited, one refitted): within
  // the 100 px ball's frame-to-frame tracking noise (0.017 px measured with the departure rule).
  EXPECT_NEAR(center_used(1), cx1, 0.025);
  EXPECT_NEAR(center_used(0), first["frames"][0]["center_px"][0].get<double>() + 0.25, 1e-9);
  // Other tracker options: every frame again.
  o_.tracker.rays = 300;
  RunPreprocess(o_);
  EXPECT_NEAR(center_used(0), first["frames"][0]["center_px"][0].get<double>(), 0.05);
  EXPECT_EQ(ParseJsonFile(track_path)["tracker"]["rays"], 300);
}

// A probe with 0.1% +Inf pixels (a broken merge, a half overflow upstream): each becomes the
// frame's largest finite value at the reader, so the map stays within the probe's own range —
// it had values up to 3.2e38 when Inf became FLT_MAX and the remap's sums overflowed. Input and
// output replacements are counted apart; a frame mostly NaN is refused, naming it.
TEST_F(PreprocessRun, InfInTheProbeStaysWithinTheFramesRangeAndAllNanIsRefused) {
  std::mt19937 rng(11);
  std::int64_t infs = 0;
  float finite_max = 0;
  for (int t = 1; t <= 3; ++t) {
    ImageF probe = ReadExr(dir_ / ("shot/truth/probe.000" + std::to_string(t) + ".exr")).pixels;
    for (float v : probe.pixels()) finite_max = std::max(finite_max, v);
    for (std::size_t i = 0; i < probe.pixel_count(); ++i)
      if (rng() % 1000 == 0) {
        for (int c = 0; c < 3; ++c) probe.data()[3 * i + c] = std::numeric_limits<float>::infinity();
        infs += 3;
      }
    test::WriteRawFloatExr(dir_ / ("inf/p.000" + std::to_string(t) + ".exr"), probe);
  }
  ASSERT_GT(infs, 3 * 200);
  PreprocessOptions o = o_;
  o.input = dir_ / "inf/p.####.exr";
  o.output = dir_ / "inf_out/env.####.exr";
  const RunSummary s = RunPreprocess(o);
  EXPECT_EQ(s.written, 3);
  EXPECT_EQ(s.input_sanitized.inf, infs);
  EXPECT_EQ(s.input_sanitized.nan, 0);
  EXPECT_EQ(s.output_sanitized.total(), 0);
  const double reflectance = LoadProbeCalibration(o_.probe_file).reflectance;
  for (int t = 1; t <= 3; ++t) {
    const ExrImage env = ReadExr(dir_ / ("inf_out/env.000" + std::to_string(t) + ".exr"));
    float env_max = 0;
    for (float v : env.pixels.pixels()) env_max = std::max(env_max, v);
    // The remap and the hidden-region blur are weighted means, divided by the ball's
    // reflectance: nothing brighter than the input's finite range allows.
    EXPECT_LE(env_max, finite_max / reflectance * (1 + 1e-3)) << "frame " << t;
    EXPECT_FALSE(env.part.channels[0].type == Imf::FLOAT && env_max > 65504) << "frame " << t;
  }
  // All NaN: an error naming the file and frame, not a black map.
  ImageF nan_probe(512, 512, 3, std::numeric_limits<float>::quiet_NaN());
  test::WriteRawFloatExr(dir_ / "nan/p.0001.exr", nan_probe);
  o.input = dir_ / "nan/p.####.exr";
  o.output = dir_ / "nan_out/env.####.exr";
  o.stabilise = false;
  EXPECT_NE(ErrorOf([&] { RunPreprocess(o); }).find("p.0001.exr: frame 1: 786432 of its 786432 samples are NaN or Inf"),
            std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "nan_out/env.0001.exr"));
}

TEST_F(PreprocessRun, BadInputNamesFrameAndValue) {
  // A calibration for another resolution.
  ProbeCalibration cal = LoadProbeCalibration(o_.probe_file);
  cal.width = 1024;
  cal.height = 1024;
  SaveProbeCalibration(dir_ / "other.json", cal);
  PreprocessOptions o = o_;
  o.probe_file = dir_ / "other.json";
  EXPECT_NE(ErrorOf([&] { RunPreprocess(o); }).find("frame 1: the image is 512x512 but probe.json is for 1024x1024"),
            std::string::npos);
  // A ball off the image.
  cal = LoadProbeCalibration(o_.probe_file);
  cal.ball.cx = 500;
  SaveProbeCalibration(dir_ / "off.json", cal);
  EXPECT_NE(ErrorOf([&] { LoadProbeCalibration(dir_ / "off.json"); }).find("runs off the 512x512 image"),
            std::string::npos);
  // A calibration without its image size.
  std::ofstream(dir_ / "nosize.json") << R"({"schema": "vbl.probe/1", "center_px": [256, 256],
    "radius_px": 200, "probe_to_world": [1, 0, 0, 0, 1, 0, 0, 0, 1]})";
  EXPECT_NE(ErrorOf([&] { LoadProbeCalibration(dir_ / "nosize.json"); }).find("/width: required field is missing"),
            std::string::npos);
  // A colour file of another schema.
  std::ofstream(dir_ / "color.json") << R"({"schema": "vbl.probe/1"})";
  o = o_;
  o.color_file = dir_ / "color.json";
  EXPECT_NE(ErrorOf([&] { RunPreprocess(o); }).find("is not a vbl.color file"), std::string::npos);
  // No ball in the frames: --strict fails naming the frame; otherwise the track holds.
  const ImageF blank(512, 512, 3, 1.0f);
  Metadata m;
  for (int i = 1; i <= 2; ++i) WriteExr(dir_ / ("blank/p.000" + std::to_string(i) + ".exr"), blank.view(), m);
  o = o_;
  o.input = dir_ / "blank/p.####.exr";
  o.output = dir_ / "blank_out/env.####.exr";
  o.strict = true;
  EXPECT_NE(ErrorOf([&] { RunPreprocess(o); }).find("frame 1: ball not found"), std::string::npos);
  o.strict = false;
  EXPECT_EQ(RunPreprocess(o).written, 2);
  // A merged frame whose vbl:demosaic names no Bayer pattern: named, not silently ignored.
  m.extra["vbl:demosaic"] = "bilinear RGBW";
  WriteExr(dir_ / "bad_cfa/p.0001.exr", blank.view(), m);
  o = o_;
  o.input = dir_ / "bad_cfa/p.####.exr";
  o.output = dir_ / "bad_cfa_out/env.####.exr";
  EXPECT_NE(ErrorOf([&] { RunPreprocess(o); }).find("p.0001.exr: frame 1: vbl:demosaic 'bilinear RGBW' names no Bayer pattern"),
            std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "bad_cfa_out/env.0001.exr")) << "nothing written";
  // A missing frame is an error unless --missing says otherwise.
  std::filesystem::remove(dir_ / "shot/truth/probe.0002.exr");
  o = o_;
  o.frames.frames = "1-3";
  EXPECT_NE(ErrorOf([&] { RunPreprocess(o); }).find("frame 2 is missing"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "env/env.0001.exr")) << "nothing written on a failed plan";
}

}  // namespace
}  // namespace vbl::preprocess
