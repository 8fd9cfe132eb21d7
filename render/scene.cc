#include "render/scene.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>

#include "core/config.h"
#include "core/error.h"
#include "core/mat3.h"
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
  for (std::size_t i = 0; i + 2 < m.indices.size(); i += 3) {
    const Vec3 a = m.positions[m.indices[i]], b = m.positions[m.indices[i + 1]], c = m.positions[m.indices[i + 2]];
    // A non-finite vertex (a NaN or Inf in the file, or a scale that overflowed) makes the
    // triangle unusable too: dropped and counted with the degenerate ones (said outright: its
    // cross product is mostly NaN, but 0 x Inf need not be the only way).
    const bool finite = std::isfinite(Dot(a, a) + Dot(b, b) + Dot(c, c));
    if (finite && Length(Cross(b - a, c - a)) > 1e-12f) {
      kept.insert(kept.end(), {m.indices[i], m.indices[i + 1], m.indices[i + 2]});
    } else {
      ++m.dropped_degenerate;
    }
  }
  m.indices.swap(kept);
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

Mesh LoadMesh(const std::string& path, Vec3 translate, float scale, float rotate_y_deg) {
  if (!fs::is_regular_file(path)) Fail("{}: no such mesh file", path);
  const ImportedMesh in = ImportMesh(path);  // in a child process: a damaged file cannot crash us
  Mesh m;
  m.name = fs::path(path).filename().string();
  const Mat3 r = RotationY(rotate_y_deg * kPi / 180);
  for (std::size_t i = 0; i + 2 < in.positions.size(); i += 3) {
    const Vec3 p{in.positions[i], in.positions[i + 1], in.positions[i + 2]};
    m.positions.push_back(r * (p * scale) + translate);
    m.normals.push_back(Normalize(r * Vec3{in.normals[i], in.normals[i + 1], in.normals[i + 2]}));
  }
  m.indices.assign(in.indices.begin(), in.indices.end());
  DropDegenerate(m);
  if (m.indices.empty()) Fail("{}: the mesh has no usable triangles", path);
  if (m.dropped_degenerate > 0)
    spdlog::warn("{}: {} triangle(s) of zero area or with a non-finite vertex dropped", path, m.dropped_degenerate);
  return m;
}

Scene LoadScene(const std::string& path) {
  ConfigFile file(path, "vbl.scene", 1);
  ConfigNode& r = file.root();
  const fs::path folder = fs::path(path).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (folder / p).string(); };
  Scene scene;
  scene.camera = LoadCameraCalibration(resolve(r.Required<std::string>("camera")));
  for (ConfigNode& o : r.Array("objects")) {
    const std::string mesh = o.Required<std::string>("mesh");
    const auto t = o.Optional<std::vector<double>>("translate", {0, 0, 0});
    if (t.size() != 3) o.FailAt("translate", "expected [x, y, z]");
    const Vec3 translate{float(t[0]), float(t[1]), float(t[2])};
    Mesh m = mesh == "sphere" ? MakeSphere(translate, float(o.Number("radius", 0.5, 1e-6, 1e6)))
                              : LoadMesh(resolve(mesh), translate, float(o.Number("scale", 1, 1e-9, 1e9)),
                                         float(o.Number("rotate_y_deg", 0, -360, 360)));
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
    }
    scene.meshes.push_back(std::move(m));
  }
  if (r.Has("ground")) {
    ConfigNode g = r.Object("ground");
    Ground ground;
    ground.height_m = float(g.Number("height_m", 0, -1e6, 1e6));
    ground.albedo = ReadColor(g, "albedo", ground.albedo);
    scene.ground = ground;
  }
  r.Finish();
  if (scene.meshes.empty()) Fail("{}: /objects: the scene has no objects", path);
  return scene;
}

}  // namespace vbl::render
