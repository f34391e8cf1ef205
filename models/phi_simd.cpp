// phi_simd.cpp — the φ pair table and the choice of kernel (phi_simd.hpp).
#include "phi_simd.hpp"

#include <cmath>

#include "fluid_drag.hpp"
#include "simd_width.hpp"

namespace dem::models::simd {

template <int D>
void PhiTable<D>::clear() {
  n = 0;
  i.clear(), j.clear(), mirror.clear();
  for (auto& a : shift) a.clear();
  for (int s = 0; s < 2; ++s)
    for (auto* a : {&big[s], &small[s], &sum[s], &diff[s], &full[s]}) a->clear();
}

template <int D>
void PhiTable<D>::add(std::int32_t row_i, std::int32_t row_j, const double* sh, double R_i, double r_j, double R_j,
                      double r_i) {
  i.push_back(row_i), j.push_back(row_j), mirror.push_back(R_i == R_j && r_i == r_j ? 1 : 0);
  for (int c = 0; c < D; ++c) shift[c].push_back(sh[c]);
  const double R[2] = {R_i, R_j}, r[2] = {r_j, r_i};
  for (int s = 0; s < 2; ++s) {
    big[s].push_back(R[s]), small[s].push_back(r[s]);
    sum[s].push_back(R[s] + r[s]), diff[s].push_back(std::abs(R[s] - r[s]));
    full[s].push_back(test_region_overlap(D, R[s], r[s], 0.0));  // (d = 0 ≤ |R − r|: the full branch)
  }
  ++n;
}

template <int D>
void PhiTable<D>::pad() {
  const double zero[D] = {};
  const std::size_t n_pairs = n;
  for (std::size_t k = 0; k < kPad; ++k) add(0, 0, zero, 1.0, 1.0, 1.0, 1.0);
  n = n_pairs;
}

template <int D>
void phi_terms(const PhiArgs<D>& args) {
  if (simd_width() == 8) phi_terms_avx512<D>(args);
  else phi_terms_avx2<D>(args);
}

template struct PhiTable<2>;
template struct PhiTable<3>;
template void phi_terms<2>(const PhiArgs<2>&);
template void phi_terms<3>(const PhiArgs<3>&);

}  // namespace dem::models::simd
