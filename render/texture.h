// Textures for materials: an image and its mip chain (box-filtered 2 x 2 levels down to 1 x 1),
// looked up bilinearly in each level and linearly between levels at a level of detail the
// caller gives (trilinear, as OpenGL's LINEAR_MIPMAP_LINEAR; the glTF sampler's filters and
// wrap modes). 8-bit images keep 8 bits a channel (a 2048^2 RGB map is 16 MiB with its chain,
// not 64), decoded through a table: sRGB-coded colour (base colour, emissive) to linear, data
// (normals, metal-roughness, occlusion) by /255; others are float.
// Texture coordinates are assimp's: origin at the image's bottom-left, v up, so v = 1 is the
// image's first row, where glTF's (top-left origin) v = 0 is.
// Why not OpenImageIO's TextureSystem: bench_render's texture rows measure it per lookup
// against this one (docs/benchmarks.md), and this one is plain data a GPU back end can share.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/math.h"

namespace vbl::render {

enum class TextureWrap : std::uint8_t { kRepeat, kClamp, kMirror };

struct TextureSampler {
  TextureWrap wrap_s = TextureWrap::kRepeat, wrap_t = TextureWrap::kRepeat;
  bool linear_mag = true;   // magnification: bilinear, else nearest
  bool linear_min = true;   // minification within a level: bilinear, else nearest
  bool mipmaps = true;      // minification across levels (trilinear), else level 0 only
};

struct TexCoord {
  float u = 0, v = 0;
};

enum class TextureEncoding : std::uint8_t { kLinear, kSrgb };

class Texture {
 public:
  // From an image's stored values (1 to 4 channels, 8-bit sources in [0, 1]); eight_bit keeps
  // 8 bits a channel (values rounded to n / 255).
  Texture(ImageView<const float> pixels, TextureEncoding encoding, bool eight_bit, std::string name);

  // The filtered value at uv with the footprint's level of detail `lod` (log2 of its width in
  // level-0 texels; <= 0 magnifies): RGBA, linear, a missing channel 0 (alpha 1).
  void Sample(TexCoord uv, float lod, const TextureSampler& s, float out[4]) const;

  int width() const { return levels_.front().w; }
  int height() const { return levels_.front().h; }
  int channels() const { return channels_; }
  int levels() const { return int(levels_.size()); }
  std::size_t bytes() const;
  TextureEncoding encoding() const { return encoding_; }
  const std::string& name() const { return name_; }

 private:
  struct Level {
    int w = 0, h = 0;
    std::vector<std::uint8_t> u8;  // eight-bit textures
    std::vector<float> f32;        // the others
  };
  void Bilinear(const Level& l, float x, float y, const TextureSampler& s, bool linear, float out[4]) const;
  void Texel(const Level& l, int x, int y, float out[4]) const;

  std::vector<Level> levels_;
  int channels_ = 0;
  TextureEncoding encoding_;
  bool eight_bit_;
  float decode_[256];  // an 8-bit code's linear value
  std::string name_;
};

// sRGB's transfer functions (IEC 61966-2-1).
float SrgbToLinear(float v);
float LinearToSrgb(float v);

}  // namespace vbl::render
