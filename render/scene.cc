#include "render/scene.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/config.h"
#include "core/error.h"
#include "core/mat3.h"
#include "render/asset_materials.h"
#include "render/mesh_import.h"

namespace fs = std::filesystem;

namespace vbl::render {
namespace {

Vec3 ReadColor(ConfigNode& node, const std::string& key, Vec3 fallback) {
  const auto v = node.Optional<std::vector<double>>(key, {fallback.x, fallback.y, fallback.z});
  if (v.size() != 3) node.FailAt(key, "expected [r, g, b]");
  for (double c : v) {
    if (!(c >= 0 && c <= 1)) node.FailAt(key, fmt::format("{} is out of range [0, 1]", c));
  }
  return {float(v[0]), float(v[1]), float(v[2])};
}

void DropDegenerate(Mesh& m) {
  std::vector<unsigned> kept;
  std::vector<std::uint32_t> kept_surfaces;
  const bool per_triangle = m.triangle_surfaces.size() * 3 == m.indices.size() && !m.triangle_surfaces.empty();
  for (std::size_t i = 0; i + 2 < m.indices.size(); i += 3) {
    const Vec3 a = m.positions[m.indices[i]], b = m.positions[m.indices[i + 1]], c = m.positions[m.indices[i + 2]];
    // A non-finite vertex (a NaN or Inf in the file, or a scale that overflowed) makes the
    // triangle unusable too: dropped and counted with the degenerate ones (said outright: its
    // cross product is mostly NaN, but 0 x Inf need not be the only way).
    const bool finite = std::isfinite(Dot(a, a) + Dot(b, b) + Dot(c, c));
    if (finite && Length(Cross(b - a, c - a)) > 1e-12f) {
      kept.insert(kept.end(), {m.indices[i], m.indices[i + 1], m.indices[i + 2]});
      if (per_triangle) kept_surfaces.push_back(m.triangle_surfaces[i / 3]);
    } else {
      ++m.dropped_degenerate;
    }
  }
  m.indices.swap(kept);
  if (per_triangle) m.triangle_surfaces.swap(kept_surfaces);
}

// Edges (vertex pairs, by index) used by more than two triangles.
int CountNonManifoldEdges(const std::vector<unsigned>& indices) {
  std::vector<std::uint64_t> edges;
  edges.reserve(indices.size());
  for (std::size_t i = 0; i + 2 < indices.size(); i += 3)
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t a = indices[i + std::size_t(k)], b = indices[i + std::size_t((k + 1) % 3)];
      edges.push_back(std::min(a, b) << 32 | std::max(a, b));
    }
  std::sort(edges.begin(), edges.end());
  int count = 0;
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    count += j - i > 2;
    i = j;
  }
  return count;
}

}  // namespace

Mesh MakeSphere(Vec3 centre, float radius, int segments) {
  Mesh m;
  m.name = "sphere";
  const int rings = segments / 2;
  for (int j = 0; j <= rings; ++j) {
    const float theta = kPiF * j / rings;
    for (int i = 0; i <= segments; ++i) {
      const float phi = 2 * kPiF * i / segments;
      const Vec3 n{std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi)};
      m.normals.push_back(n);
      m.positions.push_back(centre + n * radius);
    }
  }
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < segments; ++i) {
      const unsigned a = unsigned(j * (segments + 1) + i), b = a + 1, c = a + unsigned(segments + 1), d = c + 1;
      m.indices.insert(m.indices.end(), {a, c, b, b, c, d});
    }
  DropDegenerate(m);  // the pole triangles
  return m;
}

namespace {

Mesh LoadMeshWith(const std::string& path, const ObjectTransform& x) {
  if (!fs::is_regular_file(path)) Fail("{}: no such mesh file", path);
  const ImportedMesh in = ImportMesh(path);  // in a child process: a damaged file cannot crash us
  Mesh m;
  m.name = fs::path(path).filename().string();
  for (std::size_t i = 0; i + 2 < in.positions.size(); i += 3) {
    const Vec3 p{in.positions[i], in.positions[i + 1], in.positions[i + 2]};
    m.positions.push_back(x.Apply(p));
    m.normals.push_back(Normalize(x.rotation * Vec3{in.normals[i], in.normals[i + 1], in.normals[i + 2]}));
  }
  m.indices.assign(in.indices.begin(), in.indices.end());
  AssetMaterials materials = LoadAssetMaterials(path, in);
  m.asset_notes = std::move(materials.notes);
  if (!materials.materials.empty()) {
    m.surfaces = std::move(materials.materials);
    m.triangle_surfaces.assign(in.triangle_materials.begin(), in.triangle_materials.end());
    const std::size_t nv = m.positions.size();
    m.uvs.resize(nv);
    m.tangents.assign(nv, Vec3{});
    m.tangent_signs.assign(nv, 1.0f);
    for (std::size_t i = 0; i < nv && 2 * i + 1 < in.uvs.size(); ++i) m.uvs[i] = {in.uvs[2 * i], in.uvs[2 * i + 1]};
    for (std::size_t i = 0; i < nv && 4 * i + 3 < in.tangents.size(); ++i) {
      const Vec3 t{in.tangents[4 * i], in.tangents[4 * i + 1], in.tangents[4 * i + 2]};
      m.tangents[i] = Dot(t, t) > 0 ? Normalize(x.rotation * t) : Vec3{};
      m.tangent_signs[i] = in.tangents[4 * i + 3] < 0 ? -1.0f : 1.0f;
    }
  }
  DropDegenerate(m);
  if (m.indices.empty()) Fail("{}: the mesh has no usable triangles", path);
  if (m.dropped_degenerate > 0)
    spdlog::warn("{}: {} triangle(s) of zero area or with a non-finite vertex dropped", path, m.dropped_degenerate);
  m.non_manifold_edges = CountNonManifoldEdges(m.indices);
  if (m.non_manifold_edges > 0) {
    const std::string line = fmt::format("{}: {} edge(s) shared by more than two triangles (non-manifold): rendered as they are", path, m.non_manifold_edges);
    spdlog::warn("{}", line);
    m.asset_notes.push_back(line);
  }
  return m;
}

Vec3 ReadVec3(ConfigNode& node, const std::string& key, Vec3 fallback) {
  const auto t = node.Optional<std::vector<double>>(key, {fallback.x, fallback.y, fallback.z});
  if (t.size() != 3) node.FailAt(key, "expected [x, y, z]");
  return {float(t[0]), float(t[1]), float(t[2])};
}

// translate, scale and rotate (or rotate_y_deg) of an object or a keyframe.
ObjectTransform ReadTransform(ConfigNode& o) {
  ObjectTransform x;
  x.translate = ReadVec3(o, "translate", {});
  x.scale = o.Number("scale", 1, 1e-9, 1e9);
  if (o.Has("rotate") && o.Has("rotate_y_deg")) o.FailAt("rotate", "give rotate or rotate_y_deg, not both");
  if (o.Has("rotate")) {
    ConfigNode r = o.Object("rotate");
    const Vec3 axis = ReadVec3(r, "axis", {0, 1, 0});
    const double len = std::sqrt(double(Dot(axis, axis)));
    if (!(len > 1e-9)) r.FailAt("axis", "the axis has no length");
    const double deg = r.Number("deg", 0, -1e6, 1e6);
    const Eigen::Matrix3d m =
        Eigen::AngleAxisd(deg * kPi / 180, Eigen::Vector3d(axis.x, axis.y, axis.z) / len).toRotationMatrix();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) x.rotation.m[i][j] = m(i, j);
  } else {
    x.rotation = RotationY(o.Number("rotate_y_deg", 0, -360, 360) * kPi / 180);
  }
  return x;
}

// a after b: a(b(x)).
ObjectTransform Compose(const ObjectTransform& a, const ObjectTransform& b) {
  ObjectTransform x;
  x.rotation = a.rotation * b.rotation;
  x.scale = a.scale * b.scale;
  x.translate = a.rotation * (b.translate * float(a.scale)) + a.translate;
  return x;
}

ObjectTransform Inverse(const ObjectTransform& a) {
  ObjectTransform x;
  x.rotation = Transpose(a.rotation);
  x.scale = 1 / a.scale;
  x.translate = x.rotation * a.translate * float(-x.scale);
  return x;
}

ObjectTransform FromNodePose(const NodePose& p) {
  ObjectTransform x;
  x.rotation = p.rotation;
  x.scale = p.scale;
  x.translate = {float(p.position_m[0]), float(p.position_m[1]), float(p.position_m[2])};
  return x;
}

// The keys of an object animated in its file: per frame, the scene's placement after the node's
// motion since its rest pose (the mesh is imported at rest).
std::vector<Keyframe> FileAnimationKeys(ConfigNode& a, const std::string& mesh, const ObjectTransform& placement) {
  TrackReadOptions o;
  o.fps = a.RequiredNumber("fps", 1e-3, 1000);
  o.start_frame = a.Integer("start_frame", 1, -1000000, 1000000);
  o.camera = a.Optional<std::string>("node", "");
  const NodeAnimation anim = LoadNodeAnimation(mesh, o);
  const ObjectTransform from_rest = Inverse(FromNodePose(anim.rest));
  std::vector<Keyframe> keys;
  for (const auto& [frame, pose] : anim.frames) keys.push_back({frame, Compose(placement, Compose(FromNodePose(pose), from_rest))});
  return keys;
}

Eigen::Quaterniond QuaternionOf(const Mat3& r) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = r.m[i][j];
  return Eigen::Quaterniond(m);
}

}  // namespace

Mesh LoadMesh(const std::string& path, Vec3 translate, float scale, float rotate_y_deg) {
  ObjectTransform x;
  x.translate = translate;
  x.scale = scale;
  x.rotation = RotationY(rotate_y_deg * kPi / 180);
  return LoadMeshWith(path, x);
}

ObjectTransform Mesh::TransformAt(int frame) const {
  if (keys.empty()) return {};
  if (frame <= keys.front().frame) return keys.front().transform;
  if (frame >= keys.back().frame) return keys.back().transform;
  const auto next = std::upper_bound(keys.begin(), keys.end(), frame,
                                     [](int f, const Keyframe& k) { return f < k.frame; });
  const Keyframe& a = *(next - 1);
  const Keyframe& b = *next;
  const double u = double(frame - a.frame) / double(b.frame - a.frame);
  ObjectTransform x;
  x.translate = a.transform.translate + (b.transform.translate - a.transform.translate) * float(u);
  x.scale = a.transform.scale + (b.transform.scale - a.transform.scale) * u;
  const Eigen::Matrix3d r = QuaternionOf(a.transform.rotation).slerp(u, QuaternionOf(b.transform.rotation)).toRotationMatrix();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) x.rotation.m[i][j] = r(i, j);
  return x;
}

bool Scene::animated() const {
  return track.has_value() || std::any_of(meshes.begin(), meshes.end(), [](const Mesh& m) { return m.animated(); });
}

CameraCalibration Scene::CameraAt(int frame) const {
  return track ? CameraAtPose(camera, track->At(frame)) : camera;
}

bool Scene::PoseMeshes(int frame) {
  bool moved = false;
  for (Mesh& m : meshes) {
    if (!m.animated()) continue;
    const ObjectTransform x = m.TransformAt(frame);
    for (std::size_t i = 0; i < m.rest_positions.size(); ++i) {
      m.positions[i] = x.Apply(m.rest_positions[i]);
      m.normals[i] = Normalize(x.rotation * m.rest_normals[i]);
    }
    for (std::size_t i = 0; i < m.rest_tangents.size(); ++i) m.tangents[i] = x.rotation * m.rest_tangents[i];
    moved = true;
  }
  return moved;
}

Scene StillSceneAt(const Scene& moving, int frame) {
  Scene s = moving;
  s.camera = moving.CameraAt(frame);
  s.track.reset();
  s.PoseMeshes(frame);
  for (Mesh& m : s.meshes) {
    m.keys.clear();
    m.rest_positions.clear();
    m.rest_normals.clear();
    m.rest_tangents.clear();
  }
  return s;
}

CameraTrack LoadTrackSection(ConfigNode& t, const std::string& folder) {
  const std::string file = t.Required<std::string>("file");
  const std::string path = fs::path(file).is_absolute() ? file : (fs::path(folder) / file).string();
  TrackReadOptions o;
  o.rotation_order = ParseRotationOrder(t.Optional<std::string>("rotation_order", "ZXY"));
  o.fps = t.Number("fps", 0, 0, 1000);
  o.start_frame = t.Integer("start_frame", 1, -1000000, 1000000);
  o.camera = t.Optional<std::string>("camera", "");
  return LoadCameraTrack(path, o);
}

Scene LoadScene(const std::string& path) {
  ConfigFile file(path, "vbl.scene", 1);
  ConfigNode& r = file.root();
  const fs::path folder = fs::path(path).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (folder / p).string(); };
  Scene scene;
  scene.inputs.push_back(path);
  const std::string camera = resolve(r.Required<std::string>("camera"));
  scene.camera = LoadCameraCalibration(camera);
  scene.inputs.push_back(camera);
  if (r.Has("track")) {
    ConfigNode t = r.Object("track");
    scene.track = LoadTrackSection(t, folder.string());
    scene.inputs.push_back(scene.track->source);
  }
  for (ConfigNode& o : r.Array("objects")) {
    const std::string mesh = o.Required<std::string>("mesh");
    std::vector<Keyframe> keys;
    if (o.Has("keyframes")) {
      for (const char* still : {"translate", "scale", "rotate", "rotate_y_deg"}) {
        if (o.Has(still)) o.FailAt(still, "an object with keyframes takes its transform from them");
      }
      for (ConfigNode& k : o.Array("keyframes")) {
        Keyframe key;
        key.frame = k.Integer("frame", 0, -1000000, 1000000);
        if (!k.Has("frame")) k.FailAt("frame", "every keyframe needs its frame");
        key.transform = ReadTransform(k);
        if (!keys.empty() && key.frame <= keys.back().frame) k.FailAt("frame", "keyframes must be in increasing frame order");
        keys.push_back(key);
      }
      if (keys.empty()) o.FailAt("keyframes", "an empty list (give a still transform instead)");
    }
    ObjectTransform still = keys.empty() ? ReadTransform(o) : ObjectTransform{};
    if (o.Has("animation")) {
      // The node's rigid motion in the mesh file, placed by the still transform.
      if (mesh == "sphere") o.FailAt("animation", "the built-in sphere has no file to take an animation from");
      if (!keys.empty()) o.FailAt("animation", "give keyframes or the file's animation, not both");
      ConfigNode a = o.Object("animation");
      keys = FileAnimationKeys(a, resolve(mesh), still);
      still = ObjectTransform{};
    }
    Mesh m = mesh == "sphere"
                 ? MakeSphere(still.translate, float(o.Number("radius", 0.5, 1e-6, 1e6) * still.scale))
                 : LoadMeshWith(resolve(mesh), still);
    if (mesh != "sphere") scene.inputs.push_back(resolve(mesh));
    if (!keys.empty()) {
      m.rest_positions = m.positions;
      m.rest_normals = m.normals;
      if (m.textured()) {
        // Object space: the still transform's rotation taken back out (keys place the rest pose).
        m.rest_tangents = m.tangents;
      }
      m.keys = std::move(keys);
    }
    if (o.Has("material")) {
      ConfigNode mat = o.Object("material");
      const std::string kind = mat.Choice("kind", "lambert", {"lambert", "modified-phong", "blinn-phong", "ggx"});
      m.material.kind = kind == "lambert"          ? MaterialKind::kLambert
                        : kind == "modified-phong" ? MaterialKind::kModifiedPhong
                        : kind == "ggx"            ? MaterialKind::kGgx
                                                   : MaterialKind::kBlinnPhong;
      m.material.kd = ReadColor(mat, "kd", m.material.kd);
      m.material.ks = ReadColor(mat, "ks", m.material.ks);
      m.material.exponent = float(mat.Number("exponent", 50, 1, 1e4));
      m.material.roughness = float(mat.Number("roughness", 0.3, 1e-3, 1));
      m.surfaces.clear();  // the scene's material replaces the asset's
      m.triangle_surfaces.clear();
    }
    const bool occlusion = o.Optional<bool>("occlusion", true);
    for (SurfaceMaterial& s : m.surfaces) s.apply_occlusion = occlusion;
    scene.meshes.push_back(std::move(m));
  }
  if (r.Has("ground")) {
    ConfigNode g = r.Object("ground");
    Ground ground;
    if (g.Has("file")) {
      if (g.Has("height_m") || g.Has("albedo")) g.FailAt("file", "give the file or height_m and albedo, not both");
      const std::string f = resolve(g.Required<std::string>("file"));
      const GroundCalibration c = LoadGroundCalibration(f);
      ground.height_m = float(c.height_m);
      ground.albedo = {float(c.albedo[0]), float(c.albedo[1]), float(c.albedo[2])};
      scene.inputs.push_back(f);
    } else {
      ground.height_m = float(g.Number("height_m", 0, -1e6, 1e6));
      ground.albedo = ReadColor(g, "albedo", ground.albedo);
    }
    scene.ground = ground;
  }
  r.Finish();
  if (scene.meshes.empty()) Fail("{}: /objects: the scene has no objects", path);
  if (scene.animated()) scene.PoseMeshes(scene.track && !scene.track->empty() ? scene.track->frames.begin()->first : 0);
  return scene;
}

}  // namespace vbl::render
