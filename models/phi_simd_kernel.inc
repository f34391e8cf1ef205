// phi_simd_kernel.inc — the lanes kernel of phi_simd.hpp, written once for any lane type S (contact_simd_kernel.inc
// lists what S provides; dot and times come from there). Included by contact_simd_avx2.cpp and
// contact_simd_avx512.cpp after contact_simd_kernel.inc, inside their anonymous namespace. Its one outside call
// is libm's acos (not compiled here, as memcmp in contact_simd_kernel.inc).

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

/// std::clamp(v, lo, hi): v < lo ? lo : (hi < v ? hi : v) (a NaN stays)
DEM_SIMD_INLINE typename S::V clamp(typename S::V v, double lo, double hi) {
  return S::sel(S::gt(S::set1(lo), v), S::set1(lo), S::sel(S::gt(v, S::set1(hi)), S::set1(hi), v));
}

/// circle_intersection_area(R, r, d) (E23, fluid_drag.hpp) per lane, its operations in its order; the acos of the
/// lanes that take the lens branch by libm, lane by lane, except in the lanes of `skip` (the caller overwrites them)
DEM_SIMD_INLINE typename S::V circle_overlap(typename S::V R, typename S::V r, typename S::V sum, typename S::V diff,
                                             typename S::V full, typename S::V d, unsigned skip) {
  using V = typename S::V;
  constexpr int W = S::W;
  const typename S::M outside = S::ge(d, sum), inside = S::le(d, diff);
  const V c1 = clamp(((d * d + r * r) - R * R) / ((2.0 * d) * r), -1.0, 1.0);
  const V c2 = clamp(((d * d + R * R) - r * r) / ((2.0 * d) * R), -1.0, 1.0);
  const V k = (((-d + r) + R) * ((d + r) - R)) * ((d - r) + R) * ((d + r) + R);
  alignas(64) double a1[W], a2[W];
  S::store(a1, c1), S::store(a2, c2);
  const unsigned lens = ~(S::bits(outside) | S::bits(inside) | skip) & ((1u << W) - 1);
  for (int l = 0; l < W; ++l) {
    const bool take = lens >> l & 1u;
    a1[l] = take ? __builtin_acos(a1[l]) : 0.0;
    a2[l] = take ? __builtin_acos(a2[l]) : 0.0;
  }
  const V root = S::sqrt(S::sel(S::gt(k, S::set1(0.0)), k, S::set1(0.0)));  // std::max(0.0, k)
  const V v = ((r * r) * S::load(a1) + (R * R) * S::load(a2)) - 0.5 * root;
  return S::sel(outside, S::set1(0.0), S::sel(inside, full, v));
}

template <int D>
DEM_SIMD_INLINE void phi_run(const PhiArgs<D>& a) {
  using V = typename S::V;
  using I = typename S::I;
  constexpr int W = S::W;
  const PhiTable<D>& tb = *a.table;
  for (std::size_t q = 0; q < tb.n; q += W) {
    const I iD = times<D>(S::loadi(tb.i.data() + q)), jD = times<D>(S::loadi(tb.j.data() + q));
    V xi[D], xj[D], r[D];
    S::gather_rows<D>(a.x, iD, xi), S::gather_rows<D>(a.x, jD, xj);
    for (int c = 0; c < D; ++c) r[c] = (xi[c] - xj[c]) + S::load(tb.shift[c].data() + q);
    const V d = S::sqrt(dot<D>(r, r));
    if constexpr (D == 3) {
      for (int side = 0; side < 2; ++side)
        S::store(a.term[side] + q,
                 sphere_overlap(S::load(tb.big[side].data() + q), S::load(tb.small[side].data() + q),
                                S::load(tb.sum[side].data() + q), S::load(tb.diff[side].data() + q),
                                S::load(tb.full[side].data() + q), d));
    } else {
      // side 1 of a mirror pair is its side 0 (the same numbers, as the scalar loop's one evaluation): copied,
      // its acos calls skipped
      unsigned mirror = 0;
      for (int l = 0; l < W; ++l) mirror |= (tb.mirror[q + l] != 0 ? 1u : 0u) << l;
      for (int side = 0; side < 2; ++side)
        S::store(a.term[side] + q,
                 circle_overlap(S::load(tb.big[side].data() + q), S::load(tb.small[side].data() + q),
                                S::load(tb.sum[side].data() + q), S::load(tb.diff[side].data() + q),
                                S::load(tb.full[side].data() + q), d, side == 1 ? mirror : 0u));
      for (int l = 0; l < W; ++l)
        if (mirror >> l & 1u) a.term[1][q + l] = a.term[0][q + l];
    }
  }
}
