// stability_bound.hpp — integrator.stability_bound: an explicit step bounded by the table's stability interval over
// the spectral radius of ∂f/∂y, estimated by power iteration (ERKStepSetStabilityFn).
//
// Why. A bed's spectrum has a long negative real arm: the overdamped modes of the E9 dashpots, to −6.84 on the 3D
// control bed (benchmarks/RESULTS.md "An ERK table for the bed's spectrum"). Without a bound, ARKODE's controller
// lets the step grow past β/ρ (β the table's real stability interval), the stiff modes then grow, the error test
// fails and the step is cut: one attempted fast step in five failed on the 3D bed under flow. With h ≤ β/ρ the
// error test alone decides below that limit. The bound is an integrator's setting only: each step still passes
// ARKODE's error test, so a wrong estimate costs steps, never accuracy.
//
// How. ρ is |λ| of the dominant eigenvalue of J = ∂f_mask/∂y (OdeSystem::jacobian_times), by power iteration:
// x ← Jx/‖Jx‖. The estimate is refreshed every kRefreshCalls calls of the stability function (once per attempted
// step), warm-started from the last vector (kWarmIterations products). It starts from scratch with kColdIterations
// products, and restarts when a rebuild changes the mobile grains, then with kWarmIterations per estimate and the
// last ρ as a floor. It is trusted only when the iterate has settled on a negative real eigenvalue (the Rayleigh
// quotient xᵀJx/xᵀx ≈ −‖Jx‖): a dominant complex pair (undamped springs) or a positive eigenvalue give no bound,
// and ARKODE's error test alone holds the step, as without the setting.
#pragma once

#include <cstdio>  // (arkode_butcher.h uses FILE)

#include <arkode/arkode_butcher.h>
#include <sundials/sundials_nvector.h>

#include <cstdint>
#include <vector>

#include "ode_system.hpp"

namespace dem::arkode {

/// The real stability interval of an explicit table: the largest β with |R(−s)| ≤ 1 for every s in [0, β], R(z) =
/// 1 + z bᵀ(I − zA)⁻¹1 its stability function (BOGACKI_SHAMPINE_4_2_3: 2.5127; DEMARK_DAMPED_5_2_3: 5.42).
double real_stability_interval(ARKodeButcherTable table);

/// The terms whose Jacobian the estimate takes: the kinematics and the normal contact law (E8, E9) and the linear
/// drag. The dashpots make the negative real arm that holds the step. The tangential terms are left out: the
/// undamped E11 springs add a near-imaginary branch (±1.48i on the 3D control bed, ±2.16i in 2D), inside the tables'
/// imaginary intervals at the steps the real arm allows, and a slipping contact whose ζ has just formed has a
/// linearised E13b sweep rate −|u|/|ζ| (it reached −59 under flow) though the sweep's projection onto the cap keeps
/// ζ bounded at any step. With them the 3D flow window took the same steps, and their products cost more.
constexpr TermMask kSpectralTerms = kTermKinematics | kTermNormalSpring | kTermNormalDashpot | kTermDragLinear;

class SpectralStepBound {
 public:
  static constexpr long kRefreshCalls = 128;  ///< calls of the stability function between estimates
  static constexpr int kWarmIterations = 2;   ///< products per estimate from the last vector
  static constexpr int kColdIterations = 30;  ///< products of the first estimate, from scratch
  /// ARKODE's CFL fraction (h ≤ fraction · β/ρ; it must be < 1): the power iteration approaches ρ from below (6.77
  /// after 30 products on the 3D control bed, against 6.84 from its dense spectrum), so this lands on the limit
  static constexpr double kFraction = 0.99;

  /// mask: the terms whose Jacobian the estimate takes (the stepper's rhs terms within kSpectralTerms); interval:
  /// the table's real_stability_interval().
  SpectralStepBound(OdeSystem& system, TermMask mask, double interval);

  /// ARKExpStabFn: *h_stab = β/ρ at (t, y), or 0 (no bound) when the estimate is not a negative real eigenvalue.
  static int stability_fn(N_Vector y, realtype t, realtype* h_stab, void* data);

  /// The last estimate of ρ (0 before the first; negative if it was not trusted).
  double spectral_radius() const { return rho_; }
  long products() const { return products_; }  ///< Jacobian-vector products so far

  /// A fresh estimate of ρ at (t, y), from the last vector if its size matches; 0 ok, else the status of the
  /// Jacobian-vector product (then no bound until the next estimate).
  int estimate(double t, const double* y, Eigen::Index n);

 private:
  OdeSystem& system_;
  TermMask mask_;
  double interval_;
  std::vector<double> x_, jx_;
  double rho_ = 0.0;
  double h_stab_ = 0.0;
  long calls_ = 0;
  std::size_t grain_extent_ = 0;  ///< the x and v blocks' extent at the last estimate
  double floor_ = 0.0;            ///< the last trusted ρ while a restarted iterate converges (0: none)
  long fresh_products_ = 0;       ///< products since the iterate last restarted
  long products_ = 0;
};

}  // namespace dem::arkode
