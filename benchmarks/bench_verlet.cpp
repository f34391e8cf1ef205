// bench_verlet.cpp — Verlet throughput on a saved bed, in ns per grain-step (one thread).
//
//   bench_verlet STATE.h5 [--steps N] [--repeats R] [--method verlet|verlet_continuous] [--set key=value]...
//                [--zero-history] [--output FINAL.h5] [--vector-width 8|4|0]
// Each repeat restarts from the saved state and advances N steps of dt = t_c,ss/50 (SPEC §11) with the
// scene's own physics (from the file's /config, after the --set overrides, e.g. fluid.viscosity=0 or
// contact.convention=lammps). --zero-history starts every contact from ζ = 0 (as LAMMPS does from a data file,
// benchmarks/lammps_side_by_side.sh). --output writes the state after the last repeat (outside the timing).
// Prints every repeat and the median, min and max.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "dem_model.hpp"
#include "errors.hpp"
#include "float_env.hpp"
#include "integrator.hpp"
#include "saved_bed.hpp"
#include "scene.hpp"
#include "simd_width.hpp"
#include "state_file.hpp"

int main(int argc, char** argv) {
  dem::flush_subnormals_to_zero();  // as demark does
  CLI::App app{"Verlet throughput (ns per grain-step) on a saved bed"};
  std::string path, method = "verlet";
  long steps = 20000;
  int repeats = 5;
  std::vector<std::string> overrides;
  bool zero_history = false;
  std::string output;
  int vector_width = 8;
  app.add_option("state", path, "HDF5 state file (a settled bed)")->required()->check(CLI::ExistingFile);
  app.add_option("--steps", steps, "steps per repeat");
  app.add_option("--repeats", repeats, "repeats (median reported)");
  app.add_option("--method", method, "verlet or verlet_continuous");
  app.add_option("--set", overrides, "config override key=value (TOML value), applied to the file's /config");
  app.add_flag("--zero-history", zero_history, "start every contact from zeta = 0");
  app.add_option("--output", output, "write the state after the last repeat to this HDF5 file");
  app.add_option("--vector-width", vector_width,
                 "widest SIMD kernel of the Verlet contact pass: 8 (AVX-512, default), 4 (AVX2), 0 (the scalar loop)");
  CLI11_PARSE(app, argc, argv);
  dem::set_max_simd_width(vector_width);
  try {
    auto [bed, config, meta] = dem::benchmarks::read_saved_bed(path, overrides);
    if (zero_history) {
      bed.contacts.keys.clear();
      bed.contacts.xi.resize(bed.dim, 0);
    }
    config.integrator.method = dem::method_named(method);
    config.integrator.dt = dem::default_time_step(config.physics);
    std::vector<double> ns_per_grain_step;
    long long contacts = 0, rebuilds = 0, slots = 0;
    for (int r = 0; r < repeats; ++r) {
      auto model = dem::make_model(config, bed);
      auto integrator = dem::make_integrator(*model, config.integrator, config.neighbor, bed.time, model->initial_state());
      contacts = model->active_contacts(bed.time, integrator->state().data());
      slots = model->layout().n_slots;
      const auto t0 = std::chrono::steady_clock::now();
      integrator->advance_to(bed.time + static_cast<double>(steps) * config.integrator.dt);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      rebuilds = static_cast<long long>(integrator->stats().get("rebuilds"));
      ns_per_grain_step.push_back(1e9 * s / (static_cast<double>(steps) * static_cast<double>(bed.n_mobile())));
      if (!output.empty() && r + 1 == repeats) {
        dem::StateFileMeta out_meta = meta;
        out_meta.config_text = config.text;
        dem::write_state_file(output, model->bed_at(integrator->time(), integrator->state().data()), out_meta);
      }
      std::printf("repeat %d: %.2f ns/grain-step\n", r + 1, ns_per_grain_step.back());
    }
    std::vector<double> sorted = ns_per_grain_step;
    std::sort(sorted.begin(), sorted.end());
    std::printf("contact kernel: %d lanes\n", dem::simd_width());
    std::printf("%s: %dD, %lld mobile grains, %lld contacts (incl. plate) in %lld slots, skin %g, mu = %g, "
                "dt = %.5g, %ld steps x %d, rebuilds/repeat %lld\n",
                method.c_str(), bed.dim, static_cast<long long>(bed.n_mobile()), contacts, slots, config.neighbor.skin,
                config.physics.contact.friction, config.integrator.dt, steps, repeats, rebuilds);
    std::printf("ns per grain-step: median %.2f  min %.2f  max %.2f\n", sorted[sorted.size() / 2], sorted.front(),
                sorted.back());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_verlet: %s\n", e.what());
    return 1;
  }
  return 0;
}
