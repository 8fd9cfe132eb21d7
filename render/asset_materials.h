// An asset's own materials for the renderer: the importer's glTF metallic-roughness factors and
// texture names (render/mesh_import.h) made into SurfaceMaterials with their textures loaded
// (files beside the asset, or images embedded in a .glb), and the interchange checks a TD needs
// before trusting a render: every texture the file names and cannot be read, every glTF
// extension it uses that vbl does not implement, each as one line naming the file. A missing
// texture renders with the material's factor; an extension that changes the geometry
// (meshopt, Draco compression) and that the file requires is an error.
#pragma once

#include <string>
#include <vector>

#include "render/mesh_import.h"
#include "render/surface.h"

namespace vbl::render {

struct AssetMaterials {
  std::vector<SurfaceMaterial> materials;  // one per ImportedMesh::materials entry
  std::vector<std::string> notes;          // what was left out, one line each (also logged)
};

// Empty `materials` where the file has no PBR material (OBJ, PLY: the scene's material is used).
AssetMaterials LoadAssetMaterials(const std::string& mesh_path, const ImportedMesh& mesh);

// The glTF file's extensions vbl does not implement: lines for those it uses, and an Error for a
// required one that changes what is drawn. No lines for other formats.
std::vector<std::string> CheckGltfExtensions(const std::string& path);

}  // namespace vbl::render
