#include <gtest/gtest.h>

#include <random>

#include "core/envmap.h"
#include "core/exr_read.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

TEST(LatLong, NamedDirections) {
  // PIPELINE.md: centre looks along +Z, left edge is longitude +pi (-Z), moving right turns
  // toward -X, +Y at the top.
  auto uv = DirectionToLatLong({0, 0, 1});
  EXPECT_NEAR(uv.u, 0.5f, 1e-6);
  EXPECT_NEAR(uv.v, 0.5f, 1e-6);
  uv = DirectionToLatLong({1, 0, 0});
  EXPECT_NEAR(uv.u, 0.25f, 1e-6);
  uv = DirectionToLatLong({-1, 0, 0});
  EXPECT_NEAR(uv.u, 0.75f, 1e-6);
  uv = DirectionToLatLong({0, 0, -1});
  EXPECT_NEAR(uv.u, 0.0f, 1e-6);
  EXPECT_NEAR(DirectionToLatLong({0, 1, 0}).v, 0.0f, 1e-6);
  EXPECT_NEAR(DirectionToLatLong({0, -1, 0}).v, 1.0f, 1e-6);
}

TEST(LatLong, RoundTrip) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  for (int i = 0; i < 10000; ++i) {
    const float u = u01(rng), v = 0.001f + 0.998f * u01(rng);
    const Vec3 d = LatLongToDirection(u, v);
    EXPECT_NEAR(Length(d), 1.0f, 1e-5);
    const LatLongUV back = DirectionToLatLong(d);
    const float du = std::min(std::fabs(back.u - u), 1.0f - std::fabs(back.u - u));
    ASSERT_LT(du, 2e-5) << u << " " << v;
    ASSERT_NEAR(back.v, v, 2e-5);
  }
}

TEST(LatLong, TexelSolidAnglesSumToFourPi) {
  for (auto [w, h] : {std::pair{8, 4}, std::pair{2048, 1024}, std::pair{7, 3}}) {
    double total = 0;
    for (int y = 0; y < h; ++y) total += w * LatLongTexelSolidAngle(y, w, h);
    EXPECT_NEAR(total, 4 * kPi, 1e-9) << w << "x" << h;
  }
  // A pole row is much smaller than an equator row; both positive.
  EXPECT_GT(LatLongTexelSolidAngle(0, 2048, 1024), 0.0);
  EXPECT_LT(LatLongTexelSolidAngle(0, 2048, 1024), 0.01 * LatLongTexelSolidAngle(512, 2048, 1024));
}

TEST(LatLong, BilinearWrapsInLongitude) {
  ImageF img(4, 2, 1);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 4; ++x) img(x, y) = float(x);
  float v = 0;
  LatLongBilinear(img.view(), 0.0f, 0.25f, &v);  // left edge: halfway between x=3 and x=0
  EXPECT_NEAR(v, 1.5f, 1e-6);
  LatLongBilinear(img.view(), 0.999999f, 0.25f, &v);
  EXPECT_NEAR(v, 1.5f, 1e-3);
  LatLongBilinear(img.view(), 0.375f, 0.25f, &v);  // centre of pixel 1
  EXPECT_NEAR(v, 1.0f, 1e-6);
}

// OpenEXR's orientation test image: at each face centre (+X, +Z, -X, -Z) a black axis corner,
// with one arm toward the face's labelled horizontal axis and one up toward its "Y" label.
// A mirrored or rotated convention puts white background where the arms should be.
TEST(LatLong, MatchesOpenExrOrientationImage) {
  VBL_REQUIRE_SHARED(path, "openexr/MultiResolution_OrientationLatLong.exr");
  const ExrImage img = ReadExr(path);
  auto luminance = [&](Vec3 d) {
    float rgba[4];
    // The darkest of a 3x3 neighbourhood: the axis arms are ~2 px wide.
    const LatLongUV uv = DirectionToLatLong(d);
    float darkest = 1e9f;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        LatLongBilinear(img.pixels.view(), uv.u + dx / 1024.0f, uv.v + dy / 512.0f, rgba);
        darkest = std::min(darkest, rgba[0] + rgba[1] + rgba[2]);
      }
    return darkest;
  };
  struct Face {
    Vec3 centre, arm;
  };
  // Arms point toward +X on the +-Z faces and toward +Z on the +-X faces (where the labels are).
  const Face faces[] = {{{1, 0, 0}, {0, 0, 1}},
                        {{0, 0, 1}, {1, 0, 0}},
                        {{-1, 0, 0}, {0, 0, 1}},
                        {{0, 0, -1}, {1, 0, 0}}};
  const Vec3 up{0, 1, 0};
  for (const Face& f : faces) {
    SCOPED_TRACE(::testing::Message() << f.centre.x << "," << f.centre.y << "," << f.centre.z);
    EXPECT_LT(luminance(Normalize(f.centre + 0.15f * f.arm)), 0.8f) << "arm toward the label";
    EXPECT_GT(luminance(Normalize(f.centre - 0.15f * f.arm)), 1.0f) << "white on the other side";
    EXPECT_LT(luminance(Normalize(f.centre + 0.15f * up)), 0.8f) << "arm up toward Y";
    EXPECT_GT(luminance(Normalize(f.centre - 0.15f * up)), 1.0f) << "white below";
  }
}

}  // namespace
}  // namespace vbl
