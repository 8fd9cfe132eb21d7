#include "render/cpu/surface_at_hit.h"

namespace vbl::render {

SurfaceQuery QueryAtHit(const Mesh& m, const Hit& hit, Vec3 d, float spread) {
  const unsigned* tri = &m.indices[3 * std::size_t(hit.prim)];
  const float w0 = 1 - hit.u - hit.v, w1 = hit.u, w2 = hit.v;
  const TexCoord t0 = m.uvs[tri[0]], t1 = m.uvs[tri[1]], t2 = m.uvs[tri[2]];
  SurfaceQuery q;
  q.uv = {t0.u * w0 + t1.u * w1 + t2.u * w2, t0.v * w0 + t1.v * w1 + t2.v * w2};
  const Vec3 p0 = m.positions[tri[0]];
  const float world_area2 = Length(Cross(m.positions[tri[1]] - p0, m.positions[tri[2]] - p0));
  const float uv_area2 = std::fabs((t1.u - t0.u) * (t2.v - t0.v) - (t2.u - t0.u) * (t1.v - t0.v));
  q.footprint_log2 = FootprintLog2(hit.t * spread * Length(d), Dot(Normalize(d), hit.geometric), uv_area2, world_area2);
  q.frame.normal = hit.normal;
  q.frame.geometric = hit.geometric;
  q.frame.tangent = m.tangents[tri[0]] * w0 + m.tangents[tri[1]] * w1 + m.tangents[tri[2]] * w2;
  q.frame.sign = m.tangent_signs[tri[0]];
  q.frame.bend = hit.interpolated;
  return q;
}

SurfaceSample SurfaceAtHit(const Mesh& m, const Hit& hit, Vec3 d, float spread) {
  const SurfaceQuery q = QueryAtHit(m, hit, d, spread);
  return ResolveSurface(m.surfaces[m.triangle_surfaces[hit.prim]], q.uv, q.footprint_log2, q.frame, -d);
}

}  // namespace vbl::render
