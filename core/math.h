// Small fixed-size vector math shared by every stage and, later, by CUDA kernels: plain structs,
// inline functions, no exceptions or containers, so nvcc can compile this header unchanged.
#pragma once

#include <cmath>

#if defined(__CUDACC__)
#define VBL_HD __host__ __device__
#else
#define VBL_HD
#endif

// A hint to start loading the cache line at p (no effect on results; none on a GPU).
#if defined(__GNUC__) && !defined(__CUDA_ARCH__)
#define VBL_PREFETCH(p) __builtin_prefetch(p)
#else
#define VBL_PREFETCH(p) ((void)0)
#endif

namespace vbl {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr float kPiF = 3.14159265358979323846f;

struct Vec3 {
  float x = 0, y = 0, z = 0;
  VBL_HD constexpr Vec3() = default;
  VBL_HD constexpr Vec3(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
  VBL_HD constexpr float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

VBL_HD inline constexpr Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
VBL_HD inline constexpr Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
VBL_HD inline constexpr Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
VBL_HD inline constexpr Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
VBL_HD inline constexpr Vec3 operator*(float s, Vec3 a) { return a * s; }
VBL_HD inline constexpr Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
VBL_HD inline constexpr Vec3 operator/(Vec3 a, float s) { return {a.x / s, a.y / s, a.z / s}; }
VBL_HD inline constexpr float Dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
VBL_HD inline constexpr Vec3 Cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
VBL_HD inline float Length(Vec3 a) { return std::sqrt(Dot(a, a)); }
// Returns a unit vector; the zero vector stays zero instead of becoming NaN.
VBL_HD inline Vec3 Normalize(Vec3 a) {
  const float len = Length(a);
  return len > 0.0f ? a / len : Vec3{};
}

VBL_HD inline constexpr float Clamp(float v, float lo, float hi) {
  return v < lo ? lo : (v > hi ? hi : v);
}

}  // namespace vbl
