// arkode_counters.cpp — ARKODE statistics summed over Resize and Reset (class Counter), and RunStats.
#include "arkode_integrator_impl.hpp"


namespace dem::arkode {

// ---- statistics ----

void ArkodeIntegrator::bank_counters() {
  for (Counter& c : counters_) {
    if (c.pending) continue;  // frozen until the next Evolve restarts it
    const long now = c.read(mem());
    c.banked += static_cast<double>(now - c.base);
    c.base = now;
  }
}

void ArkodeIntegrator::rebase_counters() {
  for (Counter& c : counters_)
    if (!c.pending) c.base = c.read(mem());
}

void ArkodeIntegrator::expect_lazy_reset(unsigned kind) {
  for (Counter& c : counters_)
    if (c.lazy & kind) {
      c.base = 0;
      c.pending = true;
    }
}

void ArkodeIntegrator::lazy_resets_done() {
  for (Counter& c : counters_) c.pending = false;
}

RunStats ArkodeIntegrator::stats() const {
  RunStats s;
  s.integrator = choice_.label;
  for (const Counter& c : counters_)
    s.set(c.name, c.pending ? c.banked : c.banked + static_cast<double>(c.read(mem()) - c.base));
  if (implicit()) s.add("jac_evals", prec_jac_evals_);  // spgmr: J for the preconditioner
  if (reduced_) {  // klu_reduced or gmres_reduced: totals over the solvers of every rebuild, sizes of the last
    const ReducedKluStats& r = reduced_->stats();
    ReducedKluStats total = reduced_banked_;
    total.add_counts(r);
    const bool gmres = choice_.linear_solver == LinearSolverKind::kGmresReduced;
    if (gmres) {
      s.set("reduced_solves", static_cast<double>(total.solves));
    } else {
      s.set("klu_analyses", static_cast<double>(total.analyses));
      s.set("klu_factors", static_cast<double>(total.factors));
      s.set("klu_refactors", static_cast<double>(total.refactors));
      s.set("klu_solves", static_cast<double>(total.solves));
    }
    s.set("reduced_size", static_cast<double>(r.n_reduced));
    s.set("reduced_nnz", static_cast<double>(r.nnz_reduced));
    if (gmres) {
      s.set("gmres_failures", static_cast<double>(total.gmres_failures));
    } else {
      s.set("reduced_nnz_analysed", static_cast<double>(r.nnz_analysed));
      s.set("lu_nnz", static_cast<double>(r.nnz_lu));
      s.set("lu_nnz_max", static_cast<double>(total.nnz_lu_max));
    }
  } else if (choice_.linear_solver == LinearSolverKind::kKlu && implicit()) {
    note_klu_fill();
    s.set("lu_nnz_max", static_cast<double>(klu_lu_nnz_max_));
  }
  if (step_bound_) s.set("stability_jtimes_evals", static_cast<double>(step_bound_->products()));
  s.set("resizes", resizes_);
  s.set("history_resets", history_resets_);
  s.set("root_events", root_events_);
  s.set("rhs_retries", rhs_retries_);
  s.set("failure_retries", failure_retries_);
  s.set("wall_time_s", wall_time_s_);
  return s;
}

}  // namespace dem::arkode
