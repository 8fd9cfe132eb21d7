// What vbl-render draws: triangle meshes with a transform (or keyframes) and a material each, an
// optional shadow-catcher ground plane, and the camera (the plate's), still or tracked. Scene
// files are JSON, schema vbl.scene/1:
//   {"schema": "vbl.scene/1",
//    "camera": "plate_camera.json"            (a vbl.camera/1 file, relative to the scene file:
//                                              the lens, and the pose where there is no track)
//    "track": {"file": "track/plate.chan",    (optional: the camera's pose per frame,
//              "rotation_order": "ZXY",        core/camera_track.h; fps, start_frame and
//              "fps": 24, "start_frame": 1,    camera for glTF / FBX files)
//              "camera": "plate"},
//    "objects": [{"mesh": "bunny.ply" | "sphere", "radius": 0.5 (sphere only),
//                 "translate": [x, y, z], "scale": 1,
//                 "rotate_y_deg": 0  or  "rotate": {"axis": [x, y, z], "deg": 30},
//                 "keyframes": [{"frame": 1, "translate": [...], "rotate": {...}, "scale": 1}, ...]
//                    (instead of the still transform: per frame, translation and scale
//                     linear, rotation spherical-linear between keys, held outside them),
//                 "animation": {"fps": 24, "start_frame": 1, "node": "Body"}
//                    (a glTF / FBX file's rigid node animation, sampled per frame; the still
//                     transform places it in the set; node: default the first animated one
//                     holding a mesh),
//                 "material": {"kind": "lambert" | "modified-phong" | "blinn-phong" | "ggx",
//                              "kd": [r, g, b], "ks": [r, g, b], "exponent": 50 (Phong forms),
//                              "roughness": 0.3 (GGX alpha)}
//                    (replaces the asset's own materials; without it a glTF / FBX asset's
//                     metallic-roughness materials and textures are used, render/surface.h),
//                 "occlusion": true (apply the asset's occlusion textures)}],
//    "ground": {"height_m": 0, "albedo": [r, g, b]}  or  {"file": "calib/ground.json"}}
//                                             (optional shadow catcher; the file is what
//                                              vbl-calibrate ground measured)
// Meshes load through assimp (glTF, OBJ, PLY, ...); a missing or empty mesh is an error naming
// the file; degenerate triangles are dropped and counted.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/calibration_files.h"
#include "core/camera_track.h"
#include "core/config.h"
#include "render/bsdf.h"
#include "render/surface.h"

namespace vbl::render {

// A similarity: x -> rotation (scale x) + translate.
struct ObjectTransform {
  Mat3 rotation;
  double scale = 1;
  Vec3 translate;
  Vec3 Apply(Vec3 p) const { return rotation * (p * float(scale)) + translate; }
  Vec3 ApplyInverse(Vec3 p) const { return Transpose(rotation) * (p - translate) * float(1 / scale); }
};

struct Keyframe {
  int frame = 0;
  ObjectTransform transform;
};

struct Mesh {
  std::vector<Vec3> positions, normals;  // per vertex, world space (at the posed frame)
  std::vector<unsigned> indices;         // 3 per triangle
  Material material;                     // every triangle's where there are no surfaces
  std::string name;
  int dropped_degenerate = 0;  // triangles of zero area or with a non-finite vertex
  int non_manifold_edges = 0;  // edges shared by more than two triangles
  // The asset's own materials: per triangle an index into `surfaces` (empty: `material`), and
  // per vertex the texture coordinates and the tangent (world space) with its bitangent sign.
  std::vector<SurfaceMaterial> surfaces;
  std::vector<std::uint32_t> triangle_surfaces;
  std::vector<TexCoord> uvs;
  std::vector<Vec3> tangents;
  std::vector<float> tangent_signs;
  std::vector<std::string> asset_notes;  // what of the asset was left out (render/asset_materials.h)
  bool textured() const { return !surfaces.empty(); }
  // Animated meshes: the object-space vertices and the keyframes (sorted by frame); a still
  // mesh has none (its positions are world space once and for all).
  std::vector<Vec3> rest_positions, rest_normals, rest_tangents;
  std::vector<Keyframe> keys;
  bool animated() const { return !keys.empty(); }
  // The transform at `frame` (identity for a still mesh).
  ObjectTransform TransformAt(int frame) const;
};

struct Ground {
  float height_m = 0;
  Vec3 albedo{0.3f, 0.3f, 0.3f};
};

struct Scene {
  std::vector<Mesh> meshes;
  std::optional<Ground> ground;
  CameraCalibration camera;            // the lens; its pose where there is no track
  std::optional<CameraTrack> track;    // the camera's pose per frame
  std::vector<std::string> inputs;     // files that define the scene (their content is its hash)

  bool animated() const;  // a tracked camera or an animated mesh
  // The camera at `frame` (the track's pose through the lens; Error naming a frame the track lacks).
  CameraCalibration CameraAt(int frame) const;
  // Moves the animated meshes' world vertices and normals to `frame`; false when none moved.
  bool PoseMeshes(int frame);
};

Scene LoadScene(const std::string& path);
// The still twin of a moving scene at `frame`: the camera and every mesh where they are then,
// with no track and no keys (what a moving take's frame is compared with, in tests and benchmarks).
Scene StillSceneAt(const Scene& moving, int frame);
// The "track" section of a scene file or a shot file.
CameraTrack LoadTrackSection(ConfigNode& node, const std::string& folder);

// A UV sphere (the analytic normal at every vertex), for tests and default scenes.
Mesh MakeSphere(Vec3 centre, float radius, int segments = 128);

// Reads a mesh file with assimp into world space (scale, rotate about +Y, translate), with the
// asset's PBR materials and textures where it has them.
Mesh LoadMesh(const std::string& path, Vec3 translate, float scale, float rotate_y_deg);

}  // namespace vbl::render
