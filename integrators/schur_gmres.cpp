// schur_gmres.cpp — ILU(0) of S and SPGMR on S (schur_gmres.hpp).
#include "schur_gmres.hpp"

#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_spgmr.h>

#include <algorithm>
#include <cmath>

#include "errors.hpp"
#include "serial_vector_ops.hpp"

namespace dem::arkode {

namespace {
// Krylov space per restart and restarts: at most 50 × (1 + 2) iterations. Measured (benchmarks/RESULTS.md, "Implicit solvers against N"):
// 2–4 iterations per solve at the steps of a settled bed with rtol 1e-4; ~50 on the 2D creep tail, where the
// steps are ~100 time units and S is a stiff elastic operator. A solve that stops short is a recoverable
// failure: ARKODE retries with a smaller step, where S is closer to I.
constexpr int kMaxKrylov = 50;
constexpr int kMaxRestarts = 2;
}  // namespace

SchurGmres::SchurGmres(std::int64_t n, SUNContext ctx) : n_(n) {
  if (ctx == nullptr) throw IntegrationError("SchurGmres: needs a SUNDIALS context");
  const auto len = static_cast<sunindextype>(std::max<std::int64_t>(n, 1));
  x_ = N_VNew_Serial(len, ctx);
  b_ = N_VNew_Serial(len, ctx);
  w1_ = N_VNew_Serial(len, ctx);
  w2_ = N_VNew_Serial(len, ctx);
  for (N_Vector v : {x_, b_, w1_, w2_})  // before SPGMR clones x_ for its Krylov basis
    if (v) sundials::use_compiled_serial_ops(v);
  ls_ = SUNLinSol_SPGMR(x_, SUN_PREC_RIGHT, kMaxKrylov, ctx);
  if (!x_ || !b_ || !w1_ || !w2_ || !ls_ || SUNLinSol_SPGMRSetMaxRestarts(ls_, kMaxRestarts) != 0 ||
      SUNLinSolSetATimes(ls_, this, atimes) != 0 || SUNLinSolSetPreconditioner(ls_, this, nullptr, psolve) != 0 ||
      SUNLinSolInitialize(ls_) != 0)
    throw IntegrationError("SchurGmres: could not create the SPGMR solver");
}

SchurGmres::~SchurGmres() {
  if (ls_) SUNLinSolFree(ls_);
  for (N_Vector v : {x_, b_, w1_, w2_})
    if (v) N_VDestroy(v);
}

int SchurGmres::setup(const std::vector<std::int64_t>& cp, const std::vector<std::int64_t>& ri,
                      const std::vector<double>& av) {
  s_ptr_ = cp;
  s_idx_ = ri;
  s_val_ = av;
  // CSC → CSR (scanning columns in order leaves each row's columns sorted)
  const auto n = static_cast<std::size_t>(n_);
  row_ptr_.assign(n + 1, 0);
  for (std::int64_t r : ri) ++row_ptr_[static_cast<std::size_t>(r) + 1];
  for (std::size_t i = 0; i < n; ++i) row_ptr_[i + 1] += row_ptr_[i];
  col_.resize(ri.size());
  lu_.resize(ri.size());
  {
    std::vector<std::int64_t> next(row_ptr_.begin(), row_ptr_.end() - 1);
    for (std::size_t c = 0; c < n; ++c)
      for (std::int64_t q = cp[c]; q < cp[c + 1]; ++q) {
        const auto t = static_cast<std::size_t>(next[static_cast<std::size_t>(ri[q])]++);
        col_[t] = static_cast<std::int64_t>(c);
        lu_[t] = av[q];
      }
  }
  diag_.assign(n, -1);
  for (std::size_t i = 0; i < n; ++i)
    for (std::int64_t q = row_ptr_[i]; q < row_ptr_[i + 1]; ++q)
      if (col_[q] == static_cast<std::int64_t>(i)) diag_[i] = q;
  // ILU(0), row by row (IKJ): l_ik = a_ik / u_kk, then a_ij −= l_ik u_kj for the j of row k present in row i
  std::vector<std::int64_t> pos(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    if (diag_[i] < 0) return 1;
    for (std::int64_t q = row_ptr_[i]; q < row_ptr_[i + 1]; ++q) pos[static_cast<std::size_t>(col_[q])] = q;
    for (std::int64_t q = row_ptr_[i]; q < diag_[i]; ++q) {
      const auto k = static_cast<std::size_t>(col_[q]);
      lu_[q] /= lu_[diag_[k]];
      for (std::int64_t t = diag_[k] + 1; t < row_ptr_[k + 1]; ++t) {
        const std::int64_t p = pos[static_cast<std::size_t>(col_[t])];
        if (p >= 0) lu_[p] -= lu_[q] * lu_[t];
      }
    }
    for (std::int64_t q = row_ptr_[i]; q < row_ptr_[i + 1]; ++q) pos[static_cast<std::size_t>(col_[q])] = -1;
    const double piv = lu_[diag_[i]];
    if (!(std::fabs(piv) > 0.0) || !std::isfinite(piv)) return 1;
  }
  return 0;
}

int SchurGmres::atimes(void* data, N_Vector v, N_Vector z) {
  const auto& s = *static_cast<const SchurGmres*>(data);
  const double* vv = N_VGetArrayPointer(v);
  double* zv = N_VGetArrayPointer(z);
  std::fill(zv, zv + s.n_, 0.0);
  for (std::int64_t c = 0; c < s.n_; ++c) {
    const double vc = vv[c];
    if (vc != 0.0)
      for (std::int64_t q = s.s_ptr_[c]; q < s.s_ptr_[c + 1]; ++q) zv[s.s_idx_[q]] += s.s_val_[q] * vc;
  }
  return 0;
}

int SchurGmres::psolve(void* data, N_Vector r, N_Vector z, realtype, int) {
  const auto& s = *static_cast<const SchurGmres*>(data);
  const double* rv = N_VGetArrayPointer(r);
  double* zv = N_VGetArrayPointer(z);
  for (std::int64_t i = 0; i < s.n_; ++i) {  // L y = r (unit diagonal)
    double y = rv[i];
    for (std::int64_t q = s.row_ptr_[i]; q < s.diag_[i]; ++q) y -= s.lu_[q] * zv[s.col_[q]];
    zv[i] = y;
  }
  for (std::int64_t i = s.n_ - 1; i >= 0; --i) {  // U z = y
    double y = zv[i];
    for (std::int64_t q = s.diag_[i] + 1; q < s.row_ptr_[i + 1]; ++q) y -= s.lu_[q] * zv[s.col_[q]];
    zv[i] = y / s.lu_[s.diag_[i]];
  }
  return 0;
}

int SchurGmres::solve(double* r, double tol, const double* w1, const double* w2) {
  last_iters_ = 0;
  last_res_ = 0.0;
  if (n_ == 0) return 0;
  std::copy(r, r + n_, N_VGetArrayPointer(b_));
  if (w1) std::copy(w1, w1 + n_, N_VGetArrayPointer(w1_));
  if (w2) std::copy(w2, w2 + n_, N_VGetArrayPointer(w2_));
  if (SUNLinSolSetScalingVectors(ls_, w1 ? w1_ : nullptr, w2 ? w2_ : nullptr) != 0) return -1;
  N_VConst(0.0, x_);
  SUNLinSolSetZeroGuess(ls_, SUNTRUE);
  const int flag = SUNLinSolSolve(ls_, nullptr, x_, b_, tol);
  last_iters_ = SUNLinSolNumIters(ls_);
  last_res_ = SUNLinSolResNorm(ls_);
  std::copy(N_VGetArrayPointer(x_), N_VGetArrayPointer(x_) + n_, r);
  return flag;
}

}  // namespace dem::arkode
