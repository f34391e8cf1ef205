// bench_vector_ops.cpp — the serial N_Vector operations ARKODE spends its vector time in, Debian's library
// (libsundials_nvecserial 6.4.1, built at -O0) against the compiled ones of integrators/serial_vector_ops.cpp, in
// ns per component. The two run alternately, `repeats` times each; the medians are printed.
//
//   bench_vector_ops [--length N] [--calls C] [--repeats R]
// The default length is the ARKODE state of the 2D N = 800 bed (6,872 components: x, v, ω and ζ of 1,436 slots).
#include <CLI/CLI.hpp>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "serial_vector_ops.hpp"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Serial N_Vector operations: Debian's SUNDIALS against the compiled ones (ns per component)"};
  long length = 6872;
  int calls = 2000, repeats = 7;
  app.add_option("--length", length, "components per vector")->check(CLI::PositiveNumber);
  app.add_option("--calls", calls, "calls per timing")->check(CLI::PositiveNumber);
  app.add_option("--repeats", repeats, "alternated timings per variant (median reported)")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  SUNContext ctx = nullptr;
  SUNContext_Create(nullptr, &ctx);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // six vectors per variant, fused operations on as ARKODE's (sundials_handles.hpp)
  auto make = [&](bool compiled) {
    std::vector<N_Vector> v(6);
    for (N_Vector& x : v) {
      x = N_VNew_Serial(length, ctx);
      N_VEnableFusedOps_Serial(x, SUNTRUE);
      if (compiled) dem::sundials::use_compiled_serial_ops(x);
      for (long i = 0; i < length; ++i) NV_Ith_S(x, i) = u(rng);
    }
    return v;
  };
  std::vector<N_Vector> lib = make(false), ours = make(true);
  double sink = 0.0, c5[5] = {1.0, 0.5, 0.25, -0.125, 0.0625};
  struct Op {
    std::string name;
    std::function<void(std::vector<N_Vector>&)> run;
  };
  const std::vector<Op> ops = {
      {"WrmsNorm", [&](std::vector<N_Vector>& v) { sink += N_VWrmsNorm(v[1], v[2]); }},
      {"LinearCombination(5)", [&](std::vector<N_Vector>& v) { N_VLinearCombination(5, c5, v.data() + 1, v[0]); }},
      {"LinearSum", [&](std::vector<N_Vector>& v) { N_VLinearSum(0.3, v[1], -0.7, v[2], v[0]); }},
      {"Inv", [&](std::vector<N_Vector>& v) { N_VInv(v[1], v[0]); }},
      {"DotProd", [&](std::vector<N_Vector>& v) { sink += N_VDotProd(v[1], v[2]); }},
  };
  std::printf("%-22s %12s %12s %8s   (length %ld, median of %d alternated timings of %d calls)\n", "operation",
              "library ns", "compiled ns", "ratio", length, repeats, calls);
  for (const Op& op : ops) {
    std::vector<double> t_lib, t_ours;
    for (int r = 0; r < repeats; ++r) {
      for (int variant = 0; variant < 2; ++variant) {
        std::vector<N_Vector>& v = variant == 0 ? lib : ours;
        const auto t0 = std::chrono::steady_clock::now();
        for (int c = 0; c < calls; ++c) op.run(v);
        const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
        (variant == 0 ? t_lib : t_ours).push_back(ns / calls / double(length));
      }
    }
    const double a = median(t_lib), b = median(t_ours);
    std::printf("%-22s %12.3f %12.3f %8.1f\n", op.name.c_str(), a, b, a / b);
  }
  for (N_Vector x : lib) N_VDestroy(x);
  for (N_Vector x : ours) N_VDestroy(x);
  SUNContext_Free(&ctx);
  return sink == 12345.678 ? 1 : 0;  // keeps the reductions from being optimised away
}
