// auto_method.hpp — integrator.method = "auto": the method a run uses, chosen from its scene by fixed rules
// (docs/integrators.md "auto"), each measured as the fastest of the fixed choices on the workflow's phases
// (benchmarks/RESULTS.md "Workflow phases", "Flow response").
#pragma once

#include <string>

#include "config.hpp"

namespace dem::protocols {

/// If config.integrator.method is Auto: replace the method, its table and rtol, the multirate slow step and the
/// hand-over (method, table, rtol, speed, linear solver, setup frequency) by the first rule that matches, and
/// return the rule's one-line description (no commas: it is a CSV field of the sweep tables); every other integrator key (atol_*, h_max, max_steps, …) keeps its
/// value. Otherwise leave config as it is and return "".
///   1. the plate vibrates (P1)             → verlet (dt = t_c/50)
///   2. the fluid flows (Θ > 0, ν > 0)       → mri: fast ERK BS3(2) rtol 1e-3, slow step 20, MIS_KW3; in 3D the
///                                             fast table is DEMARK_DAMPED_5_2_3, its steps under the spectral
///                                             stability bound (integrator.stability_bound), slow step 40
///   3. otherwise (fluid at rest, or none)  → erk: BS3(2) rtol 1e-2; in 3D DEMARK_DAMPED_5_2_3 rtol 1e-2
///   rules 2 and 3 hand over to imex ARK548L2SAb (rtol 1e-5, klu_reduced, matrix setup every 20 steps) once
///   |v|max < 1e-5: the last part of a settle or of a sub-critical run coming to rest.
std::string resolve_auto_method(SceneConfig& config);

}  // namespace dem::protocols
