#include "render/mesh_import.h"

#include <assimp/GltfMaterial.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "core/error.h"

namespace vbl::render {
namespace {

using nlohmann::json;

void AppendString(std::string* out, const std::string& s) {
  const std::uint64_t n = s.size();
  AppendBytes(out, &n);
  out->append(s);
}

bool TakeString(ByteReader& in, const std::string& bytes, std::string* s) {
  std::uint64_t n = 0;
  if (!in.Take(&n) || n > in.left() || n > bytes.size()) return false;
  s->resize(n);
  return in.Take(s->data(), n);
}

// The texture of `type` (slot 0) with its glTF sampler; an embedded one ("*N" or a name assimp
// resolves) by its index among the scene's textures.
ImportedTexture ReadTexture(const aiScene* s, const aiMaterial* m, aiTextureType type, unsigned index = 0) {
  ImportedTexture t;
  aiString path;
  if (m->GetTextureCount(type) <= index || m->GetTexture(type, index, &path) != AI_SUCCESS) return t;
  t.path = path.C_Str();
  if (t.path.empty()) return t;
  if (const aiTexture* e = s->GetEmbeddedTexture(path.C_Str())) {
    for (unsigned k = 0; k < s->mNumTextures; ++k)
      if (s->mTextures[k] == e) t.embedded = int(k);
  }
  int v = 0;
  if (m->Get(AI_MATKEY_UVWSRC(type, index), v) == AI_SUCCESS) t.uv_set = v;
  aiTextureMapMode mode;
  if (m->Get(AI_MATKEY_MAPPINGMODE_U(type, index), mode) == AI_SUCCESS) t.wrap_s = int(mode);
  if (m->Get(AI_MATKEY_MAPPINGMODE_V(type, index), mode) == AI_SUCCESS) t.wrap_t = int(mode);
  if (m->Get(AI_MATKEY_GLTF_MAPPINGFILTER_MAG(type, index), v) == AI_SUCCESS) t.mag_filter = v;
  if (m->Get(AI_MATKEY_GLTF_MAPPINGFILTER_MIN(type, index), v) == AI_SUCCESS) t.min_filter = v;
  return t;
}

ImportedMaterial ReadMaterial(const aiScene* s, const aiMaterial* m) {
  ImportedMaterial out;
  aiString name;
  if (m->Get(AI_MATKEY_NAME, name) == AI_SUCCESS) out.name = name.C_Str();
  aiColor4D c;
  float f = 0;
  if (m->Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS) {
    out.pbr = true;
    out.base_color[0] = c.r, out.base_color[1] = c.g, out.base_color[2] = c.b, out.base_color[3] = c.a;
  } else if (m->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS) {
    out.base_color[0] = c.r, out.base_color[1] = c.g, out.base_color[2] = c.b;
  }
  if (m->Get(AI_MATKEY_METALLIC_FACTOR, f) == AI_SUCCESS) out.pbr = true, out.metallic = f;
  if (m->Get(AI_MATKEY_ROUGHNESS_FACTOR, f) == AI_SUCCESS) out.pbr = true, out.roughness = f;
  aiColor3D e;
  if (m->Get(AI_MATKEY_COLOR_EMISSIVE, e) == AI_SUCCESS) out.emissive[0] = e.r, out.emissive[1] = e.g, out.emissive[2] = e.b;
  if (m->Get(AI_MATKEY_EMISSIVE_INTENSITY, f) == AI_SUCCESS) out.emissive_strength = f;
  if (m->Get(AI_MATKEY_GLTF_TEXTURE_SCALE(aiTextureType_NORMALS, 0), f) == AI_SUCCESS) out.normal_scale = f;
  if (m->Get(AI_MATKEY_GLTF_TEXTURE_STRENGTH(aiTextureType_LIGHTMAP, 0), f) == AI_SUCCESS) out.occlusion_strength = f;
  aiString alpha;
  if (m->Get(AI_MATKEY_GLTF_ALPHAMODE, alpha) == AI_SUCCESS) out.alpha_mode = alpha.C_Str();
  out.base_color_texture = ReadTexture(s, m, aiTextureType_BASE_COLOR);
  if (!out.base_color_texture.present()) out.base_color_texture = ReadTexture(s, m, aiTextureType_DIFFUSE);
  // glTF's metallic-roughness texture (assimp 5.2 files it as UNKNOWN slot 0).
  out.metallic_roughness_texture = ReadTexture(s, m, AI_MATKEY_GLTF_PBRMETALLICROUGHNESS_METALLICROUGHNESS_TEXTURE);
  out.normal_texture = ReadTexture(s, m, aiTextureType_NORMALS);
  out.emissive_texture = ReadTexture(s, m, aiTextureType_EMISSIVE);
  out.occlusion_texture = ReadTexture(s, m, aiTextureType_LIGHTMAP);  // glTF's occlusion
  return out;
}

json TextureJson(const ImportedTexture& t) {
  return {{"path", t.path}, {"embedded", t.embedded}, {"uv", t.uv_set}, {"ws", t.wrap_s},
          {"wt", t.wrap_t}, {"mag", t.mag_filter}, {"min", t.min_filter}};
}
ImportedTexture TextureFromJson(const json& j) {
  ImportedTexture t;
  t.path = j.at("path");
  t.embedded = j.at("embedded");
  t.uv_set = j.at("uv");
  t.wrap_s = j.at("ws");
  t.wrap_t = j.at("wt");
  t.mag_filter = j.at("mag");
  t.min_filter = j.at("min");
  return t;
}

json MaterialJson(const ImportedMaterial& m) {
  return {{"name", m.name},
          {"pbr", m.pbr},
          {"base", std::vector<float>(m.base_color, m.base_color + 4)},
          {"metallic", m.metallic},
          {"roughness", m.roughness},
          {"emissive", std::vector<float>(m.emissive, m.emissive + 3)},
          {"emissive_strength", m.emissive_strength},
          {"normal_scale", m.normal_scale},
          {"occlusion_strength", m.occlusion_strength},
          {"alpha_mode", m.alpha_mode},
          {"textures", {TextureJson(m.base_color_texture), TextureJson(m.metallic_roughness_texture),
                        TextureJson(m.normal_texture), TextureJson(m.emissive_texture), TextureJson(m.occlusion_texture)}}};
}
ImportedMaterial MaterialFromJson(const json& j) {
  ImportedMaterial m;
  m.name = j.at("name");
  m.pbr = j.at("pbr");
  const std::vector<float> base = j.at("base"), emissive = j.at("emissive");
  for (int k = 0; k < 4 && k < int(base.size()); ++k) m.base_color[k] = base[std::size_t(k)];
  for (int k = 0; k < 3 && k < int(emissive.size()); ++k) m.emissive[k] = emissive[std::size_t(k)];
  m.metallic = j.at("metallic");
  m.roughness = j.at("roughness");
  m.emissive_strength = j.at("emissive_strength");
  m.normal_scale = j.at("normal_scale");
  m.occlusion_strength = j.at("occlusion_strength");
  m.alpha_mode = j.at("alpha_mode");
  const json& t = j.at("textures");
  m.base_color_texture = TextureFromJson(t.at(0));
  m.metallic_roughness_texture = TextureFromJson(t.at(1));
  m.normal_texture = TextureFromJson(t.at(2));
  m.emissive_texture = TextureFromJson(t.at(3));
  m.occlusion_texture = TextureFromJson(t.at(4));
  return m;
}

// In the child: import, validate, flatten. Returns the error text, empty on success.
std::string ImportInChild(const std::string& path, ImportedMesh* out) {
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(path, aiProcess_ValidateDataStructure | aiProcess_Triangulate |
                                                 aiProcess_JoinIdenticalVertices | aiProcess_GenSmoothNormals |
                                                 aiProcess_CalcTangentSpace | aiProcess_PreTransformVertices);
  if (!s) return fmt::format("cannot read a mesh: {}", importer.GetErrorString());
  if (!s->HasMeshes()) return "the file holds no mesh";
  bool any_uvs = false;
  for (unsigned k = 0; k < s->mNumMeshes; ++k) any_uvs = any_uvs || s->mMeshes[k]->HasTextureCoords(0);
  std::vector<int> material_slot(s->mNumMaterials, -1);  // the file's material -> out->materials
  for (unsigned k = 0; k < s->mNumMeshes; ++k) {
    const aiMesh* a = s->mMeshes[k];
    if (!a->mVertices) return fmt::format("mesh {} has no vertex positions", k);
    if (a->mMaterialIndex >= s->mNumMaterials) return fmt::format("mesh {}: material {} does not exist", k, a->mMaterialIndex);
    int& slot = material_slot[a->mMaterialIndex];
    if (slot < 0) {
      slot = int(out->materials.size());
      out->materials.push_back(ReadMaterial(s, s->mMaterials[a->mMaterialIndex]));
    }
    const std::uint32_t base = std::uint32_t(out->positions.size() / 3);
    const bool uvs = a->HasTextureCoords(0), tangents = uvs && a->HasTangentsAndBitangents();
    for (unsigned i = 0; i < a->mNumVertices; ++i) {
      out->positions.insert(out->positions.end(), {a->mVertices[i].x, a->mVertices[i].y, a->mVertices[i].z});
      const aiVector3D n = a->HasNormals() ? a->mNormals[i] : aiVector3D(0, 1, 0);
      out->normals.insert(out->normals.end(), {n.x, n.y, n.z});
      if (!any_uvs) continue;
      const aiVector3D uv = uvs ? a->mTextureCoords[0][i] : aiVector3D(0, 0, 0);
      out->uvs.insert(out->uvs.end(), {uv.x, uv.y});
      if (tangents) {
        // The bitangent's sign: glTF's w (assimp keeps B = cross(N, T) w), or, where assimp
        // generated the frame, the orientation of its B against cross(N, T).
        const aiVector3D t = a->mTangents[i], b = a->mBitangents[i];
        const float w = ((n ^ t) * b) < 0 ? -1.0f : 1.0f;
        out->tangents.insert(out->tangents.end(), {t.x, t.y, t.z, w});
      } else {
        out->tangents.insert(out->tangents.end(), {0, 0, 0, 1});  // none: the renderer builds one
      }
    }
    for (unsigned f = 0; f < a->mNumFaces; ++f) {
      const aiFace& face = a->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      for (int c = 0; c < 3; ++c) {
        if (face.mIndices[c] >= a->mNumVertices) {
          return fmt::format("mesh {} face {}: vertex index {} is out of range ({} vertices)", k, f, face.mIndices[c],
                             a->mNumVertices);
        }
        out->indices.push_back(base + face.mIndices[c]);
      }
      out->triangle_materials.push_back(std::uint32_t(slot));
    }
  }
  for (unsigned k = 0; k < s->mNumTextures; ++k) {
    const aiTexture* t = s->mTextures[k];
    EmbeddedImage e;
    e.format_hint = t->achFormatHint;
    e.width = int(t->mWidth);
    e.height = int(t->mHeight);
    const std::size_t bytes = t->mHeight == 0 ? std::size_t(t->mWidth) : std::size_t(t->mWidth) * t->mHeight * 4;
    e.bytes.assign(reinterpret_cast<const char*>(t->pcData), bytes);
    out->embedded.push_back(std::move(e));
  }
  return {};
}

}  // namespace

ImportedMesh ImportMesh(const std::string& path, const MeshImportLimits& limits) {
  std::error_code ec;
  (void)std::filesystem::file_size(path, ec);
  if (ec) Fail("{}: no such mesh file", path);
  const std::string bytes = RunInChild(path, "mesh importer (assimp)", limits, [&](std::string* payload) {
    ImportedMesh m;
    std::string why = ImportInChild(path, &m);
    if (!why.empty()) return why;
    const std::uint64_t nv = m.positions.size(), ni = m.indices.size(), nuv = m.uvs.size(), nt = m.tangents.size(),
                        nm = m.triangle_materials.size(), ne = m.embedded.size();
    for (const std::uint64_t* n : {&nv, &ni, &nuv, &nt, &nm, &ne}) AppendBytes(payload, n);
    AppendBytes(payload, m.positions.data(), nv);
    AppendBytes(payload, m.normals.data(), nv);
    AppendBytes(payload, m.indices.data(), ni);
    AppendBytes(payload, m.uvs.data(), nuv);
    AppendBytes(payload, m.tangents.data(), nt);
    AppendBytes(payload, m.triangle_materials.data(), nm);
    json materials = json::array();
    for (const ImportedMaterial& mat : m.materials) materials.push_back(MaterialJson(mat));
    AppendString(payload, materials.dump());
    for (const EmbeddedImage& e : m.embedded) {
      AppendString(payload, e.format_hint);
      AppendBytes(payload, &e.width);
      AppendBytes(payload, &e.height);
      AppendString(payload, e.bytes);
    }
    return std::string();
  });
  ByteReader in(bytes);
  ImportedMesh m;
  std::uint64_t nv = 0, ni = 0, nuv = 0, nt = 0, nm = 0, ne = 0;
  for (std::uint64_t* n : {&nv, &ni, &nuv, &nt, &nm, &ne}) {
    if (!in.Take(n) || *n > bytes.size()) Fail("{}: the mesh importer's answer is garbled", path);
  }
  m.positions.resize(nv);
  m.normals.resize(nv);
  m.indices.resize(ni);
  m.uvs.resize(nuv);
  m.tangents.resize(nt);
  m.triangle_materials.resize(nm);
  std::string materials;
  if (!in.Take(m.positions.data(), nv) || !in.Take(m.normals.data(), nv) || !in.Take(m.indices.data(), ni) ||
      !in.Take(m.uvs.data(), nuv) || !in.Take(m.tangents.data(), nt) || !in.Take(m.triangle_materials.data(), nm) ||
      !TakeString(in, bytes, &materials)) {
    Fail("{}: the mesh importer's answer is cut short", path);
  }
  try {
    for (const json& j : json::parse(materials)) m.materials.push_back(MaterialFromJson(j));
  } catch (const json::exception& e) {
    Fail("{}: the mesh importer's materials are garbled ({})", path, e.what());
  }
  for (std::uint64_t k = 0; k < ne; ++k) {
    EmbeddedImage e;
    if (!TakeString(in, bytes, &e.format_hint) || !in.Take(&e.width) || !in.Take(&e.height) ||
        !TakeString(in, bytes, &e.bytes)) {
      Fail("{}: the mesh importer's embedded images are cut short", path);
    }
    m.embedded.push_back(std::move(e));
  }
  for (std::uint32_t t : m.triangle_materials)
    if (t >= m.materials.size()) Fail("{}: the mesh importer's material indices are garbled", path);
  return m;
}

}  // namespace vbl::render
