// phi_simd_kernel.inc — the lanes kernel of phi_simd.hpp, written once for any lane type S (contact_simd_kernel.inc
// lists what S provides; gather_rows and dot come from there). Included by contact_simd_avx2.cpp and
// contact_simd_avx512.cpp after contact_simd_kernel.inc, inside their anonymous namespace.

/// sphere_intersection_volume(R, r, d) (E24, fluid_drag.hpp) per lane, its operations in its order; R + r, |R − r|
/// and the full volume are the table's (the same values)
DEM_SIMD_INLINE typename S::V sphere_overlap(typename S::V R, typename S::V r, typename S::V sum, typename S::V diff,
                                             typename S::V full, typename S::V d) {
  using V = typename S::V;
  const V s = sum - d;
  const V poly = ((((d * d + (2.0 * d) * r) - (3.0 * r) * r) + (2.0 * d) * R) + (6.0 * r) * R) - (3.0 * R) * R;
  const V v = ((M_PI * s) * s) * poly / (12.0 * d);
  // d ≥ R + r: 0 (tested first there, so applied last here); d ≤ |R − r|: the full volume; a NaN d: the formula
  return S::sel(S::ge(d, sum), S::set1(0.0), S::sel(S::le(d, diff), full, v));
}

DEM_SIMD_INLINE void phi_run(const PhiArgs& a) {
  using V = typename S::V;
  using I = typename S::I;
  constexpr int W = S::W;
  const PhiTable& tb = *a.table;
  for (std::size_t q = 0; q < tb.n; q += W) {
    const I iD = times<3>(S::loadi(tb.i.data() + q)), jD = times<3>(S::loadi(tb.j.data() + q));
    V xi[3], xj[3], r[3];
    gather_rows<3>(a.x, iD, xi), gather_rows<3>(a.x, jD, xj);
    for (int c = 0; c < 3; ++c) r[c] = (xi[c] - xj[c]) + S::load(tb.shift[c].data() + q);
    const V d = S::sqrt(dot<3>(r, r));
    for (int side = 0; side < 2; ++side)
      S::store(a.term[side] + q,
               sphere_overlap(S::load(tb.big[side].data() + q), S::load(tb.small[side].data() + q),
                              S::load(tb.sum[side].data() + q), S::load(tb.diff[side].data() + q),
                              S::load(tb.full[side].data() + q), d));
  }
}
