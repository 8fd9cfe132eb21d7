#include <gtest/gtest.h>

#include <cmath>

#include "capture/hdr_merge.h"
#include "capture/merge.h"
#include "core/calibration_files.h"
#include "core/exr_read.h"
#include "fixtures/fixture.h"
#include "tests/test_util.h"

namespace vbl::capture {
namespace {

RigCalibration TrueRig(const fixtures::Fixture& f) { return fixtures::TrueRigCalibration(f); }

// Relative bias below 1% wherever the scene is smooth (the demosaic's own blur aside) and some
// sensor exposes it well; pixels clipped in every sensor get the largest estimate, never Inf.
TEST(HdrMerge, UnbiasedAgainstTheFixtureTruth) {
  nlohmann::json j = fixtures::PresetJson("tiny");
  fixtures::ApplySetting(j, "probe.width=384");
  fixtures::ApplySetting(j, "probe.height=384");
  fixtures::ApplySetting(j, "probe.ball_radius_px=160");
  const fixtures::Fixture f(fixtures::FromJson(j, "test"));
  const RigCalibration rig = TrueRig(f);
  std::vector<ImageU32> raws;
  for (int k = 0; k < f.rig().sensor_count(); ++k) raws.push_back(f.SensorFrame(k, 0));
  std::vector<const ImageU32*> ptrs;
  for (const auto& r : raws) ptrs.push_back(&r);
  MergeStats stats;
  const ImageF hdr = MergeHdr(rig, ptrs, &stats);
  // The truth in the same units: camera-native channel c = K t0 n0 (resp_c . rgb).
  const ImageF truth = f.rig().SensorRadiance(0, f.rig().BallAt(0), f.TruthEnv(0).view());
  const auto& resp = f.params().probe.cfa_response;
  const double k0 = f.params().probe.photons_per_unit * f.params().sensors[0].exposure_s;
  double sum_rel = 0;
  int n = 0;
  double ch_rel[3] = {0, 0, 0};
  int ch_n[3] = {0, 0, 0};
  for (int y = 3; y < 381; ++y)
    for (int x = 3; x < 381; ++x)
      for (int c = 0; c < 3; ++c) {
        auto expected = [&](int xx, int yy) {
          const float* t = truth.view().Pixel(xx, yy);
          return k0 * (resp[3 * c] * t[0] + resp[3 * c + 1] * t[1] + resp[3 * c + 2] * t[2]);
        };
        const double e = expected(x, y);
        double lo = e, hi = e;
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx) {
            lo = std::min(lo, expected(x + dx, y + dy));
            hi = std::max(hi, expected(x + dx, y + dy));
          }
        if (hi > 1.02 * lo || e < 50 || e > 1e6) continue;  // edges, the noise floor, the sun
        sum_rel += hdr(x, y, c) / e - 1;
        ++n;
        ch_rel[c] += hdr(x, y, c) / e - 1;
        ++ch_n[c];
      }
  ASSERT_GT(n, 10000);
  for (int c = 0; c < 3; ++c) EXPECT_LT(std::fabs(ch_rel[c] / ch_n[c]), 0.01) << "channel " << c;
  EXPECT_LT(std::fabs(sum_rel / n), 0.01) << "mean relative bias " << sum_rel / n;
  std::printf("mean relative bias %.5f over %d pixel-channels\n", sum_rel / n, n);
  for (float v : hdr.pixels()) ASSERT_TRUE(std::isfinite(v));
}

TEST(HdrMerge, ClippedEverywhereIsTheLargestEstimate) {
  RigCalibration rig;
  SensorCalibration s;
  s.id = "sensor0";
  s.gain_dn_per_e = 0.5;
  s.saturation_dn = 4000;
  rig.sensors.push_back(s);
  ImageU32 raw(8, 8, 1, 4000);
  MergeStats stats;
  const ImageF out = MergeHdr(rig, {&raw}, &stats);
  EXPECT_EQ(stats.clipped_everywhere, 8 * 8 * 3);
  EXPECT_FLOAT_EQ(out(3, 3, 1), 4000 / 0.5f);
}

TEST(HdrMerge, MismatchedSizesAreNamed) {
  RigCalibration rig;
  for (int k = 0; k < 2; ++k) {
    SensorCalibration s;
    s.id = "sensor" + std::to_string(k);
    rig.sensors.push_back(s);
  }
  ImageU32 a(8, 8, 1, 100), b(8, 6, 1, 100);
  EXPECT_NE(test::ErrorOf([&] { MergeHdr(rig, {&a, &b}, nullptr); }).find("sensor1 is 8x6 but sensor0 is 8x8"),
            std::string::npos);
}

TEST(Merge, IncompleteGroupsAreCountedNotMerged) {
  test::ScratchDir dir;
  nlohmann::json j = fixtures::PresetJson("tiny");
  fixtures::ApplySetting(j, "frames=2");
  fixtures::ApplySetting(j, "dropped=[{\"sensor\":1,\"frame\":2}]");
  fixtures::WriteShot(fixtures::Fixture(fixtures::FromJson(j, "test")), dir / "shot", {});
  MergeOptions o;
  o.rig = dir / "shot/truth/calib/rig.json";
  o.raw = dir / "shot/raw/{sensor}.####.exr";
  o.output = dir / "hdr/probe.####.exr";
  const RunSummary s = RunMerge(o);
  EXPECT_EQ(s.written, 1);
  EXPECT_EQ(s.missing, 1);
  EXPECT_TRUE(std::filesystem::exists(dir / "hdr/probe.0001.exr"));
  EXPECT_FALSE(std::filesystem::exists(dir / "hdr/probe.0002.exr"));
  EXPECT_EQ(RunMerge(o).skipped, 1);
}

}  // namespace
}  // namespace vbl::capture
