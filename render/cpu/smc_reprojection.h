// SMC with moving shading points (the paper's §6: SMC "requires back projecting shading points
// to the image plane in the next frame"): a camera sample's particles follow the surface point
// it saw. For a sample of frame t that hit point p on mesh g, p is moved back by g's motion
// (its transform at t-1 after the inverse of its transform at t), projected with the camera of
// t-1 onto that frame's sample grid, and the sample there carries its particles over when it saw
// the same surface: the same mesh, within 1.5 sample footprints (widened at grazing angles), its
// normal then within 25 degrees; and only while the point's normal has turned less than 5
// degrees since (past that the particles' support no longer covers the new target). A point found nowhere (newly visible, disoccluded, or moved past
// that) is drawn afresh. With a still camera and still meshes every point finds its own sample.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "render/cpu/embree_scene.h"
#include "render/smc.h"

namespace vbl::render {

class SmcReprojection {
 public:
  SmcReprojection() = default;  // finds nothing: every point starts afresh
  // `now`: the meshes' transforms at this frame; `field` has begun the frame (BeginFrame), so its
  // previous camera and transforms are the last frame's. follow = false: a point keeps its
  // particles only where it is the same point in the same sample (the first SMC's rule).
  SmcReprojection(const Scene& scene, const SmcField& field, const std::vector<ObjectTransform>& now, int width,
                  int height, int samples_per_axis, bool follow);
  // The previous frame's point whose particles the sample `point` (which saw `hit`) takes, with
  // that point's shading normal and view direction then; none where the surface was not seen.
  std::optional<std::size_t> Find(const Hit& hit, std::size_t point, SmcField& field, Vec3* normal, Vec3* wo) const;

 private:
  struct Motion {
    bool moved = false;  // the mesh's transform changed between the frames
    ObjectTransform before, now;
  };
  bool active_ = false, follow_ = true;
  int width_ = 0, height_ = 0, n_ = 1, ground_id_ = -1;
  CameraCalibration camera_;  // the previous frame's, resolved
  Mat3 world_to_camera_;
  Vec3 origin_;
  double inv_focal_ = 0;  // radians per pixel at the image centre
  std::vector<Motion> motion_;
};

}  // namespace vbl::render
