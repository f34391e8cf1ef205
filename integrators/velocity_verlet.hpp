// velocity_verlet.hpp — the kick–drift–kick baseline of SPEC §11 on the same OdeSystem.
#pragma once

#include "integrator.hpp"

namespace dem {

/// method "verlet": discrete Coulomb truncation E13a; "verlet_continuous": the E13b slip law (same ODE as ARKODE).
std::unique_ptr<Integrator> make_verlet_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                                   const NeighborSettings& neighbor, double t0,
                                                   std::vector<double> y0, const ResumeState* resume = nullptr);

}  // namespace dem
