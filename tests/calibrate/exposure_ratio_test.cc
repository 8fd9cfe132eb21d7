// The exposure ratio between two sensors (calibrate/exposure_ratio.h) on synthetic frames whose
// truth is exact: a smooth scene from the read-noise floor to near saturation, shot and read
// noise, 12-bit quantisation.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "calibrate/exposure_ratio.h"
#include "core/error.h"

namespace vbl::calibrate {
namespace {

constexpr int kSize = 256;
const SensorLevels kBright{64, 0.2, 8, 4000}, kDim{70, 0.18, 8, 4000};

// The scene in the bright sensor's electrons: 100 to 15000 per pixel, varying over the frame
// (a ratio is only separable from a black-level error across a range of brightness).
double SceneElectrons(int x, int y) {
  const double u = double(x) / kSize, v = double(y) / kSize;
  return 100 + 14900 * u * u * (0.5 + 0.5 * v);
}

// `frames` frames of the scene at `scale` of the bright sensor's exposure, summed.
ImageU32 Shoot(const SensorLevels& s, double scale, int frames, std::uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> read(0, s.read_noise_e);
  ImageU32 img(kSize, kSize, 1);
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      std::poisson_distribution<long> shot(scale * SceneElectrons(x, y));
      double sum = 0;
      for (int f = 0; f < frames; ++f) {
        const double dn = std::round(s.black + s.gain * (double(shot(rng)) + read(rng)));
        sum += std::clamp(dn, 0.0, s.saturation);
      }
      img(x, y) = std::uint32_t(sum);
    }
  return img;
}

TEST(ExposureRatio, IsUnbiasedForADimSensorAndItsErrorIsHonest) {
  // 1/64: the dim sensor reads 1.5 to 230 electrons where the bright one is well exposed.
  const double truth = 1.0 / 64;
  // 40 trials: the standardised errors z = (ratio - truth) / std_error must look like N(0, 1) —
  // mean 0 within 4/sqrt(40), RMS 1 within 4 of its standard deviations (1/sqrt(80) = 0.11). An
  // error estimate off by 1.5x either way fails; "2 of 6 within one standard error", as this
  // once asked, passed almost anything.
  const int trials = 40;
  double sum_z = 0, sum_z2 = 0;
  for (int t = 0; t < trials; ++t) {
    const ImageU32 bright = Shoot(kBright, 1.0, 1, 100 + t), dim = Shoot(kDim, truth, 1, 200 + t);
    const RatioEstimate r = EstimateExposureRatio(bright, kBright, dim, kDim);
    ASSERT_GT(r.blocks, 500);
    EXPECT_NEAR(r.ratio / truth, 1.0, 4 * r.std_error / truth) << "trial " << t;
    EXPECT_LT(r.std_error / truth, 0.005);
    const double z = (r.ratio - truth) / r.std_error;
    sum_z += z;
    sum_z2 += z * z;
  }
  const double mean_z = sum_z / trials, rms_z = std::sqrt(sum_z2 / trials);
  EXPECT_LT(std::fabs(mean_z), 4 / std::sqrt(double(trials))) << "bias in standard errors";
  EXPECT_GT(rms_z, 1 - 4 / std::sqrt(2.0 * trials)) << "the standard error is too large";
  EXPECT_LT(rms_z, 1 + 4 / std::sqrt(2.0 * trials)) << "the standard error is too small";
}

TEST(ExposureRatio, BlackLevelErrorsDoNotMoveIt) {
  // A black level off by 0.1 DN is 0.56 electrons a pixel: 1% of the dim sensor's mean signal
  // (the demo's dimmest sensor lost 0.2% to 0.002 DN). The fit's offset absorbs it.
  const double truth = 1.0 / 64;
  const ImageU32 bright = Shoot(kBright, 1.0, 1, 7), dim = Shoot(kDim, truth, 1, 8);
  SensorLevels off = kDim;
  off.black += 0.1;
  const RatioEstimate r = EstimateExposureRatio(bright, kBright, dim, off);
  EXPECT_NEAR(r.ratio / truth, 1.0, 4 * r.std_error / truth);
  EXPECT_NEAR(r.offset_e, -0.1 / kDim.gain, 0.15);
  // What a plain ratio of the sums would have made of the same frames: the test can tell.
  double num = 0, den = 0;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      num += (dim(x, y) - off.black) / off.gain;
      den += (bright(x, y) - kBright.black) / kBright.gain;
    }
  EXPECT_GT(std::fabs(num / den / truth - 1), 8 * r.std_error / truth);
}

TEST(ExposureRatio, SumsOfStillFramesAreUnderstood) {
  // Eight still frames summed: the levels say so, and the error shrinks by about sqrt(8).
  const double truth = 1.0 / 64;
  const ImageU32 bright1 = Shoot(kBright, 1.0, 1, 11), dim1 = Shoot(kDim, truth, 1, 12);
  const ImageU32 bright8 = Shoot(kBright, 1.0, 8, 13), dim8 = Shoot(kDim, truth, 8, 14);
  SensorLevels b8 = kBright, d8 = kDim;
  b8.frames = d8.frames = 8;
  const RatioEstimate one = EstimateExposureRatio(bright1, kBright, dim1, kDim);
  const RatioEstimate eight = EstimateExposureRatio(bright8, b8, dim8, d8);
  EXPECT_NEAR(eight.ratio / truth, 1.0, 4 * eight.std_error / truth);
  EXPECT_LT(eight.std_error, 0.5 * one.std_error);
}

TEST(ExposureRatio, TooLittleInCommonIsAnError) {
  // The dim sensor clipped everywhere: no block is usable.
  const ImageU32 bright = Shoot(kBright, 1.0, 1, 21), dim = Shoot(kDim, 1000.0, 1, 22);
  EXPECT_THROW(EstimateExposureRatio(bright, kBright, dim, kDim), Error);
}

TEST(ExposureRatio, LinksCombineByTheirErrors) {
  // Two routes to the same sensor: through the reference directly (noisy) and through a
  // precisely known middle sensor (precise). The combination leans on the precise one.
  RatioLink direct{1.0, 0.0, {}}, via{0.125, 1e-10, {}};
  direct.estimate.ratio = 0.0160;
  direct.estimate.std_error = 1e-4;
  via.estimate.ratio = 0.125;
  via.estimate.std_error = 1e-5;
  const CombinedRatio c = CombineRatioLinks({direct, via});
  EXPECT_GT(c.ratio, 0.015625);
  EXPECT_LT(c.ratio, 0.015625 + 0.1 * (0.0160 - 0.015625));
  EXPECT_LT(c.variance, 1e-8 * 0.1);
  EXPECT_THROW(CombineRatioLinks({}), Error);
}

}  // namespace
}  // namespace vbl::calibrate
