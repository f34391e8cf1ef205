// bench_evaluation.cpp — the cost of one evaluation of a saved bed's forces, in ns per grain-evaluation (one thread):
// Verlet's force pass (SecondOrderSystem::advance_history_and_forces with dt = 0: the contact pass with the
// history's projection, and the body forces) against the continuous rhs an ERK stage calls (rhs_terms, every
// term: the stage guard, the contact pass with E13b, the body forces and the finiteness test).
//
//   bench_evaluation STATE.h5 [--calls N] [--repeats R] [--pass both|verlet|rhs] [--set key=value]...
//                    [--vector-width 8|4|0]
// Each repeat times N calls of each pass, the passes alternated within the repeat; prints the median and the ratio
// rhs / Verlet of the medians. For instruction counts run it under callgrind with one pass and two N
// (benchmarks/evaluation_instructions.sh).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "dem_model.hpp"
#include "errors.hpp"
#include "float_env.hpp"
#include "ode_system.hpp"
#include "saved_bed.hpp"
#include "scene.hpp"
#include "simd_width.hpp"
#include "state_file.hpp"

int main(int argc, char** argv) {
  dem::flush_subnormals_to_zero();  // as demark does
  CLI::App app{"ns per grain-evaluation of Verlet's force pass and of the continuous rhs on a saved bed"};
  std::string path, pass = "both";
  long calls = 2000;
  int repeats = 5;
  std::vector<std::string> overrides;
  int vector_width = 8;
  app.add_option("state", path, "HDF5 state file")->required()->check(CLI::ExistingFile);
  app.add_option("--calls", calls, "calls per repeat and pass");
  app.add_option("--repeats", repeats, "repeats (median reported)");
  app.add_option("--pass", pass, "both, verlet or rhs")->check(CLI::IsMember({"both", "verlet", "rhs"}));
  app.add_option("--set", overrides, "config override key=value (TOML value), applied to the file's /config");
  app.add_option("--vector-width", vector_width, "widest SIMD kernel: 8 (AVX-512, default), 4 (AVX2), 0 (scalar)");
  CLI11_PARSE(app, argc, argv);
  dem::set_max_simd_width(vector_width);
  try {
    const auto [bed, config, meta] = dem::benchmarks::read_saved_bed(path, overrides);
    auto model = dem::make_model(config, bed);
    auto* second_order = dynamic_cast<dem::SecondOrderSystem*>(model.get());
    if (second_order == nullptr) throw std::runtime_error("the model has no Verlet force pass");
    const std::vector<double> y0 = model->initial_state();
    std::vector<double> y = y0, ydot(y0.size());
    const double t = bed.time, n = static_cast<double>(bed.n_mobile());
    auto time_calls = [&](bool verlet) {
      const auto start = std::chrono::steady_clock::now();
      for (long k = 0; k < calls; ++k) {
        if (verlet) {
          y = y0;  // (dt = 0 only projects ζ: y stays y0 up to that projection)
          std::fill(ydot.begin(), ydot.end(), 0.0);
          second_order->advance_history_and_forces(t, 0.0, y.data(), ydot.data(), true);
        } else if (model->rhs(t, y0.data(), ydot.data()) != dem::kRhsOk) {
          throw std::runtime_error("rhs refused the saved state");
        }
      }
      return 1e9 * std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() /
             (static_cast<double>(calls) * n);
    };
    std::vector<double> verlet_ns, rhs_ns;
    for (int r = 0; r < repeats; ++r) {
      if (pass != "rhs") verlet_ns.push_back(time_calls(true));
      if (pass != "verlet") rhs_ns.push_back(time_calls(false));
      std::printf("repeat %d:%s%s\n", r + 1,
                  pass != "rhs" ? (" verlet " + std::to_string(verlet_ns.back()) + " ns").c_str() : "",
                  pass != "verlet" ? (" rhs " + std::to_string(rhs_ns.back()) + " ns").c_str() : "");
    }
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v.empty() ? 0.0 : v[v.size() / 2];
    };
    std::printf("%dD, %lld mobile grains, %lld contacts in %lld slots, lanes %d, flow %s\n", bed.dim,
                static_cast<long long>(bed.n_mobile()), static_cast<long long>(model->active_contacts(t, y0.data())),
                static_cast<long long>(model->layout().n_slots), dem::simd_width(),
                config.physics.fluid.shields > 0 ? "on" : "off");
    if (pass == "both")
      std::printf("ns per grain-evaluation: verlet %.2f  rhs %.2f  ratio rhs/verlet %.3f\n", median(verlet_ns),
                  median(rhs_ns), median(rhs_ns) / median(verlet_ns));
    else
      std::printf("ns per grain-evaluation (%s): %.2f\n", pass.c_str(), median(pass == "verlet" ? verlet_ns : rhs_ns));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_evaluation: %s\n", e.what());
    return 1;
  }
  return 0;
}
