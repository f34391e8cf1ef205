// arkode_integrator_impl.hpp — the ARKODE adapter class, shared by the integrators/arkode_*.cpp files only (not
// part of the interface; make_arkode_integrator() in arkode_integrator.hpp is).
#pragma once

#include <arkode/arkode_arkstep.h>
#include <arkode/arkode_erkstep.h>
#include <arkode/arkode_mristep.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "arkode_tables.hpp"
#include "reduced_klu.hpp"
#include "stability_bound.hpp"
#include "errors.hpp"
#include "integrator.hpp"
#include "sundials_handles.hpp"

namespace dem::arkode {

namespace sun = dem::sundials;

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

/// ERKStep and ARKStep share these calls (same signatures); the adapter goes through one table. MRIStep (mri) has
/// most of them; where it has none (SetInitStep, SetMaxStep, GetCurrentStep, GetNumStepAttempts,
/// GetNumErrTestFails, SVtolerances of its explicit fixed steps) its table holds stubs that fail with ARK_ILL_INPUT,
/// and the adapter calls the fast (inner) ARKStep instead.
struct StepperApi {
  std::string prefix;  ///< "ERKStep", "ARKStep" or "MRIStep", prepended to call names in messages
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

extern const StepperApi kErkApi, kArkApi, kMriApi;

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

  void advance_past(double t_check, double t_stop) override;
  double time() const override { return t_; }
  const std::vector<double>& state() const override { return y_; }
  RunStats stats() const override;
  ResumeState resume_state() const override;

 private:
  // setup pieces (also re-run after a rebuild)
  void create_stepper(double t0);
  void set_tolerances();
  void setup_linear_solver();
  void setup_preconditioner_blocks();
  void setup_reduced_klu();
  sun::Matrix pattern_matrix() const;  ///< a CSC SUNSparseMatrix with pattern_ (the diagonal stored), values 0
  void note_klu_fill() const;
  void create_fast_stepper(double t0);               ///< mri: the inner ARKStep
  void create_slow_stepper(double t0, N_Vector y0);  ///< mri: a new MRIStep (and wrapper) around it
  void set_stability_bound(void* erk_mem, TermMask mask, ARKodeButcherTable table);  ///< integrator.stability_bound
  void setup_roots();
  void enable_roots();
  void step_exactly_to_root(double t_root);
  void integrate_without_roots(double t_from, const std::vector<double>& y_from, double t_to);
  // step protocol
  bool after_accepted_step(double h_restart = 0.0);
  bool maybe_rebuild();
  bool retry_mri_step(int flag);  ///< mri: restart a failed slow step with H/4 if the failure is recoverable
  double restart_step() const;    ///< the step a restart begins with: the next one ARKODE chose (mri: fast)
  void reinitialize_after_rebuild();
  void restart_at(double t, double h_init);
  [[noreturn]] void fail(const std::string& call, int flag, const std::string& extra = "");
  // counters
  void bank_counters();
  void rebase_counters();
  void expect_lazy_reset(unsigned kind);
  void lazy_resets_done();

  void* mem() const { return erk_mem_ ? erk_mem_.get() : mri_mem_ ? mri_mem_.get() : ark_mem_.get(); }
  void* fast_mem() const { return fast_mem_.get(); }  ///< mri: the inner ERKStep (else null)
  bool implicit() const { return choice_.method == Method::kImex || choice_.method == Method::kDirk; }
  std::string call(const char* name) const { return api_->prefix + name; }
  N_Vector y_nv() const { return yout_.get(); }
  void copy_to_nv(N_Vector v) const { std::copy(y_.begin(), y_.end(), N_VGetArrayPointer(v)); }

  // C callbacks (user_data = this)
  template <typename F>
  static int guarded(void* data, const char* what, F&& body) noexcept;
  static int rhs_all(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int rhs_explicit(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int rhs_implicit(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int rhs_slow(realtype t, N_Vector y, N_Vector ydot, void* data);
  static int rhs_fast(realtype t, N_Vector y, N_Vector ydot, void* data);
  // mri: the MRIStepInnerStepper over the ERKStep (create_slow_stepper)
  static int inner_evolve(MRIStepInnerStepper stepper, realtype t0, realtype tout, N_Vector y);
  static int inner_full_rhs(MRIStepInnerStepper stepper, realtype t, N_Vector y, N_Vector f, int mode);
  static int inner_reset(MRIStepInnerStepper stepper, realtype t, N_Vector y);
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
  TermMask slow_mask_ = 0;      ///< mri: terms of the slow part (MRIStep)
  TermMask fast_mask_ = 0;      ///< mri: terms of the fast part (the inner ARKStep)
  bool has_preconditioner_ = false;  ///< spgmr: the model has a Jacobian pattern
  std::unique_ptr<SpectralStepBound> step_bound_;  ///< integrator.stability_bound: the ERKStep's stability function

  // SUNDIALS objects, destroyed in reverse order: stepper memory first, then the linear solver and
  // matrix it used, the context last
  sun::Context ctx_;
  sun::NVector yout_;        ///< ARKODE writes each returned state here; copied to y_ on success only
  sun::Matrix jac_matrix_;   ///< klu: CSC matrix with the current pattern
  sun::LinearSolver linear_solver_;
  sun::NonlinearSolver nonlinear_solver_;  ///< klu_reduced with reused matrices: Newton with a restarted test
  std::unique_ptr<ReducedKlu> reduced_;  ///< klu_reduced, gmres_reduced: the solver behind linear_solver_ (per rebuild)
  sun::ErkStepMem erk_mem_;
  sun::ArkStepMem ark_mem_;
  // mri: the fast ARKStep, its MRIStepInnerStepper wrapper and MRIStep, freed in this reverse order
  sun::ErkStepMem fast_mem_;
  sun::MriInnerStepper inner_stepper_;
  sun::MriStepMem mri_mem_;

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
  double slow_h_ = 0.0;       ///< mri: the fixed slow step set now (settings.slow_step, or a cut one while retrying)
  int last_rhs_status_ = 0;   ///< mri: what the last slow or fast rhs call returned
  bool inner_forcing_ = false;  ///< mri: inside an inner integration, whose rhs carries MRIStep's forcing
  long inner_full_rhs_calls_ = 0;  ///< mri: fast-part evaluations for MRIStep's full rhs (not the ERKStep's own)

  // statistics
  std::vector<Counter> counters_;
  ReducedKluStats reduced_banked_;  ///< klu_reduced, gmres_reduced: the counts of the solvers of earlier rebuilds
  mutable long klu_lu_nnz_max_ = 0;         ///< klu: largest nnz(L + U) seen (SUNLinSol_KLUGetNumeric)
  double history_resets_ = 0;  ///< restarts after deleting the ζ of separated pairs (E14)
  double resizes_ = 0, root_events_ = 0, rhs_retries_ = 0, failure_retries_ = 0, prec_jac_evals_ = 0, wall_time_s_ = 0;

  // messages from the last failed call
  std::string ark_message_;       ///< ARKODE's error text (err_fn)
  std::string callback_message_;  ///< exception caught in a callback
};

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

}  // namespace dem::arkode
