// reduced_klu.hpp — direct solve of the Newton systems A Δ = b, A = I − γJ, of a DEM state y = (x | v | w | xi)
// with KLU on the grain unknowns only (issue 10 §2, "3D implicit scaling").
//
// Why: with the full system the factor of I − γJ fills in badly in 3D (measured on the settled 3D N = 800 bed:
// nnz(J) pattern 724,548, of which 245,378 numerically nonzero; nnz(L+U) 4.0e6 with AMD, 2.3–2.7 s per
// (re)factorisation). Three things cause it: (1) every neighbour slot within the skin is in the pattern, about
// half of them not in contact; (2) the kinematic rows x' = v (E4) and the history rows ζ' = u (E13b) enlarge
// each grain's block of the contact graph from d + s to 2d + s unknowns plus d per slot; (3) SUNDIALS'
// SUNLinSol_KLU orders with COLAMD, which ignores the symmetric structure of I − γJ.
//
// What: the standard reduction of a second-order system, extended to the history. A's x rows are
// (A_xx Δx + A_xv Δv = b_x) with A_xx = 1 (J_xx = 0), and A's xi rows of slot k couple only to ζ_k itself and
// to grain unknowns (u_k depends on x, v, ω of its two grains and on ζ_k: E12–E13b). Eliminating first every x_e
// (a 1 × 1 pivot), then every slot's ζ_k (a d × d pivot) leaves the Schur complement S on (v | w), whose graph
// is the graph of the contacts in force: grain blocks of d + s unknowns. Exact zeros (slots not in contact) are
// dropped from S, so an inactive slot costs nothing in the factorisation. KLU factors S with AMD ordering; the
// symbolic analysis is kept while S's pattern is unchanged (klu_refactor with the old pivots, a fresh
// klu_factor when the reciprocal condition estimate drops below ε^{2/3} — the test SUNLinSol_KLU uses).
//
// The solve is exact (no approximation beyond round-off): the tests compare it with KLU on the full matrix.
//
// With SolveS::kGmres (`integrator.linear_solver = "gmres_reduced"`) S is not factorised: its solve is GMRES
// (SUNDIALS SPGMR) preconditioned on the right by an ILU(0) of S (schur_gmres.hpp). The elimination of x and ζ
// is the same, so the residual of the full system is zero on the x and ζ rows and equals S's residual on the
// v | w rows: the GMRES stopping test ‖W(r̃ − SΔ)‖₂ < δ with ARKODE's weights W and tolerance δ is ARKODE's test
// for an iterative linear solver on the full system. Why: in 3D the direct factor of S fills in like a dense
// front (§2 of the README's implicit scaling), while S = I + γM⁻¹C + γ²M⁻¹K (+ the tangential terms) has
// eigenvalues bounded away from 0 by the identity and above by the local stiffness, independent of N: the
// GMRES iterations, and with them the cost per Newton iteration, do not grow with N.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "schur_gmres.hpp"
#include "state_layout.hpp"

namespace dem::arkode {

struct ReducedKluStats {
  long setups = 0;        ///< setup() calls (one per Newton matrix)
  long analyses = 0;      ///< klu_analyze (pattern of S changed)
  long factors = 0;       ///< klu_factor (after an analysis or a poor refactorisation)
  long refactors = 0;     ///< klu_refactor (same pattern)
  long solves = 0;
  long n_reduced = 0;     ///< size of S at the last setup
  long nnz_reduced = 0;   ///< nnz(S) at the last setup (exact zeros dropped)
  long nnz_analysed = 0;  ///< nnz of the analysed pattern P ⊇ pattern(S)
  long nnz_lu = 0;        ///< nnz(L + U) of the last factorisation (off-diagonal blocks of BTF included)
  long nnz_lu_max = 0;
  long ilu_nnz = 0;           ///< gmres: nnz of the ILU(0) factor (= nnz(S))
  long gmres_iters = 0;       ///< gmres: Krylov iterations, all solves
  long gmres_failures = 0;    ///< gmres: solves that did not reach the tolerance
};

/// How S is solved.
enum class SolveS { kKlu, kGmres };

class ReducedKlu {
 public:
  /// ordering: KLU's (0 AMD, 1 COLAMD, 2 natural). kGmres needs a SUNDIALS context (for SPGMR's vectors).
  explicit ReducedKlu(const StateLayout& layout, int ordering = 0, SolveS how = SolveS::kKlu,
                      SUNContext ctx = nullptr);
  ~ReducedKlu();
  ReducedKlu(const ReducedKlu&) = delete;
  ReducedKlu& operator=(const ReducedKlu&) = delete;

  /// A in CSC (n = layout.size()). Returns 0 ok, > 0 recoverable (singular pivot), < 0 fatal (A does not have
  /// the structure above: message()).
  int setup(const std::int64_t* col_ptr, const std::int64_t* row_idx, const double* values);
  /// x = A⁻¹ b (x and b may alias). 0 ok, > 0 recoverable. kGmres: `control` gives the tolerance and weights
  /// (null: relative residual 1e-10, unit weights); a solve that stops short returns SPGMR's recoverable flag
  /// with x the best iterate.
  int solve(const double* b, double* x, const KrylovControl* control = nullptr);
  /// kGmres: iterations and scaled residual norm of the last solve
  int last_iters() const { return gmres_ ? gmres_->last_iters() : 0; }
  double last_residual() const { return gmres_ ? gmres_->last_residual() : 0.0; }

  const ReducedKluStats& stats() const { return stats_; }
  const std::string& message() const { return message_; }

 private:
  struct SlotBlock {              // one slot's ζ block after the x elimination
    std::int64_t first = 0;       // index of its first component in y
    double binv[9] = {};          // B⁻¹ (d × d, row-major), B = S1(Ξ, Ξ)
    std::vector<std::int64_t> g_rows, g_cols;  // kept (reduced) indices of C's rows and R's columns
    std::vector<double> c, r;     // C (|g_rows| × d, row-major), R (d × |g_cols|, column-major)
  };
  int factor();
  static int slot_of(std::int64_t i, const StateLayout& l) { return static_cast<int>((i - l.xi.offset) / l.dim); }

  StateLayout l_;
  int ordering_;
  SolveS how_;
  std::unique_ptr<SchurGmres> gmres_;  // kGmres only
  std::int64_t n_ = 0, nk_ = 0;    // full size, kept size
  std::vector<std::int64_t> red_;  // full index → reduced index (−1 for x and xi)
  // copies of the x rows' pivots and x columns, for the solve: x_e = (b_x − c_e Δv_e) / a_e
  std::vector<double> xa_, xc_;
  std::vector<std::int64_t> xcol_ptr_, xcol_row_;
  std::vector<double> xcol_val_;
  std::vector<SlotBlock> slots_;
  // S in CSC (reduced indices) and the pattern of the last analysis
  std::vector<std::int64_t> s_ptr_, s_idx_, p_ptr_, p_idx_;  // S; P = union of S's patterns since the analysis
  std::vector<double> s_val_, p_val_;
  std::vector<std::int64_t> trip_col_, trip_row_;  // scratch: triplets of S
  std::vector<double> trip_val_, work_;
  void* common_ = nullptr;   // klu_l_common
  void* symbolic_ = nullptr;
  void* numeric_ = nullptr;
  ReducedKluStats stats_;
  std::string message_;
};

}  // namespace dem::arkode
