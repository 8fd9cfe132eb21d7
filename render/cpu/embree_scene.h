// The scene in Embree 3: one triangle geometry per mesh (geometry id = mesh index) and, for the
// ground, a large quad of two triangles (id = meshes.size()); the BVH built once, and for an
// animated mesh refitted (RTC_BUILD_QUALITY_REFIT: the topology is fixed, so rigid motion
// keeps the tree and moves its boxes) or rebuilt after its vertices move (Update).
// Closest hits for camera rays, occlusion tests for shadow rays; the ground can be left out of a
// query so the shadow catcher's unshadowed term sees only the ground.
#pragma once

#include <embree3/rtcore.h>

#include <vector>

#include "render/scene.h"

namespace vbl::render {

// How an animated mesh's BVH follows its vertices (bench_render's moving rows compare them).
enum class BvhUpdate { kRefit, kRebuild };

struct Hit {
  bool hit = false;
  int geometry = -1;  // mesh index, or ground_id()
  unsigned prim = 0;  // the triangle
  float t = 0, u = 0, v = 0;  // distance, barycentrics
  Vec3 position, normal;  // normal: the interpolated one facing the ray, else the geometric one
  Vec3 geometric;         // the triangle's normal, facing the ray (unit)
  bool interpolated = false;  // `normal` is the vertex normals' (not seen from behind them)
};

class EmbreeScene {
 public:
  explicit EmbreeScene(const Scene& scene, BvhUpdate update = BvhUpdate::kRefit);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  Hit Intersect(Vec3 origin, Vec3 direction) const;
  // Intersect for n rays from one origin (camera rays): each full 16 as an Embree packet, the
  // rest one at a time. The same hits as Intersect, up to the last bits of t and the
  // barycentrics (Embree's packet and single-ray kernels round differently).
  void IntersectBatch(Vec3 origin, const Vec3* directions, int n, Hit* hits) const;
  // True when nothing blocks the ray (origin offset along it by `epsilon`).
  bool Visible(Vec3 origin, Vec3 direction, float epsilon = 1e-4f) const;
  // The same for n rays, an origin each: each full 16 as an Embree packet (rays from nearby
  // points share the top of the BVH: raw Embree traced them 15-40% faster than one at a time),
  // the rest one at a time (a part-filled packet costs about a full one). The estimators' shadow
  // rays, pooled across neighbouring shading points (render/direct_light.h PooledShadowRays).
  void VisibleBatch(const Vec3* origins, const Vec3* directions, int n, bool* visible, float epsilon = 1e-4f) const;
  // False when nothing in the scene can block the ray: it misses the sphere bounding every mesh
  // and does not head for the ground's plane (a ground point's rays toward the sky away from
  // the objects). Conservative: true whenever Embree could find a hit, so the estimators may
  // take false as visible without tracing the ray (the same answer).
  bool MayBlock(Vec3 origin, Vec3 direction) const {
    if (has_ground_ && (origin.y - ground_y_) * direction.y < 0) return true;
    if (!(bound_radius2_ >= 0)) return false;  // no meshes
    const Vec3 oc = bound_center_ - origin;
    const float dd = Dot(direction, direction), along = Dot(oc, direction);
    const float t = along > 0 ? along / dd : 0.0f;  // the ray's point nearest the centre
    const Vec3 gap = oc - direction * t;
    return Dot(gap, gap) <= bound_radius2_;
  }
  int ground_id() const { return int(scene_.meshes.size()); }
  double build_seconds() const { return build_seconds_; }
  // After the scene's animated meshes moved (Scene::PoseMeshes): their vertices copied in, the
  // BVH refitted or rebuilt, the bounds redone. Returns the seconds it took.
  double Update();
  RTCScene handle() const { return rtc_; }  // for benchmarks of raw Embree throughput

 private:
  void BoundMeshes(const std::vector<Mesh>& meshes);  // bound_center_, bound_radius2_
  // The hit of a ray that struck primitive `prim` of `geometry` at distance t, barycentrics (u, v).
  Hit MakeHit(Vec3 origin, Vec3 direction, unsigned geometry, unsigned prim, float t, float u, float v, Vec3 ng) const;

  const Scene& scene_;
  Vec3 bound_center_;
  float bound_radius2_ = -1;  // squared, with a margin; < 0: no triangles; infinite: no finite bound
  bool has_ground_ = false;
  float ground_y_ = 0;
  RTCDevice device_ = nullptr;
  RTCScene rtc_ = nullptr;
  std::vector<RTCGeometry> geometries_;  // per mesh (held)
  std::vector<float*> vertices_;         // their vertex buffers
  double build_seconds_ = 0;
};

}  // namespace vbl::render
