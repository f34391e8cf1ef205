// body_simd.hpp — DemSystem::body_forces (dem_rhs.cpp) for W grains at a time in SIMD lanes, the usual case only
// (gravity, linear drag, quadratic drag in 3D, fluid at rest); the terms are body_terms.inc's, so the numbers are
// the scalar loop's, bit for bit. Run when contact_simd.hpp's vector_width() ≥ 4 (AVX2: body_simd_avx2.cpp).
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
  double* torque = nullptr;                                ///< torque block of ydot (null: no spins)
  const double* w = nullptr;                               ///< spin block of y
  const double *b3 = nullptr, *inv_inertia = nullptr;
  bool rotational = false;                                 ///< E20b on
};

/// The first n − n mod 4 grains (returned); the caller's scalar loop does the rest.
template <int D>
std::ptrdiff_t body_forces_avx2(const BodyArgs<D>& a);

}  // namespace dem::models::simd
