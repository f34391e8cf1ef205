// contact_simd_avx512.cpp — contact_simd.hpp's kernel in AVX-512 lanes (8 doubles). As contact_simd_avx2.cpp: the
// pragma below comes after every include, only this file's own functions carry the target, and it is called only
// when the CPU has AVX-512 F and VL (contact_simd.cpp).
#include <immintrin.h>

#include <cstddef>
#include <cstdint>

#include "contact_simd.hpp"

#pragma GCC push_options
#pragma GCC target("avx512f,avx512vl,avx2,popcnt")
#define DEM_SIMD_INLINE inline __attribute__((always_inline))

namespace dem::models::simd {
namespace {

#include "contact_simd_transpose.inc"

struct S {
  static constexpr int W = 8;
  using V = __m512d;
  using M = __mmask8;
  using I = __m256i;
  static DEM_SIMD_INLINE V set1(double a) { return _mm512_set1_pd(a); }
  static DEM_SIMD_INLINE V load(const double* p) { return _mm512_loadu_pd(p); }
  static DEM_SIMD_INLINE V gather(const double* base, I idx) {
    return _mm512_mask_i32gather_pd(_mm512_setzero_pd(), 0xFF, idx, base, 8);
  }
  static DEM_SIMD_INLINE I loadi(const std::int32_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }
  static DEM_SIMD_INLINE I gatheri(const std::int32_t* base, I idx) {
    return _mm256_mmask_i32gather_epi32(_mm256_setzero_si256(), 0xFF, idx, base, 4);
  }
  static DEM_SIMD_INLINE I addi(I a, I b) { return _mm256_add_epi32(a, b); }
  static DEM_SIMD_INLINE I seti(std::int32_t a) { return _mm256_set1_epi32(a); }
  static DEM_SIMD_INLINE I iota() { return _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7); }
  static DEM_SIMD_INLINE void storei(std::int32_t* p, I a) { _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), a); }
  static DEM_SIMD_INLINE int compress(std::int32_t* dst, I a, unsigned bits) {
    _mm256_mask_compressstoreu_epi32(dst, static_cast<__mmask8>(bits), a);
    return __builtin_popcount(bits);
  }
  static DEM_SIMD_INLINE V sqrt(V a) { return _mm512_maskz_sqrt_pd(0xFF, a); }  // (maskz: no -Wmaybe-uninitialized)
  static DEM_SIMD_INLINE M le(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LE_OQ); }
  static DEM_SIMD_INLINE M ge(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GE_OQ); }
  static DEM_SIMD_INLINE M gt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
  static DEM_SIMD_INLINE M mor(M a, M b) { return static_cast<M>(a | b); }
  static DEM_SIMD_INLINE V sel(M m, V a, V b) { return _mm512_mask_blend_pd(m, b, a); }
  static DEM_SIMD_INLINE unsigned bits(M m) { return static_cast<unsigned>(m); }
  static DEM_SIMD_INLINE void store(double* p, V a) { _mm512_storeu_pd(p, a); }
  static DEM_SIMD_INLINE void scatter(double* base, I idx, V a) { _mm512_i32scatter_pd(base, idx, a, 8); }
  // out[l][0..R) = lane l of r[0..R): the 4-lane transpose on each half
  template <int R>
  static DEM_SIMD_INLINE void store_lanes(const V* r, double (*out)[4]) {
    for (int half = 0; half < 2; ++half) {
      __m256d h[3];
      for (int c = 0; c < R; ++c)  // (maskz: see sqrt)
        h[c] = half == 0 ? _mm512_maskz_extractf64x4_pd(0xF, r[c], 0) : _mm512_maskz_extractf64x4_pd(0xF, r[c], 1);
      store_lanes4<R>(h, out + 4 * half);
    }
  }
};

#include "contact_simd_kernel.inc"

}  // namespace

template <int D, int kConvention>
void verlet_pairs_avx512(const VerletPairArgs<D>& args) {
  run<D, kConvention>(args);
}

template void verlet_pairs_avx512<2, 0>(const VerletPairArgs<2>&);
template void verlet_pairs_avx512<2, 1>(const VerletPairArgs<2>&);
template void verlet_pairs_avx512<3, 0>(const VerletPairArgs<3>&);
template void verlet_pairs_avx512<3, 1>(const VerletPairArgs<3>&);

}  // namespace dem::models::simd

#undef DEM_SIMD_INLINE
#pragma GCC pop_options
