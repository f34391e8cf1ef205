// contact_kernel.hpp — the physics of one neighbour-pair slot, written once and templated on the scalar type:
// double for the RHS and the Verlet update, Eigen::AutoDiffScalar for the Jacobian (dem_system.cpp).
//
// Given the local variables of the slot — x_i, x_j, v_i, v_j, ω_i, ω_j, ζ (a fixed grain contributes constant
// x_j and v_j = ω_j = 0; the plate contributes z_b, ż_b and no spin) — slot_kernel() returns
//   F    = (Kδ − c v_n) n + F^t                      force on i (j receives −F)           (E8, E9, E11, E18)
//   T_i  = (a_i/σ) F^t × r,  T_j = (a_j/σ) F^t × r   torques (plate: a_i F^t × ẑ)          (E15, E16, E18)
//   u    = dζ/dt                                      E12, with the E13b sweep             (E12, E13b)
// with every branch (contact or not, stick or slip, sweep active or not) decided on the values, exactly as
// the double evaluation decides it, so the AD derivative is the exact derivative of the branch taken.
// kVerlet = true is SPEC §11 steps 3–4 instead: ζ ← ζ + dt·u (E13b only for the continuous variant),
// projected ⟂ n, E13a if discrete, and the force uses the updated ζ (double only).
//
// Symbols as in contact_laws.hpp; r = x_i − x_j + shift, δ = σ − |r|, n = r/|r| (ẑ for the plate).
//
// A second copy: the usual passes run the grain–grain slots through contact_simd_kernel.inc, which
// performs these operations (slot_geometry, slot_forces with kVerlet and kUsual; the laws' truncate, force,
// force_bounded) lane by lane in the same order. A change here must be made there too: test_invariance's
// vector_kernel_2d/3d compare the two bit for bit and fail otherwise.
#pragma once

#include <cmath>
#include <cstdint>
#include <type_traits>

#include "contact_laws.hpp"
#include "dim.hpp"

// The slot kernel runs once per neighbour pair per rhs call; GCC 12 leaves it out of line otherwise, which
// costs a call and a round trip of the result structs through memory per contact. The hot slot loops
// (dem_rhs.cpp) are flattened: grown past GCC's inlining budget, they had left cross(), the laws and even
// Eigen's operator+= out of line.
#if defined(__GNUC__)
#define DEM_ALWAYS_INLINE inline __attribute__((always_inline))
#define DEM_FLATTEN __attribute__((flatten))
#else
#define DEM_ALWAYS_INLINE inline
#define DEM_FLATTEN
#endif

namespace dem::models {

template <int D, class T>
using VecOf = Eigen::Matrix<T, D, 1>;
template <int D, class T>
using SpinOf = Eigen::Matrix<T, Dim<D>::kSpin, 1>;

/// 2D: ω ŷ × r
template <class T>
Eigen::Matrix<T, 2, 1> cross(const Eigen::Matrix<T, 1, 1>& w, const Eigen::Matrix<T, 2, 1>& r) {
  const T a = w[0] * r[1], b = -w[0] * r[0];
  return Eigen::Matrix<T, 2, 1>(a, b);
}
/// 2D: (a × b)·ŷ
template <class T>
Eigen::Matrix<T, 1, 1> cross(const Eigen::Matrix<T, 2, 1>& a, const Eigen::Matrix<T, 2, 1>& b) {
  const T c = a[1] * b[0] - a[0] * b[1];
  return Eigen::Matrix<T, 1, 1>(c);
}
/// 3D: a × b
template <class T>
Eigen::Matrix<T, 3, 1> cross(const Eigen::Matrix<T, 3, 1>& a, const Eigen::Matrix<T, 3, 1>& b) {
  const T c0 = a[1] * b[2] - a[2] * b[1], c1 = a[2] * b[0] - a[0] * b[2], c2 = a[0] * b[1] - a[1] * b[0];
  return Eigen::Matrix<T, 3, 1>(c0, c1, c2);
}

/// One neighbour pair with everything that is constant between rebuilds.
template <int D>
struct ContactSlot {
  using Vec = typename Dim<D>::Vec;
  std::int32_t i = -1, j = -1;    ///< state indices of first / second grain (−1: fixed grain or plate)
  std::int32_t gi = -1, gj = -1;  ///< bed indices (gj = −1 for the plate)
  Vec shift = Vec::Zero();        ///< periodic image shift: r_ij = x_i − x_j + shift
  double a_i = 0, a_j = 0;        ///< radii (a_j unused for the plate)
  double sigma = 0;               ///< σ_ij = a_i + a_j (sum of radii; a_i for the plate)
  double sigma2 = 0;              ///< σ_ij² (the separation test before any square root)
  double arm_i = 0, arm_j = 0;    ///< a_i/σ_ij, a_j/σ_ij: the E15 torque factors (computed once per rebuild)
  double dashpot = 0;             ///< c = γ m_ij (E10; m_ij → m_mobile against fixed grains and the plate)
  double mu = 0;                  ///< μ or μ_wall
  bool plate = false;
};

/// What is constant over one evaluation: parameters, the plate's motion and the terms switched on.
template <int D>
struct ContactContext {
  double k_n = 1.0;                                  ///< K
  double z_b = 0.0;                                  ///< plate height at t (E17)
  Eigen::Matrix<double, D, 1> v_b = Eigen::Matrix<double, D, 1>::Zero();  ///< plate velocity (0, ż_b) at t (E17)
  bool weighted = true;                              ///< W_ij = (a_iω_i + a_jω_j)/σ (else ½(ω_i + ω_j))
  bool lammps = false;                               ///< contact.convention = "lammps" (MODEL.md §3a): Coulomb
                                                     ///< bound μ|F_n|, lever arms a_i, a_j (the dashpot is in c)
  bool spring = true, dashpot = true;                ///< E8, E9 (and the plate's Kδ, dashpot)
  bool tangential = true;                            ///< E11–E16 (only with ω, ζ in the state)
  bool sweep = true;                                 ///< E13b in u (off: u is the raw slip, for diagnostics)
  const TangentialCundallStrack<D>* grain_law = nullptr;
  const TangentialCundallStrack<D>* plate_law = nullptr;
};

/// Result of slot_kernel(); force etc. are only set when contact is true.
template <int D, class T>
struct SlotRates {
  bool contact = false;
  bool slip = false;       ///< E11 slip branch taken
  bool swept = false;      ///< E13b sweep active
  double delta = 0.0;      ///< δ (value; for the overlap check)
  double f_max = 0.0;      ///< Coulomb bound μKδ or μ|F_n| (value; tangential term on, μ > 0)
  VecOf<D, T> force;       ///< on i
  SpinOf<D, T> torque_i, torque_j;
  VecOf<D, T> zeta_rate;   ///< u (RHS only; set when the tangential term is on)
};

/// Geometry of a slot: δ, n and r (n = r = ẑ for the plate). contact is decided on the value of δ.
template <int D, class T>
struct SlotGeometry {
  bool contact = false;
  double delta_value = 0.0;
  T delta, r_len, inv_r;  ///< inv_r = 1/|r|: n, the E12 turn term and the LAMMPS lever arms multiply by it
  VecOf<D, T> n, r;
};

/// First half of the slot physics: the geometry from x_i, x_j (x_j unused for the plate). Checks the sign of
/// δ before taking the square root, so separated pairs cost one squared norm.
/// kPlate: −1 = from s.plate; 0 = grain pair, 1 = plate, fixed at compile time (the hot loops, dem_rhs.cpp).
template <int D, class T, int kPlate = -1>
DEM_ALWAYS_INLINE void slot_geometry(const ContactSlot<D>& s, const ContactContext<D>& c, const VecOf<D, T>& x_i,
                          const VecOf<D, T>& x_j, SlotGeometry<D, T>& g) {
  using std::sqrt;
  constexpr int kUp = Dim<D>::kUp;
  if (kPlate < 0 ? s.plate : kPlate == 1) {
    g.n.setZero();
    g.n[kUp] = T(1.0);
    g.r = g.n;
    g.r_len = T(0.0);
    g.inv_r = T(0.0);
    g.delta = s.a_i - (x_i[kUp] - c.z_b);  // half-space: defined at any height (E18)
  } else {
    g.r = x_i - x_j + s.shift.template cast<T>();
    const T r2 = g.r.squaredNorm();
    if (s.sigma2 - value_of(r2) <= 0.0) {  // separated: nothing else is needed (a NaN goes on and
      g.contact = false;                    // makes the rhs fatal)
      g.delta_value = s.sigma2 - value_of(r2);
      return;
    }
    g.r_len = sqrt(r2);
    g.delta = s.sigma - g.r_len;
    g.inv_r = T(1.0) / g.r_len;  // (one division per contact, not one per component)
    g.n = g.r * g.inv_r;
  }
  g.delta_value = value_of(g.delta);
  g.contact = !(g.delta_value <= 0.0);
}

/// Second half, for a slot in contact: forces, torques and u (or the Verlet ζ update), see the file header.
/// v_j, w_j are unused for the plate. zeta is ζ on input; with kVerlet it is updated in place.
/// kConvention: −1 = from c.lammps; 0 = SPEC, 1 = LAMMPS fixed at compile time; kPlate as in slot_geometry();
/// kUsual: the usual model, known at compile time: spring, dashpot, tangential term and E13b on, W weighted, and
/// the Verlet update discrete (E13a).
template <int D, class T, bool kVerlet = false, int kConvention = -1, int kPlate = -1, bool kUsual = false>
DEM_ALWAYS_INLINE void slot_forces(const ContactSlot<D>& s, const ContactContext<D>& c, const SlotGeometry<D, T>& g,
                        const VecOf<D, T>& v_i, const VecOf<D, T>& v_j, const SpinOf<D, T>& w_i,
                        const SpinOf<D, T>& w_j, VecOf<D, T>& zeta, SlotRates<D, T>& out, double dt = 0.0,
                        bool discrete = false) {
  using Vec = VecOf<D, T>;
  using Spin = SpinOf<D, T>;
  static_assert(!kVerlet || std::is_same_v<T, double>, "the Verlet update is double only");
  const bool lammps = kConvention < 0 ? c.lammps : kConvention == 1;
  const bool plate = kPlate < 0 ? s.plate : kPlate == 1;
  const bool spring = kUsual || c.spring, dashpot = kUsual || c.dashpot;
  const bool tangential = kUsual || c.tangential, sweep = kUsual || c.sweep, weighted = kUsual || c.weighted;
  const bool e13a = kUsual || discrete;  // (read only by the Verlet update)
  const Vec& n = g.n;
  const Vec& r = g.r;
  const T& delta = g.delta;
  out.contact = true;
  out.delta = g.delta_value;
  // (the plate's v_b is a whole vector of the context: a vector rewritten in one component and reloaded at once
  // stalls the load; x − 0 = x exactly, so the numbers are those of v_ij[up] −= ż_b)
  const Vec v_ij = plate ? Vec(v_i - c.v_b.template cast<T>()) : Vec(v_i - v_j);

  // normal spring and dashpot (E8, E9)
  const T v_n = v_ij.dot(n);
  T f_n = T(0.0);
  if (spring) f_n += NormalHookeDashpot::spring(c.k_n, delta);
  if (dashpot) f_n += NormalHookeDashpot::dashpot(s.dashpot, v_n);
  out.force = f_n * n;
  out.torque_i.setZero(), out.torque_j.setZero();
  out.slip = out.swept = false;
  if (!kVerlet) out.zeta_rate.setZero();
  if (!tangential || !(s.mu > 0.0)) return;

  // tangential spring (E11–E16)
  const TangentialCundallStrack<D>& law = plate ? *c.plate_law : *c.grain_law;
  Vec zeta_t = zeta - zeta.dot(n) * n;
  // Coulomb bound F_max and its rate (E11, E13b). SPEC: μKδ, rate −μK v_n. LAMMPS convention (MODEL.md §3a, (ii)):
  // μ|F_n| with the whole normal force F_n = Kδ − c v_n, whatever terms the mask holds (the bound belongs to
  // the tangential term); its rate keeps the spring part ∓μK v_n only (dv_n/dt needs accelerations).
  T f_max = T(0.0), f_max_rate = T(0.0);  // SPEC: law.force(), law.sweep() form them from δ and v_n
  if (lammps) {
    const T f_normal = NormalHookeDashpot::spring(c.k_n, delta) + NormalHookeDashpot::dashpot(s.dashpot, v_n);
    const bool pushing = value_of(f_normal) >= 0.0;
    f_max = law.mu * (pushing ? f_normal : T(-f_normal));
    f_max_rate = (pushing ? -(law.mu * c.k_n) : law.mu * c.k_n) * v_n;
    out.f_max = value_of(f_max);
  } else if (!kVerlet) {
    out.f_max = law.mu * law.k_n * g.delta_value;  // for the diagnostics (BedDiagnostics::n_at_cap)
  }
  // E12: tangential slip of the contact point; the plate has infinite radius and no spin (E18)
  Vec u;
  if (plate) {
    const Spin aw = s.a_i * w_i;
    u = v_ij - v_n * n - cross(aw, n);
  } else {
    // SPEC: W = (a_iω_i + a_jω_j)/σ = (a_i/σ)ω_i + (a_j/σ)ω_j, with the factors of E15 (no division here).
    // LAMMPS convention (iii): W = (a_iω_i + a_jω_j)/|r|, so W × r = (a_iω_i + a_jω_j) × n (lever arms a_i, a_j)
    const Spin w_ij = lammps     ? Spin((s.a_i * w_i + s.a_j * w_j) * g.inv_r)
                      : weighted ? Spin(s.arm_i * w_i + s.arm_j * w_j)
                                 : Spin(0.5 * (w_i + w_j));
    const T turn = zeta_t.dot(v_ij) * g.inv_r;  // ζ turns with n
    u = v_ij - v_n * n - cross(w_ij, r) - turn * n;
  }
  if (sweep && (!kVerlet || !e13a)) {  // E13b
    out.swept = lammps ? law.sweep_bounded(zeta_t, T(f_max / law.k_t), T(f_max_rate / law.k_t), u)
                         : law.sweep(zeta_t, delta, v_n, u);
  }
  bool clipped = false;
  if constexpr (kVerlet) {
    zeta += dt * u;
    zeta -= zeta.dot(n) * n;
    if (e13a)  // E13a
      clipped = lammps ? law.truncate_to(value_of(f_max) * (1.0 / law.k_t), zeta) : law.truncate(g.delta_value, zeta);
    zeta_t = zeta;
  } else {
    out.zeta_rate = u;
  }
  // E11. After the E13a clip K_t|ζ| ≤ K_t ρ = F_max, so E11's stick branch −K_t ζ holds (its slip branch −F_max ζ̂
  // equals it at |ζ| = ρ): no Coulomb test, and "slip" is the clip
  Vec f_t;
  if (kVerlet && e13a) f_t = -law.k_t * zeta_t, out.slip = clipped;
  else f_t = lammps ? law.force_bounded(zeta_t, f_max, &out.slip) : law.force(zeta_t, delta, &out.slip);
  out.force += f_t;
  // E15–E16: T = (a/σ_ij) F^t × r_ij on both grains (for the plate, a_i F^t × ẑ); LAMMPS convention (iii):
  // T = (a/|r|) F^t × r_ij = a F^t × n
  if (plate) {
    out.torque_i = s.a_i * cross(f_t, n);
  } else if (lammps) {
    const Spin lever = cross(f_t, r) * g.inv_r;
    out.torque_i = s.a_i * lever;
    out.torque_j = s.a_j * lever;
  } else {
    const Spin lever = cross(f_t, r);
    out.torque_i = s.arm_i * lever;  // = (a_i/σ_ij) F^t × r_ij
    out.torque_j = s.arm_j * lever;
  }
}

/// The whole slot physics: slot_geometry() then, in contact, slot_forces(). out.contact = false otherwise.
template <int D, class T, bool kVerlet = false>
inline void slot_kernel(const ContactSlot<D>& s, const ContactContext<D>& c, const VecOf<D, T>& x_i,
                        const VecOf<D, T>& x_j, const VecOf<D, T>& v_i, const VecOf<D, T>& v_j,
                        const SpinOf<D, T>& w_i, const SpinOf<D, T>& w_j, VecOf<D, T>& zeta, SlotRates<D, T>& out,
                        double dt = 0.0, bool discrete = false) {
  SlotGeometry<D, T> g;
  slot_geometry(s, c, x_i, x_j, g);
  out.contact = g.contact;
  out.delta = g.delta_value;
  if (g.contact) slot_forces<D, T, kVerlet>(s, c, g, v_i, v_j, w_i, w_j, zeta, out, dt, discrete);
}

}  // namespace dem::models
