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
// front (benchmarks/RESULTS.md, "Implicit solvers against N"), while S = I + γM⁻¹C + γ²M⁻¹K (+ the tangential terms) has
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
  /// the counts of an earlier solver (of an earlier rebuild) added: counters summed, nnz_lu_max the larger
  void add_counts(const ReducedKluStats& o) {
    setups += o.setups, analyses += o.analyses, factors += o.factors, refactors += o.refactors;
    solves += o.solves, gmres_iters += o.gmres_iters, gmres_failures += o.gmres_failures;
    nnz_lu_max = nnz_lu_max > o.nnz_lu_max ? nnz_lu_max : o.nnz_lu_max;
  }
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
  /// (null: relative residual 1e-8, unit weights); a solve that stops short returns SPGMR's recoverable flag
  /// with x the best iterate.
  int solve(const double* b, double* x, const KrylovControl* control = nullptr);
  /// kGmres: iterations and scaled residual norm of the last solve
  int last_iters() const { return gmres_ ? gmres_->last_iters() : 0; }
  double last_residual() const { return gmres_ ? gmres_->last_residual() : 0.0; }

  const ReducedKluStats& stats() const { return stats_; }
  const std::string& message() const { return message_; }

 private:
  // The elimination is planned once from A's pattern (fixed between neighbour rebuilds, and a ReducedKlu lives for
  // one rebuild): where every entry of A goes (S, B, C, R, the x pivots), and the structural pattern of S. A setup
  // is then one pass over A's values and the per-slot products, no sorting. Exact zeros are dropped afterwards.
  struct SlotBlock {                  // one slot's ζ block after the x elimination
    std::int64_t first = 0;           // index of its first component in y
    std::int64_t b_pos[9];            // A positions of B = A(Ξ, Ξ) (row-major; −1: structurally zero)
    double binv[9] = {};              // B⁻¹ (d × d, row-major)
    std::int64_t c_off = 0, r_off = 0, n_rows = 0, n_cols = 0;  // C (n_rows × d), R (d × n_cols) in c_/r_
    std::int64_t g_off = 0, prod_off = 0;  // its kept rows / cols in g_rows_/g_cols_; S positions of C B⁻¹ R
    bool has_c = false, has_r = false;  // C, R not zero (a slot not in contact has neither: it costs nothing)
  };
  int plan(const std::int64_t* col_ptr, const std::int64_t* row_idx);
  template <int kDim>
  int solve_in(const double* b, double* x, const KrylovControl* control);
  int factor();
  static int slot_of(std::int64_t i, const StateLayout& l) { return static_cast<int>((i - l.xi.offset) / l.dim); }

  StateLayout l_;
  int ordering_;
  SolveS how_;
  std::unique_ptr<SchurGmres> gmres_;  // kGmres only
  std::int64_t n_ = 0, nk_ = 0;    // full size, kept size
  std::vector<std::int64_t> red_;  // full index → reduced index (−1 for x and xi)
  // the plan
  std::vector<std::int64_t> a_ptr_, a_idx_;               // A's pattern it was made for
  std::vector<std::int64_t> xa_pos_, xc_pos_;             // A positions of a_e = A(x_e, x_e), c_e = A(x_e, v_e)
  std::vector<std::int64_t> fold_ptr_, fold_row_, fold_apos_, fold_dest_;  // x columns' other entries, by e;
                                                          // dest: S position, or −1 − (index in r_) for a ξ row
  std::vector<std::int64_t> direct_apos_, direct_spos_;   // kept × kept entries of A → S
  std::vector<std::int64_t> c_apos_, c_dest_, r_apos_, r_dest_;  // A entries → C (c_) and R (r_)
  std::vector<std::int64_t> g_rows_, g_cols_, prod_dest_;  // per slot (offsets in SlotBlock)
  std::vector<std::int64_t> st_ptr_, st_idx_;             // structural pattern of S
  // values of a setup
  std::vector<double> xa_, xc_, c_, r_, st_val_;
  std::vector<std::int64_t> live_fold_ptr_, live_fold_row_;  // the x columns' nonzero entries (for the solve)
  std::vector<double> live_fold_val_;
  std::vector<SlotBlock> slots_;
  // S in CSC (reduced indices, exact zeros dropped) and the pattern of the last analysis
  std::vector<std::int64_t> s_ptr_, s_idx_, p_ptr_, p_idx_;  // S; P = union of S's patterns since the analysis
  std::vector<double> s_val_, p_val_;
  std::vector<double> work_;
  void* common_ = nullptr;   // klu_l_common
  void* symbolic_ = nullptr;
  void* numeric_ = nullptr;
  ReducedKluStats stats_;
  std::string message_;
};

}  // namespace dem::arkode
