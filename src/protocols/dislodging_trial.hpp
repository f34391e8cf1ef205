// dislodging_trial.hpp — P8, the DEM minimum dislodging force F_gc of one surface grain (MODEL.md §8 P8, R8).
//
// A trial pushes grain g of a rest state with the ramped force F_ext(t) = F·min(1, t/T_r)·ê (E5) while every other
// grain is held; F_gc is the smallest F whose trial moves g by σ_l, found by bracketing from the analytical F⁰ (§9)
// and bisection. The trial bed keeps only g (mobile) and the grains g can reach while it moves σ_l (fixed, of
// infinite mass, §4), so a trial's ODE holds g's degrees of freedom and the ζ of its contacts only.
#pragma once

#include <cstdint>

#include "bed.hpp"
#include "config.hpp"
#include "params.hpp"

namespace dem::protocols {

/// P8's constants [C] with MODEL.md's defaults (§13).
struct DislodgingSettings {
  double ramp_time = 100.0;            ///< T_r of the ramp min(1, t/T_r)
  double max_time = 2e5;               ///< T_max: a trial neither out nor at rest by then counts as held (creep)
  double viscosity = 0.1;              ///< ν_trial: fluid at rest (v_f0 = 0) that damps the grain
  double rest_tolerance = 1e-10;       ///< S(tol) of §8.0, for g
  double check_interval = 10.0;        ///< Δt_chk
  double bracket_factor = 1.02;        ///< F_hi = 1.02 F⁰ to start the bracket
  double bisection_tolerance = 1e-3;   ///< bisect until F_hi − F_lo ≤ 1e-3 F_hi
  double immovable_factor = 100.0;     ///< F_hi > 100 m_g g' ⇒ F_gc = ∞
  IntegratorSettings integrator;       ///< Verlet (E13a) by default; dt 0 = default_time_step()
  NeighborSettings neighbor;           ///< its skin is also the margin of the trial bed's reach
  double overlap_limit = 0.5;          ///< ModelOptions::overlap_limit
};

enum class TrialOutcome { Held, Out };

struct TrialResult {
  TrialOutcome outcome = TrialOutcome::Held;
  bool creep = false;          ///< held only because T_max passed
  double time = 0.0;           ///< trial time of the deciding check
  double displacement = 0.0;   ///< |x_g − x_g(0)| there
  long long steps = 0;         ///< integrator steps
  double wall_seconds = 0.0;
};

struct DislodgingResult {
  double force = 0.0;          ///< F_gc = the final F_hi (+∞ if immovable)
  double lower = 0.0;          ///< the final F_lo (the largest force found held)
  int trials = 0;
  bool creep = false;          ///< some held trial was held only because T_max passed
  bool immovable = false;
  long long steps = 0;         ///< over all trials
  double wall_seconds = 0.0;
};

/// The trial bed of P8 from a bed `rest` (time 0): grain `grain_id` mobile as it is; every grain whose centre is
/// within a_g + a_j + reach of g's (minimum image, E19) fixed with v = ω = 0; all others dropped; only the contact
/// history of g's pairs (grains and plate) kept.
Bed make_trial_bed(const Bed& rest, std::int64_t grain_id, double reach, double box_length);

/// Trials of one grain and direction from one rest state (MODEL.md P8 step 1). ê = (cos α, sin α, 0) in 3D and
/// (cos α, 0) in the 2D x–z plane, where α must be 0 or 180°.
class DislodgingTrial {
 public:
  DislodgingTrial(const PhysicsParams& physics, const Bed& rest, std::int64_t grain_id, double alpha_deg,
                  const DislodgingSettings& settings = {});
  /// Trial(F), from the rest state every time; end_state, if given, receives the trial bed at the deciding check.
  TrialResult run(double force, Bed* end_state = nullptr) const;
  /// The trial's physics with F_ext of magnitude `force` (ν_trial, Θ = 0, plate at rest, fixed grains of ∞ mass).
  PhysicsParams physics(double force) const;
  const Bed& bed() const { return bed_; }
  double weight() const { return weight_; }   ///< m_g g'
  double sigma_large() const { return sigma_l_; }

 private:
  PhysicsParams physics_;  ///< without the external force
  DislodgingSettings settings_;
  Bed bed_;
  std::int64_t grain_id_;
  double direction_[3] = {0.0, 0.0, 0.0};
  double weight_ = 0.0, sigma_l_ = 0.0;
};

/// F_gc (MODEL.md P8 steps 2–3): bracket from F_hi = 1.02·f0 (m_g g' if f0 is 0, ∞ or NaN), doubling while held,
/// then bisect; every trial starts from `rest`.
DislodgingResult dislodging_force(const PhysicsParams& physics, const Bed& rest, std::int64_t grain_id,
                                  double alpha_deg, double f0, const DislodgingSettings& settings = {});

}  // namespace dem::protocols
