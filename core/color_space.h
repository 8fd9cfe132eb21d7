// Colour spaces through OpenColorIO 2: the config (vbl's own, core/ocio/config.ocio, unless $OCIO
// or --ocio-config names a studio's, which works unchanged), the working space every map and
// render is in (the config's scene_linear role: linear Rec.709 in vbl's), conversions between
// named spaces, the previews' display and view, and what an EXR says about its pixels
// (chromaticities, oiio:ColorSpace, colorInteropID).
// Linear Rec.709 and sRGB-coded Rec.709 (glTF textures, .hdr maps, PNG / JPEG images) are known
// without the config naming them: OCIO's built-in transforms take them to ACES2065-1, and the
// config's aces_interchange role from there to its spaces.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/image.h"

namespace vbl {

struct ColorSettings {
  std::string config;   // an OCIO config file; empty: $OCIO, else vbl's
  std::string working;  // empty: the config's scene_linear role
  std::string display;  // empty: the config's default display (vbl's: sRGB)
  std::string view;     // empty: the display's default view (vbl's: Standard)
};
// The process's settings (the executables' --ocio-config, --working-space, --display, --view);
// set before the first use of ColorConfig::Current.
void SetColorSettings(const ColorSettings& settings);
const ColorSettings& CurrentColorSettings();

// The colour space names of inputs that are not in any config by name.
inline constexpr const char* kLinearRec709 = "linear Rec.709";  // scene-linear, sRGB primaries, D65
inline constexpr const char* kSrgbRec709 = "sRGB-coded Rec.709";  // the same with sRGB's curve

// A conversion of RGB values (a CPU processor; thread-safe). Default: identity.
class ColorConversion {
 public:
  ColorConversion() = default;
  bool identity() const { return cpu_ == nullptr; }
  void Apply(float* rgb) const;
  // The first three channels of every pixel (1- and 2-channel images are left alone).
  void Apply(ImageView<float> image) const;
  // The conversion as a 3 x 3 matrix (row-major), for a linear one; none for a curve.
  std::optional<std::array<float, 9>> Matrix() const;

 private:
  friend class ColorConfig;
  std::shared_ptr<const void> cpu_;  // OCIO::CPUProcessor
};

// The colour space of an input image, for converting it to the working space: `given` (a
// --plate-space / --env-space option) where set; else an EXR's own oiio:ColorSpace where the
// config knows it; else the working space for EXR and other float files, and kLinearRec709
// for the rest (Radiance .hdr is linear Rec.709; 8- and 16-bit files are sRGB-decoded as they
// are read, core/image_io.h LoadImage).
std::string InputColorSpace(const std::string& given, bool exr, const std::string& file_space);

struct Chromaticities {
  std::array<float, 2> red, green, blue, white;  // CIE 1931 xy
};

class ColorConfig {
 public:
  // The process's config (from CurrentColorSettings()), loaded once; Error naming the file when
  // it cannot be read.
  static const ColorConfig& Current();
  // `path` empty: $OCIO, else vbl's shipped config.
  explicit ColorConfig(const std::string& path, const std::string& working = "");
  ~ColorConfig();

  const std::string& source() const { return source_; }  // the config file
  const std::string& working() const { return working_; }
  // The config's name for `name` (a space, an alias or a role); Error listing the spaces.
  std::string Resolve(const std::string& name, const std::string& what = "colour space") const;
  bool IsData(const std::string& space) const;
  std::vector<std::string> Spaces() const;

  // from -> to, by names the config knows, or kLinearRec709 / kSrgbRec709.
  ColorConversion Conversion(const std::string& from, const std::string& to) const;
  // `from` shown on a display through a view (empty: the settings', else the config's defaults):
  // display-referred code values in [0, 1].
  ColorConversion ToDisplay(const std::string& from, const std::string& display = "", const std::string& view = "") const;
  std::string DefaultDisplay() const;
  std::string DefaultView(const std::string& display) const;

  // The CIE xy of a linear space's primaries and white, measured through the config (via its
  // aces_interchange role); none where the config has no such role or the space is data.
  std::optional<Chromaticities> ChromaticitiesOf(const std::string& space) const;
  // The Color Interop Forum's ID for what the space is, where it is one of them
  // ("lin_rec709_scene", "lin_ap1_scene", "lin_ap0_scene", "data"), else empty.
  std::string InteropId(const std::string& space) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string source_, working_;
};

// vbl's own config: share/vbl/ocio/config.ocio beside the executables' bin/, else the source tree's.
std::string ShippedOcioConfig();

}  // namespace vbl
