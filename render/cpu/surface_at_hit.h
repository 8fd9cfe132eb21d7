// Where a camera ray hit a textured mesh, as its materials need it: the texture coordinates,
// the footprint of the camera sample's cone there (render/surface.h FootprintLog2) and the
// surface's frame, from the hit triangle's vertices; and the asset's material at that point.
#pragma once

#include "render/cpu/embree_scene.h"
#include "render/scene.h"
#include "render/surface.h"

namespace vbl::render {

struct SurfaceQuery {
  TexCoord uv;
  float footprint_log2 = 0;
  SurfaceFrame frame;
};

// The hit of direction d (any length) on `m` (textured), the camera sample's cone `spread`
// radians wide.
SurfaceQuery QueryAtHit(const Mesh& m, const Hit& hit, Vec3 d, float spread);
SurfaceSample SurfaceAtHit(const Mesh& m, const Hit& hit, Vec3 d, float spread);

}  // namespace vbl::render
