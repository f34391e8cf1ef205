// arkode_integrator.cpp — SUNDIALS 6.4.1 ARKODE adapters behind dem::Integrator (SPEC §11 "ARKODE"): set-up and the
// step loop. The class is declared in arkode_integrator_impl.hpp; tables and method choice are in arkode_tables.cpp,
// the linear solvers and preconditioner in arkode_linear_solver.cpp, root events in arkode_roots.cpp and the
// counters in arkode_counters.cpp.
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
//   mri   MRIStep (multirate), y' = f_slow + f_fast with f_slow = rhs_terms(slow_terms), f_fast = rhs_terms(~slow_terms).
//         The slow part (default: fluid forcing and quadratic drag, the terms that need the packing fractions φ_i)
//         is evaluated once per slow stage of a fixed slow step H = settings.slow_step with an explicit MRI
//         coupling (settings.slow_table, default ARKODE_MIS_KW3); the fast part (contacts, gravity, linear drag,
//         kinematics, …) is integrated inside each slow stage by an adaptive ERKStep (ERKStepCreate(f_fast, …),
//         table settings.table, default ARKODE_BOGACKI_SHAMPINE_4_2_3; the usual tolerance vector, h_init, h_max)
//         behind our own MRIStepInnerStepper (inner_evolve, inner_full_rhs, inner_reset: FSAL, see
//         create_fast_stepper), its rhs plus MRIStep's forcing. MRIStep in 6.4.1 has fixed slow steps only, so
//         integrator.fixed_step is refused, and so are root events (a slow step cannot be re-integrated to an
//         event the way protocol item 2 does). MRIStep's fixed step ending past the stop time is cut there by
//         ARKODE itself (arkEvolve's "fixedstep + tstop" patch), so stop times work as for the other methods.
//   Implicit stages: Newton with J = ∂f_I/∂y from OdeSystem::jacobian_* (ARKODE forms I − γJ itself).
//     klu    SUNSparseMatrix CSC with the model's pattern (fixed between rebuilds), SUNLinSol_KLU.
//     klu_reduced  the same matrix, solved by ReducedKlu (reduced_klu.hpp) behind a custom SUNLinearSolver:
//            x and ζ eliminated exactly, KLU (AMD) on the Schur complement on (v | ω) with the slots not in
//            contact dropped. Same Newton iterates as klu up to round-off; 36× fewer instructions per step on
//            the 3D N = 200 bed, 30× less wall time per step at N = 800 (issue 10 §2).
//     gmres_reduced  the same reduction, S solved by GMRES with an ILU(0) of S (schur_gmres.hpp), a
//            SUNLinearSolver of type MATRIX_ITERATIVE: ARKODE's tolerance (eps_lin × Newton tolerance) and
//            weights apply to the full residual, which the exact elimination confines to the v | ω rows.
//     spgmr  matrix-free GMRES with Jv = jacobian_times, left preconditioner P = blockdiag(I − γJ):
//            a 2×2 block per (x_k, v_k) pair and 1×1 blocks for the w and xi components (from
//            jacobian_values; no preconditioner when the model has no Jacobian pattern).
//   Tolerances: rtol and a vector atol = (atol_x | atol_v | atol_w | atol_xi) by StateLayout block.
//
// Protocol (one accepted step at a time, ARK_ONE_STEP with tstop = t_stop, until t ≥ t_check; SPEC §8.0):
//   0. After every accepted step call system.delete_separated_history(t, y) (E14); if it changed y,
//      Reset ARKODE there (counted as history_resets; its first step the one ARKODE chose next) unless the
//      rebuild below restarts it anyway.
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
//      kMaxConsecutiveRetries in a row). In fixed-step mode there is no smaller step: fatal. The same for a
//      step that failed ARKODE's error test 7 times or its Newton iteration 10 times (ARK_ERR_FAILURE,
//      ARK_CONV_FAILURE; counted as "failure_retries"): a long step followed by a contact change can need
//      more cuts than ARKODE makes in one step (seen once in a 2e5-unit IMEX settle, after a step of 3423
//      time units), and a restart also forgets the step-size controller's history.
//   4. Any other negative flag throws IntegrationError naming the call, the flag, the last accepted and
//      the ARKODE time, the last and attempted step sizes and ARKODE's own message. state()/time() stay
//      at the last accepted step (the N_Vector ARKODE writes into is copied to state() only on success).
//   C callbacks never let an exception escape: they store its text (added to the error message) and
//   return −1.
//
// mri follows the same protocol, one slow step at a time, with these differences:
//   - Reset: MRIStepReset, which resets the fast ERKStep to the same state (inner_reset); the fast stepper's first
//     step after it is its last one (ARKStepSetInitStep before the Reset).
//   - Resize: ERKStepResize of the fast stepper, then a new MRIStep (and MRIStepInnerStepper wrapper) at the new y
//     in place of MRIStepResize (workaround c below), then the fast stepper's tolerance vector. MRIStep's counters
//     restart with it; they are banked like every counter (class Counter).
//   - Failures: MRIStep reports a slow stage's recoverable rhs failure as ARK_UNREC_RHSFUNC_ERR, one of the fast
//     stepper as ARK_INNERSTEP_FAIL (the inner flag, MRIStepGetLastInnerStepFlag, is then ARK_UNREC_RHSFUNC_ERR,
//     or ARK_ERR_FAILURE after 7 error-test failures), and one at the state that ends a step (MRIStep's full rhs)
//     or starts an inner integration (ARKStep's) as ARK_RHSFUNC_FAIL; the last one counts as recoverable when the
//     model's last rhs returned > 0. The adapter then restarts from the last accepted state with the slow step
//     H/4 and the fast stepper's next step /4 (rhs_retries, or failure_retries for error-test failures), and goes
//     back to H after the next accepted step; at most kMaxConsecutiveRetries in a row.
//   - Counters: steps = slow steps, fast_steps / fast_attempted_steps / error_test_failures of the fast stepper,
//     rhs_evals_slow (MRIStep: every slow stage, and once more at the end of every step) and rhs_evals_fast (the fast
//     stepper's stages, and once at the end of every slow step and after every Reset or Resize).
//   - resume_state: "arkode.h_next" is the fast stepper's next step (given back as its h_init).
//
// Three SUNDIALS 6.4.1 behaviours the adapter works around (a and b found with the toy tests, c with the DEM):
//   a. FSAL misdetection of non-FSAL tables with c_s = 1: see arkode_tables.cpp.
//   b. Stale Newton matrices with KLU. With the default ARKStepSetLSetupFrequency (20), I − γJ is kept over
//      steps whose γ differs by up to 20 %, while ARKStep tests the first Newton update of a stage with the
//      convergence rate carried over from earlier solves (fast ones, with a fresh matrix), so a first,
//      inaccurate update passes (arkStep_NlsConvTest: dcon = min(crate, 1)·|δ|/nlscoef with crate updated only
//      for m > 0 and reset to 1 only by an lsetup, so at m = 0 a correction up to nlscoef/crate is "converged"); on a damped linear oscillator (exact J) the error was 700× rtol, with
//      dense or KLU alike. The klu path therefore refreshes I − γJ every step
//      (ARKStepSetLSetupFrequency = 1; J itself is still re-evaluated only when ARKODE decides); spgmr
//      applies the exact I − γJ matrix-free and keeps the default.
//   c. MRIStepResize always fails (mri). Its last part, mriStepInnerStepper_Resize, takes the SUNTRUE that
//      arkResizeVecArray returns on success for an error and returns ARK_MEM_FAIL ("Unable to resize vector"),
//      whatever the sizes (upstream: llnl/sundials PR #677, "Bugfix: Resizing MRI", fixed in 7.3.0). The adapter
//      therefore resizes the fast ERKStep (ERKStepResize works) and builds a new MRIStep and inner-stepper wrapper
//      around it at every rebuild (create_slow_stepper): the same restart at (t, y_new) that a Resize would make.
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

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "arkode_integrator_impl.hpp"

namespace dem::arkode {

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

// MRIStep 6.4.1 lacks these calls (StepperApi): the stubs fail loudly if the adapter ever reaches them
namespace {
int mri_missing_set(void*, realtype) { return ARK_ILL_INPUT; }
int mri_missing_get(void*, realtype* v) {
  *v = 0;
  return ARK_ILL_INPUT;
}
int mri_missing_count(void*, long* v) {
  *v = 0;
  return ARK_ILL_INPUT;
}
int mri_missing_tolerances(void*, realtype, N_Vector) { return ARK_ILL_INPUT; }
// MRIStepResize has no step scale (its steps are fixed)
int mri_resize(void* mem, N_Vector y, realtype /*hscale*/, realtype t, ARKVecResizeFn f, void* data) {
  return MRIStepResize(mem, y, t, f, data);
}
}  // namespace

const StepperApi kMriApi{"MRIStep",
                         mri_missing_tolerances,
                         MRIStepRootInit,
                         MRIStepSetNoInactiveRootWarn,
                         MRIStepSetRootDirection,
                         MRIStepSetMaxNumSteps,
                         mri_missing_set,
                         mri_missing_set,
                         MRIStepSetStopTime,
                         MRIStepSetFixedStep,
                         MRIStepSetUserData,
                         MRIStepSetErrHandlerFn,
                         MRIStepEvolve,
                         mri_resize,
                         MRIStepReset,
                         MRIStepGetLastStep,
                         mri_missing_get,
                         MRIStepGetCurrentTime,
                         MRIStepGetRootInfo,
                         MRIStepGetNumSteps,
                         mri_missing_count,
                         mri_missing_count,
                         MRIStepGetNumGEvals};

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
  } else if (choice_.method == Method::kMri) {
    slow_mask_ = settings_.slow_terms & kTermAll;
    fast_mask_ = kTermAll & ~slow_mask_;
    slow_h_ = settings_.slow_step;
  }
  api_ = choice_.method == Method::kErk ? &kErkApi : choice_.method == Method::kMri ? &kMriApi : &kArkApi;

  // optional model capabilities fail at setup, not in the first step
  auto require_jacobian_times = [&](TermMask mask, const std::string& key) {
    std::vector<double> v(y_.size(), 0.0), jv(y_.size());
    try {
      system_.jacobian_times(t_, y_.data(), v.data(), mask, jv.data());
    } catch (const std::logic_error& e) {
      throw ConfigError(error_message(key, ": ", e.what()));
    }
  };
  if (implicit()) {
    try {
      system_.jacobian_pattern(implicit_mask_);
      has_preconditioner_ = true;
    } catch (const std::logic_error& e) {
      if (choice_.linear_solver == LinearSolverKind::kKlu)
        throw ConfigError(error_message("key 'integrator.linear_solver' = \"klu\": ", e.what()));
    }
    if (choice_.linear_solver == LinearSolverKind::kSpgmr)
      require_jacobian_times(implicit_mask_, "key 'integrator.linear_solver' = \"spgmr\"");
  }
  if (settings_.stability_bound && (choice_.method == Method::kErk || choice_.method == Method::kMri))
    require_jacobian_times(kSpectralTerms, "key 'integrator.stability_bound' = true");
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
  } else if (choice_.method == Method::kMri) {
    create_fast_stepper(t0);
    create_slow_stepper(t0, y_nv());  // (its coupling, fixed step, handlers and step limit too)
  } else {
    ark_mem_.reset(sun::check_ptr(ARKStepCreate(nullptr, rhs_implicit, t0, y_nv(), ctx_.get()), "ARKStepCreate"));
  }
  sun::check(api_->set_user_data(mem(), this), call("SetUserData").c_str());
  sun::check(api_->set_err_handler(mem(), err_fn, this), call("SetErrHandlerFn").c_str());

  // method tables, loaded by load_table() rather than ERKStepSetTableName/ARKStepSetTableName (workaround a,
  // arkode_tables.cpp)
  if (choice_.method == Method::kErk) {
    const sun::ButcherTable be = load_table(choice_.explicit_table, true);
    sun::check(ERKStepSetTable(mem(), be.get()), "ERKStepSetTable");
    set_stability_bound(mem(), kTermAll, be.get());
  } else if (implicit()) {  // (mri: create_fast_stepper and create_slow_stepper)
    const sun::ButcherTable bi = load_table(choice_.implicit_table, false);
    const sun::ButcherTable be =
        choice_.method == Method::kImex ? load_table(choice_.explicit_table, true) : sun::ButcherTable();
    sun::check(ARKStepSetTables(mem(), bi.get()->q, bi.get()->p, bi.get(), be.get()), "ARKStepSetTables");
  }

  set_tolerances();
  sun::check(api_->set_max_num_steps(mem(), settings_.max_steps), call("SetMaxNumSteps").c_str());
  if (choice_.method == Method::kMri) {
    // the step controls other than the slow step are the fast stepper's (ERKStepSetMaxNumSteps: per inner
    // integration, i.e. per slow stage)
    if (settings_.h_init > 0) sun::check(ERKStepSetInitStep(fast_mem(), settings_.h_init), "ERKStepSetInitStep (fast)");
    if (settings_.h_max > 0) sun::check(ERKStepSetMaxStep(fast_mem(), settings_.h_max), "ERKStepSetMaxStep (fast)");
    sun::check(ERKStepSetMaxNumSteps(fast_mem(), settings_.max_steps), "ERKStepSetMaxNumSteps (fast)");
  } else {
    if (settings_.h_init > 0) sun::check(api_->set_init_step(mem(), settings_.h_init), call("SetInitStep").c_str());
    if (settings_.h_max > 0) sun::check(api_->set_max_step(mem(), settings_.h_max), call("SetMaxStep").c_str());
    if (settings_.fixed_step) sun::check(api_->set_fixed_step(mem(), settings_.dt), call("SetFixedStep").c_str());
  }

  if (implicit()) setup_linear_solver();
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
  if (choice_.method == Method::kMri) {
    // the fast stepper's counters (read from fast_mem(), whatever the mem() handed to read); ARKODE keeps them, and
    // MRIStep's, over Reset and Resize, and the explicit ones have no lazy restarts
    auto fast = [this](int (*f)(void*, long*)) {
      return [this, f](void*) {
        long v = 0;
        f(fast_mem(), &v);
        return v;
      };
    };
    defs.push_back({"fast_steps", fast(ERKStepGetNumSteps)});
    defs.push_back({"fast_attempted_steps", fast(ERKStepGetNumStepAttempts)});
    defs.push_back({"error_test_failures", fast(ERKStepGetNumErrTestFails)});
    defs.push_back({"rhs_evals_slow", [](void* m) {
                      long fse = 0, fsi = 0;
                      MRIStepGetNumRhsEvals(m, &fse, &fsi);
                      return fse;
                    }});
    defs.push_back({"rhs_evals_fast", [this](void*) {
                      long fe = 0;
                      ERKStepGetNumRhsEvals(fast_mem(), &fe);
                      fe += inner_full_rhs_calls_;
                      return fe;
                    }});
  } else {
    defs.push_back({"attempted_steps", get(api_->get_num_step_attempts)});
    defs.push_back({"error_test_failures", get(api_->get_num_err_test_fails)});
  }
  if (choice_.method == Method::kErk) {
    defs.push_back({"rhs_evals_explicit", get(ERKStepGetNumRhsEvals)});
    // same columns as the implicit methods, so tables of runs line up
    for (const char* name : {"rhs_evals_implicit", "jac_evals", "newton_iters", "newton_conv_failures",
                             "lin_setups", "lin_iters"})
      defs.push_back({name, [](void*) { return 0L; }});
  } else if (implicit()) {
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
  if (choice_.method == Method::kMri)  // the fast stepper's error test (MRIStep's slow steps are fixed)
    sun::check(ERKStepSVtolerances(fast_mem(), settings_.rtol, atol.get()), "ERKStepSVtolerances (fast)");
  else
    sun::check(api_->sv_tolerances(mem(), settings_.rtol, atol.get()), call("SVtolerances").c_str());
}

// mri: an ERKStep on the fast terms, its table loaded as for erk (workaround a), wrapped for MRIStep by our own
// MRIStepInnerStepper (create_slow_stepper). Why not ARKStepCreateMRIStepInnerStepper: an explicit ARKStep in 6.4.1
// evaluates every stage of every step, 4 per BS3(2) step, where ERKStep reuses the last stage (FSAL), 3 per step:
// measured on the 2D N = 800 control bed under flow, 4.02 fast evaluations per attempted step against 3.00.
void ArkodeIntegrator::create_fast_stepper(double t0) {
  fast_mem_.reset(sun::check_ptr(ERKStepCreate(rhs_fast, t0, y_nv(), ctx_.get()), "ERKStepCreate (fast)"));
  // its interpolant is never evaluated (each inner integration ends at its stop time, and mri has no root events),
  // and 6.4.1 cannot switch it off: Lagrange's update copies one vector per step where Hermite's copies two
  sun::check(ERKStepSetInterpolantType(fast_mem(), ARK_INTERP_LAGRANGE), "ERKStepSetInterpolantType (fast)");
  sun::check(ERKStepSetUserData(fast_mem(), this), "ERKStepSetUserData (fast)");
  sun::check(ERKStepSetErrHandlerFn(fast_mem(), err_fn, this), "ERKStepSetErrHandlerFn (fast)");
  const sun::ButcherTable be = load_table(choice_.explicit_table, true);
  sun::check(ERKStepSetTable(fast_mem(), be.get()), "ERKStepSetTable (fast)");
  set_stability_bound(fast_mem(), fast_mask_, be.get());
}

// integrator.stability_bound (stability_bound.hpp): the ERKStep's explicit stability function, on its rhs terms
// within kSpectralTerms (MRIStep's forcing of the fast stepper depends on t only)
void ArkodeIntegrator::set_stability_bound(void* erk_mem, TermMask mask, ARKodeButcherTable table) {
  if (!settings_.stability_bound) return;
  step_bound_ = std::make_unique<SpectralStepBound>(system_, mask & kSpectralTerms, real_stability_interval(table));
  sun::check(ERKStepSetStabilityFn(erk_mem, SpectralStepBound::stability_fn, step_bound_.get()),
             "ERKStepSetStabilityFn");
  sun::check(ERKStepSetCFLFraction(erk_mem, SpectralStepBound::kFraction), "ERKStepSetCFLFraction");
  // ARKODE keeps h when the new step is 1–1.5× the current one (default bounds, for implicit methods' matrix reuse):
  // under the cap that would hold a step below it for good once the controller asks for more than the cap
  sun::check(ERKStepSetFixedStepBounds(erk_mem, 1.0, 1.0), "ERKStepSetFixedStepBounds");
}

// mri: MRIStep at (t0, y0) around the fast stepper, through a new MRIStepInnerStepper wrapper (whose forcing vectors
// MRIStep allocates at the size of y0); at the start and after every rebuild, in place of MRIStepResize (SUNDIALS
// 6.4.1 workaround c in the header)
void ArkodeIntegrator::create_slow_stepper(double t0, N_Vector y0) {
  mri_mem_.reset();  // before the wrapper it uses
  MRIStepInnerStepper inner = nullptr;
  sun::check(MRIStepInnerStepper_Create(ctx_.get(), &inner), "MRIStepInnerStepper_Create");
  inner_stepper_.reset(inner);
  sun::check(MRIStepInnerStepper_SetContent(inner, this), "MRIStepInnerStepper_SetContent");
  sun::check(MRIStepInnerStepper_SetEvolveFn(inner, inner_evolve), "MRIStepInnerStepper_SetEvolveFn");
  sun::check(MRIStepInnerStepper_SetFullRhsFn(inner, inner_full_rhs), "MRIStepInnerStepper_SetFullRhsFn");
  sun::check(MRIStepInnerStepper_SetResetFn(inner, inner_reset), "MRIStepInnerStepper_SetResetFn");
  mri_mem_.reset(sun::check_ptr(MRIStepCreate(rhs_slow, nullptr, t0, y0, inner, ctx_.get()), "MRIStepCreate"));
  sun::check(MRIStepSetUserData(mem(), this), "MRIStepSetUserData");
  sun::check(MRIStepSetErrHandlerFn(mem(), err_fn, this), "MRIStepSetErrHandlerFn");
  const sun::MriCoupling coupling = load_coupling(choice_.slow_table);  // (MRIStep keeps a copy)
  sun::check(MRIStepSetCoupling(mem(), coupling.get()), "MRIStepSetCoupling");
  sun::check(MRIStepSetFixedStep(mem(), slow_h_), "MRIStepSetFixedStep");
  sun::check(MRIStepSetMaxNumSteps(mem(), settings_.max_steps), "MRIStepSetMaxNumSteps");
}

// ---- stepping ----

// One step at a time (ARK_ONE_STEP) until t_ ≥ t_check; the stop time t_stop is the only place a step is cut.
void ArkodeIntegrator::advance_past(double t_check, double t_stop) {
  const auto wall_start = std::chrono::steady_clock::now();
  struct WallClock {  // adds the elapsed time even when a failure throws
    double& total;
    std::chrono::steady_clock::time_point start;
    ~WallClock() { total += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  } wall{wall_time_s_, wall_start};

  if (t_stop < t_ || t_stop < t_check)
    throw IntegrationError(
        error_message(call("Evolve"), ": advance_past(", t_check, ", ", t_stop, ") is behind t = ", t_));
  const double t_out = t_stop;
  long steps_this_call = 0;
  while (t_ < t_check) {
    sun::check(api_->set_stop_time(mem(), t_out), call("SetStopTime").c_str());
    ark_message_.clear();
    callback_message_.clear();
    realtype t_ret = t_;
    const int flag = api_->evolve(mem(), t_out, y_nv(), &t_ret, ARK_ONE_STEP);
    lazy_resets_done();
    if (choice_.method == Method::kMri && flag < 0) {
      if (retry_mri_step(flag)) continue;
      fail(call("Evolve"), flag);
    }

    // a recoverable RHS failure at a trial stage, or (adaptive) a step whose error test or Newton iteration failed
    // more often than ARKODE allows in one step: restart from the last accepted state with a smaller step
    const bool step_failed = !settings_.fixed_step && (flag == ARK_ERR_FAILURE || flag == ARK_CONV_FAILURE);
    if (flag == ARK_UNREC_RHSFUNC_ERR || step_failed) {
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
      ++(step_failed ? failure_retries_ : rhs_retries_);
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
    if (choice_.method == Method::kMri && slow_h_ != settings_.slow_step) {  // back from a cut step
      slow_h_ = settings_.slow_step;
      sun::check(MRIStepSetFixedStep(mem(), slow_h_), "MRIStepSetFixedStep");
    }
    after_accepted_step();
    if (settings_.max_steps > 0 && steps_this_call >= settings_.max_steps && t_ < t_check)
      fail(call("Evolve"), ARK_TOO_MUCH_WORK,
           error_message("integrator.max_steps = ", settings_.max_steps, " steps taken without reaching t = ",
                         t_check));
  }
  bank_counters();
  rebase_counters();
}

// mri: a failed slow step (protocol above). Returns false if the failure is not one a smaller step can help.
bool ArkodeIntegrator::retry_mri_step(int flag) {
  int inner_flag = 0;
  MRIStepGetLastInnerStepFlag(mem(), &inner_flag);
  const int f = flag == ARK_INNERSTEP_FAIL ? inner_flag : flag;
  const bool step_failed = f == ARK_ERR_FAILURE || f == ARK_CONV_FAILURE;
  const bool rhs_refused = f == ARK_UNREC_RHSFUNC_ERR || (f == ARK_RHSFUNC_FAIL && last_rhs_status_ > 0);
  if (!step_failed && !rhs_refused) return false;
  if (consecutive_retries_ >= kMaxConsecutiveRetries)
    fail(call("Evolve"), flag, error_message(consecutive_retries_, " consecutive step-size cuts did not help"));
  const double h = 0.25 * slow_h_;
  if (!(h > 8 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::fabs(t_))))
    fail(call("Evolve"), flag, error_message("slow step cut to ", h, " below round-off"));
  realtype h_fast = 0;  // the fast step ERKStep would have tried next
  ERKStepGetCurrentStep(fast_mem(), &h_fast);
  ++consecutive_retries_;
  ++(step_failed ? failure_retries_ : rhs_retries_);
  slow_h_ = h;
  sun::check(MRIStepSetFixedStep(mem(), slow_h_), "MRIStepSetFixedStep");
  restart_at(t_, std::min(0.25 * h_fast, h));
  return true;
}

void ArkodeIntegrator::restart_at(double t, double h_init) {
  bank_counters();  // Reset restarts some counters (e.g. root-function evaluations)
  copy_to_nv(y_nv());
  if (choice_.method == Method::kMri) {
    // h_init is the fast stepper's; MRIStepReset resets it to (t, y) too (inner_reset)
    sun::check(ERKStepSetInitStep(fast_mem(), h_init), "ERKStepSetInitStep (fast)");
    sun::check(MRIStepReset(mem(), t, y_nv()), "MRIStepReset");
  } else {
    sun::check(api_->set_init_step(mem(), h_init), call("SetInitStep").c_str());
    sun::check(api_->reset(mem(), t, y_nv()), call("Reset").c_str());
  }
  rebase_counters();
  expect_lazy_reset(kLazyOnReset);
}

// E14 and the neighbour list between accepted steps. Returns true if ARKODE was restarted at (t_, y_), with
// the initial step h_restart (0: the step ARKODE would have tried next).
bool ArkodeIntegrator::after_accepted_step(double h_restart) {
  const bool history_changed = system_.delete_separated_history(t_, y_.data());
  if (history_changed) ++history_resets_;
  if (maybe_rebuild()) return true;  // Resize restarts from y_
  if (!history_changed) return false;
  restart_at(t_, h_restart > 0 ? h_restart : restart_step());
  return true;
}

double ArkodeIntegrator::restart_step() const {
  // the step ARKODE chose for its next attempt, not the last one: a pair that touches within a step and has
  // separated at its end restarts every step, and a restart at the last step could never grow the step again
  // (an ERK BS3 settle slowed to ~1 time unit per second that way)
  realtype h = 0;
  if (choice_.method == Method::kMri) ERKStepGetCurrentStep(fast_mem(), &h);
  else api_->get_current_step(mem(), &h);
  return h;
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
  // NULL resize function: ARKODE re-clones its internal vectors from y_new and restarts at (t_, y_new); mri: the
  // fast stepper, and a new MRIStep around it (workaround c: MRIStepResize always fails in 6.4.1)
  if (choice_.method == Method::kMri) {
    sun::check(ERKStepResize(fast_mem(), y_new.get(), 1.0, t_, nullptr, nullptr), "ERKStepResize (fast)");
    create_slow_stepper(t_, y_new.get());
  } else {
    sun::check(api_->resize(mem(), y_new.get(), 1.0, t_, nullptr, nullptr), call("Resize").c_str());
  }
  yout_ = std::move(y_new);
  set_tolerances();
  if (implicit()) setup_linear_solver();
  setup_roots();
  rebase_counters();
  expect_lazy_reset(kLazyOnResize);
  ++resizes_;
}

ResumeState ArkodeIntegrator::resume_state() const {
  realtype h_next = 0;
  if (choice_.method == Method::kMri) ERKStepGetCurrentStep(fast_mem(), &h_next);  // (the slow step is fixed)
  else api_->get_current_step(mem(), &h_next);
  return ResumeState{{{"arkode.h_next", h_next}}, {}};
}

void ArkodeIntegrator::fail(const std::string& call_name, int flag, const std::string& extra) {
  realtype h_last = 0, h_try = 0, t_ark = t_;
  api_->get_last_step(mem(), &h_last);
  api_->get_current_time(mem(), &t_ark);
  std::string msg;
  if (choice_.method == Method::kMri) {
    realtype h_fast_last = 0, h_fast_try = 0, t_fast = t_;
    int inner_flag = 0;
    ERKStepGetLastStep(fast_mem(), &h_fast_last);
    ERKStepGetCurrentStep(fast_mem(), &h_fast_try);
    ERKStepGetCurrentTime(fast_mem(), &t_fast);
    MRIStepGetLastInnerStepFlag(mem(), &inner_flag);
    msg = error_message(call_name, " failed with ", sun::ark_flag_name(flag), " (flag ", flag, ") at t = ", t_,
                        " (last accepted; MRIStep at t = ", t_ark, "), slow step H = ", slow_h_,
                        ", last slow step = ", h_last, "; fast stepper at t = ", t_fast, ", last fast step h = ",
                        h_fast_last, ", attempted fast step h = ", h_fast_try, ", last fast flag ",
                        sun::ark_flag_name(inner_flag));
  } else {
    api_->get_current_step(mem(), &h_try);
    msg = error_message(call_name, " failed with ", sun::ark_flag_name(flag), " (flag ", flag, ") at t = ", t_,
                        " (last accepted; ARKODE at t = ", t_ark, "), last step h = ", h_last,
                        ", attempted step h = ", h_try);
  }
  if (!extra.empty()) msg += ": " + extra;
  if (!ark_message_.empty()) msg += "; ARKODE: " + ark_message_;
  if (!callback_message_.empty()) msg += "; " + callback_message_;
  bank_counters();
  rebase_counters();
  throw IntegrationError(msg);
}

// ---- C callbacks ----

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

int ArkodeIntegrator::rhs_slow(realtype t, N_Vector y, N_Vector ydot, void* data) {
  return guarded(data, "rhs_terms (slow part)", [&](ArkodeIntegrator& self) {
    self.last_rhs_status_ = kRhsFatal;  // (if it throws)
    return self.last_rhs_status_ =
               self.system_.rhs_terms(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), self.slow_mask_);
  });
}

int ArkodeIntegrator::rhs_fast(realtype t, N_Vector y, N_Vector ydot, void* data) {
  return guarded(data, "rhs_terms (fast part)", [&](ArkodeIntegrator& self) {
    self.last_rhs_status_ = kRhsFatal;  // (if it throws)
    self.last_rhs_status_ =
        self.system_.rhs_terms(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), self.fast_mask_);
    // inside an inner integration: plus the slow part's polynomial forcing (MRIStep's coupling)
    if (self.last_rhs_status_ == kRhsOk && self.inner_forcing_)
      sun::check(MRIStepInnerStepper_AddForcing(self.inner_stepper_.get(), t, ydot), "MRIStepInnerStepper_AddForcing");
    return self.last_rhs_status_;
  });
}

// The inner stepper's integration of one fast stage from t0 to tout, y in: the stage's start, out: its end. The
// ERKStep restarts at (t0, y) with the step it would have tried next, so that its first stage is evaluated with
// this stage's forcing (its FSAL value carries the previous stage's); then it runs to the stop time tout.
int ArkodeIntegrator::inner_evolve(MRIStepInnerStepper stepper, realtype t0, realtype tout, N_Vector y) {
  void* content = nullptr;
  if (MRIStepInnerStepper_GetContent(stepper, &content) != ARK_SUCCESS) return -1;
  return guarded(content, "the fast stepper's integration", [&](ArkodeIntegrator& self) {
    realtype h = 0;
    ERKStepGetCurrentStep(self.fast_mem(), &h);
    if (h > 0) sun::check(ERKStepSetInitStep(self.fast_mem(), h), "ERKStepSetInitStep (fast)");
    sun::check(ERKStepReset(self.fast_mem(), t0, y), "ERKStepReset (fast)");
    sun::check(ERKStepSetStopTime(self.fast_mem(), tout), "ERKStepSetStopTime (fast)");
    self.inner_forcing_ = true;
    realtype t_reached = t0;
    const int flag = ERKStepEvolve(self.fast_mem(), tout, y, &t_reached, ARK_NORMAL);
    self.inner_forcing_ = false;
    return flag < 0 ? flag : 0;
  });
}

// f = the fast part at (t, y), without forcing (MRIStep's full rhs at the end of a step)
int ArkodeIntegrator::inner_full_rhs(MRIStepInnerStepper stepper, realtype t, N_Vector y, N_Vector f, int /*mode*/) {
  void* content = nullptr;
  if (MRIStepInnerStepper_GetContent(stepper, &content) != ARK_SUCCESS) return -1;
  return guarded(content, "rhs_terms (fast part)", [&](ArkodeIntegrator& self) {
    ++self.inner_full_rhs_calls_;
    self.last_rhs_status_ = kRhsFatal;  // (if it throws)
    self.last_rhs_status_ = self.system_.rhs_terms(t, N_VGetArrayPointer(y), N_VGetArrayPointer(f), self.fast_mask_);
    return self.last_rhs_status_ == kRhsOk ? 0 : -1;
  });
}

int ArkodeIntegrator::inner_reset(MRIStepInnerStepper stepper, realtype t, N_Vector y) {
  void* content = nullptr;
  if (MRIStepInnerStepper_GetContent(stepper, &content) != ARK_SUCCESS) return -1;
  return guarded(content, "ERKStepReset (fast)", [&](ArkodeIntegrator& self) {
    return ERKStepReset(self.fast_mem(), t, y);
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

}  // namespace dem::arkode

namespace dem {

std::unique_ptr<Integrator> make_arkode_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                                   const NeighborSettings& neighbor, double t0,
                                                   std::vector<double> y0) {
  return std::make_unique<arkode::ArkodeIntegrator>(system, settings, neighbor, t0, std::move(y0));
}

}  // namespace dem
