// schur_gmres.hpp — the iterative solve of the Schur complement S of reduced_klu.hpp (linear_solver =
// "gmres_reduced"): restarted GMRES (SUNDIALS SPGMR, modified Gram–Schmidt) with an ILU(0) of S as right
// preconditioner, so the residual GMRES minimises is the true residual of S Δ = r̃.
//
// ILU(0): the incomplete LU factorisation that keeps exactly the pattern of S (the contact graph's grain
// blocks), so its cost and memory are those of S itself, linear in N. S is structurally symmetric, its grains
// in id order (a settled bed's ids follow the lattice, hence space), which suits ILU(0)'s elimination order.
#pragma once

#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_nvector.h>

#include <cstdint>
#include <vector>

namespace dem::arkode {

/// What ARKODE asks of an iterative solve (arkLsSolve): ‖diag(res_weights)(b − A x)‖₂ < tol. Both weight arrays
/// run over the full state (ARKODE's rwt and ewt); null = unit weights.
struct KrylovControl {
  double tol = 0.0;
  const double* res_weights = nullptr;
  const double* sol_weights = nullptr;
};

class SchurGmres {
 public:
  SchurGmres(std::int64_t n, SUNContext ctx);
  ~SchurGmres();
  SchurGmres(const SchurGmres&) = delete;
  SchurGmres& operator=(const SchurGmres&) = delete;

  /// S in CSC (n × n, rows sorted, diagonal stored): copy it and compute its ILU(0). 0 ok, 1 zero pivot.
  int setup(const std::vector<std::int64_t>& col_ptr, const std::vector<std::int64_t>& row_idx,
            const std::vector<double>& values);
  /// r ← S⁻¹ r to ‖W1(r − S x)‖₂ < tol (W1, W2: weights of the kept unknowns, null = 1). Returns 0 or SPGMR's
  /// flag (> 0 recoverable: the best iterate is in r; < 0 failure).
  int solve(double* r, double tol, const double* w1, const double* w2);

  int last_iters() const { return last_iters_; }
  double last_residual() const { return last_res_; }
  long nnz() const { return static_cast<long>(col_.size()); }

  // SPGMR callbacks (data = this)
  static int atimes(void* data, N_Vector v, N_Vector z);
  static int psolve(void* data, N_Vector r, N_Vector z, realtype tol, int lr);

 private:
  std::int64_t n_;
  // S in CSC (for S·v) and its ILU(0) in CSR: L unit lower (strictly below diag_), U upper (diag_ onwards)
  std::vector<std::int64_t> s_ptr_, s_idx_;
  std::vector<double> s_val_;
  std::vector<std::int64_t> row_ptr_, col_, diag_;
  std::vector<double> lu_;
  SUNLinearSolver ls_ = nullptr;
  N_Vector x_ = nullptr, b_ = nullptr, w1_ = nullptr, w2_ = nullptr;
  int last_iters_ = 0;
  double last_res_ = 0.0;
};

}  // namespace dem::arkode
