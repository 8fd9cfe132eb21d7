#include "render/texture.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/error.h"

namespace vbl::render {

float SrgbToLinear(float v) { return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f); }
float LinearToSrgb(float v) { return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f; }

namespace {

int Wrap(int i, int n, TextureWrap mode) {
  switch (mode) {
    case TextureWrap::kClamp: return std::clamp(i, 0, n - 1);
    case TextureWrap::kMirror: {
      const int period = 2 * n;
      int k = i % period;
      if (k < 0) k += period;
      return k < n ? k : period - 1 - k;
    }
    case TextureWrap::kRepeat: break;
  }
  const int k = i % n;
  return k < 0 ? k + n : k;
}

std::uint8_t Quantize(float v) { return std::uint8_t(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f); }

// sRGB's encoding of a linear value to 8 bits, by a binary search of the decoding table (the
// code whose decoded value is nearest: exact where the level averages came from codes).
std::uint8_t EncodeSrgb(const float* decode, float v) {
  int lo = 0, hi = 255;
  while (lo < hi) {  // the first code whose value is >= v
    const int mid = (lo + hi) / 2;
    if (decode[mid] < v) lo = mid + 1; else hi = mid;
  }
  if (lo > 0 && v - decode[lo - 1] < decode[lo] - v) --lo;
  return std::uint8_t(lo);
}

}  // namespace

Texture::Texture(ImageView<const float> pixels, TextureEncoding encoding, bool eight_bit, std::string name)
    : channels_(std::min(pixels.channels(), 4)), encoding_(encoding), eight_bit_(eight_bit), name_(std::move(name)) {
  if (pixels.empty() || channels_ < 1) Fail("{}: an empty texture", name_);
  for (int k = 0; k < 256; ++k) decode_[k] = encoding == TextureEncoding::kSrgb ? SrgbToLinear(k / 255.0f) : k / 255.0f;
  // Level 0, and each next level the average of 2 x 2 texels in linear values (an odd edge
  // folds its last column or row into the one before: no texel is lost or counted twice in a
  // level's mean).
  std::vector<float> linear(std::size_t(pixels.width()) * pixels.height() * channels_);
  const bool srgb = encoding == TextureEncoding::kSrgb;
  tbb::parallel_for(0, pixels.height(), [&](int y) {
    for (int x = 0; x < pixels.width(); ++x)
      for (int c = 0; c < channels_; ++c) {
        float v = pixels.Pixel(x, y)[c];
        const bool colour = srgb && c < 3;
        if (eight_bit) {
          const std::uint8_t code = Quantize(v);
          v = colour ? decode_[code] : float(code) / 255.0f;
        } else if (colour) {
          v = SrgbToLinear(v);
        }
        linear[(std::size_t(y) * pixels.width() + x) * channels_ + c] = v;
      }
  });
  int w = pixels.width(), h = pixels.height();
  while (true) {
    Level l;
    l.w = w, l.h = h;
    if (eight_bit) {
      l.u8.resize(linear.size());
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, linear.size(), 1 << 16), [&](const auto& r) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
          const bool colour = srgb && int(i % std::size_t(channels_)) < 3;
          l.u8[i] = colour ? EncodeSrgb(decode_, linear[i]) : Quantize(linear[i]);
        }
      });
    } else {
      l.f32 = linear;
    }
    levels_.push_back(std::move(l));
    if (w == 1 && h == 1) break;
    const int nw = std::max(1, w / 2), nh = std::max(1, h / 2);
    std::vector<float> next(std::size_t(nw) * nh * channels_, 0.0f);
    // Each texel of the next level averages its 2 x 2 (an odd edge's last column or row joins
    // the texel before it).
    tbb::parallel_for(0, nh, [&](int ny) {
      const int y0 = 2 * ny, y1 = ny == nh - 1 ? h : std::min(h, 2 * ny + 2);
      for (int nx = 0; nx < nw; ++nx) {
        const int x0 = 2 * nx, x1 = nx == nw - 1 ? w : std::min(w, 2 * nx + 2);
        float* out = &next[(std::size_t(ny) * nw + nx) * channels_];
        for (int y = y0; y < y1; ++y)
          for (int x = x0; x < x1; ++x)
            for (int c = 0; c < channels_; ++c) out[c] += linear[(std::size_t(y) * w + x) * channels_ + c];
        const float n = float((y1 - y0) * (x1 - x0));
        for (int c = 0; c < channels_; ++c) out[c] /= n;
      }
    });
    linear.swap(next);
    w = nw, h = nh;
  }
}

std::size_t Texture::bytes() const {
  std::size_t n = 0;
  for (const Level& l : levels_) n += l.u8.size() + l.f32.size() * sizeof(float);
  return n;
}

void Texture::Texel(const Level& l, int x, int y, float out[4]) const {
  const std::size_t o = (std::size_t(y) * std::size_t(l.w) + std::size_t(x)) * std::size_t(channels_);
  for (int c = 0; c < channels_; ++c) {
    if (!eight_bit_) {
      out[c] = l.f32[o + std::size_t(c)];
    } else {
      const std::uint8_t code = l.u8[o + std::size_t(c)];
      out[c] = c < 3 ? decode_[code] : code / 255.0f;  // alpha is never sRGB-coded
    }
  }
}

void Texture::Bilinear(const Level& l, float x, float y, const TextureSampler& s, bool linear, float out[4]) const {
  if (!linear) {
    Texel(l, Wrap(int(std::floor(x)), l.w, s.wrap_s), Wrap(int(std::floor(y)), l.h, s.wrap_t), out);
    return;
  }
  const float fx = std::floor(x - 0.5f), fy = std::floor(y - 0.5f);
  const float ax = x - 0.5f - fx, ay = y - 0.5f - fy;
  const int x0 = Wrap(int(fx), l.w, s.wrap_s), x1 = Wrap(int(fx) + 1, l.w, s.wrap_s);
  const int y0 = Wrap(int(fy), l.h, s.wrap_t), y1 = Wrap(int(fy) + 1, l.h, s.wrap_t);
  float a[4], b[4], c[4], d[4];
  Texel(l, x0, y0, a);
  Texel(l, x1, y0, b);
  Texel(l, x0, y1, c);
  Texel(l, x1, y1, d);
  for (int k = 0; k < channels_; ++k)
    out[k] = (a[k] * (1 - ax) + b[k] * ax) * (1 - ay) + (c[k] * (1 - ax) + d[k] * ax) * ay;
}

void Texture::Sample(TexCoord uv, float lod, const TextureSampler& s, float out[4]) const {
  out[0] = out[1] = out[2] = 0.0f;
  out[3] = 1.0f;
  float u = uv.u, v = 1.0f - uv.v;  // v from the image's top row
  if (!std::isfinite(u) || !std::isfinite(v)) u = v = 0;
  if (!std::isfinite(lod)) lod = 0;
  if (lod <= 0 || !s.mipmaps) {
    const Level& l = levels_.front();
    Bilinear(l, u * float(l.w), v * float(l.h), s, lod <= 0 ? s.linear_mag : s.linear_min, out);
    if (channels_ == 1) out[1] = out[2] = out[0];
    return;
  }
  const float top = float(levels_.size() - 1);
  lod = std::min(lod, top);
  const int l0 = int(lod);
  const float t = lod - float(l0);
  const Level& a = levels_[std::size_t(l0)];
  Bilinear(a, u * float(a.w), v * float(a.h), s, s.linear_min, out);
  if (t > 0 && l0 + 1 < int(levels_.size())) {
    const Level& b = levels_[std::size_t(l0) + 1];
    float o2[4] = {0, 0, 0, 1};
    Bilinear(b, u * float(b.w), v * float(b.h), s, s.linear_min, o2);
    for (int k = 0; k < channels_; ++k) out[k] = out[k] * (1 - t) + o2[k] * t;
  }
  if (channels_ == 1) out[1] = out[2] = out[0];
}

}  // namespace vbl::render
