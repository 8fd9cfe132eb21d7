// vbl-render as a library: for each frame, the lat-long map (its sampling tables rebuilt only
// when the map's content changed), the objects rendered and composited into the plate:
//   <out>/beauty.####.exr   RGBA object layer        <out>/shadow.####.exr  ground difference
//   <out>/comp.####.exr     the composite             <out>/preview/comp.####.png (sRGB)
//   <out>/preview/comp.mp4  all previews as H.264 (where ffmpeg is installed)
// Frames whose vbl:params and vbl:inputs match are skipped. A tracked camera and animated meshes
// are posed at each frame (the BVH refitted); a frame the track lacks fails the run before any
// frame is rendered.
#pragma once

#include <string>

#include "core/cli.h"
#include "core/progress.h"
#include "render/cpu/render_frame.h"
#include "render/scene.h"

namespace vbl::render {

struct RenderSequenceOptions {
  Scene scene;
  std::string scene_hash;  // content hash of what defined the scene
  std::string env;         // lat-long sequence
  std::string plate;       // plate sequence; empty: no composite
  // The maps' and the plate's colour spaces (core/color_space.h InputColorSpace: empty, each
  // file's own or its format's); both are converted into the working space as they are read.
  std::string env_space, plate_space;
  std::string out;         // output folder
  bool previews = true;
  RenderOptions render;
  BvhUpdate bvh_update = BvhUpdate::kRefit;  // for animated meshes
  EnvSamplerKind env_sampler = EnvSamplerKind::kCdf;  // which tables the map gets
  FrameOptions frames;
  OutputOptions output;
};

RunSummary RenderSequence(const RenderSequenceOptions& options);

// The default scene of a shot: its calibrated plate camera (calib/plate_camera.json), a grey
// sphere standing on the ground 4 m in front of the camera, and the ground plane
// (calib/ground.json: its height and albedo) as shadow catcher.
Scene ShotScene(const std::string& shot_dir, float sphere_radius = 0.5f);

}  // namespace vbl::render
