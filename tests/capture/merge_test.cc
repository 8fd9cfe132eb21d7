#include <gtest/gtest.h>

#include <cmath>

#include "capture/hdr_merge.h"
#include "capture/merge_efficiency.h"
#include "capture/merge.h"
#include "core/calibration_files.h"
#include "core/simd.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/raw_format.h"
#include "fixtures/fixture.h"
#include "fixtures/random.h"
#include "tests/test_util.h"

namespace vbl::capture {
namespace {

RigCalibration TrueRig(const fixtures::Fixture& f) { return fixtures::TrueRigCalibration(f); }

// A 384 px probe of the tiny preset (3 sensors, ND 8 apart) and its truth in the merge's units
// (fixtures ProbeRig::ReferenceElectrons).
struct ProbeCase {
  fixtures::Fixture fixture;
  std::vector<ImageU32> raws;
  ImageF truth;
  static nlohmann::json Params(const std::string& extra) {
    nlohmann::json j = fixtures::PresetJson("tiny");
    fixtures::ApplySetting(j, "probe.width=384");
    fixtures::ApplySetting(j, "probe.height=384");
    fixtures::ApplySetting(j, "probe.ball_radius_px=160");
    if (!extra.empty()) fixtures::ApplySetting(j, extra);
    return j;
  }
  explicit ProbeCase(const std::string& extra = "") : fixture(fixtures::FromJson(Params(extra), "test")) {
    for (int k = 0; k < fixture.rig().sensor_count(); ++k) raws.push_back(fixture.SensorFrame(k, 0));
    truth = fixture.rig().ReferenceElectrons(
        fixture.rig().SensorRadiance(0, fixture.rig().BallAt(0), fixture.TruthEnv(0).view()).view());
  }
  std::vector<const ImageU32*> Pointers() const {
    std::vector<const ImageU32*> p;
    for (const auto& r : raws) p.push_back(&r);
    return p;
  }
};

const ProbeCase& Probe() {
  static const ProbeCase probe;
  return probe;
}

// The same probe exposed 16x longer: the reference sensor clips over the sky.
const ProbeCase& BrightProbe() {
  static const ProbeCase probe("sensors.exposure_s=0.2667");
  return probe;
}

class EveryMethod : public ::testing::TestWithParam<MergeMethod> {};

// Relative bias below 1% wherever the scene is smooth (the demosaic's own blur aside) and some
// sensor exposes it well; pixels clipped in every sensor get the largest estimate, never Inf.
TEST_P(EveryMethod, UnbiasedAgainstTheFixtureTruth) {
  const ProbeCase& p = Probe();
  MergeStats stats;
  const ImageF hdr = MergeHdr(TrueRig(p.fixture), p.Pointers(), &stats, MergeSettings{GetParam()});
  double sum_rel = 0;
  int n = 0;
  double ch_rel[3] = {0, 0, 0};
  int ch_n[3] = {0, 0, 0};
  for (int y = 3; y < 381; ++y)
    for (int x = 3; x < 381; ++x)
      for (int c = 0; c < 3; ++c) {
        const double e = p.truth(x, y, c);
        double lo = e, hi = e;
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx) {
            lo = std::min(lo, double(p.truth(x + dx, y + dy, c)));
            hi = std::max(hi, double(p.truth(x + dx, y + dy, c)));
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
  std::printf("%s: mean relative bias %.5f over %d pixel-channels; %lld of %lld sensor tiles skipped\n",
              MergeMethodName(GetParam()).c_str(), sum_rel / n, n, static_cast<long long>(stats.skipped_sensor_tiles()),
              static_cast<long long>(stats.sensor_tiles));
  for (float v : hdr.pixels()) ASSERT_TRUE(std::isfinite(v));
}

// The sensors' exposures span 8^2: the probe's shadow has tiles where a sensor is wholly below
// its noise floor, the bright probe's sky tiles where the reference is wholly clipped; and
// skipping changes the estimate by no more than the skipped sensor's share of the weight.
TEST_P(EveryMethod, SkippingSensorsChangesLittle) {
  for (const ProbeCase* p : {&Probe(), &BrightProbe()}) {
    const RigCalibration rig = TrueRig(p->fixture);
    MergeStats with, without;
    const ImageF skipped = MergeHdr(rig, p->Pointers(), &with, MergeSettings{GetParam(), 16, true});
    const ImageF all = MergeHdr(rig, p->Pointers(), &without, MergeSettings{GetParam(), 16, false});
    EXPECT_GT(p == &Probe() ? with.skipped_below_floor : with.skipped_clipped, 0);
    EXPECT_EQ(without.skipped_sensor_tiles(), 0);
    EXPECT_EQ(with.sensor_tiles, without.sensor_tiles);
    double sq = 0;
    int n = 0;
    for (std::size_t i = 0; i < all.pixels().size(); ++i) {
      const double a = all.pixels()[i], b = skipped.pixels()[i];
      if (a < 50) continue;  // the noise floor itself: the shadow band's few electrons
      sq += (b / a - 1) * (b / a - 1);
      ++n;
    }
    ASSERT_GT(n, 10000);
    EXPECT_LT(std::sqrt(sq / n), 0.01) << "relative RMS change from skipping";
    std::printf("%s: skipped %lld clipped + %lld below the floor of %lld sensor tiles; RMS change %.5f\n",
                MergeMethodName(GetParam()).c_str(), static_cast<long long>(with.skipped_clipped),
                static_cast<long long>(with.skipped_below_floor), static_cast<long long>(with.sensor_tiles),
                std::sqrt(sq / n));
  }
}

// The ml merge's vector kernel at every width this CPU runs (4, 8, 16 pixels per step;
// consecutive sites loaded, others gathered, border lanes scalar) and its scalar kernel give
// the same frame on a rig with shifts and rotations, and with a keystone (positions per lane,
// not stepped), to float rounding: the vector path steps positions in float (~1e-5 px apart
// from the scalar's, which an edge's slope turns into < 1e-4 of the value) and the wider
// widths fuse multiply-adds. A wrong weight or tap is orders of magnitude more (a swapped
// pair: 3.6).
TEST(HdrMerge, VectorAndScalarPathsAgree) {
  const ProbeCase& p = Probe();
  RigCalibration keystone = TrueRig(p.fixture);
  keystone.sensors[1].homography_to_reference.m[2][0] = 2e-5;
  keystone.sensors[2].homography_to_reference.m[2][1] = -3e-5;
  for (const auto& [name, rig] : {std::pair{"similarity", TrueRig(p.fixture)}, std::pair{"keystone", keystone}}) {
    MergeSettings scalar;
    scalar.lanes = 1;
    const ImageF b = MergeHdr(rig, p.Pointers(), nullptr, scalar);
    ASSERT_GE(VectorWidths().size(), 2u);
    for (int lanes : VectorWidths()) {
      if (lanes == 1) continue;
      MergeSettings vector;
      vector.lanes = lanes;
      const ImageF a = MergeHdr(rig, p.Pointers(), nullptr, vector);
      double worst = 0;
      for (std::size_t i = 0; i < a.pixels().size(); ++i) {
        worst = std::max(worst, std::fabs(double(a.pixels()[i]) - b.pixels()[i]) /
                                    std::max(1.0, std::fabs(double(b.pixels()[i]))));
      }
      EXPECT_LT(worst, 1e-3) << lanes << " lanes, " << name;
    }
  }
}

// A raw value's estimate, scalar and in the vector loop (both column parities), against the
// noise model in double (capture/sample_model.h) for every value of a 12-bit sensor; values
// from 6 sigma under saturation, past the ADC's range and the largest uint32 are clipped.
TEST(HdrMerge, SampleModelFollowsTheNoiseModel) {
  SensorCalibration s;
  s.id = "sensor0";
  s.gain_dn_per_e = 0.19, s.black_level_dn = 64, s.read_noise_e = 8, s.saturation_dn = 3900;
  s.exposure_ratio = 1.0 / 64;
  const SampleModel model(s, 12);
  std::vector<std::uint32_t> raw;
  for (std::uint32_t v = 0; v < 4096 + 8; ++v) raw.push_back(v);
  raw.push_back(0xffffffffu), raw.push_back(1u << 31);
  const int pairs = int(raw.size()) / 2;
  std::vector<float> ev(pairs), es(pairs), ov(pairs), os(pairs);
  model.ConvertPairs(raw.data(), pairs, ev.data(), es.data(), ov.data(), os.data());
  const double clip = s.saturation_dn - 0.5 - 6 * s.read_noise_e * s.gain_dn_per_e;
  EXPECT_EQ(model.clip_dn(), std::uint32_t(std::ceil(clip)));
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const Sample a = model(raw[i]);
    const float vv = (i & 1 ? ov : ev)[i / 2], vs = (i & 1 ? os : es)[i / 2];
    EXPECT_EQ(a.value, vv) << raw[i];
    EXPECT_EQ(a.variance, vs) << raw[i];
    if (raw[i] >= model.clip_dn()) {
      EXPECT_TRUE(a.clipped()) << raw[i];
      continue;
    }
    const double e = (raw[i] - s.black_level_dn) / s.gain_dn_per_e, r = s.exposure_ratio;
    const double var = std::max((std::max(e, 0.0) + 64.0) / (r * r), 1.0 / 12 / (0.19 * 0.19 * r * r));
    EXPECT_NEAR(a.value, e / r, 1e-5 * std::max(1.0, std::fabs(e / r))) << raw[i];
    EXPECT_NEAR(a.variance, var, 1e-5 * var) << raw[i];
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, EveryMethod,
                         ::testing::Values(MergeMethod::kMl, MergeMethod::kLpa0, MergeMethod::kLpa1),
                         [](const auto& info) { return MergeMethodName(info.param); });

// A rig of two sensors, the second shifted by (0.5, 0.25) px, both seeing the same steep ramp
// (exact in DN). Every sample's variance grows with its value, so an order-0 window leans to the
// ramp's dark side; order 1 and the per-plane bilinear interpolation reproduce a plane exactly.
TEST(HdrMerge, OrderOneReproducesARampOrderZeroLeansDark) {
  RigCalibration rig;
  rig.bits = 16;
  const int w = 48, h = 40;
  std::vector<ImageU32> raws;
  for (int k = 0; k < 2; ++k) {
    SensorCalibration s;
    s.id = "sensor" + std::to_string(k);
    s.gain_dn_per_e = 1;
    s.read_noise_e = 2;
    s.saturation_dn = 65535;
    const double ox = k == 0 ? 0 : 0.5, oy = k == 0 ? 0 : 0.25;  // sensor px -> reference px
    s.homography_to_reference = Mat3::Identity();
    s.homography_to_reference.m[0][2] = ox;
    s.homography_to_reference.m[1][2] = oy;
    rig.sensors.push_back(s);
    ImageU32 raw(w, h, 1);
    // The ramp f = 2000 + 400 x + 120 y at each sample's reference position: a multiple of 1/4
    // DN there (offsets of 1/2 and 1/4 px), rounded to whole DN; exact in the reference sensor.
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) raw(x, y) = std::uint32_t(std::lround(2000 + 400 * (x + ox) + 120 * (y + oy)));
    raws.push_back(std::move(raw));
  }
  const std::vector<const ImageU32*> ptrs = {&raws[0], &raws[1]};
  auto worst = [&](MergeMethod m) {
    const ImageF out = MergeHdr(rig, ptrs, nullptr, MergeSettings{m});
    double e = 0;
    for (int y = 4; y < h - 4; ++y)
      for (int x = 4; x < w - 4; ++x)
        for (int c = 0; c < 3; ++c) e = std::max(e, std::fabs(double(out(x, y, c)) / (2000.0 + 400 * x + 120 * y) - 1));
    return e;
  };
  EXPECT_LT(worst(MergeMethod::kMl), 1e-5);
  EXPECT_LT(worst(MergeMethod::kLpa1), 1e-5);
  EXPECT_GT(worst(MergeMethod::kLpa0), 1e-3);
}

// Flat fields at three levels (the reference sensor well exposed; clipped; it and the next
// clipped), PRNU off so the spread is noise alone: each method's variance within 20% of the
// bound its own per-sensor estimates allow, and unbiased to 0.5%.
TEST(HdrMerge, VarianceNearTheBoundOnFlatFields) {
  nlohmann::json j = fixtures::PresetJson("tiny");
  fixtures::ApplySetting(j, "probe.width=224");
  fixtures::ApplySetting(j, "probe.height=224");
  fixtures::ApplySetting(j, "probe.ball_radius_px=90");
  fixtures::ApplySetting(j, "probe.prnu=0");
  fixtures::ApplySetting(j, "sensors.count=4");
  const fixtures::Fixture f(fixtures::FromJson(j, "test"));
  const RigCalibration rig = TrueRig(f);
  const double full_well = f.params().sensors[0].full_well_e;
  int level_index = 0;
  for (double level : {0.4 * full_well, 4 * full_well, 40 * full_well}) {
    const double radiance = f.rig().GreyRadianceFor(level);  // the reference sensor's electrons per unit response
    const ImageF flat(f.rig().width(), f.rig().height(), 3, float(radiance));
    std::vector<ImageU32> raws;
    for (int k = 0; k < 4; ++k) raws.push_back(f.rig().Expose(k, flat.view(), 1.0, fixtures::StreamKind::kFlat, 7000 + level_index));
    const std::vector<const ImageU32*> ptrs = {&raws[0], &raws[1], &raws[2], &raws[3]};
    const std::array<double, 3> truth = f.rig().ReferenceElectrons({radiance, radiance, radiance});
    for (MergeMethod m : {MergeMethod::kMl, MergeMethod::kLpa0, MergeMethod::kLpa1}) {
      const MergeEfficiency e = MeasureMergeEfficiency(rig, MergeSettings{m}, ptrs, truth);
      EXPECT_GE(e.sensors_used, 2) << "level " << level;
      for (std::size_t c = 0; c < 3; ++c) {
        EXPECT_LT(e.ratio[c], 1.2) << MergeMethodName(m) << " level " << level << " channel " << c;
        EXPECT_GT(e.ratio[c], 0.9) << MergeMethodName(m) << " level " << level << " channel " << c;
        EXPECT_LT(std::fabs(e.relative_bias[c]), 0.005) << MergeMethodName(m) << " level " << level << " channel " << c;
      }
      std::printf("%s level %.0f e-: var/bound %.3f %.3f %.3f, bias %+.5f %+.5f %+.5f (%d sensors)\n",
                  MergeMethodName(m).c_str(), level, e.ratio[0], e.ratio[1], e.ratio[2], e.relative_bias[0],
                  e.relative_bias[1], e.relative_bias[2], e.sensors_used);
    }
    ++level_index;
  }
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

// A full well still reads its read noise: values within 6 sigma below saturation are full wells
// (clipped), never the brightest sensor's trusted, too-low estimate; 7 sigma below is a value.
TEST(HdrMerge, FullWellsReadLowAreStillClipped) {
  RigCalibration rig;
  SensorCalibration s;
  s.id = "sensor0";
  s.gain_dn_per_e = 0.5;
  s.read_noise_e = 8;  // 4 DN
  s.saturation_dn = 4000;
  rig.sensors.push_back(s);
  ImageU32 raw(8, 8, 1, 4000 - 23);  // 5.75 sigma low
  MergeStats stats;
  MergeHdr(rig, {&raw}, &stats);
  EXPECT_EQ(stats.clipped_everywhere, 8 * 8 * 3);
  raw = ImageU32(8, 8, 1, 4000 - 29);  // 7.25 sigma low
  stats = {};
  const ImageF out = MergeHdr(rig, {&raw}, &stats);
  EXPECT_EQ(stats.clipped_everywhere, 0);
  EXPECT_FLOAT_EQ(out(3, 3, 1), (4000 - 29) / 0.5f);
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

// Bad settings are named: an unknown method, a tile too small, a rig of too many sensors, a
// vector width this CPU cannot run, a frame too small for a CFA.
TEST(HdrMerge, BadSettingsAreNamed) {
  EXPECT_NE(test::ErrorOf([] { ParseMergeMethod("lpa2"); }).find("merge method 'lpa2' is not one of ml, lpa0, lpa1"),
            std::string::npos);
  RigCalibration rig;
  SensorCalibration s;
  s.id = "sensor0";
  rig.sensors.push_back(s);
  EXPECT_NE(test::ErrorOf([&] { HdrMerger(rig, MergeSettings{MergeMethod::kMl, 4}); }).find("tile 4 px is below 8"),
            std::string::npos);
  RigCalibration many = rig;
  many.sensors.assign(17, s);
  EXPECT_NE(test::ErrorOf([&] { HdrMerger m(many); }).find("the rig has 17 sensors; the merge takes at most 16"),
            std::string::npos);
  MergeSettings lanes;
  lanes.lanes = 5;
  EXPECT_NE(test::ErrorOf([&] { HdrMerger m(rig, lanes); }).find("merge: 5 lanes is not one of this CPU's 1, 4"),
            std::string::npos);
  ImageU32 tiny(3, 3, 1, 100);
  EXPECT_NE(test::ErrorOf([&] { MergeHdr(rig, {&tiny}, nullptr); }).find("frames of 3x3 are below the 4x4"),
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

// A one-frame tiny shot in `dir`, and the merge of its raw frames with the true rig.
MergeOptions OneFrameShot(const test::ScratchDir& dir) {
  nlohmann::json j = fixtures::PresetJson("tiny");
  fixtures::ApplySetting(j, "frames=1");
  fixtures::WriteShot(fixtures::Fixture(fixtures::FromJson(j, "test")), dir / "shot", {});
  MergeOptions o;
  o.rig = dir / "shot/truth/calib/rig.json";
  o.raw = dir / "shot/raw/{sensor}.####.exr";
  o.output = dir / "hdr/probe.####.exr";
  return o;
}

// A raw frame of another bit depth (16-bit values for a 12-bit rig) fails, naming file, frame
// and sensor; nothing is written for it.
TEST(Merge, ARawFrameBeyondTheRigsBitDepthIsNamed) {
  test::ScratchDir dir;
  const MergeOptions o = OneFrameShot(dir);
  const std::string raw1 = dir / "shot/raw/sensor1.0001.exr";
  ExrImage img = ReadExr(raw1);
  img.uint_pixels(5, 5) = 40000;
  WriteExrUint(raw1, img.uint_pixels.view(), {});
  const std::string e = test::ErrorOf([&] { RunMerge(o); });
  EXPECT_NE(e.find("sensor1.0001.exr: frame 1: sensor sensor1: raw value 40000 is beyond the rig's 12-bit range"),
            std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(dir / "hdr/probe.0001.exr"));
}

// A raw frame saying another CFA than the rig file's is refused with a line naming both, before
// anything is written (the rig's guess would swap red and blue).
TEST(Merge, ARawFrameWhoseCfaDisagreesWithTheRigIsRefused) {
  test::ScratchDir dir;
  const MergeOptions o = OneFrameShot(dir);
  const std::string raw2 = dir / "shot/raw/sensor2.0001.exr";
  ExrImage img = ReadExr(raw2);
  Metadata m;
  m.extra["vbl:cfa"] = "BGGR";
  m.extra["vbl:bits"] = "12";
  WriteExrUint(raw2, img.uint_pixels.view(), m);
  const std::string e = test::ErrorOf([&] { RunMerge(o); });
  EXPECT_NE(e.find("sensor2.0001.exr: frame 1: the frame's CFA is BGGR (vbl:cfa) but " + o.rig + " says RGGB"), std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(dir / "hdr/probe.0001.exr"));
}

TEST(RawFormat, FromGenICamPixelFormats) {
  EXPECT_EQ(RawFormatOfPixelFormat("BayerRG12").cfa, "RGGB");
  EXPECT_EQ(RawFormatOfPixelFormat("BayerRG12").bits, 12);
  EXPECT_EQ(RawFormatOfPixelFormat("BayerGB10p").cfa, "GBRG");
  EXPECT_EQ(RawFormatOfPixelFormat("BayerGB10p").bits, 10);
  EXPECT_EQ(RawFormatOfPixelFormat("BayerBG16").cfa, "BGGR");
  EXPECT_EQ(RawFormatOfPixelFormat("BayerGR8").cfa, "GRBG");
  EXPECT_EQ(RawFormatOfPixelFormat("Mono16").cfa, "");
  EXPECT_EQ(RawFormatOfPixelFormat("Mono16").bits, 16);
  EXPECT_EQ(RawFormatOfPixelFormat("RGB8Packed").bits, 0);
}

}  // namespace
}  // namespace vbl::capture
