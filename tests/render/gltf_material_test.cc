// glTF 2.0 materials (render/bsdf.h MaterialKind::kGltf, render/surface.h, render/texture.h,
// render/asset_materials.h): the BRDF's furnace, reciprocity and sampling density; textures'
// filtering and glTF's texture-coordinate convention; normal maps' handedness; the interchange
// checks; and the DamagedHelmet asset, seams included.
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "core/envmap.h"
#include "render/asset_materials.h"
#include "render/cpu/render_frame.h"
#include "render/random.h"
#include "render/scene.h"
#include "tests/render/gltf_quad.h"
#include "tests/render/oracle_util.h"
#include "tests/test_util.h"

namespace vbl::render {
namespace {

using vbl::test::ErrorOf;

Material Gltf(Vec3 base, float metallic, float roughness) {
  Material m;
  m.kind = MaterialKind::kGltf;
  m.kd = base;
  m.metallic = metallic;
  m.roughness = GltfAlpha(roughness);
  return m;
}

Vec3 ViewAt(float cos) { return {std::sqrt(1 - cos * cos), cos, 0}; }

// The directional albedo  integral of f cos  by the material's own samples (f cos / pdf): its
// mean and the mean's standard error.
Stats Albedo(const Material& m, Vec3 wo, unsigned seed, int count = 20000) {
  const Vec3 n{0, 1, 0};
  Uniform u(seed);
  double sum = 0, sum2 = 0;
  for (int i = 0; i < count; ++i) {
    const Vec3 wi = SampleBsdf(m, n, wo, u(), u());
    const BsdfValue v = EvalBsdfAndPdf(m, n, wo, wi);
    const double e = v.pdf > 0 && Dot(n, wi) > 0 ? Luminance(v.f) * Dot(n, wi) / v.pdf : 0.0;
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / count;
  return {mean, std::sqrt(std::max(0.0, sum2 / count - mean * mean) / count)};
}

// Energy conservation: a white furnace never reflects more than it receives, for every
// roughness, metal fraction and view; nor loses more than single scattering does.
TEST(GltfBrdf, FurnaceAtMostOne) {
  for (float roughness : {0.05f, 0.25f, 0.5f, 0.75f, 1.0f})
    for (float metallic : {0.0f, 0.5f, 1.0f})
      for (float cos : {1.0f, 0.5f, 0.1f}) {
        SCOPED_TRACE(fmt::format("roughness {} metallic {} cos {}", roughness, metallic, cos));
        const Stats s = Albedo(Gltf({1, 1, 1}, metallic, roughness), ViewAt(cos), 7);
        EXPECT_LE(s.mean, 1.0 + 4 * s.sd_mean + 1e-4);
        EXPECT_GT(s.mean, 0.25);  // single-scattering GGX loses up to ~70% at roughness 1
      }
}

TEST(GltfBrdf, Reciprocal) {
  Uniform u(3);
  const Vec3 n{0, 1, 0};
  for (int i = 0; i < 2000; ++i) {
    const Material m = Gltf({u(), u(), u()}, u(), 0.05f + 0.95f * u());
    const Vec3 a = SampleCosine(n, u(), u()), b = SampleCosine(n, u(), u());
    const Vec3 fab = EvalBsdf(m, n, a, b), fba = EvalBsdf(m, n, b, a);
    EXPECT_NEAR(fab.x, fba.x, 1e-5f * (1 + fab.x));
    EXPECT_NEAR(fab.y, fba.y, 1e-5f * (1 + fab.y));
    EXPECT_NEAR(fab.z, fba.z, 1e-5f * (1 + fab.z));
  }
}

// The sampler's density integrates to 1, and the albedo its samples estimate is the quadrature's.
TEST(GltfBrdf, SampledDensityIsItsDistribution) {
  const Vec3 n{0, 1, 0};
  for (float metallic : {0.0f, 0.6f, 1.0f}) {
    SCOPED_TRACE(metallic);
    const Material m = Gltf({0.8f, 0.5f, 0.3f}, metallic, 0.6f);
    const Vec3 wo = ViewAt(0.7f);
    double pdf = 0, albedo = 0;
    const int w = 1024, h = 512;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const Vec3 d = LatLongPixelDirection(x, y, w, h);
        const BsdfValue v = EvalBsdfAndPdf(m, n, wo, d);
        pdf += v.pdf * LatLongTexelSolidAngle(y, w, h);
        albedo += Luminance(v.f) * AtLeastZero(Dot(n, d)) * LatLongTexelSolidAngle(y, w, h);
      }
    EXPECT_NEAR(pdf, 1.0, 0.01);
    const Stats s = Albedo(m, wo, 11, 40000);
    EXPECT_NEAR(s.mean, albedo, 4 * s.sd_mean + 0.005 * albedo);
  }
}

// glTF's metal is F(c) D V: at normal incidence and roughness 1 under a white furnace its value
// scales with the base colour per channel; a dielectric's white specular adds the same to each.
TEST(GltfBrdf, MetalTintsItsReflectionDielectricDoesNot) {
  const Vec3 n{0, 1, 0}, wo{0, 1, 0}, wi = Normalize(Vec3{0.3f, 1, 0});
  const Vec3 metal = EvalBsdf(Gltf({1, 0.5f, 0.25f}, 1, 0.5f), n, wo, wi);
  EXPECT_NEAR(metal.y / metal.x, 0.5f + 0.5f * SchlickWeight(Dot(wo, Normalize(wo + wi))), 1e-3f);
  const Vec3 black_dielectric = EvalBsdf(Gltf({0, 0, 0}, 0, 0.5f), n, wo, wi);
  EXPECT_GT(black_dielectric.x, 0);
  EXPECT_EQ(black_dielectric.x, black_dielectric.z);
}

// ---- Textures ----

TEST(Texture, MipLevelsAverageAndWrapModesFold) {
  ImageF img(4, 2, 1, 0.0f);
  img(0, 0, 0) = 1;  // one bright texel of 8
  const Texture t(img.view(), TextureEncoding::kLinear, false, "t");
  EXPECT_EQ(t.levels(), 3);  // 4x2, 2x1, 1x1
  float v[4];
  TextureSampler s;
  t.Sample({0.5f, 0.5f}, 10, s, v);  // the top level: the mean
  EXPECT_FLOAT_EQ(v[0], 1.0f / 8);
  // Level 0, nearest: texel (0, 0) is u in [0, 1/4), v in (1/2, 1] (v up, row 0 at the top).
  s.linear_mag = false;
  t.Sample({0.1f, 0.9f}, 0, s, v);
  EXPECT_EQ(v[0], 1.0f);
  t.Sample({0.1f, 0.1f}, 0, s, v);
  EXPECT_EQ(v[0], 0.0f);
  t.Sample({1.1f, 0.9f}, 0, s, v);  // repeat: u 1.1 is u 0.1
  EXPECT_EQ(v[0], 1.0f);
  s.wrap_s = TextureWrap::kClamp;
  t.Sample({1.1f, 0.9f}, 0, s, v);  // clamp: the last column
  EXPECT_EQ(v[0], 0.0f);
  s.wrap_s = TextureWrap::kMirror;
  t.Sample({-0.1f, 0.9f}, 0, s, v);  // mirror: u -0.1 is u 0.1
  EXPECT_EQ(v[0], 1.0f);
}

TEST(Texture, SrgbCodesDecodeToLinearAndEightBitsKeepTheirCodes) {
  ImageF img(2, 2, 3, 0.5f);
  const Texture t(img.view(), TextureEncoding::kSrgb, true, "t");
  float v[4];
  t.Sample({0.5f, 0.5f}, 0, {}, v);
  EXPECT_NEAR(v[0], SrgbToLinear(128 / 255.0f), 1e-6f);  // 0.5 is stored as code 128
  EXPECT_EQ(t.bytes(), std::size_t(2 * 2 * 3 + 1 * 1 * 3));
}

// ---- Assets ----

Scene QuadScene(const std::string& gltf, int w = 64, int h = 48) {
  Scene s;
  s.camera.width = w;
  s.camera.height = h;
  s.camera.fov_y_deg = 30;
  s.camera.position_m[2] = 3;
  s.camera = s.camera.Resolved();
  s.meshes.push_back(LoadMesh(gltf, {}, 1, 0));
  return s;
}

FrameLayers RenderQuad(const Scene& s, const ImageF& map, std::uint64_t seed = 1) {
  const EmbreeScene rt(s);
  const EnvCdfSampler sampler(map.view());
  RenderOptions o;
  o.seed = seed;
  o.samples_per_axis = 2;
  return RenderFrame(s, rt, EnvFrame{map.view(), &sampler, {}}, {}, o, 1);
}

// glTF's texture coordinates start at the image's top-left: a marker in the emissive texture's
// top-left quarter shows at the quad's top-left (the quad lies upright, uv (0, 0) top-left).
TEST(GltfAsset, TextureMarkerLandsWhereGltfPutsIt) {
  vbl::test::ScratchDir dir;
  gltf_test::QuadAsset a;
  a.base_color[0] = a.base_color[1] = a.base_color[2] = 0;
  a.emissive[0] = a.emissive[1] = a.emissive[2] = 1;
  a.emissive_texture = gltf_test::MarkerTexture(64, {0, 0, 255}, {255, 0, 0});
  const Scene s = QuadScene(gltf_test::WriteQuadGltf(dir.path().string(), "marker", a));
  ASSERT_TRUE(s.meshes[0].textured());
  EXPECT_TRUE(s.meshes[0].asset_notes.empty());
  const FrameLayers f = RenderQuad(s, ImageF(32, 16, 3, 0.0f));  // no light: emission alone
  const float* top_left = f.object.view().Pixel(24, 16);
  const float* bottom_right = f.object.view().Pixel(40, 32);
  const float* top_right = f.object.view().Pixel(40, 16);
  EXPECT_NEAR(top_left[0], 1.0f, 1e-3f);
  EXPECT_NEAR(top_left[2], 0.0f, 1e-3f);
  EXPECT_NEAR(bottom_right[0], 0.0f, 1e-3f);
  EXPECT_NEAR(bottom_right[2], 1.0f, 1e-3f);
  EXPECT_NEAR(top_right[2], 1.0f, 1e-3f);
}

// Constant textures are the factors: the same material at every point, so the same image to the
// bit (1 x factor and texel x 1 are the same float products).
TEST(GltfAsset, ConstantTexturesEqualTheFactors) {
  vbl::test::ScratchDir dir;
  gltf_test::QuadAsset plain;
  plain.base_color[0] = 128 / 255.0f, plain.base_color[1] = 64 / 255.0f, plain.base_color[2] = 32 / 255.0f;
  plain.roughness = 0.5f;
  gltf_test::QuadAsset textured;
  textured.roughness = 0.5f;
  textured.base_color_texture = gltf_test::ConstantTexture(8, {128, 64, 32});
  Scene a = QuadScene(gltf_test::WriteQuadGltf(dir.path().string(), "plain", plain));
  Scene b = QuadScene(gltf_test::WriteQuadGltf(dir.path().string(), "textured", textured));
  // The texture's sRGB codes decode to linear; the factor is linear: give it the decoded values.
  for (SurfaceMaterial& m : a.meshes[0].surfaces)
    m.base_color = {SrgbToLinear(128 / 255.0f), SrgbToLinear(64 / 255.0f), SrgbToLinear(32 / 255.0f)};
  const ImageF map = MapOf(64, 32, [](Vec3 d) { return Vec3{1, 1, 1} * (0.2f + std::max(0.0f, d.x)); });
  const FrameLayers fa = RenderQuad(a, map), fb = RenderQuad(b, map);
  ASSERT_EQ(fa.object.pixels().size(), fb.object.pixels().size());
  int covered = 0;
  for (std::size_t i = 0; i < fa.object.pixels().size(); ++i) {
    EXPECT_EQ(fa.object.pixels()[i], fb.object.pixels()[i]) << i;
    covered += i % 4 == 3 && fa.object.pixels()[i] > 0;
  }
  EXPECT_GT(covered, 500);
}

// A normal map whose normals lean toward the texture's +Y (green up: glTF's convention) lights
// the quad from above: brighter under a sky above it than a map leaning toward -Y, and a lean
// toward +X (red: the tangent, +u) brighter under light from the right.
TEST(GltfAsset, NormalMapLeansTheRightWay) {
  vbl::test::ScratchDir dir;
  const ImageF from_above = MapOf(64, 32, [](Vec3 d) { return Vec3{1, 1, 1} * (d.y > 0.3f ? 4.0f : 0.0f); });
  const ImageF from_right = MapOf(64, 32, [](Vec3 d) { return Vec3{1, 1, 1} * (d.x > 0.3f ? 4.0f : 0.0f); });
  auto mean_under = [&](std::array<unsigned char, 3> code, const ImageF& map) {
    gltf_test::QuadAsset a;
    a.normal_texture = gltf_test::ConstantTexture(8, code);
    const std::string name = fmt::format("n{}_{}_{}", code[0], code[1], code[2]);
    const FrameLayers f = RenderQuad(QuadScene(gltf_test::WriteQuadGltf(dir.path().string(), name, a)), map);
    double sum = 0;
    for (int y = 16; y < 32; ++y)
      for (int x = 24; x < 40; ++x) sum += f.object.view().Pixel(x, y)[1];
    return sum / 256;
  };
  // 40 degrees of lean: (sin, 0, cos) coded as 255 (v + 1) / 2.
  const unsigned char lo = 46, mid = 128, hi = 210, up = 225;
  const double toward_up = mean_under({mid, hi, up}, from_above), toward_down = mean_under({mid, lo, up}, from_above);
  EXPECT_GT(toward_up, 1.3 * toward_down);
  const double toward_right = mean_under({hi, mid, up}, from_right), toward_left = mean_under({lo, mid, up}, from_right);
  EXPECT_GT(toward_right, 1.3 * toward_left);
}

TEST(GltfAsset, MissingTextureIsOneLineAndTheFactorRenders) {
  vbl::test::ScratchDir dir;
  gltf_test::QuadAsset a;
  a.missing_texture = "gone.png";
  const Scene s = QuadScene(gltf_test::WriteQuadGltf(dir.path().string(), "missing", a));
  ASSERT_EQ(s.meshes[0].asset_notes.size(), 1u);
  EXPECT_NE(s.meshes[0].asset_notes[0].find("missing.gltf: material 'quad': base colour texture 'gone.png'"),
            std::string::npos)
      << s.meshes[0].asset_notes[0];
  EXPECT_FALSE(s.meshes[0].surfaces[0].base_color_map);
}

TEST(GltfAsset, UnsupportedExtensionsAreNamed) {
  vbl::test::ScratchDir dir;
  gltf_test::QuadAsset used;
  used.extensions_used = R"("KHR_materials_clearcoat")";
  const Scene s = QuadScene(gltf_test::WriteQuadGltf(dir.path().string(), "clearcoat", used));
  ASSERT_EQ(s.meshes[0].asset_notes.size(), 1u);
  EXPECT_NE(s.meshes[0].asset_notes[0].find("uses KHR_materials_clearcoat, which vbl does not implement"), std::string::npos);
  gltf_test::QuadAsset compressed;
  compressed.extensions_used = compressed.extensions_required = R"("EXT_meshopt_compression")";
  const std::string path = gltf_test::WriteQuadGltf(dir.path().string(), "meshopt", compressed);
  const std::string e = ErrorOf([&] { CheckGltfExtensions(path); });
  EXPECT_NE(e.find("meshopt.gltf: the file requires EXT_meshopt_compression"), std::string::npos) << e;
}

// Three triangles on one edge (a fin): counted, named in one line, rendered as they are.
TEST(GltfAsset, NonManifoldEdgesAreNamed) {
  vbl::test::ScratchDir dir;
  std::ofstream(dir / "fin.obj") << "v 0 0 0\nv 1 0 0\nv 0.5 1 0\nv 0.5 -1 0\nv 0.5 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n";
  const Mesh m = LoadMesh(dir / "fin.obj", {}, 1, 0);
  EXPECT_EQ(m.non_manifold_edges, 1);
  ASSERT_EQ(m.asset_notes.size(), 1u);
  EXPECT_NE(m.asset_notes[0].find("fin.obj: 1 edge(s) shared by more than two triangles"), std::string::npos) << m.asset_notes[0];
  EXPECT_EQ(m.indices.size(), 9u);
}

TEST(GltfAsset, SceneMaterialOverridesTheAssets) {
  vbl::test::ScratchDir dir;
  gltf_test::QuadAsset a;
  a.base_color_texture = gltf_test::ConstantTexture(8, {200, 10, 10});
  const std::string gltf = gltf_test::WriteQuadGltf(dir.path().string(), "override", a);
  const std::string camera = dir / "camera.json";
  std::ofstream(camera) << R"({"schema": "vbl.camera/1", "width": 64, "height": 48, "fov_y_deg": 30,
                               "camera_to_world": [1,0,0,0,1,0,0,0,1], "position_m": [0, 0, 3]})";
  std::ofstream(dir / "a.json") << R"({"schema": "vbl.scene/1", "camera": "camera.json",
      "objects": [{"mesh": "override.gltf"}, {"mesh": "override.gltf", "material": {"kind": "lambert", "kd": [0.2, 0.2, 0.2]}}]})";
  const Scene s = LoadScene(dir / "a.json");
  EXPECT_TRUE(s.meshes[0].textured());
  EXPECT_FALSE(s.meshes[1].textured());
  EXPECT_EQ(s.meshes[1].material.kd.x, 0.2f);
}

// ---- The DamagedHelmet ----

TEST(Helmet, LoadsItsFiveTexturesAndItsFrame) {
  VBL_REQUIRE_SHARED(path, "models/DamagedHelmet/DamagedHelmet.gltf");
  const Mesh m = LoadMesh(path, {}, 1, 0);
  ASSERT_EQ(m.surfaces.size(), 1u);
  EXPECT_TRUE(m.asset_notes.empty()) << m.asset_notes.front();
  const SurfaceMaterial& s = m.surfaces[0];
  for (const TextureRef* t : {&s.base_color_map, &s.metallic_roughness_map, &s.normal_map, &s.emissive_map, &s.occlusion_map}) {
    ASSERT_TRUE(*t);
    EXPECT_EQ(t->texture->width(), 2048);
    EXPECT_EQ(t->texture->levels(), 12);
  }
  EXPECT_EQ(s.base_color_map.texture->encoding(), TextureEncoding::kSrgb);
  EXPECT_EQ(s.normal_map.texture->encoding(), TextureEncoding::kLinear);
  // Generated tangents: unit, orthogonal to the normals.
  int bad = 0;
  for (std::size_t i = 0; i < m.tangents.size(); ++i)
    bad += !(std::fabs(Length(m.tangents[i]) - 1) < 1e-3f && std::fabs(Dot(m.tangents[i], m.normals[i])) < 0.05f);
  EXPECT_LT(bad, int(m.tangents.size() / 100));
}

// The dark lines along the helmet's panel seams are its geometry: the panels overlap, and a point
// in the groove sees the neighbouring panel's lip a few millimetres away. Not the shadow rays'
// offset (ten times smaller or larger leaves them), not the shading normals (they agree with the
// triangles' there). Pixels of one row across the seam on the crown (1280 x 720, the camera
// 2.2 m in front, 0.5 m up).
TEST(Helmet, SeamsAreTheMeshNotTheOffsetOrTheNormals) {
  VBL_REQUIRE_SHARED(path, "models/DamagedHelmet/DamagedHelmet.gltf");
  Scene s;
  s.camera.width = 1280;
  s.camera.height = 720;
  s.camera.fov_y_deg = 40;
  s.camera.position_m[1] = 0.5;
  s.camera.position_m[2] = 2.2;
  s.camera = s.camera.Resolved();
  s.meshes.push_back(LoadMesh(path, {}, 1, 0));
  const EmbreeScene rt(s);
  const Vec3 o{0, 0.5f, 2.2f};
  double smooth_blocked = 0, seam_blocked = 0, worst_offset_change = 0;
  float seam_nearest = 1e9f, worst_normals = 1;
  for (int x = 530; x < 559; ++x) {
    const Hit h = rt.Intersect(o, s.camera.PixelDirection(x + 0.5, 530.5));
    ASSERT_TRUE(h.hit) << x;
    worst_normals = std::min(worst_normals, Dot(h.normal, h.geometric));
    Pcg32 rng(1, std::uint64_t(x));
    int blocked[3] = {0, 0, 0};
    float nearest = 1e9f;
    const int rays = 512;
    for (int k = 0; k < rays; ++k) {
      const Vec3 wi = SampleCosine(h.normal, rng(), rng());
      const float offsets[3] = {1e-5f, 1e-4f, 1e-3f};
      for (int j = 0; j < 3; ++j) blocked[j] += !rt.Visible(h.position + h.normal * offsets[j], wi, offsets[j]);
      const Hit b = rt.Intersect(h.position + h.normal * 1e-4f + wi * 1e-4f, wi);
      if (b.hit) nearest = std::min(nearest, b.t);
    }
    const double f = blocked[1] / double(rays);
    if (x < 538) {
      for (int j = 0; j < 3; ++j) smooth_blocked = std::max(smooth_blocked, blocked[j] / double(rays));
    } else {
      seam_blocked = std::max(seam_blocked, f);
      seam_nearest = std::min(seam_nearest, nearest);
    }
    // Ten times the offset either way moves the blocked share only where the lip is that close.
    for (int j : {0, 2}) worst_offset_change = std::max(worst_offset_change, std::fabs(blocked[j] - blocked[1]) / double(rays));
  }
  EXPECT_GT(worst_normals, 0.95f);          // not the shading normals
  EXPECT_LT(worst_offset_change, 0.2);      // not the offset: no acne that a larger one would lift
  EXPECT_LT(smooth_blocked, 0.01);          // the panel beside it sees its whole sky at every offset
  EXPECT_GT(seam_blocked, 0.5);             // the groove: more than half its sky behind the lip
  EXPECT_LT(seam_nearest, 5e-3f);           // a few millimetres away
}

}  // namespace
}  // namespace vbl::render
