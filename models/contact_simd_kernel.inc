// contact_simd_kernel.inc — the lanes kernel of contact_simd.hpp, written once for any lane type S. Included by
// contact_simd_avx2.cpp and contact_simd_avx512.cpp after their `#pragma GCC target`, inside an anonymous namespace,
// with S defined there:
//   W lanes; V (W doubles, GCC vector operators + − * / and unary −), M (mask), I (W int32);
//   set1, load, gather(base, I), loadi, seti, iota (0, 1, …), gatheri(base, I), addi, storei, sqrt, le/ge/gt
//   (ordered: false on NaN), mor, mand, high32 (the low 32 bits of each lane cleared), sel(m, a, b) = m ? a : b,
//   bits(M) (lane l → bit l), store, scatter(base, I, V) (base[idx_l] = lane l; equal indices only with equal
//   values), compress(dst, I, bits)
//   (stores the lanes whose bit is set, in order, to dst, which has room for W; returns their number),
//   store_lanes<R>(rows, out) (R = 2, 3 rows of W lanes → out[l][0..R) = lane l of each row: a transpose);
//   gather_rows<R>(base, I, out) (out[c] lane l = base[idx_l + c], c < R: the R components of each lane's grain
//   or slot; AVX-512 by loads of a lane's components and a transpose, AVX2 by R gathers) and store_rows<R>(base,
//   I, in), the inverse (equal indices only with equal values).
// Nothing here may call a function with external linkage compiled for the baseline (Eigen, the standard library):
// it would be compiled with this file's instruction set (an ODR hazard). Only intrinsics and builtins (libc's
// memcmp, which is not compiled here, is fine).
//
// Every floating-point operation is the scalar kernel's (contact_kernel.hpp: slot_geometry, slot_forces with
// kVerlet, kUsual, a pair of mobile grains; contact_laws.hpp: truncate, force, force_bounded), in its order:
// Eigen's 3-vector dot product and squared norm are (a0 b0 + a1 b1) + a2 b2.

template <int kM>
DEM_SIMD_INLINE typename S::I times(typename S::I a) {
  if constexpr (kM == 1) return a;
  else if constexpr (kM == 2) return S::addi(a, a);
  else return S::addi(S::addi(a, a), a);
}

template <int D>
DEM_SIMD_INLINE typename S::V dot(const typename S::V* a, const typename S::V* b) {
  if constexpr (D == 2) return a[0] * b[0] + a[1] * b[1];
  else return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2];
}

/// W × r (2D: ω ŷ × r; 3D: the cross product), contact_kernel.hpp
template <int D>
DEM_SIMD_INLINE void cross_spin(const typename S::V* w, const typename S::V* r, typename S::V* out) {
  if constexpr (D == 2) {
    out[0] = w[0] * r[1];
    out[1] = -w[0] * r[0];
  } else {
    out[0] = w[1] * r[2] - w[2] * r[1];
    out[1] = w[2] * r[0] - w[0] * r[2];
    out[2] = w[0] * r[1] - w[1] * r[0];
  }
}

/// F^t × r (2D: (a × b)·ŷ; 3D: the cross product)
template <int D>
DEM_SIMD_INLINE void cross_force(const typename S::V* a, const typename S::V* b, typename S::V* out) {
  if constexpr (D == 2) {
    out[0] = a[1] * b[0] - a[0] * b[1];
  } else {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
  }
}

// Per lane, a D-vector stored at src (16-byte aligned, from S::store_lanes): dst −= src;
// as the scalar code does it per component (SSE2 pairs and a scalar)
template <int R>
DEM_SIMD_INLINE void sub_from(double* dst, const double* src) {
  _mm_storeu_pd(dst, _mm_sub_pd(_mm_loadu_pd(dst), _mm_load_pd(src)));
  if constexpr (R == 3) dst[2] -= src[2];
}

// (acc01, acc2) += c · src[0..3) per component (the scalar code's torque T = c lever, then t += T), in registers
DEM_SIMD_INLINE void add_scaled3(__m128d& acc01, double& acc2, double c, const double* src) {
  acc01 = _mm_add_pd(acc01, _mm_mul_pd(_mm_set1_pd(c), _mm_load_pd(src)));
  acc2 += c * src[2];
}
// the same into dst[0..3)
DEM_SIMD_INLINE void add_scaled3(double* dst, double c, const double* src) {
  __m128d acc01 = _mm_loadu_pd(dst);
  add_scaled3(acc01, dst[2], c, src);
  _mm_storeu_pd(dst, acc01);
}

/// Pass C's running force and torque of one grain, in registers: the same additions, in the same order, as
/// f += F and add_scaled3() (2D: t += c·lever) into memory, which load() and store() begin and end.
template <int D, bool kSpins = true>
struct Running {
  __m128d f01 = _mm_setzero_pd(), t01 = _mm_setzero_pd();  // f[0..2); 3D: t[0..2)
  double f2 = 0.0, t2 = 0.0;                                 // 3D: f[2], t[2]; 2D: t2 is the torque
  DEM_SIMD_INLINE void load(const double* f, const double* t) {
    f01 = _mm_loadu_pd(f);
    if constexpr (D == 3) f2 = f[2];
    if constexpr (D == 3 && kSpins) t01 = _mm_loadu_pd(t), t2 = t[2];
    else if constexpr (kSpins) t2 = t[0];
  }
  DEM_SIMD_INLINE void store(double* f, double* t) const {
    _mm_storeu_pd(f, f01);
    if constexpr (D == 3) f[2] = f2;
    if constexpr (D == 3 && kSpins) _mm_storeu_pd(t, t01), t[2] = t2;
    else if constexpr (kSpins) t[0] = t2;
  }
  DEM_SIMD_INLINE void add(const double* force, double c, const double* lever) {  // lever: 3D a row, 2D a value
    f01 = _mm_add_pd(f01, _mm_load_pd(force));
    if constexpr (D == 3) f2 += force[2];
    if constexpr (D == 3 && kSpins) add_scaled3(t01, t2, c, lever);
    else if constexpr (kSpins) t2 += c * lever[0];
  }
};

template <int D, bool kSpins = true>
DEM_SIMD_INLINE void add_other(const OtherSlotResult<D>& o, double* f, double* t) {
  constexpr int kS = kSpins ? OtherSlotResult<D>::kS : 0;
  const std::ptrdiff_t i = o.i;
  for (int c = 0; c < D; ++c) f[D * i + c] += o.f[c];
  for (int c = 0; c < kS; ++c) t[kS * i + c] += o.t_i[c];
}

/// The passes of contact_simd.hpp. kContinuous: the continuous rhs (ζ read only, its rate u written to
/// a.zeta_rate, E13b in u, E11's stick/slip test); else the Verlet update (ζ ← ζ + dt u, E13a). kTangential: μ > 0
/// and the tangential term on; kSpins: the state has spins (torques added, zero without kTangential). Returns false
/// (continuous only) as soon as an in-contact pair's overlap is above a.overlap_limit (the scalar loop's test).
template <int D, int kConvention, bool kTangential, bool kContinuous, bool kSpins>
DEM_SIMD_INLINE bool run(const PairArgs<D>& a) {
  using V = typename S::V;
  using M = typename S::M;
  using I = typename S::I;
  constexpr int W = S::W;
  constexpr int kS = D == 3 ? 3 : 1;
  constexpr bool lammps = kConvention == 1;
  const PairTable<D>& tb = *a.table;
  const std::size_t n = tb.n;
  const std::ptrdiff_t n_mobile = tb.n_mobile;
  const V zero = S::set1(0.0);

  // A. contact test: the in-contact pairs listed, ζ of the separated ones zeroed (E14)
  std::int32_t* const list = a.scratch;
  std::int32_t* const apart_slots = a.scratch + n + PairTable<D>::kPad;
  std::size_t n_touch = 0, n_apart = 0;
  const std::int32_t *const ti = tb.i.data(), *const tj = tb.j.data(), *const tslot = tb.slot.data();
  const double *const sigma2 = tb.sigma2.data(), *const sigma = tb.sigma.data();
  for (std::size_t p = 0; p < n; p += W) {
    const I iD = times<D>(S::loadi(ti + p)), jD = times<D>(S::loadi(tj + p));
    V r[D], xi[D], xj[D];
    S::gather_rows<D>(a.x, iD, xi), S::gather_rows<D>(a.x, jD, xj);
    for (int c = 0; c < D; ++c) r[c] = (xi[c] - xj[c]) + S::load(tb.shift[c].data() + p);
    const V r2 = dot<D>(r, r);
    // slot_geometry(): separated if σ² − r² ≤ 0 (a NaN goes on); the second test, δ = σ − |r| ≤ 0 (rounding
    // can make it true when σ² − r² > 0), is pass B's, which has |r|: no square root here
    const M apart = S::le(S::load(sigma2 + p) - r2, zero);
    const unsigned valid = n - p >= static_cast<std::size_t>(W) ? (1u << W) - 1 : (1u << (n - p)) - 1;
    const unsigned b_apart = S::bits(apart) & valid, b_touch = ~S::bits(apart) & valid;
    const std::int32_t p32 = static_cast<std::int32_t>(p);
    n_touch += S::compress(list + n_touch, S::addi(S::seti(p32), S::iota()), b_touch);
    if constexpr (!kContinuous) n_apart += S::compress(apart_slots + n_apart, S::loadi(tslot + p), b_apart);
    else (void)b_apart;  // (the rhs leaves u = 0 for them: ydot is passed zeroed)
  }
  for (std::size_t q = 0; q < n_apart; ++q)
    for (int c = 0; c < D; ++c) a.zeta[D * apart_slots[q] + c] = 0.0;

  // B and C: the kernel on W listed pairs at a time; forces added in slot order, the other slots' merged in
  double *const f = a.f, *const t = a.t;
  // the slots are sorted by their first grain, so a grain's contributions as i come in a run: summed in registers
  // (Running), stored when the run ends or before another slot's result is added (it may touch the same grain)
  Running<D, kSpins> run_i;
  std::ptrdiff_t run_grain = -1;
  auto end_run = [&]() __attribute__((always_inline)) {
    if (run_grain >= 0) run_i.store(f + D * run_grain, t + kS * run_grain);
    run_grain = -1;
  };
  const OtherSlotResult<D>* other = a.others;
  const OtherSlotResult<D>* const others_end = a.others + a.n_others;
  if (n_touch > 0)
    for (int l = 0; l < W; ++l) list[n_touch + l] = list[n_touch - 1];  // in-bounds repeats, not added
  constexpr bool tangential = kTangential;
  const double k_n = a.k_n, k_t = a.k_t, mu = a.mu, dt = a.dt;
  // (the cap's slope μK/K_t from the law, TangentialCundallStrack::cap_slope(); 1/K_t as the scalar code has it)
  const double cap_per_delta = a.cap_slope, inv_kt = 1.0 / k_t;
  const double mu_kn = a.mu_kn;  // the Coulomb bound's μK (E11), as the law has it
  (void)mu_kn, (void)inv_kt;
  // the listed pairs' table data, contiguous: copied again only when the list has changed since the last pass,
  // and then from the first group that differs on (a contact formed or broken shifts the entries after it)
  TouchingPairs<D>& tp = *a.touching;
  const std::size_t n_listed = (n_touch + W - 1) / W * W;  // whole groups (the last one with repeats)
  // (libc's memcmp: an external function, not compiled here)
  const bool valid_copy = tp.convention == kConvention;
  const bool same = valid_copy && tp.n == n_listed &&
                    __builtin_memcmp(tp.entry.data(), list, n_listed * sizeof(std::int32_t)) == 0;
  if (!same) {
    std::size_t first = 0;
    if (valid_copy) {
      const std::size_t common = tp.n < n_listed ? tp.n : n_listed;
      while (first < common && tp.entry[first] == list[first]) ++first;
    }
    const double *const c_i = lammps ? tb.a_i.data() : tb.arm_i.data(), *const c_j = lammps ? tb.a_j.data() : tb.arm_j.data();
    for (std::size_t q = first / W * W; q < n_listed; q += W) {
      const I pp = S::loadi(list + q);
      S::storei(tp.entry.data() + q, pp);
      S::storei(tp.slot.data() + q, S::gatheri(tslot, pp));
      S::storei(tp.i.data() + q, S::gatheri(ti, pp)), S::storei(tp.j.data() + q, S::gatheri(tj, pp));
      for (int c = 0; c < D; ++c) S::store(tp.shift[c].data() + q, S::gather(tb.shift[c].data(), pp));
      S::store(tp.sigma.data() + q, S::gather(sigma, pp)), S::store(tp.dashpot.data() + q, S::gather(tb.dashpot.data(), pp));
      S::store(tp.c_i.data() + q, S::gather(c_i, pp)), S::store(tp.c_j.data() + q, S::gather(c_j, pp));
    }
    tp.n = n_listed;
    tp.convention = kConvention;
  }
  for (std::size_t q = 0; q < n_touch; q += W) {
    const I ii = S::loadi(tp.i.data() + q), jj = S::loadi(tp.j.data() + q), kk = S::loadi(tp.slot.data() + q);
    const I iD = times<D>(ii), jD = times<D>(jj);
    V r[D], n_[D], vij[D], F[D], z[D], lever[kS];
    alignas(64) double cib[W], cjb[W];  // the torque factors per lane
    V gi[D], gj[D];  // a grain's x, v or ω of each lane
    S::gather_rows<D>(a.x, iD, gi), S::gather_rows<D>(a.x, jD, gj);
    for (int c = 0; c < D; ++c) r[c] = (gi[c] - gj[c]) + S::load(tp.shift[c].data() + q);
    const V r2 = dot<D>(r, r);
    const V r_len = S::sqrt(r2);
    const V delta = S::load(tp.sigma.data() + q) - r_len;
    // slot_geometry()'s second test: δ ≤ 0 is out of contact (ζ zeroed below, nothing added)
    const unsigned b_out = S::bits(S::le(delta, zero));
    const V inv_r = 1.0 / r_len;
    for (int c = 0; c < D; ++c) n_[c] = r[c] * inv_r;
    S::gather_rows<D>(a.v, iD, gi), S::gather_rows<D>(a.v, jD, gj);
    for (int c = 0; c < D; ++c) vij[c] = gi[c] - gj[c];
    // E8, E9: f_n = (0 + Kδ) − c v_n (δ > 0, so 0 + Kδ = Kδ exactly)
    const V v_n = dot<D>(vij, n_);
    const V f_n = k_n * delta + (-S::load(tp.dashpot.data() + q)) * v_n;
    for (int c = 0; c < D; ++c) F[c] = f_n * n_[c];
    V u[D];  // kContinuous and kTangential: dζ/dt (E12, E13b)
    if constexpr (kContinuous) {
      // the scalar loop's overlap test, on the lanes in contact (the repeats of the last group are a real pair)
      if (S::bits(S::gt(delta, S::set1(a.overlap_limit))) & ~b_out) return false;
    }
    if constexpr (tangential && kContinuous) {
      const I kD = times<D>(kk), iS = times<kS>(ii), jS = times<kS>(jj);
      S::gather_rows<D>(a.zeta_in, kD, z);
      V zt[D];
      const V zn = dot<D>(z, n_);
      for (int c = 0; c < D; ++c) zt[c] = z[c] - zn * n_[c];
      const V c_i = S::load(tp.c_i.data() + q), c_j = S::load(tp.c_j.data() + q);
      V w_ij[kS];
      S::gather_rows<kS>(a.w, iS, gi), S::gather_rows<kS>(a.w, jS, gj);
      for (int c = 0; c < kS; ++c) w_ij[c] = c_i * gi[c] + c_j * gj[c];
      // E12: u = v_ij − v_n n − W × r − (ζ_t·v_ij/|r|) n
      const V turn = dot<D>(zt, vij) * inv_r;
      V wr[D];
      cross_spin<D>(w_ij, r, wr);
      for (int c = 0; c < D; ++c) u[c] = ((vij[c] - v_n * n_[c]) - wr[c]) - turn * n_[c];
      // E13b (TangentialCundallStrack::sweep): where |ζ_t| ≥ ρ = (μK/K_t)δ, ζ_t ≠ 0 and ζ̂·u > ρ̇ = −(μK/K_t) v_n,
      // u ← u − (ζ̂·u − ρ̇) ζ̂ (the square root and divisions only when some lane is on the cap)
      const V z2 = dot<D>(zt, zt);
      const V rho = cap_per_delta * delta;
      const M off_cap = S::mor(S::le(z2, zero), S::gt(rho * rho, z2));
      if ((~S::bits(off_cap) & ((1u << W) - 1)) != 0) {
        const V rho_dot = -cap_per_delta * v_n;
        const V root = S::sqrt(z2);
        V zhat[D];
        for (int c = 0; c < D; ++c) zhat[c] = zt[c] / root;
        const V outward = dot<D>(zhat, u);
        const M outwards = S::gt(outward, rho_dot);
        const V excess = outward - rho_dot;
        for (int c = 0; c < D; ++c) u[c] = S::sel(off_cap, u[c], S::sel(outwards, u[c] - excess * zhat[c], u[c]));
      }
      // E11: F^t = −K_t ζ_t if K_t²|ζ_t|² ≤ F_max² (F_max = μKδ), else −(F_max/|ζ_t|) ζ_t
      const V f_max = mu_kn * delta;
      const M stick = S::le((k_t * k_t) * z2, f_max * f_max);
      V ft[D];
      if (S::bits(stick) == (1u << W) - 1) {
        for (int c = 0; c < D; ++c) ft[c] = -k_t * zt[c];
      } else {
        const V slip = -(f_max / S::sqrt(z2));
        for (int c = 0; c < D; ++c) ft[c] = S::sel(stick, -k_t * zt[c], slip * zt[c]);
      }
      for (int c = 0; c < D; ++c) F[c] = F[c] + ft[c];
      cross_force<D>(ft, r, lever);
      S::store(cib, c_i), S::store(cjb, c_j);
    } else if constexpr (tangential) {
      const I kD = times<D>(kk), iS = times<kS>(ii), jS = times<kS>(jj);
      S::gather_rows<D>(a.zeta, kD, z);
      V zt[D];
      const V zn = dot<D>(z, n_);
      for (int c = 0; c < D; ++c) zt[c] = z[c] - zn * n_[c];
      // the torque factors of E15 (SPEC: a_i/σ, a_j/σ, which also weight W) or the LAMMPS lever arms a_i, a_j
      const V c_i = S::load(tp.c_i.data() + q), c_j = S::load(tp.c_j.data() + q);
      V w_ij[kS];
      S::gather_rows<kS>(a.w, iS, gi), S::gather_rows<kS>(a.w, jS, gj);
      for (int c = 0; c < kS; ++c) w_ij[c] = c_i * gi[c] + c_j * gj[c];
      if constexpr (lammps)
        for (int c = 0; c < kS; ++c) w_ij[c] = w_ij[c] * inv_r;
      // E12: u = v_ij − v_n n − W × r − (ζ_t·v_ij/|r|) n; ζ ← ζ + dt u, projected ⟂ n
      const V turn = dot<D>(zt, vij) * inv_r;
      V wr[D];
      cross_spin<D>(w_ij, r, wr);
      for (int c = 0; c < D; ++c) z[c] = z[c] + dt * (((vij[c] - v_n * n_[c]) - wr[c]) - turn * n_[c]);
      const V zn2 = dot<D>(z, n_);
      for (int c = 0; c < D; ++c) z[c] = z[c] - zn2 * n_[c];
      // E13a: clip to ρ = (μK/K_t)δ (LAMMPS: μ|F_n|·(1/K_t)), then E11
      V rho;
      if constexpr (lammps) rho = (mu * S::sel(S::ge(f_n, zero), f_n, -f_n)) * inv_kt;  // F_max = μ|F_n|
      else rho = cap_per_delta * delta;
      // (the clip's square root and division only when some lane takes it: most contacts stick)
      const V zz = dot<D>(z, z);
      const M clip = S::gt(zz, rho * rho);
      if (S::bits(clip) != 0) {
        const V scale = rho / S::sqrt(zz);
        for (int c = 0; c < D; ++c) z[c] = S::sel(clip, z[c] * scale, z[c]);
      }
      // E11 after the clip: −K_t ζ (contact_kernel.hpp)
      V ft[D];
      for (int c = 0; c < D; ++c) ft[c] = -k_t * z[c];
      for (int c = 0; c < D; ++c) F[c] = F[c] + ft[c];
      // E15–E16: T_i = c_i (F^t × r), T_j = c_j (F^t × r) (LAMMPS: (F^t × r)/|r|), the products per lane in C
      cross_force<D>(ft, r, lever);
      if constexpr (lammps)
        for (int c = 0; c < kS; ++c) lever[c] = lever[c] * inv_r;
      S::store(cib, c_i), S::store(cjb, c_j);
      // ζ written back; zero for a lane out of contact after all (E14)
      const M out = S::le(delta, zero);
      for (int c = 0; c < D; ++c) z[c] = S::sel(out, zero, z[c]);
      S::store_rows<D>(a.zeta, kD, z);
    } else {
      for (int c = 0; c < kS; ++c) lever[c] = zero;  // (t += 0 · 0, as the scalar code adds its zero torques)
      S::store(cib, zero), S::store(cjb, zero);
    }
    // C. the lanes in slot order: each lane's vectors side by side (S::store_lanes), added per grain
    alignas(64) double fb[W][4], lb[kS == 3 ? W : 1][4];
    alignas(64) double lb1[W];  // 2D: the lever (one component) per lane
    alignas(64) std::int32_t ib[W], jb[W], kb[W];
    S::template store_lanes<D>(F, fb);
    if constexpr (kS == 3) S::template store_lanes<3>(lever, lb);
    else S::store(lb1, lever[0]);
    S::storei(ib, ii), S::storei(jb, jj), S::storei(kb, kk);
    alignas(64) double ub[kContinuous && tangential ? W : 1][4];
    if constexpr (kContinuous && tangential) S::template store_lanes<D>(u, ub);
    const int lanes = n_touch - q >= static_cast<std::size_t>(W) ? W : static_cast<int>(n_touch - q);
    for (int l = 0; l < lanes; ++l) {
      const std::int32_t k = kb[l];
      if (b_out >> l & 1u) continue;  // (rare) separated after all: nothing added (ζ zeroed above, E14)
      if (other != others_end && other->slot < k) {
        end_run();
        while (other != others_end && other->slot < k) add_other<D, kSpins>(*other++, f, t);
      }
      // rows ≥ n_mobile are held grains: nothing added to them (the scalar loop's fixed-grain slot). The run's
      // grain is never touched through j: the slots are in key order, so j's id is above every i's so far
      const std::ptrdiff_t i = ib[l], j = jb[l];
      if (i < n_mobile) {
        if (i != run_grain) end_run(), run_i.load(f + D * i, t + kS * i), run_grain = i;
        if constexpr (kS == 3) run_i.add(fb[l], cib[l], lb[l]);
        else run_i.add(fb[l], cib[l], lb1 + l);
      }
      if (j < n_mobile) {
        sub_from<D>(f + D * j, fb[l]);
        if constexpr (kS == 3 && kSpins) add_scaled3(t + 3 * j, cjb[l], lb[l]);
        else if constexpr (kSpins) t[j] += cjb[l] * lb1[l];
      }
      if constexpr (kContinuous && tangential)
        for (int c = 0; c < D; ++c) a.zeta_rate[D * k + c] = ub[l][c];
    }
  }
  end_run();
  while (other != others_end) add_other<D, kSpins>(*other++, f, t);
  return true;
}

template <int D, int kConvention>
DEM_SIMD_INLINE void run(const PairArgs<D>& a) {
  if (a.mu > 0.0) run<D, kConvention, true, false, true>(a);
  else run<D, kConvention, false, false, true>(a);
}

// the continuous rhs (SPEC forms): with spins, μ > 0 or not; without spins (no friction anywhere)
template <int D>
DEM_SIMD_INLINE bool run_rates(const PairArgs<D>& a) {
  if (!a.spins) return run<D, 0, false, true, false>(a);
  if (a.mu > 0.0) return run<D, 0, true, true, true>(a);
  return run<D, 0, false, true, true>(a);
}
