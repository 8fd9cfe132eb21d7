// A mesh's materials as its asset authored them (glTF 2.0 metallic-roughness: factors times
// textures) and their value at a surface point: the BSDF's parameters (render/bsdf.h
// MaterialKind::kGltf), the shading normal after the normal map, the emitted radiance and the
// occlusion weight.
//   base colour  = factor x texture (sRGB-coded RGB, linear here; alpha not used: opaque), in
//                  the working space
//   roughness    = factor x texture G,  metallic = factor x texture B  (glTF's channels)
//   normal       = normalize(T x + B y + N z), (x, y, z) = (2 rgb - 1) (scale, scale, 1),
//                  B = cross(N, T) w (the tangent's sign)
//   emission     = factor x texture (sRGB) x KHR_materials_emissive_strength
//   occlusion    = 1 + strength (texture R - 1), applied to the light reflected (the glTF
//                  specification's rule); "occlusion": false in the scene file turns it off.
// Textures are read at the level of detail of the camera ray's cone (Akenine-Moller et al.
// 2019, "Texture level of detail strategies for real-time ray tracing"): the cone's width at
// the hit over the cosine to the triangle, in the triangle's texture-space scale, one level
// finer (trilinear filtering's tent is two texels wide).
#pragma once

#include <array>
#include <memory>
#include <string>

#include "render/bsdf.h"
#include "render/texture.h"

namespace vbl::render {

struct TextureRef {
  std::shared_ptr<const Texture> texture;
  TextureSampler sampler;
  explicit operator bool() const { return texture != nullptr; }
};

struct SurfaceMaterial {
  std::string name;
  Vec3 base_color{1, 1, 1};
  float metallic = 1, roughness = 1;  // glTF's factors (perceptual roughness)
  Vec3 emissive{0, 0, 0};             // factor x strength
  float normal_scale = 1, occlusion_strength = 1;
  bool apply_occlusion = true;
  // glTF's colours (factors and sRGB textures) are Rec.709; this takes them into the working
  // space where that is another (core/color_space.h), row-major.
  bool convert_color = false;
  std::array<float, 9> to_working{1, 0, 0, 0, 1, 0, 0, 0, 1};
  TextureRef base_color_map, metallic_roughness_map, normal_map, emissive_map, occlusion_map;
};

// The surface's frame at a point: the interpolated normal (facing the viewer), the tangent toward
// +u and its bitangent sign, and the geometric normal.
struct SurfaceFrame {
  Vec3 normal, tangent, geometric;
  float sign = 1;
  bool bend = true;  // false: the normal map is not applied (a point seen from behind)
};

struct SurfaceSample {
  Material material;
  Vec3 normal;    // the shading normal
  Vec3 emission;  // radiance emitted toward the viewer
};

// log2 of the camera cone's footprint in texture coordinates at a hit: `width` the cone's width
// there (distance x spread angle), `cos` between the ray and the triangle's normal, and the
// triangle's areas (doubled) in texture coordinates and in the world.
float FootprintLog2(float width, float cos, float uv_area2, float world_area2);

// The material at a point with texture coordinates uv, the footprint FootprintLog2 gave, seen
// along -wo.
SurfaceSample ResolveSurface(const SurfaceMaterial& s, TexCoord uv, float footprint_log2, const SurfaceFrame& f, Vec3 wo);

}  // namespace vbl::render
