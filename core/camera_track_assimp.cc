// LoadAnimatedCameraTrack: a camera node of a glTF / FBX file and its animation, through assimp,
// in a child process (core/isolated_child.h): a damaged file is one line naming it.
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <fmt/format.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <vector>

#include "core/camera_track.h"
#include "core/error.h"
#include "core/isolated_child.h"

namespace vbl {
namespace {

const aiNodeAnim* ChannelOf(const aiScene* s, const aiString& node) {
  for (unsigned a = 0; a < s->mNumAnimations; ++a)
    for (unsigned c = 0; c < s->mAnimations[a]->mNumChannels; ++c)
      if (s->mAnimations[a]->mChannels[c]->mNodeName == node) return s->mAnimations[a]->mChannels[c];
  return nullptr;
}

// Keys at tick t: held before the first and after the last, linear (slerp) between.
template <class Key, class Lerp>
auto KeyAt(const Key* keys, unsigned n, double t, Lerp&& lerp) {
  if (n == 1 || t <= keys[0].mTime) return keys[0].mValue;
  for (unsigned i = 1; i < n; ++i) {
    if (t <= keys[i].mTime) {
      const double span = keys[i].mTime - keys[i - 1].mTime;
      const float f = span > 0 ? float((t - keys[i - 1].mTime) / span) : 1.0f;
      return lerp(keys[i - 1].mValue, keys[i].mValue, f);
    }
  }
  return keys[n - 1].mValue;
}

aiMatrix4x4 LocalAt(const aiScene* s, const aiNode* node, double tick) {
  const aiNodeAnim* ch = ChannelOf(s, node->mName);
  if (!ch) return node->mTransformation;
  aiVector3D scaling, position;
  aiQuaternion rotation;
  node->mTransformation.Decompose(scaling, rotation, position);
  auto lerp = [](const aiVector3D& a, const aiVector3D& b, float f) { return a + (b - a) * f; };
  if (ch->mNumPositionKeys > 0) position = KeyAt(ch->mPositionKeys, ch->mNumPositionKeys, tick, lerp);
  if (ch->mNumScalingKeys > 0) scaling = KeyAt(ch->mScalingKeys, ch->mNumScalingKeys, tick, lerp);
  if (ch->mNumRotationKeys > 0) {
    rotation = KeyAt(ch->mRotationKeys, ch->mNumRotationKeys, tick, [](const aiQuaternion& a, const aiQuaternion& b, float f) {
      aiQuaternion out;
      aiQuaternion::Interpolate(out, a, b, f);
      return out.Normalize();
    });
  }
  return aiMatrix4x4(scaling, rotation, position);
}

aiMatrix4x4 GlobalAt(const aiScene* s, const aiNode* node, double tick) {
  aiMatrix4x4 m = LocalAt(s, node, tick);
  for (const aiNode* p = node->mParent; p; p = p->mParent) m = LocalAt(s, p, tick) * m;
  return m;
}

// The latest key time (ticks) of any channel on the node's path to the root; 0: none animated.
double LastKey(const aiScene* s, const aiNode* node) {
  double last = -1;
  for (const aiNode* n = node; n; n = n->mParent) {
    if (const aiNodeAnim* ch = ChannelOf(s, n->mName)) {
      if (ch->mNumPositionKeys) last = std::max(last, ch->mPositionKeys[ch->mNumPositionKeys - 1].mTime);
      if (ch->mNumRotationKeys) last = std::max(last, ch->mRotationKeys[ch->mNumRotationKeys - 1].mTime);
      if (ch->mNumScalingKeys) last = std::max(last, ch->mScalingKeys[ch->mNumScalingKeys - 1].mTime);
    }
  }
  return last;
}

double TicksPerSecond(const aiScene* s, const aiNode* node) {
  for (unsigned a = 0; a < s->mNumAnimations; ++a)
    for (unsigned c = 0; c < s->mAnimations[a]->mNumChannels; ++c)
      for (const aiNode* n = node; n; n = n->mParent)
        if (s->mAnimations[a]->mChannels[c]->mNodeName == n->mName)
          return s->mAnimations[a]->mTicksPerSecond > 0 ? s->mAnimations[a]->mTicksPerSecond : 25.0;  // assimp's default
  return 25.0;
}

// In the child: the poses, as (frame, camera_to_world row-major, position) records.
std::string ImportTrack(const std::string& path, const TrackReadOptions& o, bool gltf, std::string* payload) {
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(path, aiProcess_ValidateDataStructure);
  if (!s) return fmt::format("cannot read a camera track: {}", importer.GetErrorString());
  if (s->mNumCameras == 0) return "the file holds no camera";
  const aiCamera* cam = nullptr;
  std::string names;
  for (unsigned i = 0; i < s->mNumCameras; ++i) {
    names += (i ? ", " : "") + std::string(s->mCameras[i]->mName.C_Str());
    if (o.camera.empty() ? s->mNumCameras == 1 : o.camera == s->mCameras[i]->mName.C_Str()) cam = s->mCameras[i];
  }
  if (!cam) {
    return o.camera.empty() ? fmt::format("the file holds {} cameras ({}): name one", s->mNumCameras, names)
                            : fmt::format("no camera named '{}' (the file has: {})", o.camera, names);
  }
  const aiNode* node = s->mRootNode ? s->mRootNode->FindNode(cam->mName) : nullptr;
  if (!node) return fmt::format("camera '{}' is on no node", cam->mName.C_Str());
  // The camera's own frame in its node: looking along mLookAt with mUp up.
  aiVector3D look = cam->mLookAt, up = cam->mUp;
  look.Normalize();
  up = (up - look * (up * look)).Normalize();
  const aiVector3D right = look ^ up;
  const double tps = TicksPerSecond(s, node), last = LastKey(s, node);
  const bool animated = last >= 0;
  const int count = animated ? int(std::floor(last / tps * o.fps + 1e-6)) + 1 : 1;
  if (count > 10'000'000) return fmt::format("the animation is {:.0f} s long at {} frames/s", last / tps, o.fps);
  const std::uint8_t constant = !animated;
  AppendBytes(payload, &constant);
  for (int k = 0; k < count; ++k) {
    const std::int32_t frame = o.start_frame + k;
    const aiMatrix4x4 g = GlobalAt(s, node, animated ? k / o.fps * tps : 0.0);
    aiVector3D scaling, position;
    aiQuaternion rotation;
    g.Decompose(scaling, rotation, position);
    const aiMatrix3x3 r = rotation.GetMatrix();
    const aiVector3D axes[3] = {r * right, r * up, r * -look};
    // glTF places a camera at its node's origin, looking along -Z; assimp 5.2's glTF 2 importer
    // copies the node's rest translation into mPosition as well (the fixture's track came out
    // displaced by it), so for glTF the node alone places the camera.
    const aiVector3D eye = g * (gltf ? aiVector3D(0, 0, 0) : cam->mPosition);
    double rec[12];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) rec[3 * i + j] = axes[j][i];  // columns: the camera's axes in the world
    rec[9] = eye.x, rec[10] = eye.y, rec[11] = eye.z;
    for (double v : rec) {
      if (!std::isfinite(v)) return fmt::format("frame {}: the camera's transform is not finite", frame);
    }
    AppendBytes(payload, &frame);
    AppendBytes(payload, rec, 12);
  }
  return {};
}

// A node's pose record: rotation (row-major), scale, position; false where the scale is uneven.
bool PoseRecord(const aiMatrix4x4& g, double rec[13]) {
  aiVector3D scaling, position;
  aiQuaternion rotation;
  g.Decompose(scaling, rotation, position);
  const double s = (scaling.x + scaling.y + scaling.z) / 3;
  if (!(s > 0) || std::fabs(scaling.x - s) > 1e-4 * s || std::fabs(scaling.y - s) > 1e-4 * s ||
      std::fabs(scaling.z - s) > 1e-4 * s) {
    return false;
  }
  const aiMatrix3x3 r = rotation.GetMatrix();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rec[3 * i + j] = r[i][j];
  rec[9] = s;
  rec[10] = position.x, rec[11] = position.y, rec[12] = position.z;
  return true;
}

const aiNode* FirstAnimatedMeshNode(const aiScene* s, const aiNode* n) {
  if (n->mNumMeshes > 0 && LastKey(s, n) >= 0) return n;
  for (unsigned i = 0; i < n->mNumChildren; ++i)
    if (const aiNode* f = FirstAnimatedMeshNode(s, n->mChildren[i])) return f;
  return nullptr;
}

// In the child: the node's name, its rest pose, then (frame, pose) records.
std::string ImportNodeAnimation(const std::string& path, const TrackReadOptions& o, std::string* payload) {
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(path, aiProcess_ValidateDataStructure);
  if (!s || !s->mRootNode) return fmt::format("cannot read an animation: {}", s ? "no nodes" : importer.GetErrorString());
  const aiNode* node = o.camera.empty() ? FirstAnimatedMeshNode(s, s->mRootNode) : s->mRootNode->FindNode(o.camera.c_str());
  if (!node) {
    return o.camera.empty() ? std::string("no node holding a mesh is animated") : fmt::format("no node named '{}'", o.camera);
  }
  const double tps = TicksPerSecond(s, node), last = LastKey(s, node);
  if (last < 0) return fmt::format("node '{}' is not animated", node->mName.C_Str());
  const int count = int(std::floor(last / tps * o.fps + 1e-6)) + 1;
  if (count > 10'000'000) return fmt::format("the animation is {:.0f} s long at {} frames/s", last / tps, o.fps);
  const std::uint64_t name_size = node->mName.length;
  AppendBytes(payload, &name_size);
  payload->append(node->mName.C_Str(), name_size);
  aiMatrix4x4 rest = node->mTransformation;
  for (const aiNode* p = node->mParent; p; p = p->mParent) rest = p->mTransformation * rest;
  double rec[13];
  if (!PoseRecord(rest, rec)) return fmt::format("node '{}' is scaled unevenly (only rigid motion and uniform scale)", node->mName.C_Str());
  AppendBytes(payload, rec, 13);
  for (int k = 0; k < count; ++k) {
    const std::int32_t frame = o.start_frame + k;
    if (!PoseRecord(GlobalAt(s, node, k / o.fps * tps), rec)) {
      return fmt::format("frame {}: node '{}' is scaled unevenly (only rigid motion and uniform scale)", frame, node->mName.C_Str());
    }
    for (double v : rec) {
      if (!std::isfinite(v)) return fmt::format("frame {}: the node's transform is not finite", frame);
    }
    AppendBytes(payload, &frame);
    AppendBytes(payload, rec, 13);
  }
  return {};
}

NodePose PoseOf(const double rec[13]) {
  NodePose p;
  p.rotation = Mat3::FromRowMajor(rec);
  p.scale = rec[9];
  for (int i = 0; i < 3; ++i) p.position_m[i] = rec[10 + i];
  return p;
}

}  // namespace

NodeAnimation LoadNodeAnimation(const std::string& path, const TrackReadOptions& o) {
  if (!(o.fps > 0 && o.fps < 1000)) Fail("{}: an animated object needs the plate's frame rate (fps), got {}", path, o.fps);
  const std::string bytes = RunInChild(path, "animation importer (assimp)", {}, [&](std::string* payload) {
    return ImportNodeAnimation(path, o, payload);
  });
  ByteReader in(bytes);
  NodeAnimation a;
  std::uint64_t name_size = 0;
  double rec[13];
  if (!in.Take(&name_size) || name_size > in.left()) Fail("{}: the animation importer's answer is garbled", path);
  a.node.resize(name_size);
  if (!in.Take(a.node.data(), name_size) || !in.Take(rec, 13)) Fail("{}: the animation importer's answer is cut short", path);
  a.rest = PoseOf(rec);
  while (in.left() > 0) {
    std::int32_t frame;
    if (!in.Take(&frame) || !in.Take(rec, 13)) Fail("{}: the animation importer's answer is cut short", path);
    a.frames.emplace(frame, PoseOf(rec));
  }
  return a;
}

CameraTrack LoadAnimatedCameraTrack(const std::string& path, const TrackReadOptions& o) {
  if (!(o.fps > 0 && o.fps < 1000)) Fail("{}: an animated camera file needs the plate's frame rate (fps), got {}", path, o.fps);
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  const bool gltf = ext == ".gltf" || ext == ".glb";
  const std::string bytes = RunInChild(path, "camera importer (assimp)", {}, [&](std::string* payload) {
    return ImportTrack(path, o, gltf, payload);
  });
  ByteReader in(bytes);
  CameraTrack track;
  track.source = path;
  std::uint8_t constant = 0;
  if (!in.Take(&constant)) Fail("{}: the camera importer's answer is garbled", path);
  track.constant = constant != 0;
  while (in.left() > 0) {
    std::int32_t frame;
    double rec[12];
    if (!in.Take(&frame) || !in.Take(rec, 12)) Fail("{}: the camera importer's answer is cut short", path);
    CameraPose pose;
    pose.camera_to_world = Mat3::FromRowMajor(rec);
    for (int i = 0; i < 3; ++i) pose.position_m[i] = rec[9 + i];
    track.frames.emplace(frame, pose);
  }
  if (track.frames.empty()) Fail("{}: the camera has no pose", path);
  return track;
}

}  // namespace vbl
