// libFuzzer target: the mesh loader's front end — the isolated import (a child process runs
// assimp), the answer it sends back, and what LoadMesh does with it (transforms, dropping
// degenerate and non-finite triangles); for glTF also the camera track and node animation
// importers (core/camera_track.h), the same isolation. The first byte picks the file type.
#include <cstddef>
#include <cstdint>

#include "core/camera_track.h"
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
  if (data[0] % 5 == 2) {
    vbl::TrackReadOptions o;
    o.fps = 24;
    try {
      const vbl::CameraTrack t = vbl::LoadCameraTrack(path, o);
      for (const auto& [frame, pose] : t.frames) (void)vbl::CameraAtPose(vbl::CameraCalibration{}, pose);
    } catch (const vbl::Error&) {
    }
    try {
      vbl::LoadNodeAnimation(path, o);
    } catch (const vbl::Error&) {
    }
  }
  return 0;
}
