#include "render/surface.h"

#include <algorithm>
#include <cmath>

namespace vbl::render {
namespace {

// The texture's value at uv, or `fallback` (RGBA) where the material has none.
void Lookup(const TextureRef& t, TexCoord uv, float footprint_log2, float out[4]) {
  out[0] = out[1] = out[2] = out[3] = 1.0f;
  if (!t) return;
  // The footprint in level-0 texels of this texture (its geometric mean size).
  const float lod = footprint_log2 + 0.5f * std::log2(float(t.texture->width()) * float(t.texture->height()));
  t.texture->Sample(uv, lod, t.sampler, out);
}

Vec3 ToWorking(const SurfaceMaterial& s, Vec3 c) {
  const std::array<float, 9>& m = s.to_working;
  return {m[0] * c.x + m[1] * c.y + m[2] * c.z, m[3] * c.x + m[4] * c.y + m[5] * c.z, m[6] * c.x + m[7] * c.y + m[8] * c.z};
}

}  // namespace

float FootprintLog2(float width, float cos, float uv_area2, float world_area2) {
  if (!(uv_area2 > 0) || !(world_area2 > 0) || !(width > 0)) return -30.0f;  // no footprint: the finest level
  // Less one level: the bilinear tent spans two texels, so texels half the cone's width make a
  // filter as wide as the pixel's box (the cone's own width read one level finer; with it the
  // helmet's emissive details came out blurrier than Cycles' supersampled 1024 spp).
  return 0.5f * std::log2(uv_area2 / world_area2) + std::log2(width / std::max(std::fabs(cos), 1e-3f)) - 1.0f;
}

SurfaceSample ResolveSurface(const SurfaceMaterial& s, TexCoord uv, float footprint_log2, const SurfaceFrame& f, Vec3 wo) {
  SurfaceSample out;
  float t[4];
  Lookup(s.base_color_map, uv, footprint_log2, t);
  Material& m = out.material;
  m.kind = MaterialKind::kGltf;
  Vec3 base{s.base_color.x * t[0], s.base_color.y * t[1], s.base_color.z * t[2]};
  if (s.convert_color) base = ToWorking(s, base);
  m.kd = {std::clamp(base.x, 0.0f, 1.0f), std::clamp(base.y, 0.0f, 1.0f), std::clamp(base.z, 0.0f, 1.0f)};
  Lookup(s.metallic_roughness_map, uv, footprint_log2, t);
  m.roughness = GltfAlpha(std::clamp(s.roughness * t[1], 0.0f, 1.0f));
  m.metallic = std::clamp(s.metallic * t[2], 0.0f, 1.0f);
  if (s.apply_occlusion && s.occlusion_map) {
    Lookup(s.occlusion_map, uv, footprint_log2, t);
    m.occlusion = std::clamp(1.0f + s.occlusion_strength * (t[0] - 1.0f), 0.0f, 1.0f);
  }
  out.emission = s.emissive;
  if (s.emissive_map && (s.emissive.x > 0 || s.emissive.y > 0 || s.emissive.z > 0)) {
    Lookup(s.emissive_map, uv, footprint_log2, t);
    out.emission = s.emissive * Vec3{t[0], t[1], t[2]};
  }
  if (s.convert_color) out.emission = ToWorking(s, out.emission);
  out.normal = f.normal;
  if (s.normal_map && f.bend) {
    Lookup(s.normal_map, uv, footprint_log2, t);
    // The tangent made orthogonal to the normal (interpolation bends them apart); a point
    // without one gets an arbitrary frame (its normal map then turns the wrong way: said at load).
    Vec3 tangent = f.tangent - f.normal * Dot(f.normal, f.tangent);
    if (!(Dot(tangent, tangent) > 1e-12f)) tangent = Frame(f.normal).t;
    tangent = Normalize(tangent);
    const Vec3 bitangent = Cross(f.normal, tangent) * f.sign;
    const float x = (2 * t[0] - 1) * s.normal_scale, y = (2 * t[1] - 1) * s.normal_scale, z = 2 * t[2] - 1;
    const Vec3 n = Normalize(tangent * x + bitangent * y + f.normal * z);
    // A bent normal that faces away from the viewer would make the point black: kept unbent.
    if (std::isfinite(n.x) && Dot(n, wo) > 1e-3f) out.normal = n;
  }
  return out;
}

}  // namespace vbl::render
