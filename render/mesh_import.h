// Reading a mesh file (glTF, OBJ, PLY, FBX, ...) through assimp without letting a damaged file
// take the process down. Assimp 5.2 runs its post-processing on unvalidated data (a PLY face
// index out of range crashes JoinIdenticalVertices) and asserts inside its triangulation on a
// truncated PLY (an abort no validation prevents), so the import runs in a child process: it
// validates (aiProcess_ValidateDataStructure), checks every index, and sends the triangles back
// through a pipe. A child that crashes, runs out of its memory ceiling or its time is one line
// naming the file, never the renderer's death.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/isolated_child.h"

namespace vbl::render {

struct ImportedMesh {
  std::vector<float> positions;  // x, y, z per vertex, as in the file (all of its meshes, transforms applied)
  std::vector<float> normals;    // the file's or generated (smooth), per vertex
  std::vector<std::uint32_t> indices;  // 3 per triangle, each < the vertex count
};

// The child's limits (core/isolated_child.h): by default 5 s + 2 s per MiB of file (assimp reads
// tens of MB/s, and loops for ever on some damaged headers: a PLY whose header ends
// "end_heade7", found by fuzz/mesh_fuzz) and max(2 GiB, 64 x the file) of memory.
using MeshImportLimits = ChildLimits;

// Throws vbl::Error "<path>: ..." for an unreadable, damaged or unsupported file.
ImportedMesh ImportMesh(const std::string& path, const MeshImportLimits& limits = {});

}  // namespace vbl::render
