// body_simd.hpp — per-grain loops of DemSystem in SIMD lanes (AVX2, 4 grains: body_simd_avx2.cpp), run when
// simd_width() ≥ 4 (simd_width.hpp), the same numbers as the scalar loops, bit for bit:
//   body_forces (dem_rhs.cpp), the usual cases only: gravity with a fluid at rest (linear drag, quadratic drag
//   in 3D) or without a fluid (ν = 0: gravity alone); the terms are body_terms.inc's;
//   the rebuild test's largest squared displacement (dem_system.cpp).
#pragma once

#include <cstddef>

namespace dem::models::simd {

template <int D>
struct BodyArgs {
  std::ptrdiff_t n = 0;                                    ///< mobile grains
  double* f = nullptr;                                     ///< force block of ydot: accelerations out
  const double* v = nullptr;                               ///< velocity block of y
  const double *mass = nullptr, *b1 = nullptr, *b2 = nullptr, *inv_mass = nullptr;
  double g = 0;
  bool drag = true;                                        ///< E20 (fluid at rest); false: no fluid, gravity alone
  double* torque = nullptr;                                ///< torque block of ydot (null: no spins)
  const double* w = nullptr;                               ///< spin block of y
  const double *b3 = nullptr, *inv_inertia = nullptr;
  bool rotational = false;                                 ///< E20b on
};

/// The first n − n mod 4 grains (returned); the caller's scalar loop does the rest.
template <int D>
std::ptrdiff_t body_forces_avx2(const BodyArgs<D>& a);

/// max(0, max_k |x_k − x0_k|²) over n grains (D × n, column-major), NaNs ignored (as std::max(m, d²) does): a
/// maximum does not round, so the order of the comparisons does not matter.
template <int D>
double max_displacement2_avx2(const double* x, const double* x0, std::ptrdiff_t n);

}  // namespace dem::models::simd
