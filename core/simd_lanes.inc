// Vector helpers at one width, for kernels written once and compiled at several widths
// (capture/merge_ml.cc). Include inside a namespace of its own,
// under the matching `#pragma GCC target`, with VBL_LANES defined:
//   4   SSE2 (any x86-64)        8   "avx2,fma"        16   "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma"
// Function templates cannot do this: an instantiation keeps its definition's target, and an
// intrinsic inside it fails to inline ("target specific option mismatch"). The arithmetic is
// GCC's vector extensions; intrinsics only where a generic vector cannot say it.
// (No include guard: included once per width. <immintrin.h> must be included before.)

constexpr int kLanes = VBL_LANES;
typedef float F __attribute__((vector_size(4 * kLanes)));
typedef int I __attribute__((vector_size(4 * kLanes)));

#if VBL_LANES == 4
inline F Load(const float* p) { return (F)_mm_loadu_ps(p); }
inline F Gather(const float* base, I index) {
  return F{base[index[0]], base[index[1]], base[index[2]], base[index[3]]};
}
inline bool AllTrue(I mask) { return _mm_movemask_ps((__m128)mask) == 0xf; }
#elif VBL_LANES == 8
inline F Load(const float* p) { return (F)_mm256_loadu_ps(p); }
inline F Gather(const float* base, I index) {  // the masked form: no "uninitialised" warning
  return (F)_mm256_mask_i32gather_ps(_mm256_setzero_ps(), base, (__m256i)index,
                                     _mm256_castsi256_ps(_mm256_set1_epi32(-1)), 4);
}
inline bool AllTrue(I mask) { return _mm256_movemask_ps((__m256)mask) == 0xff; }
#elif VBL_LANES == 16
inline F Load(const float* p) { return (F)_mm512_loadu_ps(p); }
inline F Gather(const float* base, I index) {
  return (F)_mm512_mask_i32gather_ps(_mm512_setzero_ps(), 0xffff, (__m512i)index, base, 4);
}
inline bool AllTrue(I mask) { return _mm512_cmplt_epi32_mask((__m512i)mask, _mm512_setzero_si512()) == 0xffff; }
#else
#error "VBL_LANES must be 4, 8 or 16"
#endif

inline I Iota() {
  I r;
  for (int l = 0; l < kLanes; ++l) r[l] = l;
  return r;
}
