#include "arkode_integrator.hpp"
#include "errors.hpp"
#include "velocity_verlet.hpp"

namespace dem {

std::unique_ptr<Integrator> make_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                            const NeighborSettings& neighbor, double t0, std::vector<double> y0) {
  const std::string& m = settings.method;
  if (m == "verlet" || m == "verlet_continuous")
    return make_verlet_integrator(system, settings, neighbor, t0, std::move(y0));
  if (m == "erk" || m == "imex" || m == "dirk")
    return make_arkode_integrator(system, settings, neighbor, t0, std::move(y0));
  throw ConfigError(error_message("key 'integrator.method' = \"", m, "\": unknown method"));
}

}  // namespace dem
