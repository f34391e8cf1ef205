// contact_laws.hpp — the contact force laws of SPEC §3–§4 for one contact, written once and used by every
// contact kind (grain–grain, grain–fixed grain, grain–plate) and by both the RHS and the Verlet update.
//
// Symbols: n unit normal (from j to i, or ẑ for the plate), δ > 0 overlap, v_n = v_ij·n, K, K_t stiffnesses,
// c = γ m_ij dashpot coefficient (E10), μ friction, ζ elongation, ρ = μKδ/K_t the Coulomb cap (E13).
#pragma once

#include <cmath>
#include <type_traits>

#include "dim.hpp"

namespace dem::models {

/// The value of a double or of an Eigen::AutoDiffScalar: branches (contact, stick/slip, sweep) are always
/// decided on values, so the double and the AD evaluation take the same branch.
template <class T>
double value_of(const T& x) {
  if constexpr (std::is_arithmetic_v<T>) return x;
  else return x.value();
}

/// E8 + E9: normal spring Kδn and dashpot −c v_n n, returned as scalar magnitudes along n.
struct NormalHookeDashpot {
  template <class T>
  static T spring(double stiffness, const T& delta) { return T(stiffness * delta); }
  template <class T>
  static T dashpot(double c, const T& v_n) { return T(-c * v_n); }
};

/// E11–E13: Cundall–Strack tangential spring with Coulomb truncation.
template <int D>
struct TangentialCundallStrack {
  using Vec = typename Dim<D>::Vec;

  double k_t = 1.0 / 3;  ///< K_t
  double k_n = 1.0;      ///< K (the cap uses the spring part Kδ only, SPEC E11)
  double mu = 0.0;

  /// dρ/dδ = μK/K_t: the cap is ρ = (μK/K_t)δ and its rate ρ̇ = −(μK/K_t) v_n (E13)
  double cap_slope() const { return mu * k_n / k_t; }
  /// Coulomb cap on |ζ|: ρ = μKδ/K_t (E13). T is double or an Eigen::AutoDiffScalar (contact_kernel.hpp).
  template <class T>
  T cap(const T& delta) const {
    return T(cap_slope() * delta);
  }

  /// E11: F^t = −K_t ζ_t if K_t|ζ_t| ≤ μKδ, else −μKδ ζ̂_t. zeta_t must already be ⟂ n. The branch is chosen
  /// from the values, so with an AutoDiffScalar this is the exact derivative of the branch taken.
  /// If slip is given, *slip tells whether the slip branch was taken.
  template <class V>
  V force(const V& zeta_t, const typename V::Scalar& delta, bool* slip = nullptr) const {
    using T = typename V::Scalar;
    return force_bounded(zeta_t, T(mu * k_n * delta), slip);
  }

  /// E11 with the Coulomb bound given: F^t = −K_t ζ_t if K_t|ζ_t| ≤ f_max, else −f_max ζ̂_t. f_max = μKδ
  /// (force()) or, with contact.convention = "lammps", μ|F_n| (contact_kernel.hpp).
  template <class V>
  V force_bounded(const V& zeta_t, const typename V::Scalar& f_max, bool* slip = nullptr) const {
    using T = typename V::Scalar;
    using std::sqrt;
    const T z2 = zeta_t.squaredNorm();
    const double z2v = value_of(z2), f_maxv = value_of(f_max);
    const bool stick = k_t * k_t * z2v <= f_maxv * f_maxv;
    if (slip) *slip = !stick;
    if (stick) return V(-k_t * zeta_t);
    return V(-(f_max / sqrt(z2)) * zeta_t);
  }

  /// E13b: on the cap (|ζ_t| ≥ ρ) and moving outwards faster than the cap grows (ζ̂·u > ρ̇), remove the
  /// excess: u ← u − (ζ̂·u − ρ̇)ζ̂, with ρ̇ = −(μK/K_t) v_n. Otherwise u is unchanged. Returns whether the
  /// sweep was active.
  template <class V>
  bool sweep(const V& zeta_t, const typename V::Scalar& delta, const typename V::Scalar& v_n, V& u) const {
    using T = typename V::Scalar;
    const T rho = cap(delta);
    const T rho_dot = -cap_slope() * v_n;
    return sweep_bounded(zeta_t, rho, rho_dot, u);
  }

  /// E13b with the cap ρ and its rate ρ̇ given (sweep() passes ρ = μKδ/K_t, ρ̇ = −(μK/K_t) v_n).
  template <class V>
  bool sweep_bounded(const V& zeta_t, const typename V::Scalar& rho, const typename V::Scalar& rho_dot,
                     V& u) const {
    using T = typename V::Scalar;
    using std::sqrt;
    const T z2 = zeta_t.squaredNorm();
    const double z2v = value_of(z2), rhov = value_of(rho);
    if (z2v == 0.0 || z2v < rhov * rhov) return false;
    const V zhat = zeta_t / sqrt(z2);
    const T outward = zhat.dot(u);
    if (!(value_of(outward) > value_of(rho_dot))) return false;
    u -= (outward - rho_dot) * zhat;
    return true;
  }

  /// E13a: clip the stored elongation to the cap after a step. Returns whether it clipped.
  bool truncate(double delta, Vec& zeta) const { return truncate_to(cap(delta), zeta); }
  /// E13a with the cap ρ given.
  static bool truncate_to(double rho, Vec& zeta) {
    const double z2 = zeta.squaredNorm();
    if (!(z2 > rho * rho)) return false;
    zeta *= rho / std::sqrt(z2);
    return true;
  }
};

}  // namespace dem::models
