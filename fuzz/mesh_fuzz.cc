// libFuzzer target: the mesh loader's front end — the isolated import (a child process runs
// assimp), the answer it sends back, and what LoadMesh does with it (transforms, dropping
// degenerate and non-finite triangles). The first byte picks the file type assimp is told.
#include <cstddef>
#include <cstdint>

#include "core/error.h"
#include "fuzz/fuzz_input_file.h"
#include "render/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kExtensions[] = {".ply", ".obj", ".gltf", ".off", ".stl"};
  const std::string path = vbl::fuzz::WriteInput(data + 1, size - 1, kExtensions[data[0] % 5]);
  try {
    vbl::render::LoadMesh(path, {0, 0, 0}, 1.0f, 30.0f);
  } catch (const vbl::Error&) {
  }
  return 0;
}
