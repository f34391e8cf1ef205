// contact_simd_avx512.cpp — contact_simd.hpp's kernel (and phi_simd.hpp's) in AVX-512 lanes (8 doubles). As
// contact_simd_avx2.cpp: the pragma below comes after every include, only this file's own functions carry the
// target, and it is called only when the CPU has AVX-512 F, VL and DQ (contact_simd.cpp).
#include <immintrin.h>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "contact_simd.hpp"
#include "phi_simd.hpp"

#pragma GCC push_options
#pragma GCC target("avx512f,avx512vl,avx512dq,avx2,popcnt")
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
  static DEM_SIMD_INLINE M mand(M a, M b) { return static_cast<M>(a & b); }
  static DEM_SIMD_INLINE V high32(V a) {  // the low 32 bits of each lane cleared
    return _mm512_castsi512_pd(_mm512_and_si512(_mm512_castpd_si512(a), _mm512_set1_epi64(static_cast<long long>(0xffffffff00000000ull))));
  }
  static DEM_SIMD_INLINE M mor(M a, M b) { return static_cast<M>(a | b); }
  static DEM_SIMD_INLINE V sel(M m, V a, V b) { return _mm512_mask_blend_pd(m, b, a); }
  static DEM_SIMD_INLINE unsigned bits(M m) { return static_cast<unsigned>(m); }
  static DEM_SIMD_INLINE void store(double* p, V a) { _mm512_storeu_pd(p, a); }
  static DEM_SIMD_INLINE void scatter(double* base, I idx, V a) { _mm512_i32scatter_pd(base, idx, a, 8); }
  // rows of three: out[c] lane l = base[idx_l + c] (c < 3), by eight masked loads of three doubles and a transpose
  // in registers (eight lanes' x, y, z by gathers are three gathers of eight loads each, slower); store_rows3 the
  // inverse, by masked stores (a scatter is slower still). Pure data movement: the values are the gathers'.
  // (maskz forms with every lane on, as in sqrt)
  static DEM_SIMD_INLINE void gather_rows3(const double* base, I idx, V* out) {
    alignas(32) std::int32_t o[8];
    storei(o, idx);
    V z[4];  // z[l] = (lane l | lane l + 4), each [x y z 0]
    for (int l = 0; l < 4; ++l)
      z[l] = _mm512_maskz_insertf64x4(0xFF, _mm512_maskz_loadu_pd(0x7, base + o[l]),
                                      _mm256_maskz_loadu_pd(0x7, base + o[l + 4]), 1);
    const V lo01 = _mm512_maskz_unpacklo_pd(0xFF, z[0], z[1]), hi01 = _mm512_maskz_unpackhi_pd(0xFF, z[0], z[1]);
    const V lo23 = _mm512_maskz_unpacklo_pd(0xFF, z[2], z[3]), hi23 = _mm512_maskz_unpackhi_pd(0xFF, z[2], z[3]);
    const __m512i even = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
    const __m512i odd = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    out[0] = _mm512_maskz_permutex2var_pd(0xFF, lo01, even, lo23);
    out[1] = _mm512_maskz_permutex2var_pd(0xFF, hi01, even, hi23);
    out[2] = _mm512_maskz_permutex2var_pd(0xFF, lo01, odd, lo23);
  }
  // rows of two (2D): the same with loads of two doubles, four to a register
  static DEM_SIMD_INLINE void gather_rows2(const double* base, I idx, V* out) {
    alignas(32) std::int32_t o[8];
    storei(o, idx);
    V z[2];  // z[h] = lanes 4h .. 4h + 3, each [x y]
    for (int h = 0; h < 2; ++h) {
      const double* const p = base;
      z[h] = _mm512_maskz_loadu_pd(0x3, p + o[4 * h]);
      z[h] = _mm512_maskz_insertf64x2(0xFF, z[h], _mm_loadu_pd(p + o[4 * h + 1]), 1);
      z[h] = _mm512_maskz_insertf64x2(0xFF, z[h], _mm_loadu_pd(p + o[4 * h + 2]), 2);
      z[h] = _mm512_maskz_insertf64x2(0xFF, z[h], _mm_loadu_pd(p + o[4 * h + 3]), 3);
    }
    const __m512i even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14);
    const __m512i odd = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
    out[0] = _mm512_maskz_permutex2var_pd(0xFF, z[0], even, z[1]);
    out[1] = _mm512_maskz_permutex2var_pd(0xFF, z[0], odd, z[1]);
  }
  static DEM_SIMD_INLINE void store_rows2(double* base, I idx, const V* in) {
    alignas(32) std::int32_t o[8];
    storei(o, idx);
    const __m512i lo = _mm512_setr_epi64(0, 8, 1, 9, 2, 10, 3, 11), hi = _mm512_setr_epi64(4, 12, 5, 13, 6, 14, 7, 15);
    const V z[2] = {_mm512_maskz_permutex2var_pd(0xFF, in[0], lo, in[1]),
                    _mm512_maskz_permutex2var_pd(0xFF, in[0], hi, in[1])};
    for (int h = 0; h < 2; ++h) {
      _mm512_mask_storeu_pd(base + o[4 * h], 0x03, z[h]);
      _mm_storeu_pd(base + o[4 * h + 1], _mm512_maskz_extractf64x2_pd(0x3, z[h], 1));
      _mm_storeu_pd(base + o[4 * h + 2], _mm512_maskz_extractf64x2_pd(0x3, z[h], 2));
      _mm_storeu_pd(base + o[4 * h + 3], _mm512_maskz_extractf64x2_pd(0x3, z[h], 3));
    }
  }
  // base[idx_l + c] = in[c] lane l; equal indices only with equal values (as scatter)
  static DEM_SIMD_INLINE void store_rows3(double* base, I idx, const V* in) {
    alignas(32) std::int32_t o[8];
    storei(o, idx);
    const __m512i even = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
    const __m512i odd = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    const V lo01 = _mm512_maskz_permutex2var_pd(0xFF, in[0], even, in[2]);
    const V lo23 = _mm512_maskz_permutex2var_pd(0xFF, in[0], odd, in[2]);
    const V hi01 = in[1], hi23 = _mm512_maskz_permutex_pd(0xFF, in[1], 0xEE);  // y2 y3 y2 y3 y6 y7 y6 y7
    // z[l] = (lane l | lane l + 4), each [x y z *]
    const V z[4] = {_mm512_maskz_unpacklo_pd(0xFF, lo01, hi01), _mm512_maskz_unpackhi_pd(0xFF, lo01, hi01),
                    _mm512_maskz_unpacklo_pd(0xFF, lo23, hi23), _mm512_maskz_unpackhi_pd(0xFF, lo23, hi23)};
    for (int l = 0; l < 4; ++l) {
      _mm512_mask_storeu_pd(base + o[l], 0x07, z[l]);
      _mm256_mask_storeu_pd(base + o[l + 4], 0x7, _mm512_maskz_extractf64x4_pd(0xF, z[l], 1));
    }
  }
  // the R components of each lane's grain or slot (contact_simd_kernel.inc): rows of three and two as above, one
  // component by a gather or a scatter
  template <int R>
  static DEM_SIMD_INLINE void gather_rows(const double* base, I idx, V* out) {
    if constexpr (R == 3) gather_rows3(base, idx, out);
    else if constexpr (R == 2) gather_rows2(base, idx, out);
    else out[0] = gather(base, idx);
  }
  template <int R>
  static DEM_SIMD_INLINE void store_rows(double* base, I idx, const V* in) {
    if constexpr (R == 3) store_rows3(base, idx, in);
    else if constexpr (R == 2) store_rows2(base, idx, in);
    else scatter(base, idx, in[0]);
  }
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
#include "phi_simd_kernel.inc"

}  // namespace

template <int D, int kConvention>
void verlet_pairs_avx512(const PairArgs<D>& args) {
  run<D, kConvention>(args);
}

template void verlet_pairs_avx512<2, 0>(const PairArgs<2>&);
template void verlet_pairs_avx512<2, 1>(const PairArgs<2>&);
template void verlet_pairs_avx512<3, 0>(const PairArgs<3>&);
template void verlet_pairs_avx512<3, 1>(const PairArgs<3>&);

template <int D>
bool rate_pairs_avx512(const PairArgs<D>& args) {
  return run_rates<D>(args);
}

template bool rate_pairs_avx512<2>(const PairArgs<2>&);
template bool rate_pairs_avx512<3>(const PairArgs<3>&);

template <int D>
void phi_terms_avx512(const PhiArgs<D>& args) {
  phi_run<D>(args);
}

template void phi_terms_avx512<2>(const PhiArgs<2>&);
template void phi_terms_avx512<3>(const PhiArgs<3>&);

}  // namespace dem::models::simd

#undef DEM_SIMD_INLINE
#pragma GCC pop_options
