// The OpenCV peer's demosaicing code for each CFA (bench/common/opencv_bayer.h): a flat colour
// mosaicked with the project's own site layout (core/bayer.h) must come back as that colour
// from cv::cvtColor. A swapped red and blue, as the benchmark had for RGGB, fails here.
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "bench/common/opencv_bayer.h"
#include "core/error.h"

namespace vbl::bench {
namespace {

TEST(OpenCvBayer, EveryPatternDemosaicsAFlatColourToItself) {
  const int rgb[3] = {200, 100, 30};
  for (const std::string& cfa : BayerPatterns()) {
    cv::Mat mosaic(16, 16, CV_8U);
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) mosaic.at<std::uint8_t>(y, x) = std::uint8_t(rgb[BayerChannel(cfa, x, y)]);
    cv::Mat out;
    cv::cvtColor(mosaic, out, OpenCvBayerToRgb(cfa));
    ASSERT_EQ(out.type(), CV_8UC3);
    // Away from the border, where every method interpolates from full neighbourhoods.
    for (int y = 4; y < 12; ++y)
      for (int x = 4; x < 12; ++x) {
        const cv::Vec3b p = out.at<cv::Vec3b>(y, x);
        for (int c = 0; c < 3; ++c) ASSERT_EQ(int(p[c]), rgb[c]) << cfa << " at (" << x << ", " << y << ") channel " << c;
      }
  }
}

TEST(OpenCvBayer, AnotherLayoutIsRefused) {
  EXPECT_THROW(OpenCvBayerToRgb("RGBW"), Error);
}

}  // namespace
}  // namespace vbl::bench
