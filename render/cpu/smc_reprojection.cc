#include "render/cpu/smc_reprojection.h"

#include <cmath>

namespace vbl::render {
namespace {

// The particles' target g_{t-1} is zero on the part of the new hemisphere the old one did not
// cover, so light there is never seen (the incremental weights need g_{t-1} > 0 where g_t > 0):
// a normal turned by d loses about d^2 / pi of a Lambert point's light each frame. A sphere rolling
// 23 degrees a frame lost 16% in four frames (tests/render/moving_test.cc); within 5 degrees
// (0.25% a frame) the particles are kept, past it the point is drawn afresh.
constexpr float kMinNormalCosine = 0.9962f;  // cos 5 degrees

}  // namespace

SmcReprojection::SmcReprojection(const Scene& scene, const SmcField& field, const std::vector<ObjectTransform>& now,
                                 int width, int height, int n, bool follow)
    : active_(true), follow_(follow), width_(width), height_(height), n_(n), ground_id_(int(scene.meshes.size())) {
  camera_ = field.previous_camera.Resolved();
  world_to_camera_ = Transpose(camera_.camera_to_world);
  origin_ = {float(camera_.position_m[0]), float(camera_.position_m[1]), float(camera_.position_m[2])};
  inv_focal_ = camera_.fy > 0 ? 1.0 / camera_.fy : 0.0;
  active_ = camera_.width == width && camera_.height == height && inv_focal_ > 0 &&
            field.previous_transforms.size() == now.size();
  for (std::size_t g = 0; active_ && g < now.size(); ++g) {
    Motion m;
    m.before = field.previous_transforms[g];
    m.now = now[g];
    m.moved = RowMajor(m.before.rotation) != RowMajor(m.now.rotation) || m.before.scale != m.now.scale ||
              m.before.translate.x != m.now.translate.x || m.before.translate.y != m.now.translate.y ||
              m.before.translate.z != m.now.translate.z;
    motion_.push_back(m);
  }
}

std::optional<std::size_t> SmcReprojection::Find(const Hit& hit, std::size_t point, SmcField& field, Vec3* normal,
                                                 Vec3* wo) const {
  if (!active_) return std::nullopt;
  // The surface point and its normal where they were at t-1.
  Vec3 p = hit.position, nrm = hit.normal;
  if (hit.geometry != ground_id_) {
    const Motion& m = motion_[std::size_t(hit.geometry)];
    if (m.moved) {
      p = m.before.Apply(m.now.ApplyInverse(p));
      nrm = Normalize(m.before.rotation * (Transpose(m.now.rotation) * nrm));
    }
  }
  std::size_t j = point;
  float tol2;
  if (follow_) {
    const Vec3 c = world_to_camera_ * (p - origin_);
    if (!(c.z < 0)) return std::nullopt;  // behind the previous camera
    const vbl::Point2 px = camera_.ProjectCameraDirection(c);
    const double sx = std::floor(px.x * n_), sy = std::floor(px.y * n_);
    if (!(sx >= 0 && sy >= 0 && sx < double(width_) * n_ && sy < double(height_) * n_)) return std::nullopt;
    const std::size_t ix = std::size_t(sx), iy = std::size_t(sy), nn = std::size_t(n_);
    j = ((iy / nn) * std::size_t(width_) + ix / nn) * nn * nn + (iy % nn) * nn + ix % nn;
    // A sample's footprint on the surface: distance x angle per sample, over the cosine.
    const float dist = Length(p - origin_);
    const float cosine = std::fabs(Dot(nrm, (origin_ - p) * (1.0f / std::max(dist, 1e-12f))));
    const float footprint = float(dist * inv_focal_ / n_) / std::max(0.2f, cosine);
    tol2 = std::pow(1.5f * footprint + 1e-4f * (1 + Length(p)), 2.0f);
  } else {
    tol2 = 1e-10f * (1 + Dot(p, p));  // only the same point
  }
  const SmcPoint q = field.Previous(j);
  if (!*q.valid || *q.geometry != hit.geometry) return std::nullopt;
  const Vec3 gap = *q.key - p;
  // The same surface (its normal then, within 25 degrees), and a normal that has not turned
  // past what the particles bridge.
  if (!(Dot(gap, gap) <= tol2) || Dot(*q.normal, nrm) < 0.906f || Dot(*q.normal, hit.normal) < kMinNormalCosine) {
    return std::nullopt;
  }
  *normal = *q.normal;
  *wo = *q.wo;
  return j;
}

}  // namespace vbl::render
