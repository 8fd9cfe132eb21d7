// The colour fit as an OCIO file (calibrate/color_clf.h): vbl's config's "vbl - camera native"
// space, found through $VBL_CALIB, converts as the fit does.
#include <gtest/gtest.h>

#include <cstdlib>

#include "calibrate/color_clf.h"
#include "core/color_space.h"
#include "tests/test_util.h"

namespace vbl::calibrate {
namespace {

TEST(ColorClf, TheConfigsCameraNativeSpaceIsTheFit) {
  test::ScratchDir dir;
  ColorTransform t;
  const double m[3][3] = {{1.21, -0.13, 0.05}, {-0.08, 0.97, 0.11}, {0.02, -0.2, 1.3}};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t.matrix.m[i][j] = m[i][j];
  t.offset[0] = 0.002, t.offset[1] = -0.001, t.offset[2] = 0.0005;
  t.exponent[0] = 1.0, t.exponent[1] = 1.05, t.exponent[2] = 0.95;
  WriteColorClf(dir / "color.clf", t);
  ::setenv("VBL_CALIB", dir.path().c_str(), 1);
  const ColorConfig c("");
  const ColorConversion native = c.Conversion("vbl - camera native", "lin_rec709");
  ::unsetenv("VBL_CALIB");
  for (float v : {0.01f, 0.18f, 0.7f, 3.0f, 40.0f}) {
    float got[3] = {v, 0.6f * v, 0.3f * v + 0.02f};
    float want[3] = {got[0], got[1], got[2]};
    native.Apply(got);
    t.Apply(want);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], 2e-5f * (1 + std::fabs(want[k]))) << v << " " << k;
  }
}

}  // namespace
}  // namespace vbl::calibrate
