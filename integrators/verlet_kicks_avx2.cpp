// verlet_kicks_avx2.cpp — verlet_kicks.hpp in AVX2. As models/contact_simd_avx2.cpp: the pragma comes after every
// include, only this file's functions carry the target, called only when the CPU has AVX2.
#include <immintrin.h>

#include "verlet_kicks.hpp"

#pragma GCC push_options
#pragma GCC target("avx2")

namespace dem::verlet_avx2 {

void kick_clear(double* y, double* a, double c, std::ptrdiff_t n) {
  const __m256d cv = _mm256_set1_pd(c), zero = _mm256_setzero_pd();
  std::ptrdiff_t k = 0;
  for (; k + 4 <= n; k += 4) {
    _mm256_storeu_pd(y + k, _mm256_add_pd(_mm256_loadu_pd(y + k), _mm256_mul_pd(cv, _mm256_loadu_pd(a + k))));
    _mm256_storeu_pd(a + k, zero);
  }
  for (; k < n; ++k) y[k] += c * a[k], a[k] = 0.0;
}

void kick_clear_drift(double* x, double* v, double* a, double c, double h, std::ptrdiff_t n, double* s) {
  const __m256d cv = _mm256_set1_pd(c), hv = _mm256_set1_pd(h), zero = _mm256_setzero_pd();
  __m256d sum = _mm256_loadu_pd(s);
  std::ptrdiff_t k = 0;
  for (; k + 4 <= n; k += 4) {
    const __m256d v_new = _mm256_add_pd(_mm256_loadu_pd(v + k), _mm256_mul_pd(cv, _mm256_loadu_pd(a + k)));
    _mm256_storeu_pd(v + k, v_new);
    _mm256_storeu_pd(a + k, zero);
    const __m256d x_new = _mm256_add_pd(_mm256_loadu_pd(x + k), _mm256_mul_pd(hv, v_new));
    _mm256_storeu_pd(x + k, x_new);
    sum = _mm256_add_pd(sum, x_new);
  }
  _mm256_storeu_pd(s, sum);
  for (; k < n; ++k) v[k] += c * a[k], a[k] = 0.0, s[0] += x[k] += h * v[k];
}

void kick(double* v, const double* a, double c, std::ptrdiff_t n, double* s) {
  const __m256d cv = _mm256_set1_pd(c);
  __m256d sum = _mm256_loadu_pd(s);
  std::ptrdiff_t k = 0;
  for (; k + 4 <= n; k += 4) {
    const __m256d a_k = _mm256_loadu_pd(a + k);
    const __m256d v_new = _mm256_add_pd(_mm256_loadu_pd(v + k), _mm256_mul_pd(cv, a_k));
    _mm256_storeu_pd(v + k, v_new);
    sum = _mm256_add_pd(sum, _mm256_add_pd(a_k, v_new));
  }
  _mm256_storeu_pd(s, sum);
  for (; k < n; ++k) s[0] += a[k] + (v[k] += c * a[k]);
}

}  // namespace dem::verlet_avx2

#pragma GCC pop_options
