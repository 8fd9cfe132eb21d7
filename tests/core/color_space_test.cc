// Colour spaces (core/color_space.h): vbl's shipped OCIO config, round trips within half-float
// precision, the previews' display code values, what an EXR says of its colour and how another
// tool (OpenImageIO) reads that back, a studio config (Blender's) used unchanged, and the colour
// fit's CLF file (calibrate/color_clf.h) as the config's camera-native space.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>

#include "core/color_space.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/image_io.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

using test::ErrorOf;

TEST(ColorSpace, ShippedConfigHasTheWorkingSpaceAndTheCameras) {
  const ColorConfig c("");
  EXPECT_EQ(c.working(), "lin_rec709");
  for (const char* s : {"ACEScg", "ACES2065-1", "CIE-XYZ-D65", "sRGB - Texture", "ARRI LogC3 (EI800) - AWG",
                        "Sony S-Log3 - S-Gamut3.Cine", "vbl - camera native", "raw"}) {
    EXPECT_EQ(c.Resolve(s), s);
  }
  EXPECT_EQ(c.Resolve("scene_linear"), "lin_rec709");  // roles and aliases resolve
  EXPECT_EQ(c.Resolve("lin_ap1"), "ACEScg");
  EXPECT_TRUE(c.IsData("raw"));
  const std::string e = ErrorOf([&] { c.Resolve("Kodak 2383"); });
  EXPECT_NE(e.find("no colour space 'Kodak 2383'"), std::string::npos) << e;
  EXPECT_NE(e.find("ACEScg"), std::string::npos);  // the line lists what there is
}

// working -> plate space -> working returns every value to within half-float precision (2^-11
// relative), from the darkest a plate holds to a sun's highlights where the curve covers it.
TEST(ColorSpace, RoundTripsStayWithinHalfPrecision) {
  const ColorConfig c("");
  for (const char* space : {"ACEScg", "ACES2065-1", "ARRI LogC3 (EI800) - AWG", "Sony S-Log3 - S-Gamut3.Cine",
                            "RED Log3G10 - REDWideGamutRGB", "sRGB - Texture", "ACEScct", kLinearRec709}) {
    SCOPED_TRACE(space);
    const ColorConversion there = c.Conversion("lin_rec709", space), back = c.Conversion(space, "lin_rec709");
    const float top = std::string(space) == "sRGB - Texture" ? 1.0f : 50.0f;
    for (float v = 0.001f; v <= top; v *= 1.7f) {
      float rgb[3] = {v, 0.5f * v, 0.25f * v + 0.01f};
      const float in[3] = {rgb[0], rgb[1], rgb[2]};
      there.Apply(rgb);
      back.Apply(rgb);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(rgb[k], in[k], 4.9e-4f * in[k] + 1e-6f) << v;
    }
  }
  EXPECT_TRUE(c.Conversion(kLinearRec709, "lin_rec709").identity());  // the same space: no work
  EXPECT_TRUE(c.Conversion("lin_rec709", "raw").identity());          // data is never converted
}

TEST(ColorSpace, ChromaticitiesAndInteropIds) {
  const ColorConfig c("");
  const auto rec709 = c.ChromaticitiesOf("lin_rec709");
  ASSERT_TRUE(rec709);
  EXPECT_FLOAT_EQ(rec709->red[0], 0.64f);
  EXPECT_FLOAT_EQ(rec709->white[1], 0.3290f);
  EXPECT_FLOAT_EQ(c.ChromaticitiesOf("ACEScg")->green[1], 0.830f);
  EXPECT_FLOAT_EQ(c.ChromaticitiesOf("ACES2065-1")->blue[1], -0.0770f);
  // Measured through the config for a linear space it does not recognise: XYZ's primaries.
  const auto xyz = c.ChromaticitiesOf("CIE-XYZ-D65");
  ASSERT_TRUE(xyz);
  EXPECT_NEAR(xyz->red[0], 1.0f, 1e-4f);
  EXPECT_NEAR(xyz->green[1], 1.0f, 1e-4f);
  EXPECT_FALSE(c.ChromaticitiesOf("raw"));
  EXPECT_EQ(c.InteropId("lin_rec709"), "lin_rec709_scene");
  EXPECT_EQ(c.InteropId("ACEScg"), "lin_ap1_scene");
  EXPECT_EQ(c.InteropId("ACES2065-1"), "lin_ap0_scene");
  EXPECT_EQ(c.InteropId("raw"), "data");
  EXPECT_EQ(c.InteropId("ARRI LogC3 (EI800) - AWG"), "");
}

// A preview of a known linear value through the sRGB display (Standard view) is sRGB's code:
// the linear value of each code (IEC 61966-2-1's decoding) comes back as that code, and values
// past 1 clip.
TEST(ColorSpace, PreviewThroughTheSrgbDisplayGivesSrgbCodes) {
  test::ScratchDir dir;
  const int codes[] = {0, 1, 10, 64, 128, 188, 254, 255};
  ImageF img(9, 1, 3);
  for (int x = 0; x < 8; ++x) {
    const double v = codes[x] / 255.0;
    const double linear = v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
    for (int c = 0; c < 3; ++c) img(x, 0, c) = float(linear);
  }
  for (int c = 0; c < 3; ++c) img(8, 0, c) = 4.0f;
  WritePreview(dir / "p.png", img.view());
  const StoredImage back = LoadStoredImage(dir / "p.png");
  ASSERT_EQ(back.bits, 8);
  for (int x = 0; x < 8; ++x) EXPECT_EQ(std::lround(back.pixels(x, 0, 1) * 255), codes[x]);
  EXPECT_EQ(std::lround(back.pixels(8, 0, 1) * 255), 255);
}

// What an EXR says of its colour, and another tool reading it: OpenImageIO sees the same
// pixels, the chromaticities and the colour space's name.
TEST(ColorSpace, ExrCarriesItsColourSpaceAndOpenImageIoReadsIt) {
  test::ScratchDir dir;
  ImageF img(8, 4, 3);
  for (std::size_t i = 0; i < img.pixels().size(); ++i) img.pixels()[i] = 0.01f * float(i) + 0.5f;
  Metadata m;
  m.stage = "test";
  WriteExr(dir / "w.exr", img.view(), m);
  const ExrImage exr = ReadExr(dir / "w.exr");
  std::map<std::string, std::string> attrs;
  for (const AttributeText& a : exr.part.attributes) attrs[a.name] = a.value;
  EXPECT_EQ(attrs["oiio:ColorSpace"], "lin_rec709");
  EXPECT_EQ(attrs["colorInteropID"], "lin_rec709_scene");
  EXPECT_NE(attrs["chromaticities"].find("0.64"), std::string::npos) << attrs["chromaticities"];
  const StoredImage oiio = LoadStoredImageFromMemory("w.exr", [&] {
    std::ifstream f(dir / "w.exr", std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  }());
  ASSERT_EQ(oiio.pixels.pixels().size(), exr.pixels.pixels().size());
  for (std::size_t i = 0; i < exr.pixels.pixels().size(); ++i) EXPECT_EQ(oiio.pixels.pixels()[i], exr.pixels.pixels()[i]);
  // oiiotool (openimageio-tools, an install-deps package) lists the attributes as OpenImageIO has them.
  const std::string info = dir / "info.txt";
  ASSERT_EQ(std::system(("oiiotool --info -v " + (dir / "w.exr") + " > " + info + " 2>&1").c_str()), 0);
  std::ifstream in(info);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("oiio:ColorSpace: \"lin_rec709\""), std::string::npos) << text;
  EXPECT_NE(text.find("chromaticities: 0.64, 0.33, 0.3, 0.6, 0.15, 0.06, 0.3127, 0.329"), std::string::npos) << text;
  // Camera-native data says so, without chromaticities it does not have.
  m.color_space = "raw";
  WriteExr(dir / "raw.exr", img.view(), m);
  std::map<std::string, std::string> raw;
  for (const AttributeText& a : ReadExr(dir / "raw.exr").part.attributes) raw[a.name] = a.value;
  EXPECT_EQ(raw["oiio:ColorSpace"], "raw");
  EXPECT_EQ(raw["colorInteropID"], "data");
  EXPECT_EQ(raw.count("chromaticities"), 0u);
}

// A config vbl did not write (Blender's, FACTS.md) works unchanged: its scene_linear role is the
// working space, recognised as linear Rec.709 through its aces_interchange role, and its
// displays show previews.
TEST(ColorSpace, AStudioConfigWorksUnchanged) {
  const std::string blender = "/usr/share/blender/datafiles/colormanagement/config.ocio";
  if (!std::filesystem::exists(blender)) GTEST_SKIP() << blender << " is absent (install-deps --peers installs Blender)";
  const ColorConfig c(blender);
  EXPECT_EQ(c.working(), "Linear");
  EXPECT_EQ(c.InteropId("Linear"), "lin_rec709_scene");
  EXPECT_EQ(c.InteropId("Linear ACEScg"), "lin_ap1_scene");
  float v[3] = {0.18f, 0.18f, 0.18f};
  c.Conversion(kLinearRec709, "Linear").Apply(v);
  EXPECT_NEAR(v[0], 0.18f, 1e-4f);
  float d[3] = {0.214041f, 0.214041f, 0.214041f};
  c.ToDisplay("Linear", "sRGB", "Standard").Apply(d);
  EXPECT_NEAR(d[1], 0.5f, 2e-3f);
}

}  // namespace
}  // namespace vbl
