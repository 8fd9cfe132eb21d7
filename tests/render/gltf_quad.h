// A glTF 2.0 test asset: a 2 x 2 m quad in the z = 0 plane facing +Z, upright (glTF's texture
// coordinates (0, 0) at its top-left corner, (1, 1) at its bottom-right, as an image is laid
// on it), with one metallic-roughness material and its textures as PNG files beside it.
#pragma once

#include <fmt/format.h>

#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "core/image_io.h"

namespace vbl::render::gltf_test {

struct QuadTexture {
  int size = 0;  // 0: none
  std::vector<unsigned char> rgb;  // size x size x 3 codes, the image's first row first
};

struct QuadAsset {
  float base_color[3] = {1, 1, 1};
  float metallic = 0, roughness = 1;
  float emissive[3] = {0, 0, 0};
  QuadTexture base_color_texture, emissive_texture, normal_texture;
  std::string missing_texture;            // a base colour texture URI that does not exist
  std::string extensions_used, extensions_required;  // JSON arrays' contents, e.g. "\"EXT_x\""
};

// A texture of one colour with a square of another in its top-left quarter.
inline QuadTexture MarkerTexture(int size, std::array<unsigned char, 3> fill, std::array<unsigned char, 3> marker) {
  QuadTexture t{size, std::vector<unsigned char>(std::size_t(size) * size * 3)};
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      for (int c = 0; c < 3; ++c)
        t.rgb[(std::size_t(y) * size + x) * 3 + c] = x < size / 2 && y < size / 2 ? marker[c] : fill[c];
  return t;
}

inline QuadTexture ConstantTexture(int size, std::array<unsigned char, 3> value) { return MarkerTexture(size, value, value); }

// Writes <folder>/<name>.gltf, .bin and the PNGs; returns the .gltf path.
inline std::string WriteQuadGltf(const std::string& folder, const std::string& name, const QuadAsset& a) {
  const float positions[] = {-1, 1, 0, 1, 1, 0, 1, -1, 0, -1, -1, 0};
  const float normals[] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  const float uvs[] = {0, 0, 1, 0, 1, 1, 0, 1};
  const std::uint16_t indices[] = {0, 3, 2, 0, 2, 1};  // counter-clockwise seen from +Z
  std::string bin;
  bin.append(reinterpret_cast<const char*>(positions), sizeof positions);
  bin.append(reinterpret_cast<const char*>(normals), sizeof normals);
  bin.append(reinterpret_cast<const char*>(uvs), sizeof uvs);
  bin.append(reinterpret_cast<const char*>(indices), sizeof indices);
  std::ofstream(folder + "/" + name + ".bin", std::ios::binary) << bin;
  std::vector<std::string> images, textures;
  auto texture = [&](const QuadTexture& t, const std::string& role) -> std::string {
    if (t.size == 0) return "";
    const std::string file = name + "_" + role + ".png";
    WriteImage8(folder + "/" + file, t.size, t.size, 3, t.rgb);
    images.push_back(fmt::format(R"({{"uri": "{}"}})", file));
    textures.push_back(fmt::format(R"({{"source": {}}})", images.size() - 1));
    return std::to_string(textures.size() - 1);
  };
  std::string pbr = fmt::format(R"("baseColorFactor": [{}, {}, {}, 1], "metallicFactor": {}, "roughnessFactor": {})",
                                a.base_color[0], a.base_color[1], a.base_color[2], a.metallic, a.roughness);
  if (const std::string t = texture(a.base_color_texture, "base"); !t.empty()) pbr += R"(, "baseColorTexture": {"index": )" + t + "}";
  if (!a.missing_texture.empty()) {
    images.push_back(fmt::format(R"({{"uri": "{}"}})", a.missing_texture));
    textures.push_back(fmt::format(R"({{"source": {}}})", images.size() - 1));
    pbr += fmt::format(R"(, "baseColorTexture": {{"index": {}}})", textures.size() - 1);
  }
  std::string material = "\"pbrMetallicRoughness\": {" + pbr + "}";
  material += fmt::format(R"(, "emissiveFactor": [{}, {}, {}])", a.emissive[0], a.emissive[1], a.emissive[2]);
  if (const std::string t = texture(a.emissive_texture, "emissive"); !t.empty()) material += R"(, "emissiveTexture": {"index": )" + t + "}";
  if (const std::string t = texture(a.normal_texture, "normal"); !t.empty()) material += R"(, "normalTexture": {"index": )" + t + "}";
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& e : v) s += (s.empty() ? "" : ", ") + e;
    return s;
  };
  std::string extensions;
  if (!a.extensions_used.empty()) extensions += ", \"extensionsUsed\": [" + a.extensions_used + "]";
  if (!a.extensions_required.empty()) extensions += ", \"extensionsRequired\": [" + a.extensions_required + "]";
  const std::string json = fmt::format(R"({{
  "asset": {{"version": "2.0"}}{},
  "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}}, "indices": 3, "material": 0}}]}}],
  "materials": [{{"name": "quad", {}}}],
  "textures": [{}], "images": [{}],
  "buffers": [{{"uri": "{}.bin", "byteLength": {}}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 48}},
                  {{"buffer": 0, "byteOffset": 96, "byteLength": 32}}, {{"buffer": 0, "byteOffset": 128, "byteLength": 12}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"}},
    {{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}},
    {{"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}}]
}})",
                                       extensions, material, join(textures), join(images), name, bin.size());
  const std::string path = folder + "/" + name + ".gltf";
  std::ofstream(path) << json;
  return path;
}

}  // namespace vbl::render::gltf_test
