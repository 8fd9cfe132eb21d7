// Reading a mesh file (glTF, OBJ, PLY, FBX, ...) through assimp without letting a damaged file
// take the process down. Assimp 5.2 runs its post-processing on unvalidated data (a PLY face
// index out of range crashes JoinIdenticalVertices) and asserts inside its triangulation on a
// truncated PLY (an abort no validation prevents), so the import runs in a child process: it
// validates (aiProcess_ValidateDataStructure), checks every index, and sends the triangles, their
// texture coordinates, tangents and materials back through a pipe. A child that crashes, runs
// out of its memory ceiling or its time is one line naming the file, never the renderer's death.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/isolated_child.h"

namespace vbl::render {

// A texture a material names: a file (relative to the mesh file) or an image embedded in it
// (.glb), with its glTF sampler.
struct ImportedTexture {
  std::string path;       // as the file gives it; empty: no texture
  int embedded = -1;      // index into ImportedMesh::embedded, or -1
  int uv_set = 0;         // TEXCOORD_n
  int wrap_s = 0, wrap_t = 0;     // aiTextureMapMode: 0 wrap, 1 clamp, 3 mirror
  int mag_filter = 0, min_filter = 0;  // glTF's codes (9728 nearest, 9729 linear, 9984..9987), 0: unset
  bool present() const { return !path.empty(); }
};

// A glTF 2.0 metallic-roughness material as assimp reads it (factors and textures).
struct ImportedMaterial {
  std::string name;
  bool pbr = false;  // the file gave metallic-roughness values (glTF, FBX's PBR materials)
  float base_color[4] = {1, 1, 1, 1};
  float metallic = 1, roughness = 1;
  float emissive[3] = {0, 0, 0};
  float emissive_strength = 1;  // KHR_materials_emissive_strength
  float normal_scale = 1, occlusion_strength = 1;
  std::string alpha_mode = "OPAQUE";
  ImportedTexture base_color_texture, metallic_roughness_texture, normal_texture, emissive_texture, occlusion_texture;
};

// An image held inside the mesh file: encoded bytes (format_hint "png", "jpg", ...) or, where
// assimp decoded it, width x height BGRA8 texels.
struct EmbeddedImage {
  std::string format_hint;
  int width = 0, height = 0;  // height 0: `bytes` is an encoded file
  std::string bytes;
};

struct ImportedMesh {
  std::vector<float> positions;  // x, y, z per vertex, as in the file (all of its meshes, transforms applied)
  std::vector<float> normals;    // the file's or generated (smooth), per vertex
  std::vector<std::uint32_t> indices;  // 3 per triangle, each < the vertex count
  // Per vertex: the first texture coordinates (u, v; assimp's bottom-left origin), and the
  // tangent toward +u with the bitangent's sign (x, y, z, w: the file's or generated from the
  // coordinates). Empty where no mesh of the file has texture coordinates.
  std::vector<float> uvs, tangents;
  std::vector<std::uint32_t> triangle_materials;  // per triangle: an index into materials
  std::vector<ImportedMaterial> materials;
  std::vector<EmbeddedImage> embedded;
};

// The child's limits (core/isolated_child.h): by default 5 s + 2 s per MiB of file (assimp reads
// tens of MB/s, and loops for ever on some damaged headers: a PLY whose header ends
// "end_heade7", found by fuzz/mesh_fuzz) and max(2 GiB, 64 x the file) of memory.
using MeshImportLimits = ChildLimits;

// Throws vbl::Error "<path>: ..." for an unreadable, damaged or unsupported file.
ImportedMesh ImportMesh(const std::string& path, const MeshImportLimits& limits = {});

}  // namespace vbl::render
