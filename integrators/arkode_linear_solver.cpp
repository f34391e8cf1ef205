// arkode_linear_solver.cpp — the linear solvers of implicit stages: KLU on the model's CSC Jacobian, or matrix-free
// SPGMR with J·v and a block-diagonal preconditioner; their ARKODE callbacks.
#include "arkode_integrator_impl.hpp"
#include "sparse_matrix_ops.hpp"

#include <sunlinsol/sunlinsol_klu.h>
#include <sunnonlinsol/sunnonlinsol_newton.h>
#include <sunlinsol/sunlinsol_spgmr.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <algorithm>
#include <cmath>
#include <map>

namespace dem::arkode {

void ArkodeIntegrator::setup_linear_solver() {
  const auto n = static_cast<sunindextype>(y_.size());
  // Newton settings (arkode_integrator.cpp header, "Newton"); set again after every Resize, which re-creates ARKStep's
  // nonlinear solver
  sun::check(ARKStepSetMaxNonlinIters(mem(), kMaxNonlinIters), "ARKStepSetMaxNonlinIters");
  if (has_preconditioner_ || choice_.linear_solver != LinearSolverKind::kSpgmr) {
    pattern_ = system_.jacobian_pattern(implicit_mask_);
    const CscPattern& p = pattern_;
    if (p.n != n || static_cast<sunindextype>(p.col_ptr.size()) != n + 1 || p.col_ptr.front() != 0 ||
        p.col_ptr.back() != p.nnz())
      throw IntegrationError(error_message("jacobian_pattern: inconsistent CSC pattern (n = ", p.n, ", state size ",
                                           n, ", nnz = ", p.nnz(), ")"));
    // ARKODE forms I − γJ in place (SUNMatScaleAddI), which reallocates unless every diagonal is stored
    for (sunindextype c = 0; c < n; ++c) {
      const auto b = p.row_idx.begin() + p.col_ptr[c], e = p.row_idx.begin() + p.col_ptr[c + 1];
      if (!std::binary_search(b, e, static_cast<std::int64_t>(c)))
        throw IntegrationError(error_message("jacobian_pattern: diagonal entry (", c, ", ", c,
                                             ") missing: ", system_.describe_component(c)));
    }
  }

  if (choice_.linear_solver == LinearSolverKind::kKluReduced ||
      choice_.linear_solver == LinearSolverKind::kGmresReduced) {
    setup_reduced_klu();
  } else if (choice_.linear_solver == LinearSolverKind::kKlu) {
    note_klu_fill();
    const sunindextype nnz = std::max<sunindextype>(pattern_.nnz(), 1);
    sun::Matrix a = pattern_matrix();
    if (linear_solver_) {
      // same KLU object, new pattern: drop the symbolic and numeric factorisations
      sun::check_module(SUNLinSol_KLUReInit(linear_solver_.get(), a.get(), nnz, SUNKLU_REINIT_FULL),
                        "SUNLinSol_KLUReInit");
      sun::check(ARKStepSetLinearSolver(mem(), linear_solver_.get(), a.get()), "ARKStepSetLinearSolver");
    } else {
      sun::LinearSolver ls(sun::check_ptr(SUNLinSol_KLU(y_nv(), a.get(), ctx_.get()), "SUNLinSol_KLU"));
      // AMD, not SUNLinSol_KLU's default COLAMD: I − γJ is structurally symmetric, and COLAMD's fill on the 3D
      // N = 800 bed is 3× AMD's (12.1e6 against 4.05e6 entries in L + U, benchmarks/klu_fill)
      sun::check_module(SUNLinSol_KLUSetOrdering(ls.get(), 0), "SUNLinSol_KLUSetOrdering");
      sun::check(ARKStepSetLinearSolver(mem(), ls.get(), a.get()), "ARKStepSetLinearSolver");
      linear_solver_ = std::move(ls);
    }
    jac_matrix_ = std::move(a);  // the old matrix is released only after ARKODE let go of it
    sun::check(ARKStepSetJacFn(mem(), jac_fn), "ARKStepSetJacFn");
    // workaround b (arkode_integrator.cpp header)
    sun::check(ARKStepSetLSetupFrequency(mem(), 1), "ARKStepSetLSetupFrequency");
  } else {
    // SPGMR keeps Krylov vectors of the old size: always a new solver
    sun::LinearSolver ls(sun::check_ptr(
        SUNLinSol_SPGMR(y_nv(), has_preconditioner_ ? SUN_PREC_LEFT : SUN_PREC_NONE, 0, ctx_.get()),
        "SUNLinSol_SPGMR"));
    sun::check(ARKStepSetLinearSolver(mem(), ls.get(), nullptr), "ARKStepSetLinearSolver");
    linear_solver_ = std::move(ls);
    sun::check(ARKStepSetJacTimes(mem(), nullptr, jtimes_fn), "ARKStepSetJacTimes");
    if (has_preconditioner_) {
      setup_preconditioner_blocks();
      sun::check(ARKStepSetPreconditioner(mem(), psetup_fn, psolve_fn), "ARKStepSetPreconditioner");
    }
  }
}

// ---- klu_reduced: a SUNLinearSolver of type DIRECT around ReducedKlu (content = the ReducedKlu) ----
// ---- gmres_reduced: the same, of type MATRIX_ITERATIVE: ARKODE passes its weights and the tolerance ----

namespace {
struct ReducedContent {
  ReducedKlu* solver = nullptr;
  N_Vector res_weights = nullptr, sol_weights = nullptr;  // ARKODE's rwt, ewt (gmres_reduced)
};
ReducedContent& content(SUNLinearSolver s) { return *static_cast<ReducedContent*>(s->content); }
ReducedKlu& reduced(SUNLinearSolver s) { return *content(s).solver; }
SUNLinearSolver_Type reduced_type(SUNLinearSolver) { return SUNLINEARSOLVER_DIRECT; }
SUNLinearSolver_Type reduced_iterative_type(SUNLinearSolver) { return SUNLINEARSOLVER_MATRIX_ITERATIVE; }
int reduced_set_scaling(SUNLinearSolver s, N_Vector res_weights, N_Vector sol_weights) {
  content(s).res_weights = res_weights;
  content(s).sol_weights = sol_weights;
  return 0;
}
int reduced_num_iters(SUNLinearSolver s) { return reduced(s).last_iters(); }
realtype reduced_res_norm(SUNLinearSolver s) { return reduced(s).last_residual(); }
int reduced_iterative_solve(SUNLinearSolver s, SUNMatrix, N_Vector x, N_Vector b, realtype tol) {
  const ReducedContent& c = content(s);
  const KrylovControl control{tol, c.res_weights ? N_VGetArrayPointer(c.res_weights) : nullptr,
                              c.sol_weights ? N_VGetArrayPointer(c.sol_weights) : nullptr};
  return reduced(s).solve(N_VGetArrayPointer(b), N_VGetArrayPointer(x), &control);
}
SUNLinearSolver_ID reduced_id(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
int reduced_initialize(SUNLinearSolver) { return 0; }
int reduced_setup(SUNLinearSolver s, SUNMatrix a) {
  // ARKODE passes A = I − γJ with the pattern of jac_fn (SUNMatCopy + SUNMatScaleAddI keep it: diagonal stored)
  return reduced(s).setup(SM_INDEXPTRS_S(a), SM_INDEXVALS_S(a), SM_DATA_S(a));
}
int reduced_solve(SUNLinearSolver s, SUNMatrix, N_Vector x, N_Vector b, realtype) {
  return reduced(s).solve(N_VGetArrayPointer(b), N_VGetArrayPointer(x));
}
sunindextype reduced_last_flag(SUNLinearSolver) { return 0; }

// Newton convergence test for reused matrices (workaround b, arkode_integrator.cpp header): ARKODE's own test
// (arkStep_NlsConvTest) with the rate estimate restarted at the first iteration of every stage solve, so that a
// first correction made with a stale I − γJ is judged as |δ| ≤ nlscoef and not as crate_old·|δ| ≤ nlscoef.
// crdown = 0.3 and rdiv = 2.3 are ARKODE's defaults. State per nonlinear solver (ctest_data = the solver).
struct ConvState {
  double crate = 1.0, delp = 0.0;
};
std::map<SUNNonlinearSolver, ConvState>& conv_states() {
  static std::map<SUNNonlinearSolver, ConvState> s;
  return s;
}
int restarted_conv_test(SUNNonlinearSolver nls, N_Vector, N_Vector del, realtype tol, N_Vector ewt, void* data) {
  ConvState& st = conv_states()[static_cast<SUNNonlinearSolver>(data)];
  int m = 0;
  SUNNonlinSolGetCurIter(nls, &m);
  const double delnrm = N_VWrmsNorm(del, ewt);
  st.crate = m == 0 ? 1.0 : std::max(0.3 * st.crate, delnrm / st.delp);
  if (std::min(st.crate, 1.0) * delnrm / tol <= 1.0) return SUN_NLS_SUCCESS;
  if (m >= 1 && delnrm > 2.3 * st.delp) return SUN_NLS_CONV_RECVR;
  st.delp = delnrm;
  return SUN_NLS_CONTINUE;
}
// ARKStep installs arkStep_NlsConvTest at every (re)initialisation; this setter installs the test above instead
int set_restarted_conv_test(SUNNonlinearSolver nls, SUNNonlinSolConvTestFn, void*) {
  return SUNNonlinSolSetConvTestFn_Newton(nls, restarted_conv_test, nls);
}
int reduced_free(SUNLinearSolver s) {
  delete &content(s);  // the ReducedKlu itself is owned by the integrator
  s->content = nullptr;
  SUNLinSolFreeEmpty(s);
  return 0;
}
}  // namespace

sun::Matrix ArkodeIntegrator::pattern_matrix() const {
  const auto n = static_cast<sunindextype>(y_.size());
  const sunindextype nnz = std::max<sunindextype>(pattern_.nnz(), 1);
  sun::Matrix a(sun::check_ptr(SUNSparseMatrix(n, n, nnz, CSC_MAT, ctx_.get()), "SUNSparseMatrix"));
  sun::use_compiled_sparse_ops(a.get());  // and so ARKODE's clone of it (the saved J)
  std::copy(pattern_.col_ptr.begin(), pattern_.col_ptr.end(), SM_INDEXPTRS_S(a.get()));
  std::copy(pattern_.row_idx.begin(), pattern_.row_idx.end(), SM_INDEXVALS_S(a.get()));
  std::fill(SM_DATA_S(a.get()), SM_DATA_S(a.get()) + nnz, 0.0);
  return a;
}

void ArkodeIntegrator::setup_reduced_klu() {
  sun::Matrix a = pattern_matrix();
  const bool iterative = choice_.linear_solver == LinearSolverKind::kGmresReduced;
  auto solver = std::make_unique<ReducedKlu>(system_.layout(), 0, iterative ? SolveS::kGmres : SolveS::kKlu,
                                             ctx_.get());
  SUNLinearSolver s = sun::check_ptr(SUNLinSolNewEmpty(ctx_.get()), "SUNLinSolNewEmpty");
  s->content = new ReducedContent{solver.get()};
  s->ops->gettype = iterative ? reduced_iterative_type : reduced_type;
  s->ops->getid = reduced_id;
  s->ops->initialize = reduced_initialize;
  s->ops->setup = reduced_setup;
  s->ops->solve = iterative ? reduced_iterative_solve : reduced_solve;
  s->ops->lastflag = reduced_last_flag;
  s->ops->free = reduced_free;
  if (iterative) {
    s->ops->setscalingvectors = reduced_set_scaling;
    s->ops->numiters = reduced_num_iters;
    s->ops->resnorm = reduced_res_norm;
  }
  sun::LinearSolver ls(s);
  sun::check(ARKStepSetLinearSolver(mem(), ls.get(), a.get()), "ARKStepSetLinearSolver");
  // the old solver, matrix and ReducedKlu are released only after ARKODE let go of them
  linear_solver_ = std::move(ls);
  jac_matrix_ = std::move(a);
  if (reduced_) reduced_banked_.add_counts(reduced_->stats());
  reduced_ = std::move(solver);
  sun::check(ARKStepSetJacFn(mem(), jac_fn), "ARKStepSetJacFn");
  // integrator.lsetup_frequency: 1 = workaround b as for klu; > 1 reuses I − γJ, with the restarted test
  const auto lsetup_frequency = static_cast<int>(settings_.lsetup_frequency);
  if (lsetup_frequency != 1) {
    // matrices kept over steps: Newton with the restarted convergence test (a new solver after every Resize)
    SUNNonlinearSolver nls = sun::check_ptr(SUNNonlinSol_Newton(y_nv(), ctx_.get()), "SUNNonlinSol_Newton");
    nls->ops->setctestfn = set_restarted_conv_test;
    sun::NonlinearSolver owner(nls);
    sun::check(ARKStepSetNonlinearSolver(mem(), nls), "ARKStepSetNonlinearSolver");
    sun::check(ARKStepSetMaxNonlinIters(mem(), kMaxNonlinIters), "ARKStepSetMaxNonlinIters");
    if (nonlinear_solver_) conv_states().erase(nonlinear_solver_.get());
    nonlinear_solver_ = std::move(owner);
  }
  sun::check(ARKStepSetLSetupFrequency(mem(), lsetup_frequency), "ARKStepSetLSetupFrequency");
}

void ArkodeIntegrator::note_klu_fill() const {
  if (choice_.linear_solver != LinearSolverKind::kKlu || !linear_solver_) return;
  const sun_klu_numeric* nu = SUNLinSol_KLUGetNumeric(linear_solver_.get());
  if (nu != nullptr) klu_lu_nnz_max_ = std::max<long>(klu_lu_nnz_max_, static_cast<long>(nu->lnz + nu->unz + nu->nzoff));
}

void ArkodeIntegrator::setup_preconditioner_blocks() {
  const CscPattern& p = pattern_;
  auto find_nz = [&p](Eigen::Index row, Eigen::Index col) -> std::int64_t {
    const auto b = p.row_idx.begin() + p.col_ptr[col], e = p.row_idx.begin() + p.col_ptr[col + 1];
    const auto it = std::lower_bound(b, e, static_cast<std::int64_t>(row));
    return it != e && *it == row ? static_cast<std::int64_t>(it - p.row_idx.begin()) : -1;
  };
  const StateLayout& l = system_.layout();
  const auto n = static_cast<Eigen::Index>(y_.size());
  jac_values_.assign(static_cast<std::size_t>(p.nnz()), 0.0);
  prec_blocks2_.clear();
  prec_blocks1_.clear();
  std::vector<bool> in_pair(static_cast<std::size_t>(n), false);
  if (l.x.size == l.v.size) {
    for (Eigen::Index k = 0; k < l.x.size; ++k) {
      PrecBlock2 b;
      b.ix = l.x.offset + k;
      b.iv = l.v.offset + k;
      b.nz_xx = find_nz(b.ix, b.ix);
      b.nz_xv = find_nz(b.ix, b.iv);
      b.nz_vx = find_nz(b.iv, b.ix);
      b.nz_vv = find_nz(b.iv, b.iv);
      in_pair[static_cast<std::size_t>(b.ix)] = in_pair[static_cast<std::size_t>(b.iv)] = true;
      prec_blocks2_.push_back(b);
    }
  }
  for (Eigen::Index i = 0; i < n; ++i)
    if (!in_pair[static_cast<std::size_t>(i)]) prec_blocks1_.push_back(PrecBlock1{i, find_nz(i, i), 1.0});
}

int ArkodeIntegrator::jac_fn(realtype t, N_Vector y, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector,
                             N_Vector) {
  return guarded(data, "jacobian_values", [&](ArkodeIntegrator& self) {
    const CscPattern& p = self.pattern_;
    if (SM_NP_S(J) != p.n || SM_NNZ_S(J) < p.nnz()) {
      self.callback_message_ = "jacobian_values: ARKODE passed a matrix that does not fit the pattern";
      return -1;
    }
    // ARKODE calls SUNMatZero first, which for CSC also clears the index arrays: copy the (fixed) pattern
    std::copy(p.col_ptr.begin(), p.col_ptr.end(), SM_INDEXPTRS_S(J));
    std::copy(p.row_idx.begin(), p.row_idx.end(), SM_INDEXVALS_S(J));
    return self.system_.jacobian_values(t, N_VGetArrayPointer(y), self.implicit_mask_, SM_DATA_S(J));
  });
}

int ArkodeIntegrator::jtimes_fn(N_Vector v, N_Vector Jv, realtype t, N_Vector y, N_Vector, void* data, N_Vector) {
  return guarded(data, "jacobian_times", [&](ArkodeIntegrator& self) {
    return self.system_.jacobian_times(t, N_VGetArrayPointer(y), N_VGetArrayPointer(v), self.implicit_mask_,
                                       N_VGetArrayPointer(Jv));
  });
}

int ArkodeIntegrator::psetup_fn(realtype t, N_Vector y, N_Vector, booleantype jok, booleantype* jcur,
                                realtype gamma, void* data) {
  return guarded(data, "jacobian_values (preconditioner)", [&](ArkodeIntegrator& self) {
    if (!jok) {
      const int status = self.system_.jacobian_values(t, N_VGetArrayPointer(y), self.implicit_mask_,
                                                      self.jac_values_.data());
      if (status != 0) return status;
      self.prec_jac_evals_ += 1;
      *jcur = SUNTRUE;
    } else {
      *jcur = SUNFALSE;
    }
    const std::vector<double>& J = self.jac_values_;
    auto value = [&J](std::int64_t nz) { return nz >= 0 ? J[static_cast<std::size_t>(nz)] : 0.0; };
    // invert the blocks of I − γJ; a singular block is recoverable (ARKODE retries with a smaller γ)
    for (PrecBlock2& b : self.prec_blocks2_) {
      const double a11 = 1.0 - gamma * value(b.nz_xx), a12 = -gamma * value(b.nz_xv);
      const double a21 = -gamma * value(b.nz_vx), a22 = 1.0 - gamma * value(b.nz_vv);
      const double det = a11 * a22 - a12 * a21;
      if (!(std::fabs(det) > 0.0) || !std::isfinite(det)) return 1;
      b.inv[0] = a22 / det;
      b.inv[1] = -a12 / det;
      b.inv[2] = -a21 / det;
      b.inv[3] = a11 / det;
    }
    for (PrecBlock1& b : self.prec_blocks1_) {
      const double d = 1.0 - gamma * value(b.nz);
      if (!(std::fabs(d) > 0.0) || !std::isfinite(d)) return 1;
      b.inv = 1.0 / d;
    }
    return 0;
  });
}

int ArkodeIntegrator::psolve_fn(realtype, N_Vector, N_Vector, N_Vector r, N_Vector z, realtype, realtype, int,
                                void* data) {
  return guarded(data, "preconditioner solve", [&](ArkodeIntegrator& self) {
    const double* rv = N_VGetArrayPointer(r);
    double* zv = N_VGetArrayPointer(z);
    for (const PrecBlock2& b : self.prec_blocks2_) {
      const double rx = rv[b.ix], rw = rv[b.iv];
      zv[b.ix] = b.inv[0] * rx + b.inv[1] * rw;
      zv[b.iv] = b.inv[2] * rx + b.inv[3] * rw;
    }
    for (const PrecBlock1& b : self.prec_blocks1_) zv[b.i] = b.inv * rv[b.i];
    return 0;
  });
}

}  // namespace dem::arkode
