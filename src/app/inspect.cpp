// inspect.cpp — `demark inspect FILE`: counts, bed height, packing fraction, energies, largest overlap, the
// surface set and the /protocol history.
#include "inspect.hpp"

#include <cstdio>

#include "dem_model.hpp"
#include "errors.hpp"
#include "run_scene.hpp"
#include "state_file.hpp"

namespace dem {

int inspect_state(const std::string& path) {
  StateFileMeta meta;
  const Bed bed = read_state_file(path, &meta);
  SceneConfig config;
  try {
    config = parse_config(meta.config_text, path + ":/config");
  } catch (const ConfigError& e) {
    throw FileError(error_message("state file '", path, "': its /config does not parse: ", e.what()));
  }
  if (config.physics.dim != bed.dim)
    throw FileError(error_message("state file '", path, "': dim = ", bed.dim, " but its /config has scene.dim = ",
                                  config.physics.dim));
  config.physics.box_length = resolve_box_length(config, &meta);
  std::unique_ptr<DemModel> model = make_model(config, bed);
  const std::vector<double> y = model->initial_state();
  const double tol = config.run.stop_tolerance;
  const BedDiagnostics d = model->diagnostics(bed.time, y.data(), tol);
  std::printf("file             %s\n", path.c_str());
  std::printf("code version     %s\n", meta.code_version.c_str());
  std::printf("dimension        %d\n", bed.dim);
  std::printf("time             %.9g\n", bed.time);
  std::printf("grains           %lld (mobile %lld, fixed %lld)\n", static_cast<long long>(d.n_grains),
              static_cast<long long>(d.n_mobile), static_cast<long long>(d.n_fixed));
  std::printf("neighbour slots  %lld (state size %lld)\n", static_cast<long long>(d.n_slots),
              static_cast<long long>(model->size()));
  std::printf("contacts         %lld grain-grain, %lld plate (stored histories %lld)\n",
              static_cast<long long>(d.n_contacts), static_cast<long long>(d.n_plate_contacts),
              static_cast<long long>(bed.contacts.size()));
  std::printf("bed height       %.6f\n", d.bed_height);
  std::printf("packing fraction %.6f\n", d.packing_fraction);
  std::printf("kinetic energy   %.6e\n", d.kinetic_energy);
  std::printf("elastic energy   %.6e\n", d.elastic_energy);
  std::printf("max overlap      %.6e\n", d.max_overlap);
  std::printf("at rest          %s\n", model->at_rest(bed.time, y.data(), tol) ? "yes: S(tol) holds" : "no: S(tol) fails");
  std::printf("%s", format_rest_report(d, tol).c_str());
  std::printf("%s", meta.stats.format().c_str());
  if (!bed.surface.empty()) {
    long long n = 0;
    for (const auto f : bed.surface) n += f;
    std::printf("surface set      %lld grains (P4)\n", n);
  }
  // how the bed was made: one line per phase, its fields as name=value
  for (std::size_t k = 0; k < meta.protocol.size(); ++k) {
    std::printf("protocol %03zu    ", k);
    for (const auto& [name, value] : meta.protocol[k])
      if (name.rfind("stats.", 0) != 0) std::printf(" %s=%s", name.c_str(), value.c_str());
    std::printf("\n");
  }
  return 0;
}

}  // namespace dem
