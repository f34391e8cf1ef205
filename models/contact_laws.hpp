// contact_laws.hpp — the contact force laws of SPEC §3–§4 for one contact, written once and used by every
// contact kind (grain–grain, grain–fixed grain, grain–plate) and by both the RHS and the Verlet update.
//
// Symbols: n unit normal (from j to i, or ẑ for the plate), δ > 0 overlap, v_n = v_ij·n, K, K_t stiffnesses,
// c = γ m_ij dashpot coefficient (E10), μ friction, ζ elongation, ρ = μKδ/K_t the Coulomb cap (E13).
#pragma once

#include <cmath>

#include "dim.hpp"

namespace dem::models {

/// E8 + E9: normal spring Kδn and dashpot −c v_n n, returned as scalar magnitudes along n.
struct NormalHookeDashpot {
  static double spring(double stiffness, double delta) { return stiffness * delta; }
  static double dashpot(double c, double v_n) { return -c * v_n; }
};

/// E11–E13: Cundall–Strack tangential spring with Coulomb truncation.
template <int D>
struct TangentialCundallStrack {
  using Vec = typename Dim<D>::Vec;

  double k_t = 1.0 / 3;  ///< K_t
  double k_n = 1.0;      ///< K (the cap uses the spring part Kδ only, SPEC E11)
  double mu = 0.0;

  /// Coulomb cap on |ζ|: ρ = μKδ/K_t (E13).
  double cap(double delta) const { return mu * k_n * delta / k_t; }

  /// E11: F^t = −K_t ζ_t if K_t|ζ_t| ≤ μKδ, else −μKδ ζ̂_t. zeta_t must already be ⟂ n.
  Vec force(const Vec& zeta_t, double delta) const {
    const double z2 = zeta_t.squaredNorm();
    const double f_max = mu * k_n * delta;
    if (k_t * k_t * z2 <= f_max * f_max) return -k_t * zeta_t;
    return -(f_max / std::sqrt(z2)) * zeta_t;
  }

  /// E13b: on the cap (|ζ_t| ≥ ρ) and moving outwards faster than the cap grows (ζ̂·u > ρ̇), remove the
  /// excess: u ← u − (ζ̂·u − ρ̇)ζ̂, with ρ̇ = −(μK/K_t) v_n. Otherwise u is unchanged.
  void sweep(const Vec& zeta_t, double delta, double v_n, Vec& u) const {
    const double z2 = zeta_t.squaredNorm();
    const double rho = cap(delta);
    if (z2 == 0.0 || z2 < rho * rho) return;
    const Vec zhat = zeta_t / std::sqrt(z2);
    const double rho_dot = -(mu * k_n / k_t) * v_n;
    const double outward = zhat.dot(u);
    if (outward > rho_dot) u -= (outward - rho_dot) * zhat;
  }

  /// E13a: clip the stored elongation to the cap after a step.
  void truncate(double delta, Vec& zeta) const {
    const double rho = cap(delta);
    const double z2 = zeta.squaredNorm();
    if (z2 > rho * rho) zeta *= rho / std::sqrt(z2);
  }
};

}  // namespace dem::models
