// body_terms.inc — the per-grain terms of DemSystem::body_forces (dem_rhs.cpp), written once for one grain
// (T = double, dem_rhs.cpp) and for W grains in SIMD lanes (T a GCC vector type, body_simd_avx2.cpp): only the
// operators + − * and the sqrt passed in, so both perform the same floating-point operations in the same order.
// Included inside an anonymous namespace (each file's instantiations are its own: no ODR clash between the
// baseline and the AVX2 code), with DEM_BODY_INLINE defined.

// E20 and gravity, then the conversion to an acceleration: F ← (F − m g ẑ − B1 v + B1 v_f + B2|w|w) / m with
// w = v_f − v (fluid: v_f, read only with a moving fluid; at rest w = −v exactly). f: the contact force in,
// the acceleration out. The flags are bool or std::bool_constant (the usual case has no branches).
template <int D, class T, class Sqrt, class G, class L, class Q, class F>
DEM_BODY_INLINE void translational_terms(T* f, const T* v, T m, T b1, T b2, T inv_m, T g, const T* fluid,
                                         bool forcing, G with_gravity, L with_linear, Q with_quadratic,
                                         F with_moving_fluid, Sqrt sqrt) {
  constexpr int kUp = D - 1;
  if (with_gravity) f[kUp] = f[kUp] - m * g;
  if (with_linear)
    for (int a = 0; a < D; ++a) f[a] = f[a] - b1 * v[a];
  if (with_moving_fluid && forcing)
    for (int a = 0; a < D; ++a) f[a] = f[a] + b1 * fluid[a];
  if (with_quadratic) {
    T w[D];
    for (int a = 0; a < D; ++a) w[a] = with_moving_fluid ? T(fluid[a] - v[a]) : T(-v[a]);
    T w2 = w[0] * w[0] + w[1] * w[1];  // |w|² as Eigen's norm() sums it: (w0² + w1²) + w2²
    if constexpr (D == 3) w2 = w2 + w[2] * w[2];
    const T b2w = b2 * sqrt(w2);
    for (int a = 0; a < D; ++a) f[a] = f[a] + b2w * w[a];
  }
  for (int a = 0; a < D; ++a) f[a] = f[a] * inv_m;
}

// E20b and the conversion to an angular acceleration, one spin component: T ← (T − B3 ω) / I
template <class T, class R>
DEM_BODY_INLINE T spin_terms(T torque, T w, T b3, T inv_inertia, R with_rotational) {
  if (with_rotational) torque = torque - b3 * w;
  return torque * inv_inertia;
}
