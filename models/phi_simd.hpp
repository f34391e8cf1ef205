// phi_simd.hpp — E22's pair terms (E23 in 2D, E24 in 3D: circle_intersection_area(), sphere_intersection_volume()
// of fluid_drag.hpp) for every φ pair, several pairs at a time in SIMD lanes (AVX2: 4, AVX-512: 8;
// phi_simd_kernel.inc, compiled into contact_simd_avx2.cpp and contact_simd_avx512.cpp), chosen at run time as
// the contact kernel is.
//
// Same numbers as the scalar loop (dem_rhs.cpp, packing_fraction_terms), bit for bit: each lane performs the
// scalar function's operations in its order, with its branches as selects, on the same distance ((x_i − x_j) +
// shift, Eigen's squared norm, √); E23's two acos per term are libm's acos, called per lane where the term is a
// lens (the same calls as the scalar code's). The kernel only writes each pair's two terms (the part of j in the
// test region of i, and of i in that of j); the caller adds them into φ in pair order (for either path).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace dem::models::simd {

/// The φ pairs in their order (structure of arrays): rows of the positions array (a mobile grain: its state
/// index; a fixed grain: n_mobile + its rank), the periodic shift, and per side (0: the test region of i holding
/// grain j; 1: that of j holding i) R, r, R + r, |R − r| and the full term π min(R, r)² or (4/3)π min(R, r)³
/// (the branches of E23, E24); `mirror`: the two sides are the same numbers (equal radii), side 1 is a copy.
/// Every array has kPad entries beyond size() (row 0 with itself, harmless values).
template <int D>
struct PhiTable {
  static constexpr std::size_t kPad = 8;
  std::vector<std::int32_t> i, j, mirror;
  std::vector<double> shift[D];
  std::vector<double> big[2], small[2], sum[2], diff[2], full[2];
  std::size_t n = 0;
  std::size_t size() const { return n; }
  void clear();
  /// append a pair: rows, shift, and (R_i, r_j) for side 0, (R_j, r_i) for side 1
  void add(std::int32_t row_i, std::int32_t row_j, const double* sh, double R_i, double r_j, double R_j, double r_i);
  void pad();  ///< after the last add()
};

template <int D>
struct PhiArgs {
  const PhiTable<D>* table = nullptr;
  const double* x = nullptr;                 ///< the positions, D per row
  double* term[2] = {nullptr, nullptr};      ///< out: each pair's two terms (table size + kPad entries)
};

/// the terms of every pair of the table with the widest kernel available (simd_width() > 0 required)
template <int D>
void phi_terms(const PhiArgs<D>& args);
template <int D>
void phi_terms_avx2(const PhiArgs<D>& args);
template <int D>
void phi_terms_avx512(const PhiArgs<D>& args);

}  // namespace dem::models::simd
