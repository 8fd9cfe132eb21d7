// The materials (ALGORITHMS.md §3): value, sampling and density of each, in plain inline
// functions (no virtual calls, exceptions or containers: CUDA shares them). Directions are unit
// vectors in world space; wo points away from the surface toward the viewer, wi toward the light.
//   Lambert          f = kd / pi; cosine sampling.
//   Modified Phong   f = ks (n + 2) / (2 pi) cos^n(alpha), alpha to the mirror direction
//                    (Lafortune & Willems 1994): albedo at normal incidence exactly ks.
//   Blinn-Phong      microfacet form, D(h) = (n + 2) / (2 pi) (N.H)^n, f = D / (4 cos_i cos_o)
//                    (F = G = 1), the paper's material; sampled by its half vector,
//                    p(wi) = (n + 1) / (2 pi) (N.H)^n / (4 wo.h).
//   GGX              Walter et al. 2007: D(h) = a^2 / (pi ((N.H)^2 (a^2 - 1) + 1)^2), the
//                    height-correlated Smith G2 = 1 / (1 + L(wo) + L(wi)) (Heitz 2014), F = ks;
//                    f = ks D G2 / (4 cos_i cos_o); sampled from the visible normals (Heitz 2018),
//                    p(wi) = G1(wo) D(h) / (4 cos_o). It loses energy at high roughness (no
//                    multiple scattering), which the furnace test expects.
//   glTF             the glTF 2.0 specification's metallic-roughness BRDF (its Appendix B):
//                    mix(dielectric, metal, metallic) with
//                      dielectric = W c / pi + F(0.04) D V,   metal = F(c) D V,
//                    F(f0) = f0 + (1 - f0)(1 - wo.h)^5 (Schlick), c the base colour, D and
//                    V = G2 / (4 cos_i cos_o) GGX's as above with alpha = roughness^2.
//                    The diffuse weight: the Appendix's 1 - F(0.04) at wo.h reflects up to
//                    1.55 of the light at grazing views (GltfBrdf.FurnaceAtMostOne measured
//                    it), so W = (1 - F(cos_o))(1 - F(cos_i)) / (1 - 0.04), Schlick's F at
//                    each side's own cosine (Shirley et al. 1997's coupling): reciprocal, at
//                    most 1 in the furnace, and the Appendix's 0.96 at normal incidence.
//                    Sampled as a mixture: the visible normals with probability P (the
//                    specular share at the view, GltfSpecularProbability), else cosine.
// Samples below the horizon are returned with their density (they contribute 0).
#pragma once

#include <cmath>

#include "core/math.h"
#include "render/batch_math.h"

namespace vbl::render {

enum class MaterialKind { kLambert, kModifiedPhong, kBlinnPhong, kGgx, kGltf };

struct Material {
  MaterialKind kind = MaterialKind::kLambert;
  Vec3 kd{0.5f, 0.5f, 0.5f};  // diffuse albedo (Lambert); glTF: the base colour
  Vec3 ks{0.5f, 0.5f, 0.5f};  // specular scale (Phong forms)
  float exponent = 50;        // n, 1 .. 1e4 (Phong forms)
  float roughness = 0.3f;     // GGX alpha, 1e-3 .. 1 (glTF: its roughness squared)
  float metallic = 0;         // glTF: 0 dielectric .. 1 metal
  float occlusion = 1;        // glTF: the occlusion texture's weight on the light reflected
};

// glTF's alpha from its perceptual roughness (clamped where GGX's D is still finite in float).
VBL_HD inline float GltfAlpha(float roughness) {
  const float a = roughness * roughness;
  return a < 1e-3f ? 1e-3f : (a > 1.0f ? 1.0f : a);
}

struct Frame {  // an orthonormal basis around a normal (Duff et al. 2017)
  Vec3 t, b, n;
  VBL_HD explicit Frame(Vec3 normal) : n(normal) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float bb = n.x * n.y * a;
    t = {1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x};
    b = {bb, sign + n.y * n.y * a, -n.y};
  }
  VBL_HD Vec3 ToWorld(Vec3 v) const { return t * v.x + b * v.y + n * v.z; }
  VBL_HD Vec3 ToLocal(Vec3 v) const { return {Dot(v, t), Dot(v, b), Dot(v, n)}; }
};

// max(0, x), 0 for a NaN x as std::fmax gives: one instruction, where GCC calls libm's fmaxf
// (0.7% of a Blinn-Phong MIS frame).
VBL_HD inline float AtLeastZero(float x) { return 0.0f < x ? x : 0.0f; }

// GGX pieces in the local frame of the normal (z up).
VBL_HD inline float GgxD(float cos_h, float alpha) {
  if (cos_h <= 0) return 0.0f;
  const float a2 = alpha * alpha, d = cos_h * cos_h * (a2 - 1.0f) + 1.0f;
  return a2 / (kPiF * d * d);
}
// Smith's Lambda for a direction at cos theta = c.
VBL_HD inline float GgxLambda(float c, float alpha) {
  if (c <= 0) return 0.0f;
  const float tan2 = AtLeastZero(1.0f - c * c) / (c * c);
  return 0.5f * (-1.0f + std::sqrt(1.0f + alpha * alpha * tan2));
}
// A visible normal for local view direction v (Heitz 2018, "Sampling the GGX distribution of
// visible normals"): stretch the view to the unit-roughness configuration, sample the projected
// hemisphere there, unstretch.
// The same with the azimuth's cosine and sine given (cos, sin of 2 pi u2: the batch paths take
// them a vector at a time).
VBL_HD inline Vec3 SampleGgxVisibleNormalCs(Vec3 v, float alpha, float u1, float cos_phi, float sin_phi) {
  const Vec3 vh = Normalize(Vec3{alpha * v.x, alpha * v.y, v.z});
  const float len2 = vh.x * vh.x + vh.y * vh.y;
  const Vec3 t1 = len2 > 0 ? Vec3{-vh.y, vh.x, 0} / std::sqrt(len2) : Vec3{1, 0, 0};
  const Vec3 t2 = Cross(vh, t1);
  const float r = std::sqrt(u1);
  const float p1 = r * cos_phi;
  const float s = 0.5f * (1.0f + vh.z);
  const float p2 = (1.0f - s) * std::sqrt(AtLeastZero(1.0f - p1 * p1)) + s * r * sin_phi;
  const Vec3 nh = t1 * p1 + t2 * p2 + vh * std::sqrt(AtLeastZero(1.0f - p1 * p1 - p2 * p2));
  return Normalize(Vec3{alpha * nh.x, alpha * nh.y, AtLeastZero(nh.z)});
}
VBL_HD inline Vec3 SampleGgxVisibleNormal(Vec3 v, float alpha, float u1, float u2) {
  const float phi = 2.0f * kPiF * u2;
  return SampleGgxVisibleNormalCs(v, alpha, u1, std::cos(phi), std::sin(phi));
}

VBL_HD inline Vec3 Reflect(Vec3 w, Vec3 n) { return n * (2.0f * Dot(w, n)) - w; }

// Cosine-weighted hemisphere direction around n.
VBL_HD inline Vec3 SampleCosine(Vec3 n, float u1, float u2) {
  const float r = std::sqrt(u1), phi = 2.0f * kPiF * u2;
  return Frame(n).ToWorld({r * std::cos(phi), r * std::sin(phi), std::sqrt(AtLeastZero(1.0f - u1))});
}

// A direction around `axis` with density (e + 1) / (2 pi) cos^e (angle to axis).
VBL_HD inline Vec3 SamplePowerCosine(Vec3 axis, float e, float u1, float u2) {
  const float c = std::pow(u1, 1.0f / (e + 1.0f));
  const float s = std::sqrt(AtLeastZero(1.0f - c * c)), phi = 2.0f * kPiF * u2;
  return Frame(axis).ToWorld({s * std::cos(phi), s * std::sin(phi), c});
}

// A material's value f(wo, wi) (without the cosine) and the density (solid angle) of SampleBsdf
// returning wi, computed together: MIS needs both for every sample, and they share the Phong
// forms' power (a libm pow), the half vector, GGX's D and Lambda (two pows a sample were 6% of
// a Blinn-Phong MIS frame). Always inlined: as a call, its 16-byte result went back through
// the stack and the caller's load of it waited on a store it could not forward from (a quarter
// of the function's time, perf).
struct BsdfValue {
  Vec3 f;
  float pdf;
};
// The Phong forms from their power p (of the reflected direction's cosine, or of the half
// vector's), lit: both cosines positive, oh: the half vector's cosine to wo.
VBL_HD inline BsdfValue ModifiedPhongValue(const Material& m, bool lit, float p) {
  return {lit ? m.ks * ((m.exponent + 2.0f) / (2.0f * kPiF) * p) : Vec3{}, (m.exponent + 1.0f) / (2.0f * kPiF) * p};
}
VBL_HD inline BsdfValue BlinnPhongValue(const Material& m, bool lit, float ci, float co, float oh, float p) {
  BsdfValue v{{}, oh <= 0 ? 0.0f : (m.exponent + 1.0f) / (2.0f * kPiF) * p / (4.0f * oh)};
  if (lit) v.f = m.ks * ((m.exponent + 2.0f) / (2.0f * kPiF) * p / (4.0f * ci * co));
  return v;
}

VBL_HD inline float SchlickWeight(float cos) {
  const float m = AtLeastZero(1.0f - cos), m2 = m * m;
  return m2 * m2 * m;
}

// The probability that a glTF sample is drawn from the specular lobe: its Fresnel-weighted
// share at the view (the base colour's luminance for the diffuse part), so that a metal draws
// only specular samples and a rough dielectric mostly cosine ones. A function of the material
// and wo alone: the density below must agree with the sampler.
VBL_HD inline float GltfSpecularProbability(const Material& m, float co) {
  const float w = SchlickWeight(co);
  const float base = 0.2126f * m.kd.x + 0.7152f * m.kd.y + 0.0722f * m.kd.z;
  const float f_dielectric = 0.04f + 0.96f * w;
  const float specular = (1.0f - m.metallic) * f_dielectric + m.metallic * (base + (1.0f - base) * w);
  const float diffuse = (1.0f - m.metallic) * (1.0f - f_dielectric) * base;
  const float total = specular + diffuse;
  return total > 0 ? specular / total : 0.5f;
}

// What a glTF point's values share across its samples: the view's cosine, the specular lobe's
// probability, Smith's Lambda and the diffuse weight's view factor (computed once a point in
// the batch paths; the single-sample path computes them the same way, so both agree to the bit).
struct GltfView {
  float co, p_spec, lambda_o, diffuse_o;
};
VBL_HD inline GltfView GltfViewOf(const Material& m, float co) {
  return {co, GltfSpecularProbability(m, co), GgxLambda(co, m.roughness), 0.96f - 0.96f * SchlickWeight(co)};
}

VBL_HD inline BsdfValue GltfValue(const Material& m, const GltfView& g, Vec3 n, Vec3 wo, Vec3 wi, float ci) {
  const float co = g.co;
  const bool lit = ci > 0 && co > 0;
  const Vec3 h = Normalize(wo + wi);
  const float oh = Dot(wo, h);
  const float d = GgxD(Dot(n, h), m.roughness);
  const float spec_pdf = co <= 0 || oh <= 0 ? 0.0f : 1.0f / (1.0f + g.lambda_o) * d / (4.0f * co);
  BsdfValue v{{}, g.p_spec * spec_pdf + (1.0f - g.p_spec) * AtLeastZero(ci) / kPiF};
  if (!lit) return v;
  const float w = SchlickWeight(oh);
  const float dv = d * (1.0f / (1.0f + g.lambda_o + GgxLambda(ci, m.roughness))) / (4.0f * ci * co);
  const float f_dielectric = 0.04f + 0.96f * w;
  const float diffuse_weight = g.diffuse_o * (1.0f - SchlickWeight(ci));  // W: (1 - F(cos_o))(1 - F(cos_i)) / 0.96
  const Vec3 f_metal = m.kd + (Vec3{1, 1, 1} - m.kd) * w;
  v.f = (m.kd * ((1.0f - m.metallic) * diffuse_weight / kPiF) +
         (Vec3{1, 1, 1} * ((1.0f - m.metallic) * f_dielectric) + f_metal * m.metallic) * dv) *
        m.occlusion;
  return v;
}

#if defined(__GNUC__) && !defined(__CUDACC__)
[[gnu::always_inline]]
#endif
VBL_HD inline BsdfValue EvalBsdfAndPdf(const Material& m, Vec3 n, Vec3 wo, Vec3 wi) {
  const float ci = Dot(n, wi), co = Dot(n, wo);
  const bool lit = ci > 0 && co > 0;
  switch (m.kind) {
    case MaterialKind::kLambert:
      return {lit ? m.kd * (1.0f / kPiF) : Vec3{}, AtLeastZero(ci) / kPiF};
    case MaterialKind::kModifiedPhong:
      return ModifiedPhongValue(m, lit, std::pow(AtLeastZero(Dot(Reflect(wo, n), wi)), m.exponent));
    case MaterialKind::kBlinnPhong: {
      const Vec3 h = Normalize(wo + wi);
      return BlinnPhongValue(m, lit, ci, co, Dot(wo, h), std::pow(AtLeastZero(Dot(n, h)), m.exponent));
    }
    case MaterialKind::kGgx: {
      const Vec3 h = Normalize(wo + wi);
      const float d = GgxD(Dot(n, h), m.roughness), lambda_o = GgxLambda(co, m.roughness);
      BsdfValue v{{}, co <= 0 || Dot(wo, h) <= 0 ? 0.0f : 1.0f / (1.0f + lambda_o) * d / (4.0f * co)};
      if (lit) v.f = m.ks * (d * (1.0f / (1.0f + lambda_o + GgxLambda(ci, m.roughness))) / (4.0f * ci * co));
      return v;
    }
    case MaterialKind::kGltf:
      return GltfValue(m, GltfViewOf(m, co), n, wo, wi, ci);
  }
  return {{}, 0.0f};
}

// EvalBsdfAndPdf at count <= kBatchMathMax directions, the Phong forms' powers a vector at a
// time (PowUnitBatch: within ~1e-7 (1 + |e log2 x|) of libm's; its powf was 3% of a Blinn-Phong
// MIS frame).
inline void EvalBsdfAndPdfBatch(const Material& m, Vec3 n, Vec3 wo, const Vec3* wi, int count, BsdfValue* out) {
  if (m.kind == MaterialKind::kGltf) {
    const GltfView g = GltfViewOf(m, Dot(n, wo));
    for (int i = 0; i < count; ++i) out[i] = GltfValue(m, g, n, wo, wi[i], Dot(n, wi[i]));
    return;
  }
  const bool modified = m.kind == MaterialKind::kModifiedPhong;
  if (!modified && m.kind != MaterialKind::kBlinnPhong) {
    for (int i = 0; i < count; ++i) out[i] = EvalBsdfAndPdf(m, n, wo, wi[i]);
    return;
  }
  const float co = Dot(n, wo);
  const Vec3 r = Reflect(wo, n);
  float base[kBatchMathMax] = {}, oh[kBatchMathMax] = {}, p[kBatchMathMax];  // zeroed, as in SampleBsdfBatch
  for (int i = 0; i < count; ++i) {
    if (modified) {
      base[i] = AtLeastZero(Dot(r, wi[i]));
    } else {
      const Vec3 h = Normalize(wo + wi[i]);
      base[i] = AtLeastZero(Dot(n, h));
      oh[i] = Dot(wo, h);
    }
  }
  PowUnitBatch(base, m.exponent, count, p);
  for (int i = 0; i < count; ++i) {
    const float ci = Dot(n, wi[i]);
    const bool lit = ci > 0 && co > 0;
    out[i] = modified ? ModifiedPhongValue(m, lit, p[i]) : BlinnPhongValue(m, lit, ci, co, oh[i], p[i]);
  }
}

VBL_HD inline Vec3 EvalBsdf(const Material& m, Vec3 n, Vec3 wo, Vec3 wi) { return EvalBsdfAndPdf(m, n, wo, wi).f; }
VBL_HD inline float BsdfPdf(const Material& m, Vec3 n, Vec3 wo, Vec3 wi) { return EvalBsdfAndPdf(m, n, wo, wi).pdf; }

// A glTF sample in the normal's frame f (v: wo there), p the specular lobe's probability: u1
// picks the lobe and is stretched back to [0, 1) for it (the points stay stratified).
// cos_phi, sin_phi: of 2 pi u2.
VBL_HD inline Vec3 SampleGltfCs(const Material& m, const Frame& f, Vec3 v, Vec3 wo, float p, float u1, float cos_phi,
                                float sin_phi) {
  if (u1 >= p) {
    const float u = Clamp((u1 - p) / (1.0f - p), 0.0f, 0.99999994f);
    const float r = std::sqrt(u);
    return f.ToWorld({r * cos_phi, r * sin_phi, std::sqrt(AtLeastZero(1.0f - u))});
  }
  if (v.z <= 0) return f.n;  // viewed from below: a specular density of 0
  return Reflect(wo, f.ToWorld(SampleGgxVisibleNormalCs(v, m.roughness, Clamp(u1 / p, 0.0f, 0.99999994f), cos_phi, sin_phi)));
}
VBL_HD inline Vec3 SampleGltf(const Material& m, const Frame& f, Vec3 v, Vec3 wo, float p, float u1, float u2) {
  const float phi = 2.0f * kPiF * u2;
  return SampleGltfCs(m, f, v, wo, p, u1, std::cos(phi), std::sin(phi));
}

VBL_HD inline Vec3 SampleBsdf(const Material& m, Vec3 n, Vec3 wo, float u1, float u2) {
  switch (m.kind) {
    case MaterialKind::kLambert:
      return SampleCosine(n, u1, u2);
    case MaterialKind::kModifiedPhong:
      return SamplePowerCosine(Reflect(wo, n), m.exponent, u1, u2);
    case MaterialKind::kBlinnPhong: {
      const Vec3 h = SamplePowerCosine(n, m.exponent, u1, u2);
      return Reflect(wo, h);
    }
    case MaterialKind::kGgx: {
      const Frame f(n);
      const Vec3 v = f.ToLocal(wo);
      if (v.z <= 0) return n;  // viewed from below: density 0 (BsdfPdf agrees)
      return Reflect(wo, f.ToWorld(SampleGgxVisibleNormal(v, m.roughness, u1, u2)));
    }
    case MaterialKind::kGltf: {
      const float co = Dot(n, wo);
      const Frame f(n);
      return SampleGltf(m, f, f.ToLocal(wo), wo, GltfSpecularProbability(m, co), u1, u2);
    }
  }
  return n;
}

// SampleBsdf of `count` <= kBatchMathMax points (u1[i], u2[i]), the same directions: where the
// lobe is a cosine power around one axis (Lambert and the Phong forms) the azimuths' sines and
// cosines (and the Phong forms' powers) are taken a vector at a time (render/batch_math.h) and the
// axis' frame once; GGX one by one.
inline void SampleBsdfBatch(const Material& m, Vec3 n, Vec3 wo, const float* u1, const float* u2, int count, Vec3* out) {
  if (m.kind == MaterialKind::kGgx) {
    for (int i = 0; i < count; ++i) out[i] = SampleBsdf(m, n, wo, u1[i], u2[i]);
    return;
  }
  if (m.kind == MaterialKind::kGltf) {  // the frame and the lobe's probability once a point
    const Frame f(n);
    const Vec3 v = f.ToLocal(wo);
    const float p = GltfSpecularProbability(m, Dot(n, wo));
    float phi[kBatchMathMax] = {}, s[kBatchMathMax], c[kBatchMathMax];  // the azimuths a vector at a time
    for (int i = 0; i < count; ++i) phi[i] = 2.0f * kPiF * u2[i];
    SinCosBatch(phi, count, s, c);
    for (int i = 0; i < count; ++i) out[i] = SampleGltfCs(m, f, v, wo, p, u1[i], c[i], s[i]);
    return;
  }
  // Zeroed: GCC cannot see that count >= 1, and warned of reads of phi.
  float phi[kBatchMathMax] = {}, s[kBatchMathMax], c[kBatchMathMax], power[kBatchMathMax];
  for (int i = 0; i < count; ++i) phi[i] = 2.0f * kPiF * u2[i];
  SinCosBatch(phi, count, s, c);
  const bool lambert = m.kind == MaterialKind::kLambert;
  // The Phong forms' cos theta = u1^(1 / (e + 1)), a vector at a time (a libm powf a sample
  // was 3% of a Blinn-Phong MIS frame).
  if (!lambert) PowUnitBatch(u1, 1.0f / (m.exponent + 1.0f), count, power);
  const Frame f(m.kind == MaterialKind::kModifiedPhong ? Reflect(wo, n) : n);
  for (int i = 0; i < count; ++i) {
    float sin_t, cos_t;  // of the angle to the axis
    if (lambert) {
      sin_t = std::sqrt(u1[i]);
      cos_t = std::sqrt(AtLeastZero(1.0f - u1[i]));
    } else {
      cos_t = power[i];
      sin_t = std::sqrt(AtLeastZero(1.0f - cos_t * cos_t));
    }
    const Vec3 d = f.ToWorld({sin_t * c[i], sin_t * s[i], cos_t});
    out[i] = m.kind == MaterialKind::kBlinnPhong ? Reflect(wo, d) : d;
  }
}

// The angular width of the lobe (radians, about): the scale of SMC's local moves.
VBL_HD inline float LobeWidth(const Material& m) {
  switch (m.kind) {
    case MaterialKind::kLambert: return 1.0f;
    case MaterialKind::kGgx: return std::fmin(1.0f, m.roughness);
    case MaterialKind::kGltf: return m.metallic > 0.5f ? std::fmin(1.0f, m.roughness) : 1.0f;
    default: return std::fmin(1.0f, 1.0f / std::sqrt(m.exponent + 1.0f));
  }
}

// Luminance of an RGB value (Rec.709), the scalar the samplers and resampling weights use.
VBL_HD inline float Luminance(Vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

}  // namespace vbl::render
