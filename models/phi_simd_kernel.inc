// phi_simd_kernel.inc — the lanes kernel of phi_simd.hpp, written once for any lane type S (contact_simd_kernel.inc
// lists what S provides; dot and times come from there). Included by contact_simd_avx2.cpp and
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

/// std::clamp(v, lo, hi): v < lo ? lo : (hi < v ? hi : v) (a NaN stays)
DEM_SIMD_INLINE typename S::V clamp(typename S::V v, double lo, double hi) {
  return S::sel(S::gt(S::set1(lo), v), S::set1(lo), S::sel(S::gt(v, S::set1(hi)), S::set1(hi), v));
}

/// acos_fdlibm(x) (fluid_drag.hpp) per lane: its three branches' operations, each lane's result selected by the
/// scalar code's tests in their order
DEM_SIMD_INLINE typename S::V acos_lanes(typename S::V x) {
  using V = typename S::V;
  const double pi = 3.14159265358979311600e+00, pio2_hi = 1.57079632679489655800e+00,
               pio2_lo = 6.12323399573676603587e-17;
  const V zero = S::set1(0.0);
  const typename S::M one = S::ge(x, S::set1(1.0));
  const typename S::M small = S::mand(S::gt(S::set1(0.5), x), S::gt(x, S::set1(-0.5)));
  const typename S::M negative = S::gt(zero, x);
  const V z = S::sel(small, x * x, S::sel(negative, (1.0 + x) * 0.5, (1.0 - x) * 0.5));
  const V p = z * (1.66666666666666657415e-01 +
                   z * (-3.25565818622400915405e-01 +
                        z * (2.01212532134862925881e-01 +
                             z * (-4.00555345006794114027e-02 +
                                  z * (7.91534994289814532176e-04 + z * 3.47933107596021167570e-05)))));
  const V q = 1.0 + z * (-2.40339491173441421878e+00 +
                         z * (2.02094576023350569471e+00 +
                              z * (-6.88283971605453293030e-01 + z * 7.70381505559019352791e-02)));
  const V ratio = p / q;
  const V s = S::sqrt(z);
  const V df = S::high32(s);
  const V c = (z - df * df) / (s + df);
  const V near_zero = pio2_hi - (x - (pio2_lo - x * ratio));
  const V below = pi - 2.0 * (s + (ratio * s - pio2_lo));
  const V above = 2.0 * (df + (ratio * s + c));
  return S::sel(one, zero, S::sel(small, near_zero, S::sel(negative, below, above)));
}

/// circle_intersection_area(R, r, d) (E23, fluid_drag.hpp) per lane, its operations in its order (the branches
/// as selects: lanes outside or inside may compute NaN, which the selects drop)
DEM_SIMD_INLINE typename S::V circle_overlap(typename S::V R, typename S::V r, typename S::V sum, typename S::V diff,
                                             typename S::V full, typename S::V d) {
  using V = typename S::V;
  const typename S::M outside = S::ge(d, sum), inside = S::le(d, diff);
  const V c1 = clamp(((d * d + r * r) - R * R) / ((2.0 * d) * r), -1.0, 1.0);
  const V c2 = clamp(((d * d + R * R) - r * r) / ((2.0 * d) * R), -1.0, 1.0);
  const V k = (((-d + r) + R) * ((d + r) - R)) * ((d - r) + R) * ((d + r) + R);
  const V root = S::sqrt(S::sel(S::gt(k, S::set1(0.0)), k, S::set1(0.0)));  // std::max(0.0, k)
  const V v = ((r * r) * acos_lanes(c1) + (R * R) * acos_lanes(c2)) - 0.5 * root;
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
      // and a group of mirror pairs only is evaluated once
      unsigned mirror = 0;
      for (int l = 0; l < W; ++l) mirror |= (tb.mirror[q + l] != 0 ? 1u : 0u) << l;
      for (int side = 0; side < (mirror == (1u << W) - 1 ? 1 : 2); ++side)
        S::store(a.term[side] + q,
                 circle_overlap(S::load(tb.big[side].data() + q), S::load(tb.small[side].data() + q),
                                S::load(tb.sum[side].data() + q), S::load(tb.diff[side].data() + q),
                                S::load(tb.full[side].data() + q), d));
      for (int l = 0; l < W; ++l)
        if (mirror >> l & 1u) a.term[1][q + l] = a.term[0][q + l];
    }
  }
}
