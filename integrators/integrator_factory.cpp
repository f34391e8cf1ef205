#include "arkode_integrator.hpp"
#include "arkode_tables.hpp"
#include "errors.hpp"
#include "velocity_verlet.hpp"

namespace dem {

namespace {
void refuse_auto(const IntegratorSettings& settings) {
  if (settings.method == IntegratorMethod::Auto)  // (run_scene resolves it: protocols::resolve_auto_method)
    throw ConfigError("key 'integrator.method' = \"auto\": not resolved to a method before the integrator was made");
}
}  // namespace

void check_integrator_settings(const IntegratorSettings& settings) {
  refuse_auto(settings);
  if (!is_verlet(settings.method)) arkode::choose_method(settings);
}

std::unique_ptr<Integrator> make_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                            const NeighborSettings& neighbor, double t0, std::vector<double> y0,
                                            const ResumeState* resume) {
  refuse_auto(settings);
  // freezing is the ARKODE first part's (a hand-over or Verlet gets every grain back)
  if (system.set_freeze_speed(is_verlet(settings.method) ? 0.0 : settings.freeze_speed)) system.rebuild(t0, y0, true);
  if (is_verlet(settings.method))
    return make_verlet_integrator(system, settings, neighbor, t0, std::move(y0), resume);
  // ARKODE goes on with the step size it would have tried next (not its own estimate of a first step); its
  // error-controller history and FSAL stage are not carried, so a resumed run differs at roundoff level
  IntegratorSettings s = settings;
  if (resume && s.h_init <= 0) s.h_init = resume->number("arkode.h_next", 0.0);
  return make_arkode_integrator(system, s, neighbor, t0, std::move(y0));
}

}  // namespace dem
