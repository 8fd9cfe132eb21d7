// What vbl-render draws: triangle meshes with a transform and a material each, an optional
// shadow-catcher ground plane, and the camera (the plate's). Scene files are JSON, schema
// vbl.scene/1:
//   {"schema": "vbl.scene/1",
//    "camera": "plate_camera.json"            (a vbl.camera/1 file, relative to the scene file)
//    "objects": [{"mesh": "bunny.ply" | "sphere", "radius": 0.5 (sphere only),
//                 "translate": [x, y, z], "scale": 1, "rotate_y_deg": 0,
//                 "material": {"kind": "lambert" | "modified-phong" | "blinn-phong" | "ggx",
//                              "kd": [r, g, b], "ks": [r, g, b], "exponent": 50 (Phong forms),
//                              "roughness": 0.3 (GGX alpha)}}],
//    "ground": {"height_m": 0, "albedo": [r, g, b]}}   (optional shadow catcher)
// Meshes load through assimp (glTF, OBJ, PLY, ...); a missing or empty mesh is an error naming
// the file; degenerate triangles are dropped and counted.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/calibration_files.h"
#include "render/bsdf.h"

namespace vbl::render {

struct Mesh {
  std::vector<Vec3> positions, normals;  // per vertex, world space
  std::vector<unsigned> indices;         // 3 per triangle
  Material material;
  std::string name;
  int dropped_degenerate = 0;  // triangles of zero area or with a non-finite vertex
};

struct Ground {
  float height_m = 0;
  Vec3 albedo{0.3f, 0.3f, 0.3f};
};

struct Scene {
  std::vector<Mesh> meshes;
  std::optional<Ground> ground;
  CameraCalibration camera;
};

Scene LoadScene(const std::string& path);

// A UV sphere (the analytic normal at every vertex), for tests and default scenes.
Mesh MakeSphere(Vec3 centre, float radius, int segments = 128);

// Reads a mesh file with assimp into world space (scale, rotate about +Y, translate).
Mesh LoadMesh(const std::string& path, Vec3 translate, float scale, float rotate_y_deg);

}  // namespace vbl::render
