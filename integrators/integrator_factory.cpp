#include "arkode_integrator.hpp"
#include "arkode_tables.hpp"
#include "errors.hpp"
#include "velocity_verlet.hpp"

namespace dem {

void check_integrator_settings(const IntegratorSettings& settings) {
  if (!is_verlet(settings.method)) arkode::choose_method(settings);
}

std::unique_ptr<Integrator> make_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                            const NeighborSettings& neighbor, double t0, std::vector<double> y0) {
  if (is_verlet(settings.method)) return make_verlet_integrator(system, settings, neighbor, t0, std::move(y0));
  return make_arkode_integrator(system, settings, neighbor, t0, std::move(y0));
}

}  // namespace dem
