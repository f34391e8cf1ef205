// contact_simd_transpose.inc — out[l][0..R) = lane l of the 4-lane rows r[0..R) (R = 2 or 3): the transpose both
// kernels store their per-lane vectors with (contact_simd_avx2.cpp for its rows, contact_simd_avx512.cpp for each
// half of its 8-lane rows). Included after the files' `#pragma GCC target` (it needs AVX), with DEM_SIMD_INLINE.
template <int R>
DEM_SIMD_INLINE void store_lanes4(const __m256d* r, double (*out)[4]) {
  const __m256d t0 = _mm256_unpacklo_pd(r[0], r[1]), t1 = _mm256_unpackhi_pd(r[0], r[1]);  // r0[0] r1[0] r0[2] r1[2]
  if constexpr (R == 2) {
    _mm_store_pd(out[0], _mm256_castpd256_pd128(t0)), _mm_store_pd(out[1], _mm256_castpd256_pd128(t1));
    _mm_store_pd(out[2], _mm256_extractf128_pd(t0, 1)), _mm_store_pd(out[3], _mm256_extractf128_pd(t1, 1));
  } else {
    const __m256d t2 = _mm256_unpacklo_pd(r[2], r[2]), t3 = _mm256_unpackhi_pd(r[2], r[2]);
    _mm256_store_pd(out[0], _mm256_permute2f128_pd(t0, t2, 0x20));
    _mm256_store_pd(out[1], _mm256_permute2f128_pd(t1, t3, 0x20));
    _mm256_store_pd(out[2], _mm256_permute2f128_pd(t0, t2, 0x31));
    _mm256_store_pd(out[3], _mm256_permute2f128_pd(t1, t3, 0x31));
  }
}
