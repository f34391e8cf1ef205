// bed_jacobian.cpp — the analytic Jacobian ∂f/∂y of a saved bed's full rhs (every term), written as a text
// triplet list for a spectral analysis of the explicit step's stability limit (benchmarks/erk_stability.py).
//
//   bed_jacobian STATE.h5 OUT.txt [--set key=value]...
// OUT.txt: a first line "n nnz", then one "row col value" line per stored entry (0-based). It also prints the
// power-iteration estimate of the spectral radius that integrator.stability_bound uses (stability_bound.hpp), from
// scratch and after more products, to compare with the eigenvalues erk_stability.py finds.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "dem_model.hpp"
#include "errors.hpp"
#include "float_env.hpp"
#include "ode_system.hpp"
#include "saved_bed.hpp"
#include "stability_bound.hpp"

int main(int argc, char** argv) {
  dem::flush_subnormals_to_zero();  // as demark does
  CLI::App app{"the analytic Jacobian of a saved bed's rhs as a triplet list"};
  std::string path, out;
  std::vector<std::string> overrides;
  app.add_option("state", path, "HDF5 state file")->required()->check(CLI::ExistingFile);
  app.add_option("out", out, "output text file")->required();
  app.add_option("--set", overrides, "config override key=value (TOML value), applied to the file's /config");
  CLI11_PARSE(app, argc, argv);
  try {
    const auto [bed, config, meta] = dem::benchmarks::read_saved_bed(path, overrides);
    auto model = dem::make_model(config, bed);
    const std::vector<double> y = model->initial_state();
    const dem::CscPattern& pattern = model->jacobian_pattern(dem::kTermAll);
    std::vector<double> values(pattern.row_idx.size());
    if (model->jacobian_values(bed.time, y.data(), dem::kTermAll, values.data()) != dem::kRhsOk)
      throw std::runtime_error("the Jacobian refused the saved state");
    std::FILE* f = std::fopen(out.c_str(), "w");
    if (f == nullptr) throw std::runtime_error("cannot write " + out);
    std::fprintf(f, "%lld %zu\n", static_cast<long long>(pattern.n), values.size());
    for (Eigen::Index c = 0; c < pattern.n; ++c)
      for (std::int64_t k = pattern.col_ptr[c]; k < pattern.col_ptr[c + 1]; ++k)
        std::fprintf(f, "%lld %lld %.17g\n", static_cast<long long>(pattern.row_idx[k]), static_cast<long long>(c),
                     values[k]);
    std::fclose(f);
    std::printf("%dD, %lld mobile grains, %lld contacts in %lld slots, n = %lld\n", bed.dim,
                static_cast<long long>(bed.n_mobile()), static_cast<long long>(model->active_contacts(bed.time, y.data())),
                static_cast<long long>(model->layout().n_slots), static_cast<long long>(pattern.n));
    // (interval 1: ρ itself; a negative value is an estimate the bound would not trust)
    dem::arkode::SpectralStepBound bound(*model, dem::kTermAll & ~dem::kTermFluidForcing, 1.0);
    for (int k = 0; k < 20; ++k) {
      if (bound.estimate(bed.time, y.data(), pattern.n) != 0) throw std::runtime_error("J·v refused the saved state");
      if (k == 0 || k == 1 || k == 3 || k == 9 || k == 19)
        std::printf("power iteration: rho = %.4f after %ld products\n", bound.spectral_radius(), bound.products());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bed_jacobian: %s\n", e.what());
    return 1;
  }
}
