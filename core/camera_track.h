// A moving camera's pose per frame, as a matchmove department delivers it:
//  - Nuke / Houdini channel files (.chan): one line per frame, `frame tx ty tz rx ry rz [vfov]`,
//    Euler angles in degrees applied in a named order (Nuke's default ZXY: Z first, then X,
//    then Y, so camera_to_world = Ry Rx Rz), the optional last column the vertical field of view
//    in degrees; '#' starts a comment;
//  - glTF 2.0 and FBX files through assimp (a camera node's global transform with its
//    animation's channels, sampled at each frame's time (frame - start_frame) / fps, positions
//    and scales interpolated linearly, rotations spherically; in a child process, as meshes).
// Poses are in the world of the set (the ground chart's, core/calibration_files.h), metres; a
// camera looks along its -Z with +Y up (glTF's and Nuke's convention, the plate camera's too).
#pragma once

#include <map>
#include <string>

#include "core/calibration_files.h"
#include "core/mat3.h"

namespace vbl {

// Which axis turns first: kZXY is R = Ry Rx Rz (Z applied first).
enum class RotationOrder { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };
RotationOrder ParseRotationOrder(const std::string& name);  // "ZXY", case-insensitive
const char* RotationOrderName(RotationOrder order);

// The rotation of Euler angles (degrees about X, Y, Z) applied in `order`.
Mat3 EulerToMatrix(const double degrees[3], RotationOrder order);
// The angles (degrees) that EulerToMatrix turns back into `r` (a rotation), for writing tracks.
void MatrixToEuler(const Mat3& r, RotationOrder order, double degrees[3]);

struct CameraPose {
  Mat3 camera_to_world;
  double position_m[3] = {0, 0, 0};
  double vfov_deg = 0;  // 0: not in the track (the intrinsics file's focal length holds)
};

struct CameraTrack {
  std::string source;  // the file, for messages
  std::map<int, CameraPose> frames;
  bool constant = false;  // one pose for every frame (an animated file without an animation)
  // Throws Error "<source>: no camera for frame N (the track has frames A-B)".
  const CameraPose& At(int frame) const;
  bool empty() const { return frames.empty(); }
};

struct TrackReadOptions {
  RotationOrder rotation_order = RotationOrder::kZXY;  // .chan only
  double fps = 0;        // glTF / FBX: the plate's frame rate (required for those)
  int start_frame = 1;   // glTF / FBX: the frame shown at the animation's time 0
  std::string camera;    // glTF / FBX: the camera's node name; empty: the file's only camera
};

// By extension: .chan, or .gltf / .glb / .fbx (anything else assimp reads with a camera).
// Throws Error naming the file and line or field.
CameraTrack LoadCameraTrack(const std::string& path, const TrackReadOptions& options);
CameraTrack ParseChan(const std::string& text, const std::string& source, RotationOrder order);
CameraTrack LoadAnimatedCameraTrack(const std::string& path, const TrackReadOptions& options);
// A node's rigid animation in a glTF / FBX file (an animated object): its global transform at
// each frame of the animation (as LoadAnimatedCameraTrack samples it) and at rest (the file's
// own transforms, what a mesh import with the transforms applied shows). `options.camera` names
// the node; empty: the first node holding a mesh whose transform is animated.
struct NodePose {
  Mat3 rotation;
  double scale = 1;  // uniform; a node scaled unevenly is refused
  double position_m[3] = {0, 0, 0};
};
struct NodeAnimation {
  std::string node;
  NodePose rest;
  std::map<int, NodePose> frames;
};
NodeAnimation LoadNodeAnimation(const std::string& path, const TrackReadOptions& options);

// The channel file of a track (7 columns, 8 where it has a field of view).
std::string ChanText(const CameraTrack& track, RotationOrder order);

// The plate camera at one pose: the lens of `lens` (its intrinsics and distortion) at the
// pose's position and rotation; a field of view in the track scales both focal lengths
// (a zoom), the principal point and distortion kept.
CameraCalibration CameraAtPose(const CameraCalibration& lens, const CameraPose& pose);

}  // namespace vbl
