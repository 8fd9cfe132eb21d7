#include "render/mesh_import.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <string>

#include "core/error.h"

namespace vbl::render {
namespace {

// In the child: import, validate, flatten. Returns the error text, empty on success.
std::string ImportInChild(const std::string& path, ImportedMesh* out) {
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(path, aiProcess_ValidateDataStructure | aiProcess_Triangulate |
                                                 aiProcess_JoinIdenticalVertices | aiProcess_GenSmoothNormals |
                                                 aiProcess_PreTransformVertices);
  if (!s) return fmt::format("cannot read a mesh: {}", importer.GetErrorString());
  if (!s->HasMeshes()) return "the file holds no mesh";
  for (unsigned k = 0; k < s->mNumMeshes; ++k) {
    const aiMesh* a = s->mMeshes[k];
    if (!a->mVertices) return fmt::format("mesh {} has no vertex positions", k);
    const std::uint32_t base = std::uint32_t(out->positions.size() / 3);
    for (unsigned i = 0; i < a->mNumVertices; ++i) {
      out->positions.insert(out->positions.end(), {a->mVertices[i].x, a->mVertices[i].y, a->mVertices[i].z});
      if (a->HasNormals()) {
        out->normals.insert(out->normals.end(), {a->mNormals[i].x, a->mNormals[i].y, a->mNormals[i].z});
      } else {
        out->normals.insert(out->normals.end(), {0.0f, 1.0f, 0.0f});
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
    }
  }
  return {};
}

}  // namespace

ImportedMesh ImportMesh(const std::string& path, const MeshImportLimits& limits) {
  std::error_code ec;
  std::filesystem::file_size(path, ec);
  if (ec) Fail("{}: no such mesh file", path);
  const std::string bytes = RunInChild(path, "mesh importer (assimp)", limits, [&](std::string* payload) {
    ImportedMesh m;
    std::string why = ImportInChild(path, &m);
    if (!why.empty()) return why;
    const std::uint64_t nv = m.positions.size(), ni = m.indices.size();
    AppendBytes(payload, &nv);
    AppendBytes(payload, &ni);
    AppendBytes(payload, m.positions.data(), nv);
    AppendBytes(payload, m.normals.data(), nv);
    AppendBytes(payload, m.indices.data(), ni);
    return std::string();
  });
  ByteReader in(bytes);
  ImportedMesh m;
  std::uint64_t nv = 0, ni = 0;
  if (!in.Take(&nv) || !in.Take(&ni) || nv > bytes.size() || ni > bytes.size()) {
    Fail("{}: the mesh importer's answer is garbled", path);
  }
  m.positions.resize(nv);
  m.normals.resize(nv);
  m.indices.resize(ni);
  if (!in.Take(m.positions.data(), nv) || !in.Take(m.normals.data(), nv) || !in.Take(m.indices.data(), ni)) {
    Fail("{}: the mesh importer's answer is cut short", path);
  }
  return m;
}

}  // namespace vbl::render
