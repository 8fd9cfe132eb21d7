// The camera-track options every stage that follows a moving rig takes (vbl-render,
// vbl-preprocess, vbl-calibrate color): --camera-track and how to read it.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

#include "core/camera_track.h"

namespace vbl {

struct TrackOptions {
  std::string path;
  std::string rotation_order = "ZXY";
  TrackReadOptions read;
  // The track, or none where --camera-track was not given.
  std::optional<CameraTrack> Load() const;
  // What decides the poses (for up-to-date checks): the file's content and the options.
  std::string Key() const;
};

void AddTrackOptions(CLI::App& app, TrackOptions& options);

}  // namespace vbl
