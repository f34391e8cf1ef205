// body_simd_avx2.cpp — body_simd.hpp in AVX2 lanes (4 grains). As contact_simd_avx2.cpp: the pragma comes after
// every include, only this file's own functions carry the target, called only when the CPU has AVX2.
#include <immintrin.h>

#include <cstddef>
#include <type_traits>

#include "body_simd.hpp"

#pragma GCC push_options
#pragma GCC target("avx2")
#define DEM_BODY_INLINE inline __attribute__((always_inline))

namespace dem::models::simd {
namespace {

#include "body_terms.inc"

using V = __m256d;

struct Sqrt {  // (a member function, not a lambda: GCC gives lambdas no target of the pragma)
  DEM_BODY_INLINE V operator()(V x) const { return _mm256_sqrt_pd(x); }
};

// 4 grains' D-vectors, contiguous in memory (D × 4 doubles), as D lane vectors (out[c] = component c of grains
// 0–3) and back: shuffles, not gathers. 3D: a = (x0 y0 z0 x1), b = (y1 z1 x2 y2), c = (z2 x3 y3 z3).
template <int D>
DEM_BODY_INLINE void load_lanes(const double* p, V* out) {
  const V a = _mm256_loadu_pd(p), b = _mm256_loadu_pd(p + 4);
  if constexpr (D == 2) {
    const V lo = _mm256_permute2f128_pd(a, b, 0x20), hi = _mm256_permute2f128_pd(a, b, 0x31);  // (x0 z0 x2 z2), (x1 z1 x3 z3)
    out[0] = _mm256_unpacklo_pd(lo, hi), out[1] = _mm256_unpackhi_pd(lo, hi);
  } else {
    const V c = _mm256_loadu_pd(p + 8);
    const V m1 = _mm256_permute2f128_pd(a, c, 0x21);  // (z0 x1 z2 x3)
    const V m2 = _mm256_permute2f128_pd(a, c, 0x30);  // (x0 y0 y3 z3)
    out[0] = _mm256_blend_pd(_mm256_blend_pd(m2, m1, 0xA), b, 0x4);
    out[1] = _mm256_permute_pd(_mm256_shuffle_pd(m2, b, 0x9), 0x6);  // (y0 y1 y3 y2) → (y0 y1 y2 y3)
    out[2] = _mm256_blend_pd(_mm256_blend_pd(m1, b, 0x2), m2, 0x8);
  }
}

template <int D>
DEM_BODY_INLINE void store_lanes(double* p, const V* in) {
  if constexpr (D == 2) {
    const V lo = _mm256_unpacklo_pd(in[0], in[1]), hi = _mm256_unpackhi_pd(in[0], in[1]);  // (x0 z0 x2 z2), (x1 z1 x3 z3)
    _mm256_storeu_pd(p, _mm256_permute2f128_pd(lo, hi, 0x20));
    _mm256_storeu_pd(p + 4, _mm256_permute2f128_pd(lo, hi, 0x31));
  } else {
    const V xy_lo = _mm256_unpacklo_pd(in[0], in[1]);                                  // (x0 y0 x2 y2)
    const V m1 = _mm256_blend_pd(in[2], in[0], 0xA);                                   // (z0 x1 z2 x3)
    const V m2 = _mm256_blend_pd(xy_lo, _mm256_shuffle_pd(in[1], in[2], 0xC), 0xC);   // (x0 y0 y3 z3)
    _mm256_storeu_pd(p, _mm256_permute2f128_pd(m2, m1, 0x20));
    _mm256_storeu_pd(p + 4, _mm256_blend_pd(_mm256_unpackhi_pd(in[1], in[2]), xy_lo, 0xC));
    _mm256_storeu_pd(p + 8, _mm256_permute2f128_pd(m1, m2, 0x31));
  }
}

// the 3D spin block of 4 grains is 12 contiguous doubles (3 vectors): a per-grain value b (lane l = grain l)
// widened to them, (b0 b0 b0 b1), (b1 b1 b2 b2), (b2 b3 b3 b3)
DEM_BODY_INLINE void widen3(V b, V* out) {
  out[0] = _mm256_permute4x64_pd(b, 0x40), out[1] = _mm256_permute4x64_pd(b, 0xA5);
  out[2] = _mm256_permute4x64_pd(b, 0xFE);
}

template <int D, bool kDrag>
std::ptrdiff_t run(const BodyArgs<D>& a) {
  constexpr int kS = D == 3 ? 3 : 1;
  const std::true_type on;
  const std::bool_constant<kDrag> drag;
  const std::bool_constant<kDrag && D == 3> quadratic;
  const V g = _mm256_set1_pd(a.g), zero = _mm256_setzero_pd();
  const std::ptrdiff_t n4 = a.n - a.n % 4;
  for (std::ptrdiff_t k = 0; k < n4; k += 4) {
    V f[D], v[D];
    load_lanes<D>(a.f + D * k, f);
    if constexpr (kDrag) load_lanes<D>(a.v + D * k, v);
    const V b1 = kDrag ? _mm256_loadu_pd(a.b1 + k) : zero, b2 = kDrag && D == 3 ? _mm256_loadu_pd(a.b2 + k) : zero;
    translational_terms<D, V>(f, v, _mm256_loadu_pd(a.mass + k), b1, b2, _mm256_loadu_pd(a.inv_mass + k), g,
                              nullptr, false, on, drag, quadratic, std::false_type(), Sqrt());
    store_lanes<D>(a.f + D * k, f);
  }
  if (a.torque) {
    auto spins = [&](auto with_rotational) {
      for (std::ptrdiff_t k = 0; k < n4; k += 4) {
        const V b3 = _mm256_loadu_pd(a.b3 + k), inv_i = _mm256_loadu_pd(a.inv_inertia + k);
        double* const t = a.torque + kS * k;
        const double* const w = a.w + kS * k;
        if constexpr (kS == 1) {
          _mm256_storeu_pd(t, spin_terms(_mm256_loadu_pd(t), _mm256_loadu_pd(w), b3, inv_i, with_rotational));
        } else {
          V b3s[3], inv_is[3];
          widen3(b3, b3s), widen3(inv_i, inv_is);
          for (int q = 0; q < 3; ++q)
            _mm256_storeu_pd(t + 4 * q, spin_terms(_mm256_loadu_pd(t + 4 * q), _mm256_loadu_pd(w + 4 * q), b3s[q],
                                                   inv_is[q], with_rotational));
        }
      }
    };
    if (a.rotational) spins(on);
    else spins(std::false_type());
  }
  return n4;
}

}  // namespace

template <int D>
double max_displacement2_avx2(const double* x, const double* x0, std::ptrdiff_t n) {
  V m = _mm256_setzero_pd();
  std::ptrdiff_t k = 0;
  for (; k + 4 <= n; k += 4) {
    V d[D], p[D];
    load_lanes<D>(x + D * k, d), load_lanes<D>(x0 + D * k, p);
    for (int c = 0; c < D; ++c) d[c] = d[c] - p[c];
    V d2 = d[0] * d[0] + d[1] * d[1];  // (d0² + d1²) + d2², as Eigen's squaredNorm()
    if constexpr (D == 3) d2 = d2 + d[2] * d[2];
    m = _mm256_max_pd(d2, m);  // (the second operand where either is NaN: m)
  }
  alignas(32) double lane[4];
  _mm256_store_pd(lane, m);
  double out = 0.0;
  for (const double a : lane) out = out < a ? a : out;
  for (; k < n; ++k) {
    double d[D];
    for (int c = 0; c < D; ++c) d[c] = x[D * k + c] - x0[D * k + c];
    double d2 = d[0] * d[0] + d[1] * d[1];
    if constexpr (D == 3) d2 = d2 + d[2] * d[2];
    out = out < d2 ? d2 : out;
  }
  return out;
}

template double max_displacement2_avx2<2>(const double*, const double*, std::ptrdiff_t);
template double max_displacement2_avx2<3>(const double*, const double*, std::ptrdiff_t);

template <int D>
std::ptrdiff_t body_forces_avx2(const BodyArgs<D>& a) {
  return a.drag ? run<D, true>(a) : run<D, false>(a);
}

template std::ptrdiff_t body_forces_avx2<2>(const BodyArgs<2>&);
template std::ptrdiff_t body_forces_avx2<3>(const BodyArgs<3>&);

}  // namespace dem::models::simd

#undef DEM_BODY_INLINE
#pragma GCC pop_options
