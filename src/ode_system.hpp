// ode_system.hpp — the one interface between models/ and integrators/.
//
// Protocol (enforced by every integrator):
//  1. rhs() and the other evaluation methods are pure in (t, y): no history update, no neighbour rebuild,
//     no I/O. They may be called at stage states and at states of rejected steps.
//  2. Return codes follow ARKODE's ARKRhsFn: 0 ok, > 0 recoverable (the integrator must cut the step and
//     retry), < 0 fatal. They never throw (a trampoline would turn an exception into −1 anyway).
//  3. size() and layout() are fixed between rebuilds. rebuild() may only be called between accepted
//     steps; it may change the size and the slot order of y and bumps topology_version().
//  4. Terms are split by TermMask for IMEX (f = f_E + f_I) and for the multirate method (f = f_slow + f_fast),
//     each physical term in exactly one part.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "state_layout.hpp"

namespace dem {

/// Physical terms of the right-hand side, each written once in models/ and assigned to a part by mask.
enum Term : unsigned {
  kTermKinematics = 1u << 0,       ///< dx/dt = v (E4)
  kTermNormalSpring = 1u << 1,     ///< E8 and the plate's Kδ (E18)
  kTermNormalDashpot = 1u << 2,    ///< E9 and the plate's dashpot (E18)
  kTermTangential = 1u << 3,       ///< E11–E16: tangential force, torques and dζ/dt
  kTermGravity = 1u << 4,          ///< −m g' ẑ
  kTermDragLinear = 1u << 5,       ///< −B1 v (E20, the part linear in v)
  kTermDragQuadratic = 1u << 6,    ///< B2 |w| w (E20)
  kTermFluidForcing = 1u << 7,     ///< +B1 v_f0 f(φ) r̂_f (E20, the part independent of v)
  kTermDragRotational = 1u << 8,   ///< −B3 ω (E20b), only with spins in the state and ν > 0
  kTermAll = 0x1ffu,
};
using TermMask = unsigned;

/// SPEC §11 default IMEX split: contact springs, dashpots, tangential springs, linear and rotational drag
/// and the kinematics implicit; gravity, fluid forcing and quadratic drag explicit.
constexpr TermMask kDefaultImplicitTerms = kTermKinematics | kTermNormalSpring | kTermNormalDashpot |
                                           kTermTangential | kTermDragLinear | kTermDragRotational;

/// Default slow part of the multirate method (integrator.method = "mri", integrator.slow_terms): the terms that need
/// the packing fractions φ_i (E22), which change with y only through the positions. Every other term is fast.
constexpr TermMask kDefaultSlowTerms = kTermFluidForcing | kTermDragQuadratic;

/// Rhs return codes (ARKODE convention).
enum RhsStatus : int { kRhsOk = 0, kRhsRecoverable = 1, kRhsFatal = -1 };

/// Compressed sparse column pattern of an n × n Jacobian (fixed between rebuilds, diagonal always stored).
struct CscPattern {
  Eigen::Index n = 0;
  std::vector<std::int64_t> col_ptr;   ///< n + 1
  std::vector<std::int64_t> row_idx;   ///< nnz, sorted within each column
  Eigen::Index nnz() const { return static_cast<Eigen::Index>(row_idx.size()); }
};

/// What a rebuild did.
struct RebuildResult {
  bool rebuilt = false;
  Eigen::Index old_size = 0;
  Eigen::Index new_size = 0;
};

class OdeSystem {
 public:
  virtual ~OdeSystem() = default;

  virtual Eigen::Index size() const = 0;
  virtual const StateLayout& layout() const = 0;
  /// Incremented by every rebuild (the slot set, the slot order and the size of y may have changed): a Jacobian
  /// pattern or an integrator's vectors made at one version are invalid at the next.
  virtual std::uint64_t topology_version() const = 0;

  /// ydot = f(t, y) restricted to the terms in mask (E4–E26). Pure.
  virtual int rhs_terms(double t, const double* y, double* ydot, TermMask mask) = 0;
  /// ydot = f(t, y), all terms.
  int rhs(double t, const double* y, double* ydot) { return rhs_terms(t, y, ydot, kTermAll); }

  /// Jacobian ∂f_mask/∂y: pattern fixed between rebuilds; values written in pattern order.
  virtual const CscPattern& jacobian_pattern(TermMask /*mask*/) {
    throw std::logic_error("this OdeSystem has no analytic Jacobian");
  }
  virtual int jacobian_values(double /*t*/, const double* /*y*/, TermMask /*mask*/, double* /*values*/) {
    throw std::logic_error("this OdeSystem has no analytic Jacobian");
  }
  /// Jv = (∂f_mask/∂y) v. Default: not available.
  virtual int jacobian_times(double /*t*/, const double* /*y*/, const double* /*v*/, TermMask /*mask*/,
                             double* /*jv*/) {
    throw std::logic_error("this OdeSystem has no Jacobian-vector product");
  }

  /// Number of root functions for contact-event location (integrator.root_events): one per neighbour-pair
  /// slot. Fixed between rebuilds. Default: none.
  virtual int n_root_functions() const { return 0; }
  /// g[k] = δ_k(t, y), the overlap of slot k (> 0 in contact, < 0 apart), k < n_root_functions(). Pure;
  /// 0 ok, < 0 fatal. Default: not available.
  virtual int root_functions(double /*t*/, const double* /*y*/, double* /*g*/) {
    throw std::logic_error("this OdeSystem has no root functions");
  }

  /// Between accepted steps only: rebuild the neighbour list if needed (or if force) and remap y in place.
  /// y is resized when the slot count changes. Zeroes the ζ of slots that are not in contact. "Needed" is
  /// a displacement above 0.4·skin, below the skin/2 at which rhs() refuses a stage, so that adaptive steps
  /// cannot creep up to the stage limit without ever triggering a rebuild.
  virtual RebuildResult rebuild(double t, std::vector<double>& y, bool force) = 0;

  /// E14 for integrators that do not edit ζ themselves (ARKODE), between accepted steps only: zero the ζ of
  /// every slot that is not in contact. Returns true if y changed; the integrator must then restart from y
  /// (ARKStepReset/ERKStepReset). This makes the trajectory independent of when rebuilds happen.
  virtual bool delete_separated_history(double /*t*/, double* /*y*/) { return false; }

  /// integrator.freeze_speed: an integrator's approximation that the integrator switches on or off (0) before its
  /// first step. From the next rebuild on, parts of the system that are quiet at this speed are held constant
  /// out of y (DEM: quiet grains with quiet neighbours) and given back when something near them moves.
  /// Returns true if the change needs rebuild(t, y, true) before the next step. Default: not supported (a
  /// nonzero speed is refused).
  virtual bool set_freeze_speed(double speed) {
    if (speed > 0) throw std::logic_error("this OdeSystem cannot freeze parts of its state");
    return false;
  }
  /// How many parts (grains) are frozen now.
  virtual Eigen::Index n_frozen() const { return 0; }

  /// Names of the blocks for diagnostics, e.g. "grain 17 (id 203) x".
  virtual std::string describe_component(Eigen::Index k) const = 0;
};

/// Optional capability for kick–drift–kick schemes (velocity Verlet, SPEC §11) on a system whose state has a
/// history block (xi) that the scheme advances between the drift and the force evaluation. Integrators find it
/// by dynamic_cast; a system with an empty xi block does not need it (Verlet then uses rhs()).
class SecondOrderSystem {
 public:
  virtual ~SecondOrderSystem() = default;
  /// SPEC §11 steps 3–4 in one pass over the contacts, at y = (x_{n+1}, v_{n+½}, ω_{n+½}, ζ_n):
  /// ζ ← ζ + dt·u(t, y), then the history's projection (DEM: ζ ⟂ n, the E13a clip if discrete, E14 deletion
  /// of separated pairs; with discrete = false the rate u already follows E13b), and the v and w blocks of
  /// ydot = f(t, y) at the updated history, added to those blocks, which the caller passes zeroed (Verlet clears
  /// them in its first kick, which reads them anyway: no separate pass); the x and xi blocks of ydot are not
  /// written. Modifies the xi block of y. dt = 0 only projects. Returns an RhsStatus (ode_system.hpp protocol 2).
  virtual int advance_history_and_forces(double t, double dt, double* y, double* ydot, bool discrete) = 0;
};

}  // namespace dem
