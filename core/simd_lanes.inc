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

// The lanes of a and b alternated: (a0, b0, a1, b1, ...) from the low halves, then the high.
inline F InterleaveLow(F a, F b) {
#if VBL_LANES == 4
  return __builtin_shufflevector(a, b, 0, 4, 1, 5);
#elif VBL_LANES == 8
  return __builtin_shufflevector(a, b, 0, 8, 1, 9, 2, 10, 3, 11);
#else
  return __builtin_shufflevector(a, b, 0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
#endif
}
inline F InterleaveHigh(F a, F b) {
#if VBL_LANES == 4
  return __builtin_shufflevector(a, b, 2, 6, 3, 7);
#elif VBL_LANES == 8
  return __builtin_shufflevector(a, b, 4, 12, 5, 13, 6, 14, 7, 15);
#else
  return __builtin_shufflevector(a, b, 8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
#endif
}

// dst[3 i + k] = (a, b, c)[k][i]: three planes interleaved into RGB triples, two shuffles per
// output vector (from a and b, then c's elements put in).
inline void StoreInterleaved3(float* dst, F a, F b, F c) {
#if VBL_LANES == 4
  const F o0 = __builtin_shufflevector(__builtin_shufflevector(a, b, 0, 4, 0, 1), c, 0, 1, 4, 3);
  const F o1 = __builtin_shufflevector(__builtin_shufflevector(a, b, 5, 0, 2, 6), c, 0, 5, 2, 3);
  const F o2 = __builtin_shufflevector(__builtin_shufflevector(a, b, 0, 3, 7, 0), c, 6, 1, 2, 7);
#elif VBL_LANES == 8
  const F o0 = __builtin_shufflevector(__builtin_shufflevector(a, b, 0, 8, 0, 1, 9, 0, 2, 10), c,
                                       0, 1, 8, 3, 4, 9, 6, 7);
  const F o1 = __builtin_shufflevector(__builtin_shufflevector(a, b, 0, 3, 11, 0, 4, 12, 0, 5), c,
                                       10, 1, 2, 11, 4, 5, 12, 7);
  const F o2 = __builtin_shufflevector(__builtin_shufflevector(a, b, 13, 0, 6, 14, 0, 7, 15, 0), c,
                                       0, 13, 2, 3, 14, 5, 6, 15);
#else
  const F o0 = __builtin_shufflevector(
      __builtin_shufflevector(a, b, 0, 16, 0, 1, 17, 0, 2, 18, 0, 3, 19, 0, 4, 20, 0, 5), c,
      0, 1, 16, 3, 4, 17, 6, 7, 18, 9, 10, 19, 12, 13, 20, 15);
  const F o1 = __builtin_shufflevector(
      __builtin_shufflevector(a, b, 21, 0, 6, 22, 0, 7, 23, 0, 8, 24, 0, 9, 25, 0, 10, 26), c,
      0, 21, 2, 3, 22, 5, 6, 23, 8, 9, 24, 11, 12, 25, 14, 15);
  const F o2 = __builtin_shufflevector(
      __builtin_shufflevector(a, b, 0, 11, 27, 0, 12, 28, 0, 13, 29, 0, 14, 30, 0, 15, 31, 0), c,
      26, 1, 2, 27, 4, 5, 28, 7, 8, 29, 10, 11, 30, 13, 14, 31);
#endif
  __builtin_memcpy(dst, &o0, sizeof o0);
  __builtin_memcpy(dst + kLanes, &o1, sizeof o1);
  __builtin_memcpy(dst + 2 * kLanes, &o2, sizeof o2);
}
