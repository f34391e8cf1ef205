// arkode_integrator.cpp — SUNDIALS 6.4.1 ARKODE adapters behind dem::Integrator (SPEC §11 "ARKODE").
//
// Methods (IntegratorSettings::method):
//   erk   ERKStep, y' = f(t, y) with f = rhs_terms(kTermAll). Table by name (settings.table, default
//         ARKODE_DORMAND_PRINCE_7_4_5).
//   imex  ARKStep, y' = f_E + f_I with f_E = rhs_terms(~implicit_terms), f_I = rhs_terms(implicit_terms).
//         Table: base name of an ARK pair (ARK324L2SA, ARK436L2SA [default], ARK437L2SA, ARK548L2SA,
//         ARK548L2SAb) → ARKODE_<base>_DIRK_* + ARKODE_<base>_ERK_*.
//   dirk  ARKStep fully implicit, f_I = rhs_terms(kTermAll), f_E = NULL. Table: any DIRK name, or an ARK
//         base name (its DIRK part). Default ARKODE_ARK436L2SA_DIRK_6_3_4 (L-stable ESDIRK with stage
//         order 2, the implicit half of the imex default, so imex-vs-dirk runs differ only in the split).
//   Implicit stages: Newton with J = ∂f_I/∂y from OdeSystem::jacobian_* (ARKODE forms I − γJ itself).
//     klu    SUNSparseMatrix CSC with the model's pattern (fixed between rebuilds), SUNLinSol_KLU.
//     spgmr  matrix-free GMRES with Jv = jacobian_times, left preconditioner P = blockdiag(I − γJ):
//            a 2×2 block per (x_k, v_k) pair and 1×1 blocks for the w and xi components (from
//            jacobian_values; no preconditioner when the model has no Jacobian pattern).
//   Tolerances: rtol and a vector atol = (atol_x | atol_v | atol_w | atol_xi) by StateLayout block.
//
// Protocol (one accepted step at a time, ARK_ONE_STEP with tstop = t_out):
//   0. After every accepted step call system.delete_separated_history(t, y) (E14); if it changed y,
//      Reset ARKODE there (counted as history_resets) unless the rebuild below restarts it anyway.
//   1. After every accepted step call system.rebuild(t, y, force), force = (rebuild_every > 0 and
//      rebuild_every steps since the last rebuild). If it rebuilt (or topology_version() moved):
//      ERKStepResize/ARKStepResize(mem, y_new, 1, t, NULL, NULL) (ARKODE drops its cached derivatives),
//      new atol vector, new sparse matrix + SUNLinSol_KLUReInit (or a new SPGMR), root functions re-init.
//      Counters: ARKODE keeps the step counters over Resize/Reset, but the linear-solver counters restart
//      with the re-attached solver, the Newton and root-evaluation counters inside the next Evolve call
//      after a Resize (root evaluations also after a Reset). Every counter is therefore banked before
//      and re-based after such operations (class Counter), so RunStats holds totals over the whole run.
//   2. Root events (settings.root_events): g_k = δ_k of every slot (OdeSystem::root_functions). On
//      ARK_ROOT_RETURN ARKODE returns y(t_root) from its interpolant (not error-controlled: restarting from
//      it left R1 rebound errors of 1.7e-4–1.2e-2 at rtol 1e-6 and up to 500× those without events at 1e-9) and
//      would continue from the end of the step that crossed the root. The adapter discards that step and
//      re-integrates from the last accepted state with root finding off (RootInit with 0 functions) and
//      stop times, so that one step ends just before the crossing of the numerical solution and one tiny
//      step (≤ 2.5e-12·max(1, |t|)) ends just after it, every fired g_k on its new side
//      (step_exactly_to_root). That state is the event: rebuild() may run there, and ARKODE restarts from it
//      (Reset, initial step = the step that crossed the root) with root finding back on and, for the fired
//      slots, only the opposite crossing direction (ARKStepSetRootDirection; reset to both at a rebuild).
//      Fixed-step mode keeps the interpolated restart at t_root (no stop times inside a fixed step).
//   3. Recoverable RHS failures (return > 0): ARKStep's Newton iteration retries them itself, but in
//      6.4.1 ERKStep and the explicit part of ARKStep return ARK_UNREC_RHSFUNC_ERR. The adapter then
//      restarts from the last accepted state with a step 4× smaller (counted as "rhs_retries"; at most
//      kMaxConsecutiveRetries in a row). In fixed-step mode there is no smaller step: fatal.
//   4. Any other negative flag throws IntegrationError naming the call, the flag, the last accepted and
//      the ARKODE time, the last and attempted step sizes and ARKODE's own message. state()/time() stay
//      at the last accepted step (the N_Vector ARKODE writes into is copied to state() only on success).
//   C callbacks never let an exception escape: they store its text (added to the error message) and
//   return −1.
//
// Two SUNDIALS 6.4.1 behaviours the adapter works around (both found with the toy tests):
//   a. FSAL misdetection. At the end of a step ERKStep/ARKStep reuse the last stage's RHS as f(y_{n+1})
//      whenever the last node c_s == 1 (within 1e-10), without checking that the last stage equals the
//      solution (A[s−1][·] == b). For tables with c_s = 1 that are not FSAL (HEUN_EULER, SAYFY_ABURUB,
//      VERNER_8_5_6, FEHLBERG_13_7_8 and every ARK*_ERK table, hence every imex pair; the DIRK tables are
//      all stiffly accurate, so dirk is not affected) the next step then starts from the wrong
//      derivative: VERNER_8_5_6 shows order ≈ 3.3 instead of 6 in fixed-step mode. The adapter
//      loads such tables itself, moves c_s to 1 − kFsalShift (stage time off by 1e-9·h, far below any
//      tolerance), and passes them with ERKStepSetTable/ARKStepSetTables, which makes ARKODE re-evaluate
//      f(y_{n+1}) (one more RHS call per step, as the method requires). Upstream: llnl/sundials issue
//      #311, "Incorrect stage value for ERKs with c_s=1 but not FSAL", fixed after 6.4.1 (PR #324).
//   b. Stale Newton matrices with KLU. With the default ARKStepSetLSetupFrequency (20), I − γJ is kept over
//      steps whose γ differs by up to 20 %, while ARKStep tests the first Newton update of a stage with the
//      convergence rate carried over from earlier solves (fast ones, with a fresh matrix), so a first,
//      inaccurate update passes; on a damped linear oscillator (exact J) the error was 700× rtol, with
//      dense or KLU alike. The klu path therefore refreshes I − γJ every step
//      (ARKStepSetLSetupFrequency = 1; J itself is still re-evaluated only when ARKODE decides); spgmr
//      applies the exact I − γJ matrix-free and keeps the default.
// Newton (imex, dirk): kMaxNonlinIters = 5 instead of ARKODE's 3. (The maximum-order predictor,
//   ARKStepSetPredictorMethod(1), cut Newton iterations by ~15% but raised the R1 error at rtol = 1e-9 to
//   1.3e-6 δ_max — above rtol·1e3 — in tests/integrators/test_arkode_closed_forms.cpp, so the trivial
//   predictor stays.)
//   f_I is discontinuous: E9's dashpot switches on at δ = 0 and E13b switches dζ/dt on the Coulomb cap
//   |ζ| = ρ. A stage whose solution lies on such a switch may have no solution at all: the modified Newton
//   iteration then alternates between the two branches with a constant update (measured: |Δ| = 1.7e-4 in
//   every iteration on a vibrated 2D pile at dt = t_c/50; 1.66e-3 in ξ of a sliding contact on the 2D pile,
//   adaptive). Adaptive steps recover by a convergence failure and a smaller h; in fixed-step mode it is
//   fatal (ARK_CONV_FAILURE). The Jacobian itself matches central differences of f_I to 1e-9 along these
//   runs, and KLU's solves have residuals ~1e-18. Sliding contacts sit on the E13b switch permanently,
//   which is why implicit "tangential" terms cost most of the convergence failures (see the report in the
//   commit message); the split is integrator.implicit_terms.
#include "arkode_integrator.hpp"

#include <arkode/arkode_arkstep.h>
#include <arkode/arkode_butcher_dirk.h>
#include <arkode/arkode_butcher_erk.h>
#include <arkode/arkode_erkstep.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunlinsol/sunlinsol_spgmr.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "errors.hpp"
#include "sundials_handles.hpp"

namespace dem {
namespace {

namespace sun = dem::sundials;

// ---- table names (SUNDIALS 6.4.1 arkode_butcher_erk.h / arkode_butcher_dirk.h) ----

constexpr const char* kErkTables[] = {
    "ARKODE_HEUN_EULER_2_1_2",     "ARKODE_BOGACKI_SHAMPINE_4_2_3", "ARKODE_ARK324L2SA_ERK_4_2_3",
    "ARKODE_ZONNEVELD_5_3_4",      "ARKODE_ARK436L2SA_ERK_6_3_4",   "ARKODE_SAYFY_ABURUB_6_3_4",
    "ARKODE_CASH_KARP_6_4_5",      "ARKODE_FEHLBERG_6_4_5",         "ARKODE_DORMAND_PRINCE_7_4_5",
    "ARKODE_ARK548L2SA_ERK_8_4_5", "ARKODE_VERNER_8_5_6",           "ARKODE_FEHLBERG_13_7_8",
    "ARKODE_KNOTH_WOLKE_3_3",      "ARKODE_ARK437L2SA_ERK_7_3_4",   "ARKODE_ARK548L2SAb_ERK_8_4_5"};

constexpr const char* kDirkTables[] = {
    "ARKODE_SDIRK_2_1_2",          "ARKODE_BILLINGTON_3_3_2",       "ARKODE_TRBDF2_3_3_2",
    "ARKODE_KVAERNO_4_2_3",        "ARKODE_ARK324L2SA_DIRK_4_2_3",  "ARKODE_CASH_5_2_4",
    "ARKODE_CASH_5_3_4",           "ARKODE_SDIRK_5_3_4",            "ARKODE_KVAERNO_5_3_4",
    "ARKODE_ARK436L2SA_DIRK_6_3_4", "ARKODE_KVAERNO_7_4_5",         "ARKODE_ARK548L2SA_DIRK_8_4_5",
    "ARKODE_ARK437L2SA_DIRK_7_3_4", "ARKODE_ARK548L2SAb_DIRK_8_4_5", "ARKODE_ESDIRK324L2SA_4_2_3",
    "ARKODE_ESDIRK325L2SA_5_2_3",  "ARKODE_ESDIRK32I5L2SA_5_2_3",   "ARKODE_ESDIRK436L2SA_6_3_4",
    "ARKODE_ESDIRK43I6L2SA_6_3_4", "ARKODE_QESDIRK436L2SA_6_3_4",   "ARKODE_ESDIRK437L2SA_7_3_4",
    "ARKODE_ESDIRK547L2SA_7_4_5",  "ARKODE_ESDIRK547L2SA2_7_4_5"};

struct ArkPair {
  const char* base;
  const char* dirk;
  const char* erk;
};
constexpr ArkPair kArkPairs[] = {
    {"ARK324L2SA", "ARKODE_ARK324L2SA_DIRK_4_2_3", "ARKODE_ARK324L2SA_ERK_4_2_3"},
    {"ARK436L2SA", "ARKODE_ARK436L2SA_DIRK_6_3_4", "ARKODE_ARK436L2SA_ERK_6_3_4"},
    {"ARK437L2SA", "ARKODE_ARK437L2SA_DIRK_7_3_4", "ARKODE_ARK437L2SA_ERK_7_3_4"},
    {"ARK548L2SA", "ARKODE_ARK548L2SA_DIRK_8_4_5", "ARKODE_ARK548L2SA_ERK_8_4_5"},
    {"ARK548L2SAb", "ARKODE_ARK548L2SAb_DIRK_8_4_5", "ARKODE_ARK548L2SAb_ERK_8_4_5"},
};

constexpr const char* kDefaultErkTable = "ARKODE_DORMAND_PRINCE_7_4_5";
constexpr const char* kDefaultArkPair = "ARK436L2SA";
constexpr const char* kDefaultDirkTable = "ARKODE_ARK436L2SA_DIRK_6_3_4";

/// Shift of a non-FSAL table's last node c_s = 1 (workaround a in the file header).
constexpr double kFsalShift = 1e-9;

/// ARKStepSetMaxNonlinIters (default 3): one more iteration lets a stage that crosses a contact onset
/// (E9's dashpot switches on at δ = 0, a jump in f_I) converge instead of failing.
constexpr int kMaxNonlinIters = 5;

/// Successive recoverable-RHS restarts (each with a 4× smaller step) before giving up: 4^-40 ≈ 1e-24.
constexpr int kMaxConsecutiveRetries = 40;

/// Root events (step_exactly_to_root): τ = kRootTau·max(1, |t|); the step across the crossing is at most
/// kRootBracket·τ long; at most kMaxRootIterations re-integrations per event.
constexpr double kRootTau = 1e-12;
constexpr double kRootBracket = 2.5;
constexpr int kMaxRootIterations = 12;

template <std::size_t N>
bool in_list(const std::string& name, const char* const (&list)[N]) {
  return std::find_if(std::begin(list), std::end(list), [&](const char* s) { return name == s; }) !=
         std::end(list);
}

template <std::size_t N>
std::string join(const char* const (&list)[N]) {
  std::string s;
  for (const char* n : list) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}

const ArkPair* find_ark_pair(const std::string& table) {
  std::string base = table.rfind("ARKODE_", 0) == 0 ? table.substr(7) : table;
  for (const ArkPair& p : kArkPairs)
    if (base == p.base) return &p;
  return nullptr;
}

std::string ark_pair_names() {
  std::string s;
  for (const ArkPair& p : kArkPairs) s += (s.empty() ? "" : ", ") + std::string(p.base);
  return s;
}

ConfigError table_error(const std::string& table, const std::string& why) {
  return ConfigError(error_message("key 'integrator.table' = \"", table, "\": ", why));
}

enum class Method { kErk, kImex, kDirk };
enum class LinearSolverKind { kKlu, kSpgmr };

/// Everything the settings decide before any SUNDIALS object exists (validated, with ConfigErrors).
struct MethodChoice {
  Method method = Method::kErk;
  LinearSolverKind linear_solver = LinearSolverKind::kKlu;
  std::string implicit_table;  ///< DIRK table name (imex, dirk)
  std::string explicit_table;  ///< ERK table name (erk, imex)
  std::string label;           ///< RunStats::integrator
};

/// Throw unless the named table has an embedding (needed for adaptive steps).
void require_embedding(ARKodeButcherTable table, const std::string& name) {
  sun::ButcherTable owner(table);
  if (!owner) throw table_error(name, "SUNDIALS cannot load this table");
  if (owner.get()->d == nullptr)
    throw table_error(name, "the table has no embedded method, so it needs integrator.fixed_step = true");
}

/// A copy of the named table that ARKODE 6.4.1 will not mistake for FSAL (workaround a).
sun::ButcherTable load_table(const std::string& name, bool erk) {
  sun::ButcherTable b(erk ? ARKodeButcherTable_LoadERKByName(name.c_str())
                          : ARKodeButcherTable_LoadDIRKByName(name.c_str()));
  if (!b) throw table_error(name, "SUNDIALS cannot load this table");
  ARKodeButcherTable t = b.get();
  const int last = t->stages - 1;
  if (last < 0 || std::fabs(t->c[last] - 1.0) > 1e-10) return b;
  bool fsal = true;
  for (int j = 0; j < t->stages; ++j) fsal = fsal && std::fabs(t->A[last][j] - t->b[j]) <= 1e-14;
  if (!fsal) t->c[last] = 1.0 - kFsalShift;
  return b;
}

MethodChoice choose_method(const IntegratorSettings& s) {
  MethodChoice c;
  const std::string& t = s.table;
  if (s.method == "erk") {
    c.method = Method::kErk;
    c.explicit_table = t.empty() ? kDefaultErkTable : t;
    if (!in_list(c.explicit_table, kErkTables))
      throw table_error(t, "unknown ERK table for integrator.method = \"erk\" (known: " + join(kErkTables) + ")");
    if (!s.fixed_step)
      require_embedding(ARKodeButcherTable_LoadERKByName(c.explicit_table.c_str()), c.explicit_table);
    c.label = "erk:" + c.explicit_table;
  } else if (s.method == "imex") {
    c.method = Method::kImex;
    const ArkPair* p = find_ark_pair(t.empty() ? kDefaultArkPair : t);
    if (p == nullptr)
      throw table_error(t, "unknown ARK pair for integrator.method = \"imex\" (known: " + ark_pair_names() + ")");
    c.implicit_table = p->dirk;
    c.explicit_table = p->erk;
    c.label = std::string("imex:") + p->base;
  } else if (s.method == "dirk") {
    c.method = Method::kDirk;
    if (t.empty()) {
      c.implicit_table = kDefaultDirkTable;
    } else if (const ArkPair* p = find_ark_pair(t)) {
      c.implicit_table = p->dirk;
    } else if (in_list(t, kDirkTables)) {
      c.implicit_table = t;
    } else {
      throw table_error(t, "unknown DIRK table for integrator.method = \"dirk\" (known: " + join(kDirkTables) +
                               "; or an ARK pair: " + ark_pair_names() + ")");
    }
    if (!s.fixed_step)
      require_embedding(ARKodeButcherTable_LoadDIRKByName(c.implicit_table.c_str()), c.implicit_table);
    c.label = "dirk:" + c.implicit_table;
  } else {
    throw ConfigError(error_message("key 'integrator.method' = \"", s.method, "\": not an ARKODE method"));
  }
  if (c.method != Method::kErk) {
    if (s.linear_solver == "klu")
      c.linear_solver = LinearSolverKind::kKlu;
    else if (s.linear_solver == "spgmr")
      c.linear_solver = LinearSolverKind::kSpgmr;
    else
      throw ConfigError(error_message("key 'integrator.linear_solver' = \"", s.linear_solver,
                                      "\": unknown linear solver (klu | spgmr)"));
    c.label += "/" + s.linear_solver;
  }
  if (s.fixed_step && !(s.dt > 0.0))
    throw ConfigError(error_message("key 'integrator.dt' = ", s.dt, ": must be > 0 with integrator.fixed_step"));
  if (!(s.rtol > 0.0)) throw ConfigError(error_message("key 'integrator.rtol' = ", s.rtol, ": must be > 0"));
  if (s.post_step_truncation)
    throw ConfigError("key 'integrator.post_step_truncation' = true: not supported by the ARKODE adapter "
                      "(the model has no post-step E13a hook; E13b is part of the RHS)");
  if (s.method == "imex" && (s.implicit_terms & kTermAll) == 0)
    throw ConfigError("key 'integrator.implicit_terms': empty implicit part for integrator.method = \"imex\"");
  return c;
}

/// ERKStep and ARKStep share these calls (same signatures); the adapter goes through one table.
struct StepperApi {
  std::string prefix;  ///< "ERKStep" or "ARKStep", prepended to call names in messages
  int (*sv_tolerances)(void*, realtype, N_Vector);
  int (*root_init)(void*, int, ARKRootFn);
  int (*set_no_inactive_root_warn)(void*);
  int (*set_root_direction)(void*, int*);
  int (*set_max_num_steps)(void*, long);
  int (*set_init_step)(void*, realtype);
  int (*set_max_step)(void*, realtype);
  int (*set_stop_time)(void*, realtype);
  int (*set_fixed_step)(void*, realtype);
  int (*set_user_data)(void*, void*);
  int (*set_err_handler)(void*, ARKErrHandlerFn, void*);
  int (*evolve)(void*, realtype, N_Vector, realtype*, int);
  int (*resize)(void*, N_Vector, realtype, realtype, ARKVecResizeFn, void*);
  int (*reset)(void*, realtype, N_Vector);
  int (*get_last_step)(void*, realtype*);
  int (*get_current_step)(void*, realtype*);
  int (*get_current_time)(void*, realtype*);
  int (*get_root_info)(void*, int*);
  int (*get_num_steps)(void*, long*);
  int (*get_num_step_attempts)(void*, long*);
  int (*get_num_err_test_fails)(void*, long*);
  int (*get_num_g_evals)(void*, long*);
};

const StepperApi kErkApi{"ERKStep",
                         ERKStepSVtolerances,
                         ERKStepRootInit,
                         ERKStepSetNoInactiveRootWarn,
                         ERKStepSetRootDirection,
                         ERKStepSetMaxNumSteps,
                         ERKStepSetInitStep,
                         ERKStepSetMaxStep,
                         ERKStepSetStopTime,
                         ERKStepSetFixedStep,
                         ERKStepSetUserData,
                         ERKStepSetErrHandlerFn,
                         ERKStepEvolve,
                         ERKStepResize,
                         ERKStepReset,
                         ERKStepGetLastStep,
                         ERKStepGetCurrentStep,
                         ERKStepGetCurrentTime,
                         ERKStepGetRootInfo,
                         ERKStepGetNumSteps,
                         ERKStepGetNumStepAttempts,
                         ERKStepGetNumErrTestFails,
                         ERKStepGetNumGEvals};

const StepperApi kArkApi{"ARKStep",
                         ARKStepSVtolerances,
                         ARKStepRootInit,
                         ARKStepSetNoInactiveRootWarn,
                         ARKStepSetRootDirection,
                         ARKStepSetMaxNumSteps,
                         ARKStepSetInitStep,
                         ARKStepSetMaxStep,
                         ARKStepSetStopTime,
                         ARKStepSetFixedStep,
                         ARKStepSetUserData,
                         ARKStepSetErrHandlerFn,
                         ARKStepEvolve,
                         ARKStepResize,
                         ARKStepReset,
                         ARKStepGetLastStep,
                         ARKStepGetCurrentStep,
                         ARKStepGetCurrentTime,
                         ARKStepGetRootInfo,
                         ARKStepGetNumSteps,
                         ARKStepGetNumStepAttempts,
                         ARKStepGetNumErrTestFails,
                         ARKStepGetNumGEvals};

/// ARKODE 6.4.1 restarts some counters only inside the next Evolve call after a Resize or Reset
/// (when it re-initialises the nonlinear solver and the root finder); measured with the toy systems.
enum LazyReset : unsigned { kLazyOnResize = 1u << 0, kLazyOnReset = 1u << 1 };

/// One ARKODE counter, summed over operations that restart it: total = banked + (current − base).
/// Immediate restarts (re-attached linear solver, Resize of the linear-solver setup count) are covered by
/// banking before and re-basing after the operation; lazy ones (LazyReset) by base = 0 from the next
/// Evolve call on, the counter being frozen (pending) until then.
struct Counter {
  std::string name;
  std::function<long(void*)> read;
  unsigned lazy = 0;     ///< LazyReset bits
  long base = 0;
  double banked = 0.0;
  bool pending = false;  ///< a lazy restart is due in the next Evolve call
};

/// 2×2 preconditioner block for the pair (x_k, v_k); nz indices into the CSC values (−1 = not stored).
struct PrecBlock2 {
  Eigen::Index ix = 0, iv = 0;
  std::int64_t nz_xx = -1, nz_xv = -1, nz_vx = -1, nz_vv = -1;
  double inv[4] = {1, 0, 0, 1};  ///< (I − γJ)^{-1} of the block, row-major
};
/// 1×1 preconditioner block.
struct PrecBlock1 {
  Eigen::Index i = 0;
  std::int64_t nz = -1;
  double inv = 1.0;
};

class ArkodeIntegrator final : public Integrator {
 public:
  ArkodeIntegrator(OdeSystem& system, const IntegratorSettings& settings, const NeighborSettings& neighbor,
                   double t0, std::vector<double> y0);
  ArkodeIntegrator(const ArkodeIntegrator&) = delete;
  ArkodeIntegrator& operator=(const ArkodeIntegrator&) = delete;

  void advance_to(double t_out) override;
  double time() const override { return t_; }
  const std::vector<double>& state() const override { return y_; }
  RunStats stats() const override;

 private:
  // setup pieces (also re-run after a rebuild)
  void create_stepper(double t0);
  void set_tolerances();
  void setup_linear_solver();
  void setup_preconditioner_blocks();
  void setup_roots();
  void enable_roots();
  void step_exactly_to_root(double t_root);
  void integrate_without_roots(double t_from, const std::vector<double>& y_from, double t_to);
  // step protocol
  bool after_accepted_step(double h_restart = 0.0);
  bool maybe_rebuild();
  void reinitialize_after_rebuild();
  void restart_at(double t, double h_init);
  [[noreturn]] void fail(const std::string& call, int flag, const std::string& extra = "");
  // counters
  void bank_counters();
  void rebase_counters();
  void expect_lazy_reset(unsigned kind);
  void lazy_resets_done();

  void* mem() const { return erk_mem_ ? erk_mem_.get() : ark_mem_.get(); }
  std::string call(const char* name) const { return api_->prefix + name; }
  N_Vector y_nv() const { return yout_.get(); }
  void copy_to_nv(N_Vector v) const { std::copy(y_.begin(), y_.end(), N_VGetArrayPointer(v)); }

  // C callbacks (user_data = this)
  template <typename F>
  static int guarded(void* data, const char* what, F&& body) noexcept;
  static int rhs_all(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int rhs_explicit(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int rhs_implicit(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int jac_fn(realtype t, N_Vector y, N_Vector fy, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector);
  static int jtimes_fn(N_Vector v, N_Vector Jv, realtype t, N_Vector y, N_Vector fy, void* data, N_Vector);
  static int psetup_fn(realtype t, N_Vector y, N_Vector fy, booleantype jok, booleantype* jcur, realtype gamma,
                       void* data);
  static int psolve_fn(realtype t, N_Vector y, N_Vector fy, N_Vector r, N_Vector z, realtype gamma,
                       realtype delta, int lr, void* data);
  static int root_fn(realtype t, N_Vector y, realtype* g, void* data);
  static void err_fn(int code, const char* module, const char* function, char* msg, void* data);

  // inputs
  OdeSystem& system_;
  IntegratorSettings settings_;
  NeighborSettings neighbor_;
  MethodChoice choice_;
  const StepperApi* api_ = nullptr;
  TermMask explicit_mask_ = 0;  ///< terms in f_E (imex)
  TermMask implicit_mask_ = 0;  ///< terms in f_I and in the Jacobian (imex, dirk)
  bool has_preconditioner_ = false;  ///< spgmr: the model has a Jacobian pattern

  // SUNDIALS objects, destroyed in reverse order: stepper memory first, then the linear solver and
  // matrix it used, the context last
  sun::Context ctx_;
  sun::NVector yout_;        ///< ARKODE writes each returned state here; copied to y_ on success only
  sun::Matrix jac_matrix_;   ///< klu: CSC matrix with the current pattern
  sun::LinearSolver linear_solver_;
  sun::ErkStepMem erk_mem_;
  sun::ArkStepMem ark_mem_;

  // per-rebuild data
  CscPattern pattern_;                 ///< copy of system.jacobian_pattern(implicit_mask_)
  std::vector<double> jac_values_;     ///< spgmr: J values saved at the last preconditioner setup
  std::vector<PrecBlock2> prec_blocks2_;
  std::vector<PrecBlock1> prec_blocks1_;
  std::uint64_t topology_ = 0;
  int n_roots_ = 0;
  std::vector<int> roots_found_;
  std::vector<int> root_dir_;  ///< ARKStepSetRootDirection: after an event, only the opposite crossing

  // integrator state: the last accepted step
  double t_ = 0.0;
  std::vector<double> y_;
  long steps_since_rebuild_ = 0;
  int consecutive_retries_ = 0;

  // statistics
  std::vector<Counter> counters_;
  double history_resets_ = 0;  ///< restarts after deleting the ζ of separated pairs (E14)
  double resizes_ = 0, root_events_ = 0, rhs_retries_ = 0, prec_jac_evals_ = 0, wall_time_s_ = 0;

  // messages from the last failed call
  std::string ark_message_;       ///< ARKODE's error text (err_fn)
  std::string callback_message_;  ///< exception caught in a callback
};

ArkodeIntegrator::ArkodeIntegrator(OdeSystem& system, const IntegratorSettings& settings,
                                   const NeighborSettings& neighbor, double t0, std::vector<double> y0)
    : system_(system), settings_(settings), neighbor_(neighbor), choice_(choose_method(settings)), t_(t0),
      y_(std::move(y0)) {
  if (static_cast<Eigen::Index>(y_.size()) != system_.size())
    throw std::invalid_argument(error_message("make_arkode_integrator: y0 has ", y_.size(),
                                              " components but system.size() = ", system_.size()));
  if (choice_.method == Method::kImex) {
    implicit_mask_ = settings_.implicit_terms & kTermAll;
    explicit_mask_ = kTermAll & ~implicit_mask_;
  } else if (choice_.method == Method::kDirk) {
    implicit_mask_ = kTermAll;
  }
  api_ = choice_.method == Method::kErk ? &kErkApi : &kArkApi;

  // optional model capabilities fail at setup, not in the first step
  if (choice_.method != Method::kErk) {
    try {
      system_.jacobian_pattern(implicit_mask_);
      has_preconditioner_ = true;
    } catch (const std::logic_error& e) {
      if (choice_.linear_solver == LinearSolverKind::kKlu)
        throw ConfigError(error_message("key 'integrator.linear_solver' = \"klu\": ", e.what()));
    }
    if (choice_.linear_solver == LinearSolverKind::kSpgmr) {
      std::vector<double> v(y_.size(), 0.0), jv(y_.size());
      try {
        system_.jacobian_times(t_, y_.data(), v.data(), implicit_mask_, jv.data());
      } catch (const std::logic_error& e) {
        throw ConfigError(error_message("key 'integrator.linear_solver' = \"spgmr\": ", e.what()));
      }
    }
  }
  if (settings_.root_events && system_.n_root_functions() > 0) {
    std::vector<double> g(system_.n_root_functions());
    try {
      system_.root_functions(t_, y_.data(), g.data());
    } catch (const std::logic_error& e) {
      throw ConfigError(error_message("key 'integrator.root_events' = true: ", e.what()));
    }
  }

  ctx_ = sun::make_context();
  create_stepper(t0);
  topology_ = system_.topology_version();
  rebase_counters();
  // the root-evaluation count is not even initialised before the first Evolve; all lazy ones start at 0
  expect_lazy_reset(kLazyOnResize | kLazyOnReset);
}

void ArkodeIntegrator::create_stepper(double t0) {
  const auto n = static_cast<sunindextype>(y_.size());
  yout_ = sun::make_serial_vector(n, ctx_.get());
  copy_to_nv(y_nv());
  if (choice_.method == Method::kErk) {
    erk_mem_.reset(sun::check_ptr(ERKStepCreate(rhs_all, t0, y_nv(), ctx_.get()), "ERKStepCreate"));
  } else if (choice_.method == Method::kImex) {
    ark_mem_.reset(
        sun::check_ptr(ARKStepCreate(rhs_explicit, rhs_implicit, t0, y_nv(), ctx_.get()), "ARKStepCreate"));
  } else {
    ark_mem_.reset(sun::check_ptr(ARKStepCreate(nullptr, rhs_implicit, t0, y_nv(), ctx_.get()), "ARKStepCreate"));
  }
  sun::check(api_->set_user_data(mem(), this), call("SetUserData").c_str());
  sun::check(api_->set_err_handler(mem(), err_fn, this), call("SetErrHandlerFn").c_str());

  // method tables (loaded here rather than by ERKStepSetTableName/ARKStepSetTableName: workaround a)
  if (choice_.method == Method::kErk) {
    const sun::ButcherTable be = load_table(choice_.explicit_table, true);
    sun::check(ERKStepSetTable(mem(), be.get()), "ERKStepSetTable");
  } else {
    const sun::ButcherTable bi = load_table(choice_.implicit_table, false);
    const sun::ButcherTable be =
        choice_.method == Method::kImex ? load_table(choice_.explicit_table, true) : sun::ButcherTable();
    sun::check(ARKStepSetTables(mem(), bi.get()->q, bi.get()->p, bi.get(), be.get()), "ARKStepSetTables");
  }

  set_tolerances();
  if (settings_.h_init > 0) sun::check(api_->set_init_step(mem(), settings_.h_init), call("SetInitStep").c_str());
  if (settings_.h_max > 0) sun::check(api_->set_max_step(mem(), settings_.h_max), call("SetMaxStep").c_str());
  sun::check(api_->set_max_num_steps(mem(), settings_.max_steps), call("SetMaxNumSteps").c_str());
  if (settings_.fixed_step) sun::check(api_->set_fixed_step(mem(), settings_.dt), call("SetFixedStep").c_str());

  if (choice_.method != Method::kErk) setup_linear_solver();
  setup_roots();

  auto get = [](int (*f)(void*, long*)) {
    return [f](void* m) {
      long v = 0;
      f(m, &v);
      return v;
    };
  };
  struct Def {
    std::string name;
    std::function<long(void*)> read;
    unsigned lazy = 0;
  };
  std::vector<Def> defs;
  defs.push_back({"steps", get(api_->get_num_steps)});
  defs.push_back({"attempted_steps", get(api_->get_num_step_attempts)});
  defs.push_back({"error_test_failures", get(api_->get_num_err_test_fails)});
  if (choice_.method == Method::kErk) {
    defs.push_back({"rhs_evals_explicit", get(ERKStepGetNumRhsEvals)});
    // same columns as the implicit methods, so tables of runs line up
    for (const char* name : {"rhs_evals_implicit", "jac_evals", "newton_iters", "newton_conv_failures",
                             "lin_setups", "lin_iters"})
      defs.push_back({name, [](void*) { return 0L; }});
  } else {
    defs.push_back({"rhs_evals_explicit", [](void* m) {
                      long fe = 0, fi = 0;
                      ARKStepGetNumRhsEvals(m, &fe, &fi);
                      return fe;
                    }});
    defs.push_back({"rhs_evals_implicit", [](void* m) {
                      long fe = 0, fi = 0;
                      ARKStepGetNumRhsEvals(m, &fe, &fi);
                      return fi;
                    }});
    defs.push_back({"jac_evals", get(ARKStepGetNumJacEvals)});
    defs.push_back({"newton_iters", get(ARKStepGetNumNonlinSolvIters), kLazyOnResize});
    defs.push_back({"newton_conv_failures", get(ARKStepGetNumNonlinSolvConvFails), kLazyOnResize});
    defs.push_back({"step_solve_failures", get(ARKStepGetNumStepSolveFails)});
    defs.push_back({"lin_setups", get(ARKStepGetNumLinSolvSetups)});
    defs.push_back({"lin_iters", get(ARKStepGetNumLinIters)});
    defs.push_back({"lin_conv_failures", get(ARKStepGetNumLinConvFails)});
    defs.push_back({"jtimes_evals", get(ARKStepGetNumJtimesEvals)});
    defs.push_back({"prec_evals", get(ARKStepGetNumPrecEvals)});
    defs.push_back({"prec_solves", get(ARKStepGetNumPrecSolves)});
  }
  if (settings_.root_events)
    defs.push_back({"root_fn_evals", get(api_->get_num_g_evals), kLazyOnResize | kLazyOnReset});
  counters_.clear();
  for (Def& d : defs) {
    Counter c;
    c.name = d.name;
    c.read = std::move(d.read);
    c.lazy = d.lazy;
    counters_.push_back(std::move(c));
  }
}

void ArkodeIntegrator::set_tolerances() {
  const StateLayout& l = system_.layout();
  const auto n = static_cast<Eigen::Index>(y_.size());
  if (l.size() != n)
    throw IntegrationError(error_message("layout() covers ", l.size(), " components but the state has ", n));
  sun::NVector atol = sun::make_serial_vector(n, ctx_.get());
  double* a = N_VGetArrayPointer(atol.get());
  auto fill = [a](const Block& b, double value) { std::fill(a + b.offset, a + b.end(), value); };
  fill(l.x, settings_.atol_x);
  fill(l.v, settings_.atol_v);
  fill(l.w, settings_.atol_w);
  fill(l.xi, settings_.atol_xi);
  sun::check(api_->sv_tolerances(mem(), settings_.rtol, atol.get()), call("SVtolerances").c_str());
}

void ArkodeIntegrator::setup_linear_solver() {
  const auto n = static_cast<sunindextype>(y_.size());
  // Newton settings (file header, "Newton"); set again after every Resize, which re-creates ARKStep's
  // nonlinear solver
  sun::check(ARKStepSetMaxNonlinIters(mem(), kMaxNonlinIters), "ARKStepSetMaxNonlinIters");
  if (has_preconditioner_ || choice_.linear_solver == LinearSolverKind::kKlu) {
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

  if (choice_.linear_solver == LinearSolverKind::kKlu) {
    const sunindextype nnz = std::max<sunindextype>(pattern_.nnz(), 1);
    sun::Matrix a(sun::check_ptr(SUNSparseMatrix(n, n, nnz, CSC_MAT, ctx_.get()), "SUNSparseMatrix"));
    std::copy(pattern_.col_ptr.begin(), pattern_.col_ptr.end(), SM_INDEXPTRS_S(a.get()));
    std::copy(pattern_.row_idx.begin(), pattern_.row_idx.end(), SM_INDEXVALS_S(a.get()));
    std::fill(SM_DATA_S(a.get()), SM_DATA_S(a.get()) + nnz, 0.0);
    if (linear_solver_) {
      // same KLU object, new pattern: drop the symbolic and numeric factorisations
      sun::check_module(SUNLinSol_KLUReInit(linear_solver_.get(), a.get(), nnz, SUNKLU_REINIT_FULL),
                        "SUNLinSol_KLUReInit");
      sun::check(ARKStepSetLinearSolver(mem(), linear_solver_.get(), a.get()), "ARKStepSetLinearSolver");
    } else {
      sun::LinearSolver ls(sun::check_ptr(SUNLinSol_KLU(y_nv(), a.get(), ctx_.get()), "SUNLinSol_KLU"));
      sun::check(ARKStepSetLinearSolver(mem(), ls.get(), a.get()), "ARKStepSetLinearSolver");
      linear_solver_ = std::move(ls);
    }
    jac_matrix_ = std::move(a);  // the old matrix is released only after ARKODE let go of it
    sun::check(ARKStepSetJacFn(mem(), jac_fn), "ARKStepSetJacFn");
    sun::check(ARKStepSetLSetupFrequency(mem(), 1), "ARKStepSetLSetupFrequency");  // workaround b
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

void ArkodeIntegrator::setup_roots() {
  n_roots_ = settings_.root_events ? system_.n_root_functions() : 0;
  roots_found_.assign(static_cast<std::size_t>(n_roots_), 0);
  root_dir_.assign(static_cast<std::size_t>(n_roots_), 0);  // new slots: both directions
  if (!settings_.root_events) return;
  enable_roots();
}

void ArkodeIntegrator::enable_roots() {
  // ARKRootFn with nrtfn = 0 frees the root memory (no slots: nothing to locate)
  sun::check(api_->root_init(mem(), n_roots_, n_roots_ > 0 ? root_fn : nullptr), call("RootInit").c_str());
  if (n_roots_ > 0) {
    sun::check(api_->set_no_inactive_root_warn(mem()), call("SetNoInactiveRootWarn").c_str());
    sun::check(api_->set_root_direction(mem(), root_dir_.data()), call("SetRootDirection").c_str());
  }
}

// Root event (protocol 2): ARKODE found g_k = 0 at t_root inside the step (t_, t_ + h]; its y(t_root) is the
// interpolant. Instead the adapter re-integrates from the last accepted state (t_, y_), root finding off, with
// stop times: f jumps where δ_k changes sign (E9's dashpot), so every step whose last stages (c = 1) or
// whose first stage lies on the wrong side of the switch makes an O(h·Δf) error that the embedded estimate
// barely sees. The adapter therefore brackets the crossing t* of the numerical solution itself: it steps to
// t_lo just before t* (every fired g on the old side), then one tiny step of ≤ kRootBracket·τ across t*
// (τ = 1e-12·max(1, |t|)), whose kink error is O(τ·Δf), to a state on the new side. t* is estimated by the
// secant of the signed g between the bracketing states (δ is smooth on each side); normally 2–3 integrations
// of one step each. On return t_, y_ hold the event state; root finding is re-enabled by the caller (RootInit
// + a Reset/Resize, which re-initialise ARKODE's g values there). If the bracketing does not converge
// (kMaxRootIterations), the last re-integrated state is the event state.
void ArkodeIntegrator::step_exactly_to_root(double t_root) {
  // RootInit(0) only sets nrtfn = 0 (no g evaluations; the g-evaluation count stays), so the Resets below are
  // not lazy restarts of root_fn_evals
  sun::check(api_->root_init(mem(), 0, nullptr), call("RootInit").c_str());
  const double tau = kRootTau * std::max(1.0, std::fabs(t_root));
  std::vector<double> g(static_cast<std::size_t>(n_roots_));
  // side of the fired slots: −1 all on the old side, +1 all on the new side, 0 mixed; s = signed g of the first
  // fired slot (< 0 old side), for the secant
  auto classify = [&](double t, const std::vector<double>& y, double& s_out) {
    if (system_.root_functions(t, y.data(), g.data()) < 0)
      fail(call("Evolve"), ARK_RTFUNC_FAIL, "root_functions failed at a re-integrated event state");
    bool all_old = true, all_new = true, first = true;
    for (int k = 0; k < n_roots_; ++k) {
      const int dir = roots_found_[static_cast<std::size_t>(k)];
      if (dir == 0) continue;
      const double gk = g[static_cast<std::size_t>(k)];
      const bool old_side = dir > 0 ? !(gk > 0) : gk > 0;  // δ > 0: in contact
      all_old = all_old && old_side;
      all_new = all_new && !old_side;
      if (first) s_out = dir * gk, first = false;
    }
    return all_old ? -1 : (all_new ? 1 : 0);
  };
  double lo = t_, s_lo = 0, hi = std::numeric_limits<double>::infinity(), s_hi = 0;
  double lo_prev = lo, s_lo_prev = 0;
  std::vector<double> y_lo = y_;
  classify(lo, y_lo, s_lo);
  s_lo_prev = s_lo;
  double t_try = t_root;
  for (int it = 0; it < kMaxRootIterations; ++it) {
    integrate_without_roots(lo, y_lo, t_try);
    double s = 0;
    const int side = classify(t_, y_, s);
    if (side == 1 && t_try - lo <= 1.01 * kRootBracket * tau) return;  // tiny step across t*: done
    if (side == -1) {
      lo_prev = lo, s_lo_prev = s_lo;
      lo = t_try, s_lo = s, y_lo = y_;
    } else {
      hi = t_try, s_hi = s;
    }
    // secant estimate of t* (between lo and hi, else extrapolated from the last two old-side states)
    double t_est;
    if (std::isfinite(hi))
      t_est = s_hi > s_lo ? lo + (hi - lo) * (-s_lo) / (s_hi - s_lo) : 0.5 * (lo + hi);
    else
      t_est = s_lo > s_lo_prev && lo > lo_prev ? lo + (lo - lo_prev) * (-s_lo) / (s_lo - s_lo_prev)
                                               : lo + 2 * (lo - lo_prev);
    if (t_est - lo <= 1.5 * tau || (std::isfinite(hi) && hi - lo <= kRootBracket * tau)) {
      t_try = std::min(std::max(t_est, lo) + tau, lo + kRootBracket * tau);  // step across t*
    } else {
      t_try = t_est - tau;  // just before t*
      if (std::isfinite(hi) && !(t_try < hi)) t_try = 0.5 * (lo + hi);
      if (!(t_try > lo)) t_try = lo + tau;
    }
  }
}

// Re-integration for step_exactly_to_root: Reset at (t_from, y_from), step to t_to exactly (stop time).
void ArkodeIntegrator::integrate_without_roots(double t_from, const std::vector<double>& y_from, double t_to) {
  bank_counters();
  t_ = t_from;
  y_ = y_from;
  copy_to_nv(y_nv());
  sun::check(api_->set_init_step(mem(), t_to - t_from), call("SetInitStep").c_str());
  sun::check(api_->reset(mem(), t_from, y_nv()), call("Reset").c_str());
  rebase_counters();
  sun::check(api_->set_stop_time(mem(), t_to), call("SetStopTime").c_str());
  for (int k = 0; t_ < t_to; ++k) {
    if (k >= 1000) fail(call("Evolve"), ARK_TOO_MUCH_WORK, error_message("1000 steps to the event at ", t_to));
    ark_message_.clear();
    callback_message_.clear();
    realtype t_ret = t_;
    const int flag = api_->evolve(mem(), t_to, y_nv(), &t_ret, ARK_ONE_STEP);
    lazy_resets_done();
    if (flag < 0) fail(call("Evolve"), flag, error_message("re-integrating to the event at t = ", t_to));
    t_ = flag == ARK_TSTOP_RETURN ? t_to : t_ret;
    const double* yv = N_VGetArrayPointer(y_nv());
    std::copy(yv, yv + y_.size(), y_.begin());
  }
}

// ---- stepping ----

void ArkodeIntegrator::advance_to(double t_out) {
  const auto wall_start = std::chrono::steady_clock::now();
  struct WallClock {  // adds the elapsed time even when a failure throws
    double& total;
    std::chrono::steady_clock::time_point start;
    ~WallClock() { total += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  } wall{wall_time_s_, wall_start};

  if (t_out < t_)
    throw IntegrationError(error_message(call("Evolve"), ": advance_to(", t_out, ") is behind t = ", t_));
  long steps_this_call = 0;
  while (t_ < t_out) {
    sun::check(api_->set_stop_time(mem(), t_out), call("SetStopTime").c_str());
    ark_message_.clear();
    callback_message_.clear();
    realtype t_ret = t_;
    const int flag = api_->evolve(mem(), t_out, y_nv(), &t_ret, ARK_ONE_STEP);
    lazy_resets_done();

    if (flag == ARK_UNREC_RHSFUNC_ERR) {
      // recoverable RHS failure at a trial stage: restart from the last accepted state with a smaller step
      if (settings_.fixed_step) fail(call("Evolve"), flag, "recoverable RHS failure in fixed-step mode");
      if (consecutive_retries_ >= kMaxConsecutiveRetries)
        fail(call("Evolve"), flag, error_message(consecutive_retries_, " consecutive step-size cuts did not help"));
      realtype h_try = 0, h_last = 0;
      api_->get_current_step(mem(), &h_try);
      api_->get_last_step(mem(), &h_last);
      const double h = 0.25 * (h_try > 0 ? h_try : h_last);
      if (!(h > 8 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::fabs(t_))))
        fail(call("Evolve"), flag, error_message("step size cut to ", h, " below round-off"));
      ++consecutive_retries_;
      ++rhs_retries_;
      restart_at(t_, h);
      continue;
    }
    if (flag < 0) fail(call("Evolve"), flag);

    consecutive_retries_ = 0;
    if (flag == ARK_ROOT_RETURN) {
      sun::check(api_->get_root_info(mem(), roots_found_.data()), call("GetRootInfo").c_str());
      root_events_ += static_cast<double>(
          std::count_if(roots_found_.begin(), roots_found_.end(), [](int r) { return r != 0; }));
      // the next crossing of a slot that just crossed goes the other way: this keeps the root finder from
      // reporting the same crossing again when the event state is still (by round-off) on the old side
      for (int k = 0; k < n_roots_; ++k)
        if (roots_found_[static_cast<std::size_t>(k)] != 0)
          root_dir_[static_cast<std::size_t>(k)] = -roots_found_[static_cast<std::size_t>(k)];
      realtype h_last = 0;
      api_->get_last_step(mem(), &h_last);
      if (!settings_.fixed_step && t_ret > t_) {
        step_exactly_to_root(t_ret);
        ++steps_this_call;
        ++steps_since_rebuild_;
        enable_roots();
      } else {
        // fixed steps: continue from ARKODE's interpolated y(t_root)
        t_ = t_ret;
        const double* yv = N_VGetArrayPointer(y_nv());
        std::copy(yv, yv + y_.size(), y_.begin());
        if (n_roots_ > 0)
          sun::check(api_->set_root_direction(mem(), root_dir_.data()), call("SetRootDirection").c_str());
      }
      // restart at the event unless the rebuild below restarts there anyway (Resize at t_root)
      if (!after_accepted_step(h_last)) restart_at(t_, h_last);
      continue;
    }

    // accepted: ARKODE's y_nv() holds the state at t_ret
    const double* yv = N_VGetArrayPointer(y_nv());
    // finiteness invariant: a step can overflow with every rhs value finite (fixed steps have no error
    // test); (t_, y_) then stay at the last finite state, which the failure report saves
    if (!std::all_of(yv, yv + y_.size(), [](double v) { return std::isfinite(v); }))
      fail(call("Evolve"), ARK_RHSFUNC_FAIL, "non-finite state after an accepted step");
    t_ = t_ret;
    std::copy(yv, yv + y_.size(), y_.begin());
    ++steps_this_call;
    ++steps_since_rebuild_;
    after_accepted_step();
    if (settings_.max_steps > 0 && steps_this_call >= settings_.max_steps && t_ < t_out)
      fail(call("Evolve"), ARK_TOO_MUCH_WORK,
           error_message("integrator.max_steps = ", settings_.max_steps, " steps taken in one advance_to(", t_out,
                         ")"));
  }
  bank_counters();
  rebase_counters();
}

void ArkodeIntegrator::restart_at(double t, double h_init) {
  bank_counters();  // Reset restarts some counters (e.g. root-function evaluations)
  copy_to_nv(y_nv());
  sun::check(api_->set_init_step(mem(), h_init), call("SetInitStep").c_str());
  sun::check(api_->reset(mem(), t, y_nv()), call("Reset").c_str());
  rebase_counters();
  expect_lazy_reset(kLazyOnReset);
}

// E14 and the neighbour list between accepted steps. Returns true if ARKODE was restarted at (t_, y_), with
// the initial step h_restart (0: the last step).
bool ArkodeIntegrator::after_accepted_step(double h_restart) {
  const bool history_changed = system_.delete_separated_history(t_, y_.data());
  if (history_changed) ++history_resets_;
  if (maybe_rebuild()) return true;  // Resize restarts from y_
  if (!history_changed) return false;
  realtype h_last = h_restart;
  if (!(h_last > 0)) api_->get_last_step(mem(), &h_last);
  restart_at(t_, h_last);
  return true;
}

bool ArkodeIntegrator::maybe_rebuild() {
  const bool force = neighbor_.rebuild_every > 0 && steps_since_rebuild_ >= neighbor_.rebuild_every;
  const RebuildResult r = system_.rebuild(t_, y_, force);
  if (!r.rebuilt && system_.topology_version() == topology_) return false;
  topology_ = system_.topology_version();
  steps_since_rebuild_ = 0;
  reinitialize_after_rebuild();
  return true;
}

void ArkodeIntegrator::reinitialize_after_rebuild() {
  const auto n = static_cast<sunindextype>(system_.size());
  if (static_cast<sunindextype>(y_.size()) != n)
    throw IntegrationError(error_message("rebuild at t = ", t_, " left y with ", y_.size(),
                                         " components but system.size() = ", n));
  bank_counters();
  sun::NVector y_new = sun::make_serial_vector(n, ctx_.get());
  copy_to_nv(y_new.get());
  // NULL resize function: ARKODE re-clones its internal vectors from y_new and restarts at (t_, y_new)
  sun::check(api_->resize(mem(), y_new.get(), 1.0, t_, nullptr, nullptr), call("Resize").c_str());
  yout_ = std::move(y_new);
  set_tolerances();
  if (choice_.method != Method::kErk) setup_linear_solver();
  setup_roots();
  rebase_counters();
  expect_lazy_reset(kLazyOnResize);
  ++resizes_;
}

void ArkodeIntegrator::fail(const std::string& call_name, int flag, const std::string& extra) {
  realtype h_last = 0, h_try = 0, t_ark = t_;
  api_->get_last_step(mem(), &h_last);
  api_->get_current_step(mem(), &h_try);
  api_->get_current_time(mem(), &t_ark);
  std::string msg = error_message(call_name, " failed with ", sun::ark_flag_name(flag), " (flag ", flag,
                                  ") at t = ", t_, " (last accepted; ARKODE at t = ", t_ark,
                                  "), last step h = ", h_last, ", attempted step h = ", h_try);
  if (!extra.empty()) msg += ": " + extra;
  if (!ark_message_.empty()) msg += "; ARKODE: " + ark_message_;
  if (!callback_message_.empty()) msg += "; " + callback_message_;
  bank_counters();
  rebase_counters();
  throw IntegrationError(msg);
}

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
  if (choice_.method != Method::kErk) s.add("jac_evals", prec_jac_evals_);  // spgmr: J for the preconditioner
  s.set("resizes", resizes_);
  s.set("history_resets", history_resets_);
  s.set("root_events", root_events_);
  s.set("rhs_retries", rhs_retries_);
  s.set("wall_time_s", wall_time_s_);
  return s;
}

// ---- C callbacks ----

template <typename F>
int ArkodeIntegrator::guarded(void* data, const char* what, F&& body) noexcept {
  auto* self = static_cast<ArkodeIntegrator*>(data);
  try {
    return body(*self);
  } catch (const std::exception& e) {
    self->callback_message_ = error_message(what, " threw: ", e.what());
  } catch (...) {
    self->callback_message_ = error_message(what, " threw a non-standard exception");
  }
  return -1;
}

int ArkodeIntegrator::rhs_all(realtype t, N_Vector y, N_Vector ydot, void* data) {
  return guarded(data, "rhs_terms", [&](ArkodeIntegrator& self) {
    return self.system_.rhs_terms(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), kTermAll);
  });
}

int ArkodeIntegrator::rhs_explicit(realtype t, N_Vector y, N_Vector ydot, void* data) {
  return guarded(data, "rhs_terms (explicit part)", [&](ArkodeIntegrator& self) {
    return self.system_.rhs_terms(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), self.explicit_mask_);
  });
}

int ArkodeIntegrator::rhs_implicit(realtype t, N_Vector y, N_Vector ydot, void* data) {
  return guarded(data, "rhs_terms (implicit part)", [&](ArkodeIntegrator& self) {
    return self.system_.rhs_terms(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), self.implicit_mask_);
  });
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

int ArkodeIntegrator::root_fn(realtype t, N_Vector y, realtype* g, void* data) {
  return guarded(data, "root_functions", [&](ArkodeIntegrator& self) {
    return self.system_.root_functions(t, N_VGetArrayPointer(y), g);
  });
}

void ArkodeIntegrator::err_fn(int code, const char* /*module*/, const char* function, char* msg, void* data) {
  auto* self = static_cast<ArkodeIntegrator*>(data);
  if (code < 0) {
    const std::string where = function != nullptr ? function : "";
    self->ark_message_ = (where.empty() || where == "ARKODE" ? "" : where + ": ") + msg;
  } else {
    std::fprintf(stderr, "demark: ARKODE warning in %s: %s\n", function, msg);
  }
}

}  // namespace

std::unique_ptr<Integrator> make_arkode_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                                   const NeighborSettings& neighbor, double t0,
                                                   std::vector<double> y0) {
  return std::make_unique<ArkodeIntegrator>(system, settings, neighbor, t0, std::move(y0));
}

}  // namespace dem
