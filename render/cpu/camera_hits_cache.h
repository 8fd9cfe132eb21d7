// The camera samples of a scene that does not move: each sample's direction and first hit are
// the same every frame. vbl live renders one fixed camera and scene for a whole take, so it
// traces them once instead of once a frame (the lens model's inversion and the camera rays were
// half of a MIS 1 + 1 preview frame: bench/live). RenderFrame fills and reads it; a change of
// camera or sample count refills it; an animated scene never uses it.
#pragma once

#include <array>
#include <vector>

#include "core/calibration_files.h"
#include "render/cpu/embree_scene.h"

namespace vbl::render {

class CameraHitsCache {
 public:
  // True when the cache holds `camera`'s samples at n x n a pixel in the scene `rt` traces.
  bool Holds(const EmbreeScene& rt, const CameraCalibration& camera, int n) const {
    return !hits_.empty() && scene_ == &rt && key_ == KeyOf(camera, n);
  }
  // Makes room for `camera` at n x n (contents to be written by the caller, sample by sample in
  // the image's row-major pixel order, each pixel's n x n in a row).
  void Reset(const EmbreeScene& rt, const CameraCalibration& camera, int n) {
    scene_ = &rt;
    key_ = KeyOf(camera, n);
    const std::size_t count = std::size_t(camera.width) * std::size_t(camera.height) * std::size_t(n * n);
    directions_.assign(count, Vec3{});
    hits_.assign(count, Hit{});
  }
  Vec3* directions() { return directions_.data(); }
  Hit* hits() { return hits_.data(); }
  const Vec3* directions() const { return directions_.data(); }
  const Hit* hits() const { return hits_.data(); }

 private:
  using Key = std::array<double, 24>;
  static Key KeyOf(const CameraCalibration& c, int n) {
    const CameraCalibration r = c.Resolved();
    Key k{double(r.width), double(r.height), r.fx, r.fy, r.cx, r.cy, double(n)};
    for (int i = 0; i < 5; ++i) k[std::size_t(7 + i)] = r.distortion[i];
    for (int i = 0; i < 9; ++i) k[std::size_t(12 + i)] = r.camera_to_world.m[i / 3][i % 3];
    for (int i = 0; i < 3; ++i) k[std::size_t(21 + i)] = r.position_m[i];
    return k;
  }
  const EmbreeScene* scene_ = nullptr;
  Key key_{};
  std::vector<Vec3> directions_;
  std::vector<Hit> hits_;
};

}  // namespace vbl::render
