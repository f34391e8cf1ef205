// contact_simd_avx2.cpp — contact_simd.hpp's kernel (and phi_simd.hpp's) in AVX2 lanes (4 doubles). Compiled for
// the baseline and switched to AVX2 by the pragma below, after every include: only this file's own functions
// (internal linkage, contact_simd_kernel.inc, phi_simd_kernel.inc) and the exported entry points carry the AVX2
// target. Called only when the CPU has AVX2 (contact_simd.cpp, phi_simd.cpp).
#include <immintrin.h>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "contact_simd.hpp"
#include "phi_simd.hpp"

#pragma GCC push_options
#pragma GCC target("avx2,popcnt")
#define DEM_SIMD_INLINE inline __attribute__((always_inline))

namespace dem::models::simd {
namespace {

// compress(): _mm_shuffle_epi8 masks that move the int32 lanes whose bit is set to the front, in order
struct CompressTable {
  alignas(16) std::int8_t m[16][16];
  constexpr CompressTable() : m() {
    for (int bits = 0; bits < 16; ++bits) {
      int out = 0;
      for (int l = 0; l < 4; ++l)
        if (bits >> l & 1) {
          for (int b = 0; b < 4; ++b) m[bits][4 * out + b] = static_cast<std::int8_t>(4 * l + b);
          ++out;
        }
      for (int b = 4 * out; b < 16; ++b) m[bits][b] = -1;
    }
  }
};
constexpr CompressTable kCompress;

#include "contact_simd_transpose.inc"

struct S {
  static constexpr int W = 4;
  using V = __m256d;
  using M = __m256d;
  using I = __m128i;
  static DEM_SIMD_INLINE V set1(double a) { return _mm256_set1_pd(a); }
  static DEM_SIMD_INLINE V load(const double* p) { return _mm256_loadu_pd(p); }
  // (the masked forms with every lane on: the same instruction, without GCC 12's -Wmaybe-uninitialized)
  static DEM_SIMD_INLINE V gather(const double* base, I idx) {
    const __m256d all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    return _mm256_mask_i32gather_pd(_mm256_setzero_pd(), base, idx, all, 8);
  }
  static DEM_SIMD_INLINE I loadi(const std::int32_t* p) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)); }
  static DEM_SIMD_INLINE I gatheri(const std::int32_t* base, I idx) {
    return _mm_mask_i32gather_epi32(_mm_setzero_si128(), reinterpret_cast<const int*>(base), idx, _mm_set1_epi32(-1), 4);
  }
  static DEM_SIMD_INLINE I addi(I a, I b) { return _mm_add_epi32(a, b); }
  static DEM_SIMD_INLINE I seti(std::int32_t a) { return _mm_set1_epi32(a); }
  static DEM_SIMD_INLINE I iota() { return _mm_setr_epi32(0, 1, 2, 3); }
  static DEM_SIMD_INLINE int compress(std::int32_t* dst, I a, unsigned bits) {
    const __m128i m = _mm_load_si128(reinterpret_cast<const __m128i*>(kCompress.m[bits]));
    storei(dst, _mm_shuffle_epi8(a, m));
    return __builtin_popcount(bits);
  }
  static DEM_SIMD_INLINE void storei(std::int32_t* p, I a) { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), a); }
  static DEM_SIMD_INLINE V sqrt(V a) { return _mm256_sqrt_pd(a); }
  static DEM_SIMD_INLINE M le(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LE_OQ); }
  static DEM_SIMD_INLINE M ge(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GE_OQ); }
  static DEM_SIMD_INLINE M gt(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
  static DEM_SIMD_INLINE M mand(M a, M b) { return _mm256_and_pd(a, b); }
  static DEM_SIMD_INLINE V high32(V a) {  // the low 32 bits of each lane cleared
    return _mm256_and_pd(a, _mm256_castsi256_pd(_mm256_set1_epi64x(static_cast<long long>(0xffffffff00000000ull))));
  }
  static DEM_SIMD_INLINE M mor(M a, M b) { return _mm256_or_pd(a, b); }
  static DEM_SIMD_INLINE V sel(M m, V a, V b) { return _mm256_blendv_pd(b, a, m); }
  static DEM_SIMD_INLINE unsigned bits(M m) { return static_cast<unsigned>(_mm256_movemask_pd(m)); }
  static DEM_SIMD_INLINE void store(double* p, V a) { _mm256_storeu_pd(p, a); }
  // the R components of each lane's grain or slot (contact_simd_kernel.inc): R gathers, R scatters
  template <int R>
  static DEM_SIMD_INLINE void gather_rows(const double* base, I idx, V* out) {
    for (int c = 0; c < R; ++c) out[c] = gather(base + c, idx);
  }
  static DEM_SIMD_INLINE void scatter(double* base, I idx, V a) {  // (AVX2 has no scatter: lane by lane)
    alignas(32) double v[4];
    alignas(16) std::int32_t k[4];
    store(v, a), storei(k, idx);
    for (int l = 0; l < 4; ++l) base[k[l]] = v[l];
  }
  template <int R>
  static DEM_SIMD_INLINE void store_rows(double* base, I idx, const V* in) {
    for (int c = 0; c < R; ++c) scatter(base + c, idx, in[c]);
  }
  template <int R>
  static DEM_SIMD_INLINE void store_lanes(const V* r, double (*out)[4]) { store_lanes4<R>(r, out); }
};

#include "contact_simd_kernel.inc"
#include "phi_simd_kernel.inc"

}  // namespace

template <int D, int kConvention>
void verlet_pairs_avx2(const PairArgs<D>& args) {
  run<D, kConvention>(args);
}

template void verlet_pairs_avx2<2, 0>(const PairArgs<2>&);
template void verlet_pairs_avx2<2, 1>(const PairArgs<2>&);
template void verlet_pairs_avx2<3, 0>(const PairArgs<3>&);
template void verlet_pairs_avx2<3, 1>(const PairArgs<3>&);

template <int D>
bool rate_pairs_avx2(const PairArgs<D>& args) {
  return run_rates<D>(args);
}

template bool rate_pairs_avx2<2>(const PairArgs<2>&);
template bool rate_pairs_avx2<3>(const PairArgs<3>&);

template <int D>
void phi_terms_avx2(const PhiArgs<D>& args) {
  phi_run<D>(args);
}

template void phi_terms_avx2<2>(const PhiArgs<2>&);
template void phi_terms_avx2<3>(const PhiArgs<3>&);

}  // namespace dem::models::simd

#undef DEM_SIMD_INLINE
#pragma GCC pop_options
