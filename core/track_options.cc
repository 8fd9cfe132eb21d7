#include "core/track_options.h"

#include <fmt/format.h>

#include "core/content_hash.h"

namespace vbl {

void AddTrackOptions(CLI::App& app, TrackOptions& o) {
  app.add_option("--camera-track", o.path, "the plate camera's track (.chan, .gltf, .glb, .fbx): its pose per frame");
  app.add_option("--rotation-order", o.rotation_order, "the .chan file's Euler order, first axis first (Nuke: ZXY)")
      ->capture_default_str();
  app.add_option("--track-fps", o.read.fps, "glTF / FBX tracks: the plate's frame rate");
  app.add_option("--track-start-frame", o.read.start_frame, "glTF / FBX tracks: the frame at animation time 0")
      ->capture_default_str();
  app.add_option("--track-camera", o.read.camera, "glTF / FBX tracks: the camera's node name (where there are several)");
}

std::optional<CameraTrack> TrackOptions::Load() const {
  if (path.empty()) return std::nullopt;
  TrackReadOptions r = read;
  r.rotation_order = ParseRotationOrder(rotation_order);
  return LoadCameraTrack(path, r);
}

std::string TrackOptions::Key() const {
  if (path.empty()) return "none";
  return HashBytes(fmt::format("{} {} {} {} {}", HashFile(path), rotation_order, read.fps, read.start_frame, read.camera));
}

}  // namespace vbl
