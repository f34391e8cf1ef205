// arkode_integrator.hpp — SUNDIALS 6.4.1 ARKODE adapters: ERKStep (method "erk"), ARKStep ("imex", "dirk") and
// MRIStep with an explicit ARKStep inside ("mri").
#pragma once

#include "integrator.hpp"

namespace dem {

std::unique_ptr<Integrator> make_arkode_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                                   const NeighborSettings& neighbor, double t0,
                                                   std::vector<double> y0);

}  // namespace dem
