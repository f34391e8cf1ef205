// integrator.hpp — common interface of every time stepper (Verlet, ERKStep, ARKStep, MRIStep).
//
// An Integrator owns the state vector y and the time; it drives an OdeSystem through ode_system.hpp only.
// Rebuilds of the neighbour list happen between accepted steps, inside advance_to().
#pragma once

#include <memory>
#include <vector>

#include "config.hpp"
#include "ode_system.hpp"
#include "run_stats.hpp"
#include "state_file.hpp"

namespace dem {

class Integrator {
 public:
  virtual ~Integrator() = default;
  /// Take accepted steps until time() ≥ t_check, never past t_stop (t_check ≤ t_stop): the call ends with
  /// the first accepted step at or after t_check, and only a step that would cross t_stop is shortened to
  /// land on it exactly. So the steps taken do not depend on how a run places its checks (SPEC §8.0).
  /// Throws IntegrationError on failure; the state then stays at the last accepted step.
  virtual void advance_past(double t_check, double t_stop) = 0;
  /// Advance to exactly t_out (the last step is shortened).
  void advance_to(double t_out) { advance_past(t_out, t_out); }
  virtual double time() const = 0;
  /// The state at time(); its size follows system.size() (rebuilds may change it).
  virtual const std::vector<double>& state() const = 0;
  virtual RunStats stats() const = 0;
  /// What the next step needs beyond (t, y), for a checkpoint (state_file.hpp ResumeState): given back to
  /// make_integrator, a resumed run takes the steps the uninterrupted one would have taken.
  virtual ResumeState resume_state() const = 0;
};

/// Check the settings of an ARKODE method before a run needs them (ConfigError naming the key); Verlet: nothing.
void check_integrator_settings(const IntegratorSettings& settings);

/// Build the integrator named by settings.method for system, starting from (t0, y0); `resume` (a checkpoint's,
/// or null) continues the steps of the integrator that wrote it (Verlet: bit for bit; ARKODE: its next step size).
std::unique_ptr<Integrator> make_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                            const NeighborSettings& neighbor, double t0, std::vector<double> y0,
                                            const ResumeState* resume = nullptr);

}  // namespace dem
