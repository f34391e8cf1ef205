// serial_vector_ops_avx2.cpp — the loops of N_VLinearCombination and N_VInv (serial_vector_ops.cpp) in AVX2 lanes:
// four components at a time, each with the library's operations in its order (N_VLinearCombination: acc = c0·x0,
// or z, or z·c0; then acc += c_i·x_i for i = 1, 2, …, one pass over memory). Lanes do not change a component's
// roundings (no fused multiply-add: the target has none, and the file is built with -ffp-contract=off), so the
// results are bitwise the scalar loops'.
// As models/contact_simd_avx2.cpp: the pragma comes after every include, only this file's function carries the
// target, called only when the CPU has AVX2.
#include <immintrin.h>

#include <cstddef>

#include "serial_vector_ops_avx2.hpp"

#pragma GCC push_options
#pragma GCC target("avx2")

namespace dem::sundials::avx2 {

void linear_combination(int nvec, const double* c, const double* const* x, double* z, std::ptrdiff_t n,
                        LinCombStart start) {
  std::ptrdiff_t j = 0;
  const __m256d c0 = _mm256_set1_pd(c[0]);
  for (; j + 4 <= n; j += 4) {
    __m256d acc = start == LinCombStart::kC0X0 ? _mm256_mul_pd(c0, _mm256_loadu_pd(x[0] + j))
                  : start == LinCombStart::kZ  ? _mm256_loadu_pd(z + j)
                                               : _mm256_mul_pd(_mm256_loadu_pd(z + j), c0);
    for (int i = 1; i < nvec; ++i)
      acc = _mm256_add_pd(acc, _mm256_mul_pd(_mm256_set1_pd(c[i]), _mm256_loadu_pd(x[i] + j)));
    _mm256_storeu_pd(z + j, acc);
  }
  for (; j < n; ++j) {
    double acc = start == LinCombStart::kC0X0 ? c[0] * x[0][j] : start == LinCombStart::kZ ? z[j] : z[j] * c[0];
    for (int i = 1; i < nvec; ++i) acc += c[i] * x[i][j];
    z[j] = acc;
  }
}

void inv(const double* x, double* z, std::ptrdiff_t n) {
  std::ptrdiff_t j = 0;
  const __m256d one = _mm256_set1_pd(1.0);
  for (; j + 4 <= n; j += 4) _mm256_storeu_pd(z + j, _mm256_div_pd(one, _mm256_loadu_pd(x + j)));
  for (; j < n; ++j) z[j] = 1.0 / x[j];
}

}  // namespace dem::sundials::avx2

#pragma GCC pop_options
