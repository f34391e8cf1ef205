// klu_fill.cpp — nnz(J) and the KLU fill of I − γJ (IMEX default implicit terms) at a saved bed's state, per
// ordering (0 AMD, 1 COLAMD = SUNLinSol_KLU's default, 2 natural) with and without BTF, and of the reduced
// system of integrators/reduced_klu.hpp; times of one analysis, factorisation and refactorisation (issue 10 §2).
//   klu_fill STATE.h5 [GAMMA=10] [ORDERING: all | 0 | 1 | 2 (BTF on only) | 9 (reduced only)] [REDUCED ORDERING: 0 AMD | 1 COLAMD]
#include <klu.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include "dem_model.hpp"
#include "saved_bed.hpp"
#include "scene.hpp"
#include "state_file.hpp"
#include "float_env.hpp"
#include "reduced_klu.hpp"
#include <cmath>
int main(int argc, char** argv) {
  dem::flush_subnormals_to_zero();
  setvbuf(stdout, nullptr, _IONBF, 0);
  std::string path = argv[1];
  double gamma = argc > 2 ? atof(argv[2]) : 10.0;
  const auto [bed, config, meta] = dem::benchmarks::read_saved_bed(path);
  auto model = dem::make_model(config, bed);
  auto y = model->initial_state();
  const dem::TermMask mask = dem::kDefaultImplicitTerms;
  const dem::CscPattern p = model->jacobian_pattern(mask);
  std::vector<double> val(p.nnz());
  model->jacobian_values(bed.time, y.data(), mask, val.data());
  const auto& l = model->layout();
  long nonzero = 0; for (double v : val) nonzero += v != 0.0;
  std::printf("%s: n=%ld (x %ld v %ld w %ld xi %ld) slots %ld contacts %ld nnz(J) pattern %ld, numerically nonzero %ld\n",
     path.c_str(), (long)p.n, (long)l.x.size, (long)l.v.size, (long)l.w.size, (long)l.xi.size, (long)l.n_slots,
     (long)model->active_contacts(bed.time, y.data()), (long)p.nnz(), nonzero);
  // A = I - gamma J
  std::vector<long> Ap(p.col_ptr.begin(), p.col_ptr.end()), Ai(p.row_idx.begin(), p.row_idx.end());
  std::vector<double> Ax(p.nnz());
  for (long c = 0; c < p.n; ++c) for (long q = Ap[c]; q < Ap[c+1]; ++q) Ax[q] = (Ai[q]==c ? 1.0 : 0.0) - gamma*val[q];
  const int ord_only = argc > 3 ? atoi(argv[3]) : -1;
  for (int ord = 0; ord <= 2; ++ord) for (int btf = 0; btf <= 1; ++btf) {
    if (ord_only >= 0 && (ord != ord_only || btf == 0)) continue;
    std::printf("  ordering %d btf %d ...\n", ord, btf);
    klu_l_common c; klu_l_defaults(&c); c.ordering = ord; c.btf = btf;
    auto t0 = std::chrono::steady_clock::now();
    klu_l_symbolic* s = klu_l_analyze(p.n, Ap.data(), Ai.data(), &c);
    auto t1 = std::chrono::steady_clock::now();
    klu_l_numeric* nu = klu_l_factor(Ap.data(), Ai.data(), Ax.data(), s, &c);
    auto t2 = std::chrono::steady_clock::now();
    klu_l_refactor(Ap.data(), Ai.data(), Ax.data(), s, nu, &c);
    auto t3 = std::chrono::steady_clock::now();
    std::printf("  ordering %d btf %d: blocks %ld, lnz+unz %ld (sym est %g), offdiag piv %ld, analyze %.1f ms factor %.1f ms refactor %.1f ms, flops %g, mem %.1f MB\n",
      ord, btf, (long)s->nblocks, (long)(nu->lnz+nu->unz), s->lnz+s->unz, (long)c.noffdiag,
      1e3*std::chrono::duration<double>(t1-t0).count(), 1e3*std::chrono::duration<double>(t2-t1).count(),
      1e3*std::chrono::duration<double>(t3-t2).count(), c.flops, c.mempeak/1e6);
    klu_l_free_numeric(&nu,&c); klu_l_free_symbolic(&s,&c);
  }
  {
    // reduced solve vs full KLU (AMD) on a random b
    std::vector<double> b(p.n), xr(p.n), xf(p.n);
    for (long i = 0; i < p.n; ++i) b[i] = std::sin(1.0 + 7.3 * i);
    dem::arkode::ReducedKlu red(l, argc > 4 ? atoi(argv[4]) : 0);  // 0 AMD, 1 COLAMD
    auto t0 = std::chrono::steady_clock::now();
    int st = red.setup(Ap.data(), Ai.data(), Ax.data());
    auto t1 = std::chrono::steady_clock::now();
    int st2 = red.setup(Ap.data(), Ai.data(), Ax.data());
    auto t2 = std::chrono::steady_clock::now();
    red.solve(b.data(), xr.data());
    auto t3 = std::chrono::steady_clock::now();
    const auto& rs = red.stats();
    std::printf("  reduced: status %d %d (%s) n %ld nnz(S) %ld lnz+unz %ld; setup+analyze %.1f ms, setup+refactor %.1f ms, solve %.2f ms; analyses %ld factors %ld refactors %ld\n",
      st, st2, red.message().c_str(), rs.n_reduced, rs.nnz_reduced, rs.nnz_lu, 1e3*std::chrono::duration<double>(t1-t0).count(),
      1e3*std::chrono::duration<double>(t2-t1).count(), 1e3*std::chrono::duration<double>(t3-t2).count(), rs.analyses, rs.factors, rs.refactors);
    if (ord_only != 9) {
      klu_l_common c; klu_l_defaults(&c); c.ordering = 0;
      klu_l_symbolic* s = klu_l_analyze(p.n, Ap.data(), Ai.data(), &c);
      klu_l_numeric* nu = klu_l_factor(Ap.data(), Ai.data(), Ax.data(), s, &c);
      xf = b; klu_l_solve(s, nu, p.n, 1, xf.data(), &c);
      double md = 0, mx = 0; for (long i = 0; i < p.n; ++i) { md = std::max(md, std::fabs(xr[i]-xf[i])); mx = std::max(mx, std::fabs(xf[i])); }
      std::printf("  reduced vs full: max|diff| %.3g, max|x| %.3g\n", md, mx);
      klu_l_free_numeric(&nu,&c); klu_l_free_symbolic(&s,&c);
    }
  }
}
