// arkode_roots.cpp — contact events (integrator.root_events): root functions δ_k of every slot, and ending the
// event step at the numerical crossing (protocol item 2 in arkode_integrator.cpp).
#include "arkode_integrator_impl.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dem::arkode {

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

int ArkodeIntegrator::root_fn(realtype t, N_Vector y, realtype* g, void* data) {
  return guarded(data, "root_functions", [&](ArkodeIntegrator& self) {
    return self.system_.root_functions(t, N_VGetArrayPointer(y), g);
  });
}

}  // namespace dem::arkode
