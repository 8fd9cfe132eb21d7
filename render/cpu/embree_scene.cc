#include "render/cpu/embree_scene.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "core/error.h"

namespace vbl::render {
namespace {

void OnEmbreeError(void*, RTCError code, const char* message) {
  std::fprintf(stderr, "vbl-render: Embree error %d: %s\n", int(code), message ? message : "");
}

}  // namespace

EmbreeScene::EmbreeScene(const Scene& scene, BvhUpdate update) : scene_(scene) {
  const auto t0 = std::chrono::steady_clock::now();
  device_ = rtcNewDevice(nullptr);
  if (!device_) Fail("Embree: cannot create a device (error {})", int(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(device_, OnEmbreeError, nullptr);
  rtc_ = rtcNewScene(device_);
  const bool animated = std::any_of(scene.meshes.begin(), scene.meshes.end(), [](const Mesh& m) { return m.animated(); });
  // An animated scene is committed again every frame: Embree's dynamic-scene settings for it (the
  // top level over a handful of geometries costs nothing to trace at low quality, and rebuilt at
  // high quality it took 4.5 ms of a refit's 5: bench_render's moving rows, refit_ms).
  rtcSetSceneBuildQuality(rtc_, animated ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_HIGH);
  if (animated) rtcSetSceneFlags(rtc_, RTC_SCENE_FLAG_DYNAMIC);
  auto add = [&](const std::vector<Vec3>& p, const std::vector<unsigned>& idx, unsigned id, bool animated) {
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (animated) rtcSetGeometryBuildQuality(g, update == BvhUpdate::kRefit ? RTC_BUILD_QUALITY_REFIT : RTC_BUILD_QUALITY_MEDIUM);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), p.size()));
    for (std::size_t i = 0; i < p.size(); ++i) {
      v[3 * i] = p[i].x;
      v[3 * i + 1] = p[i].y;
      v[3 * i + 2] = p[i].z;
    }
    auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), idx.size() / 3));
    std::copy(idx.begin(), idx.end(), t);
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(rtc_, g, id);
    return std::pair{g, v};
  };
  for (std::size_t i = 0; i < scene.meshes.size(); ++i) {
    const auto [g, v] = add(scene.meshes[i].positions, scene.meshes[i].indices, unsigned(i), scene.meshes[i].animated());
    geometries_.push_back(g);
    vertices_.push_back(v);
  }
  BoundMeshes(scene.meshes);
  if (scene.ground) {
    has_ground_ = true;
    ground_y_ = scene.ground->height_m;
    const float y = scene.ground->height_m, s = 1e4f;
    rtcReleaseGeometry(
        add({{-s, y, -s}, {s, y, -s}, {s, y, s}, {-s, y, s}}, {0, 2, 1, 0, 3, 2}, unsigned(scene.meshes.size()), false).first);
  }
  rtcCommitScene(rtc_);
  build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The sphere around the box of the triangles' vertices (vertices no triangle uses do not count),
// widened by a margin far above float rounding. A non-finite vertex leaves no finite bound: every
// ray may then be blocked (MayBlock stays conservative whatever the meshes hold).
void EmbreeScene::BoundMeshes(const std::vector<Mesh>& meshes) {
  Vec3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  bool finite = true, any = false;
  for (const Mesh& m : meshes)
    for (unsigned i : m.indices) {
      const Vec3 p = m.positions[i];
      finite = finite && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
      lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
      hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
      any = true;
    }
  if (!any) return;  // no triangles: only the ground can block
  if (!finite) {
    bound_radius2_ = INFINITY;
    return;
  }
  bound_center_ = (lo + hi) * 0.5f;
  float r2 = 0;
  for (const Mesh& m : meshes)
    for (unsigned i : m.indices) r2 = std::max(r2, Dot(m.positions[i] - bound_center_, m.positions[i] - bound_center_));
  const float r = std::sqrt(r2) * 1.001f + 1e-3f;
  bound_radius2_ = std::isfinite(r * r) ? r * r : INFINITY;
}

double EmbreeScene::Update() {
  const auto t0 = std::chrono::steady_clock::now();
  bool any = false;
  for (std::size_t i = 0; i < scene_.meshes.size(); ++i) {
    const Mesh& m = scene_.meshes[i];
    if (!m.animated()) continue;
    float* v = vertices_[i];
    for (std::size_t k = 0; k < m.positions.size(); ++k) {
      v[3 * k] = m.positions[k].x;
      v[3 * k + 1] = m.positions[k].y;
      v[3 * k + 2] = m.positions[k].z;
    }
    rtcUpdateGeometryBuffer(geometries_[i], RTC_BUFFER_TYPE_VERTEX, 0);
    rtcCommitGeometry(geometries_[i]);
    any = true;
  }
  if (!any) return 0;
  rtcCommitScene(rtc_);
  BoundMeshes(scene_.meshes);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

EmbreeScene::~EmbreeScene() {
  for (RTCGeometry g : geometries_) rtcReleaseGeometry(g);
  if (rtc_) rtcReleaseScene(rtc_);
  if (device_) rtcReleaseDevice(device_);
}

Hit EmbreeScene::Intersect(Vec3 o, Vec3 d) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = o.x; rh.ray.org_y = o.y; rh.ray.org_z = o.z;
  rh.ray.dir_x = d.x; rh.ray.dir_y = d.y; rh.ray.dir_z = d.z;
  rh.ray.tnear = 0;
  rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.mask = 0xFFFFFFFF;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(rtc_, &ctx, &rh);
  return MakeHit(o, d, rh.hit.geomID, rh.hit.primID, rh.ray.tfar, rh.hit.u, rh.hit.v,
                 {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z});
}

void EmbreeScene::IntersectBatch(Vec3 o, const Vec3* d, int n, Hit* hits) const {
  int k0 = 0;
  for (; k0 + 16 <= n; k0 += 16) {
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    for (int k = 0; k < 16; ++k) {
      const Vec3 dk = d[k0 + k];
      valid[k] = -1;
      rh.ray.org_x[k] = o.x, rh.ray.org_y[k] = o.y, rh.ray.org_z[k] = o.z;
      rh.ray.dir_x[k] = dk.x, rh.ray.dir_y[k] = dk.y, rh.ray.dir_z[k] = dk.z;
      rh.ray.tnear[k] = 0;
      rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
      rh.ray.time[k] = 0;
      rh.ray.mask[k] = 0xFFFFFFFF;
      rh.ray.id[k] = unsigned(k);
      rh.ray.flags[k] = 0;
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcIntersect16(valid, rtc_, &ctx, &rh);
    for (int k = 0; k < 16; ++k)
      hits[k0 + k] = MakeHit(o, d[k0 + k], rh.hit.geomID[k], rh.hit.primID[k], rh.ray.tfar[k], rh.hit.u[k], rh.hit.v[k],
                             {rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]});
  }
  for (; k0 < n; ++k0) hits[k0] = Intersect(o, d[k0]);
}

Hit EmbreeScene::MakeHit(Vec3 o, Vec3 d, unsigned geometry, unsigned prim, float t, float u, float v, Vec3 ng) const {
  Hit h;
  if (geometry == RTC_INVALID_GEOMETRY_ID) return h;
  h.hit = true;
  h.geometry = int(geometry);
  h.t = t;
  h.prim = prim;
  h.u = u;
  h.v = v;
  h.position = o + d * h.t;
  if (h.geometry == ground_id()) {
    h.normal = h.geometric = {0, 1, 0};
  } else {
    // Smooth shading: the vertex normals interpolated with the hit's barycentrics.
    const Mesh& m = scene_.meshes[std::size_t(h.geometry)];
    const unsigned* tri = &m.indices[3 * std::size_t(prim)];
    h.normal = Normalize(m.normals[tri[0]] * (1 - u - v) + m.normals[tri[1]] * u + m.normals[tri[2]] * v);
    const Vec3 g = Normalize(ng);
    h.geometric = Dot(g, d) < 0 ? g : -g;
    h.interpolated = Dot(h.normal, d) <= 0;
    if (!h.interpolated) h.normal = h.geometric;  // seen from behind the shading normal
  }
  return h;
}

bool EmbreeScene::Visible(Vec3 o, Vec3 d, float eps) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r;
  r.org_x = o.x; r.org_y = o.y; r.org_z = o.z;
  r.dir_x = d.x; r.dir_y = d.y; r.dir_z = d.z;
  r.tnear = eps;
  r.tfar = std::numeric_limits<float>::infinity();
  r.mask = 0xFFFFFFFF;
  r.flags = 0;
  rtcOccluded1(rtc_, &ctx, &r);
  return r.tfar >= 0;  // Embree sets tfar to -inf on a hit
}

void EmbreeScene::VisibleBatch(const Vec3* o, const Vec3* d, int n, bool* visible, float eps) const {
  if (n <= 0) return;
  if (n > 16) {  // one packet at a time
    for (int k0 = 0; k0 < n; k0 += 16) VisibleBatch(o + k0, d + k0, std::min(16, n - k0), visible + k0, eps);
    return;
  }
  // A packet costs about what 16 single rays from the same point cost, however few of its lanes
  // are valid (bench_render, 640x360 sphere, 2 threads: 16 valid 14.9 Mrays/s against 14.5 for
  // single rays, 12 valid 12.2, 8 valid 11.2, 4 valid 6.5, 2 valid 3.6): only a full one is
  // traced as a packet.
  if (n < 16) {
    for (int k = 0; k < n; ++k) visible[k] = Visible(o[k], d[k], eps);
    return;
  }
  alignas(64) RTCRay16 r;
  alignas(64) int valid[16];
  for (int k = 0; k < 16; ++k) {
    valid[k] = -1;
    r.org_x[k] = o[k].x, r.org_y[k] = o[k].y, r.org_z[k] = o[k].z;
    r.dir_x[k] = d[k].x, r.dir_y[k] = d[k].y, r.dir_z[k] = d[k].z;
    r.tnear[k] = eps;
    r.tfar[k] = std::numeric_limits<float>::infinity();
    r.time[k] = 0;
    r.mask[k] = 0xFFFFFFFF;
    r.id[k] = unsigned(k);
    r.flags[k] = 0;
  }
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcOccluded16(valid, rtc_, &ctx, &r);
  for (int k = 0; k < 16; ++k) visible[k] = r.tfar[k] >= 0;  // tfar = -inf on a hit
}

}  // namespace vbl::render
