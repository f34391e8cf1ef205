// sundials_handles.hpp — RAII owners for the SUNDIALS 6.4.1 C handles used by the ARKODE adapters, and the
// check() helpers that turn a failed library call into a dem::IntegrationError naming the call.
//
// Every owner is non-copyable and movable (a moved-from owner holds nothing). Destruction order matters
// to ARKODE only in one place: a linear solver or matrix must outlive its attachment to the stepper, so
// the adapter attaches a new solver (ARKStepSetLinearSolver) before it drops the old owner.
//
// Handles: Context (SUNContext), NVector (N_Vector), Matrix (SUNMatrix), LinearSolver (SUNLinearSolver),
// ErkStepMem / ArkStepMem / MriStepMem (void* stepper memory from ERKStepCreate / ARKStepCreate / MRIStepCreate),
// MriInnerStepper (MRIStepInnerStepper), ButcherTable, MriCoupling (MRIStepCoupling). MRIStep's memory must be
// freed before its inner stepper and the inner stepper before the ARKStep memory it wraps.
#pragma once

#include <arkode/arkode_arkstep.h>
#include <arkode/arkode_erkstep.h>
#include <arkode/arkode_mristep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nonlinearsolver.h>

#include <cstdlib>
#include <string>
#include <utility>

#include "errors.hpp"
#include "serial_vector_ops.hpp"

namespace dem::sundials {

/// Unique owner of a C handle T released by Deleter (T is a pointer type; nullptr = empty).
template <typename T, typename Deleter>
class UniqueHandle {
 public:
  UniqueHandle() = default;
  explicit UniqueHandle(T handle) : handle_(handle) {}
  ~UniqueHandle() { reset(); }
  UniqueHandle(const UniqueHandle&) = delete;
  UniqueHandle& operator=(const UniqueHandle&) = delete;
  UniqueHandle(UniqueHandle&& other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}
  UniqueHandle& operator=(UniqueHandle&& other) noexcept {
    if (this != &other) {
      reset();
      handle_ = std::exchange(other.handle_, nullptr);
    }
    return *this;
  }

  T get() const { return handle_; }
  explicit operator bool() const { return handle_ != nullptr; }
  /// Release the current handle (if any) and own `handle` instead.
  void reset(T handle = nullptr) {
    if (handle_ != nullptr) Deleter{}(handle_);
    handle_ = handle;
  }

 private:
  T handle_ = nullptr;
};

struct ContextDeleter {
  void operator()(SUNContext ctx) const { SUNContext_Free(&ctx); }
};
struct NVectorDeleter {
  void operator()(N_Vector v) const { N_VDestroy(v); }
};
struct MatrixDeleter {
  void operator()(SUNMatrix m) const { SUNMatDestroy(m); }
};
struct LinearSolverDeleter {
  void operator()(SUNLinearSolver ls) const { SUNLinSolFree(ls); }
};
struct NonlinearSolverDeleter {
  void operator()(SUNNonlinearSolver s) const { SUNNonlinSolFree(s); }
};
struct ErkStepDeleter {
  void operator()(void* mem) const { ERKStepFree(&mem); }
};
struct ArkStepDeleter {
  void operator()(void* mem) const { ARKStepFree(&mem); }
};
struct MriStepDeleter {
  void operator()(void* mem) const { MRIStepFree(&mem); }
};
struct MriInnerStepperDeleter {
  void operator()(MRIStepInnerStepper s) const { MRIStepInnerStepper_Free(&s); }
};
struct MriCouplingDeleter {
  void operator()(MRIStepCoupling c) const { MRIStepCoupling_Free(c); }
};
struct ButcherTableDeleter {
  void operator()(ARKodeButcherTable b) const { ARKodeButcherTable_Free(b); }
};

using Context = UniqueHandle<SUNContext, ContextDeleter>;
using NVector = UniqueHandle<N_Vector, NVectorDeleter>;
using NonlinearSolver = UniqueHandle<SUNNonlinearSolver, NonlinearSolverDeleter>;
using Matrix = UniqueHandle<SUNMatrix, MatrixDeleter>;
using LinearSolver = UniqueHandle<SUNLinearSolver, LinearSolverDeleter>;
using ErkStepMem = UniqueHandle<void*, ErkStepDeleter>;
using ArkStepMem = UniqueHandle<void*, ArkStepDeleter>;
using MriStepMem = UniqueHandle<void*, MriStepDeleter>;
using MriInnerStepper = UniqueHandle<MRIStepInnerStepper, MriInnerStepperDeleter>;
using ButcherTable = UniqueHandle<ARKodeButcherTable, ButcherTableDeleter>;
using MriCoupling = UniqueHandle<MRIStepCoupling, MriCouplingDeleter>;

/// Name of an ARKODE return flag, e.g. "ARK_ERR_FAILURE" (ERKStep, ARKStep and MRIStep share the flag table).
inline std::string ark_flag_name(long flag) {
  char* name = ARKStepGetReturnFlagName(flag);  // malloc'ed by SUNDIALS
  std::string s = name != nullptr ? name : "unknown flag";
  std::free(name);
  return s;
}

/// Throw IntegrationError if an ARKODE call (ARKStep*, ERKStep*, MRIStep*) returned a negative flag:
///   "ARKStepSetJacFn failed: flag -22 (ARK_ILL_INPUT)".
inline void check(int flag, const char* call) {
  if (flag < 0)
    throw IntegrationError(error_message(call, " failed: flag ", flag, " (", ark_flag_name(flag), ")"));
}

/// Throw IntegrationError if a SUNDIALS module call (SUNLinSol_*, SUNMat*, SUNContext_*) returned nonzero.
inline void check_module(int flag, const char* call) {
  if (flag != 0) throw IntegrationError(error_message(call, " failed: flag ", flag));
}

/// Throw IntegrationError if a constructor-like call returned NULL; otherwise return the handle.
template <typename T>
T check_ptr(T handle, const char* call) {
  if (handle == nullptr) throw IntegrationError(error_message(call, " failed: returned NULL"));
  return handle;
}

/// A new SUNContext (no MPI communicator).
inline Context make_context() {
  SUNContext ctx = nullptr;
  check_module(SUNContext_Create(nullptr, &ctx), "SUNContext_Create");
  return Context(ctx);
}

/// A new serial N_Vector of length n (values uninitialised), with fused operations on (ARKODE's stage sums become
/// one call instead of one N_VLinearSum per term) and the compiled operations of serial_vector_ops.hpp (Debian's
/// library is built without optimisation). Clones, i.e. ARKODE's internal vectors, inherit both.
inline NVector make_serial_vector(sunindextype n, SUNContext ctx) {
  NVector v(check_ptr(N_VNew_Serial(n, ctx), "N_VNew_Serial"));
  check(N_VEnableFusedOps_Serial(v.get(), SUNTRUE), "N_VEnableFusedOps_Serial");
  use_compiled_serial_ops(v.get());
  return v;
}

}  // namespace dem::sundials
