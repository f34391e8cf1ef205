// contact_simd.cpp — the pair table and the choice of kernel (contact_simd.hpp).
#include "contact_simd.hpp"

#include "simd_width.hpp"

namespace dem::models::simd {

template <int D>
void PairTable<D>::clear() {
  n = 0, n_mobile = 0, held = false;
  for (auto* a : {&slot, &i, &j, &others}) a->clear();
  for (auto* a : {&sigma2, &sigma, &a_i, &a_j, &arm_i, &arm_j, &dashpot}) a->clear();
  for (auto& a : shift) a.clear();
}

template <int D>
void PairTable<D>::add(std::int32_t k, std::int32_t gi, std::int32_t gj, const double* sh, double s2, double s,
                       double ai, double aj, double armi, double armj, double c) {
  slot.push_back(k), i.push_back(gi), j.push_back(gj);
  for (int d = 0; d < D; ++d) shift[d].push_back(sh[d]);
  sigma2.push_back(s2), sigma.push_back(s), a_i.push_back(ai), a_j.push_back(aj);
  arm_i.push_back(armi), arm_j.push_back(armj), dashpot.push_back(c);
  ++n;
}

template <int D>
void PairTable<D>::pad() {
  // grain 0 with itself at σ² = σ = 0: read, never listed (the lanes beyond n are masked off)
  const double zero[D] = {};
  const std::size_t n_pairs = n;
  for (std::size_t k = 0; k < kPad; ++k) add(0, 0, 0, zero, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
  n = n_pairs;
}

template <int D>
void TouchingPairs<D>::reset(std::size_t capacity) {
  for (auto* a : {&entry, &slot, &i, &j}) a->assign(capacity, 0);
  for (auto* a : {&sigma, &dashpot, &c_i, &c_j}) a->assign(capacity, 0.0);
  for (auto& a : shift) a.assign(capacity, 0.0);
  n = 0;
  convention = -1;
}

template struct TouchingPairs<2>;
template struct TouchingPairs<3>;
template struct PairTable<2>;
template struct PairTable<3>;

template <int D, int kConvention>
void verlet_pairs(const PairArgs<D>& args) {
  if (simd_width() == 8) verlet_pairs_avx512<D, kConvention>(args);
  else verlet_pairs_avx2<D, kConvention>(args);
}

template <int D>
bool rate_pairs(const PairArgs<D>& args) {
  return simd_width() == 8 ? rate_pairs_avx512<D>(args) : rate_pairs_avx2<D>(args);
}

template bool rate_pairs<2>(const PairArgs<2>&);
template bool rate_pairs<3>(const PairArgs<3>&);

template void verlet_pairs<2, 0>(const PairArgs<2>&);
template void verlet_pairs<2, 1>(const PairArgs<2>&);
template void verlet_pairs<3, 0>(const PairArgs<3>&);
template void verlet_pairs<3, 1>(const PairArgs<3>&);

}  // namespace dem::models::simd
