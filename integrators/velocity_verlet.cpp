// velocity_verlet.cpp — SPEC §11 kick–drift–kick on an OdeSystem:
//   1. v += (h/2) a_v, ω += (h/2) a_ω          (dynamic blocks, forces of the previous step)
//   2. x += h v                                 (kinematic block, half-step velocity)
//   3–4. ζ += h u(x_{n+1}, v_{n+½}, ω_{n+½}); project; E13a (or E13b in u); forces at the new state
//        — one fused model call, SecondOrderSystem::advance_history_and_forces() (ode_system.hpp); a system
//        without a history block needs only rhs()
//   5. v += (h/2) a_v, ω += (h/2) a_ω
// The velocity-dependent terms (dashpot, drag, ζ rate) see v_{n+½}: first order in them, as in LAMMPS.
// The neighbour list is rebuilt after step 5 when the model asks for it (or every rebuild_every steps).
// Resuming bit for bit (resume_state): the first kick uses the forces of the previous step, computed with
// v_{n+½} and ζ updated in that step — forces recomputed at the saved state (full-step v, ζ projected again)
// differ at roundoff — and t = t_origin + n·dt is a grid that a resumed run must keep. Both go into the
// checkpoint. The neighbour list is not needed: the trajectory does not depend on when it is rebuilt (slots
// sorted by key, test_invariance).
#include "velocity_verlet.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "errors.hpp"
#include "simd_width.hpp"
#include "verlet_kicks.hpp"

namespace dem {

namespace {

class VelocityVerlet final : public Integrator {
 public:
  VelocityVerlet(OdeSystem& system, const IntegratorSettings& settings, const NeighborSettings& neighbor, double t0,
                 std::vector<double> y0, const ResumeState* resume)
      : system_(system), second_order_(dynamic_cast<SecondOrderSystem*>(&system)),
        discrete_(settings.method == IntegratorMethod::Verlet), dt_(settings.dt),
        rebuild_every_(neighbor.rebuild_every), t_origin_(t0), t_(t0), y_(std::move(y0)) {
    if (!(dt_ > 0) || !std::isfinite(dt_))
      throw ConfigError(error_message("key 'integrator.dt' = ", dt_, ": Verlet needs a step > 0"));
    if (static_cast<Eigen::Index>(y_.size()) != system_.size())
      throw IntegrationError(error_message("Verlet: state has ", y_.size(), " entries, system expects ", system_.size()));
    if (!second_order_ && system_.layout().xi.size > 0)
      throw ConfigError(error_message("integrator.method = \"", method_name(settings.method), "\": the system has ",
                                      system_.layout().xi.size, " history variables but no SecondOrderSystem "
                                      "update for them"));
    stats_.integrator = method_name(settings.method);
    for (const char* c : {"steps", "force_evals", "rebuilds", "wall_time_s"}) stats_.set(c, 0.0);
    a_.resize(y_.size());
    const Eigen::Index v0 = system_.layout().v.offset, n_vw = system_.layout().w.end() - v0;
    if (resume && resume->number("verlet.dt", 0.0) == dt_ && static_cast<Eigen::Index>(resume->data.size()) == n_vw) {
      std::copy(resume->data.begin(), resume->data.end(), a_.begin() + v0);  // the forces of the last step
      t_origin_ = resume->number("verlet.t_origin", t0);
      n_since_origin_ = static_cast<long long>(resume->number("verlet.steps_since_origin", 0.0));
      n_steps_ = static_cast<long long>(resume->number("verlet.steps", 0.0));
    } else {
      forces(0.0);  // forces at the initial state (h = 0: ζ is only projected and, for E13a, clipped)
    }
    good_y_ = y_;
    good_t_ = t_;
  }

  void advance_past(double t_check, double t_stop) override {
    const auto start = std::chrono::steady_clock::now();
    if (t_stop < t_check || t_stop < t_)
      throw IntegrationError(error_message("Verlet: advance_past(", t_check, ", ", t_stop, ") at t = ", t_));
    while (t_ < t_check) {
      const double remaining = t_stop - t_;
      const bool last = remaining <= dt_ * (1.0 + 1e-6);  // never leave a sliver step
      const double t_new = last ? t_stop : t_origin_ + static_cast<double>(n_since_origin_ + 1) * dt_;
      step(t_new - t_, t_new);
      ++n_since_origin_;
      if (last) {  // land exactly on t_stop and count steps from there
        t_origin_ = t_stop;
        n_since_origin_ = 0;
      }
    }
    stats_.add("wall_time_s", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }

  double time() const override { return t_; }
  const std::vector<double>& state() const override { return y_; }
  RunStats stats() const override { return stats_; }
  ResumeState resume_state() const override {
    const StateLayout& l = system_.layout();
    ResumeState r;
    r.numbers = {{"verlet.dt", dt_},
                 {"verlet.t_origin", t_origin_},
                 {"verlet.steps_since_origin", static_cast<double>(n_since_origin_)},
                 {"verlet.steps", static_cast<double>(n_steps_)}};
    r.data.assign(a_.begin() + l.v.offset, a_.begin() + l.w.end());
    return r;
  }

 private:
  void step(double h, double t_new) {
    const StateLayout& l = system_.layout();
    double* y = y_.data();
    const Eigen::Index v0 = l.v.offset, w_end = l.w.end(), nx = l.x.size;
    // finiteness rides on loops that run anyway: a sum is NaN/inf iff some term is (or it overflows ~1e308).
    // Four partial sums (k mod 4) instead of one: a single running sum is a chain of dependent additions, one
    // add latency per state component; the sums only feed the isfinite() test, never the state.
    double s[4] = {0.0, 0.0, 0.0, 0.0};
    const double c = 0.5 * h;
    double* const a = a_.data();
    // (the loops in AVX2 lanes if the CPU has it, verlet_kicks.hpp: the same numbers)
    const bool lanes = simd_width() >= 4;
    // 1. kick; the forces block is cleared as it is read (advance_history_and_forces wants it zero, ode_system.hpp);
    // 2. drift, in the same pass over the translational components (the same operations as two loops)
    double* x = y + l.x.offset;
    double* v = y + v0;
    const Eigen::Index w0 = l.w.offset;  // (= v0 + nx: the spin block follows the velocities)
    if (lanes) {
      verlet_avx2::kick_clear_drift(x, v, a + v0, c, h, nx, s);
      verlet_avx2::kick_clear(y + w0, a + w0, c, w_end - w0);
    } else {
      sum4(nx, s, [&](Eigen::Index k) {
        v[k] += c * a[v0 + k], a[v0 + k] = 0.0;
        return x[k] += h * v[k];
      });
      for (Eigen::Index k = w0; k < w_end; ++k) y[k] += c * a[k], a[k] = 0.0;
    }
    t_ = t_new;
    forces(h);                                                                 // 3–4.
    double* vw = y + v0;
    const double* avw = a + v0;
    if (lanes) verlet_avx2::kick(vw, avw, c, w_end - v0, s);                  // 5. kick
    else sum4(w_end - v0, s, [&](Eigen::Index k) { return avw[k] + (vw[k] += c * avw[k]); });
    stats_.add("steps", 1);
    ++n_steps_;
    if (!std::isfinite((s[0] + s[1]) + (s[2] + s[3]))) fail_non_finite(l);
    // ζ is not in the sum: it only enters through the forces, which are (a non-finite ζ of a slot out of
    // contact is zeroed by the step itself); the xi block is checked with the snapshot below
    if (n_steps_ % 1000 == 0) snapshot(l);
    const bool force = rebuild_every_ > 0 && n_steps_ % rebuild_every_ == 0;
    const RebuildResult r = system_.rebuild(t_, y_, force);  // sees only finite positions
    if (r.rebuilt) {
      stats_.add("rebuilds", 1);
      a_.resize(y_.size());  // the v and w blocks keep their place; the forces stay valid
      snapshot(l);           // good_y_ must have the new layout
    }
  }

  // s[k mod 4] += term(k) for k = 0..n−1 (the tail into s[0]); the sums in locals, so that they stay in registers
  template <class Term>
  static void sum4(Eigen::Index n, double* s, const Term& term) {
    double s0 = s[0], s1 = s[1], s2 = s[2], s3 = s[3];
    Eigen::Index k = 0;
    for (; k + 4 <= n; k += 4) s0 += term(k), s1 += term(k + 1), s2 += term(k + 2), s3 += term(k + 3);
    for (; k < n; ++k) s0 += term(k);
    s[0] = s0, s[1] = s1, s[2] = s2, s[3] = s3;
  }

  // steps 3–4 at (t_, y_) with step h (0: project only); a failed evaluation ends the run at the last healthy state
  void forces(double h) {
    const int status = second_order_ ? second_order_->advance_history_and_forces(t_, h, y_.data(), a_.data(), discrete_)
                                     : system_.rhs(t_, y_.data(), a_.data());
    stats_.add("force_evals", 1);
    if (status == kRhsOk) return;
    auto finite = [](const std::vector<double>& u) {
      return std::all_of(u.begin(), u.end(), [](double v) { return std::isfinite(v); });
    };
    if (status < 0 && !(finite(y_) && finite(a_))) fail_non_finite(system_.layout());  // the usual cause
    const std::string what = error_message("Verlet: the force evaluation at t = ", t_, " returned ", status,
                                           " (", status > 0 ? "recoverable" : "fatal",
                                           "; a fixed step cannot be retried); state reset to the last healthy "
                                           "one, t = ", good_t_);
    if (!good_y_.empty()) y_ = good_y_, t_ = good_t_;
    throw IntegrationError(what);
  }

  // The last healthy state (at most 1000 steps old) is what a failure hands back: copying y every step
  // would cost ~15% of a step, so it is refreshed every 1000 steps and at every rebuild, after a full check.
  void snapshot(const StateLayout& l) {
    for (Eigen::Index k = 0; k < l.size(); ++k)
      if (!std::isfinite(y_[k])) fail_non_finite(l);
    good_y_ = y_;
    good_t_ = t_;
  }

  [[noreturn]] void fail_non_finite(const StateLayout& l) {
    Eigen::Index bad = 0;
    while (bad < l.size() && std::isfinite(y_[bad])) ++bad;
    const std::string where = bad < l.size() ? system_.describe_component(bad) : std::string("forces, or a sum beyond 1e308");
    const std::string what = error_message("Verlet: non-finite state at t = ", t_, " (", where, "), step ", dt_,
                                           "; state reset to the last healthy one, t = ", good_t_);
    y_ = good_y_;  // same size: good_y_ is refreshed at every rebuild
    t_ = good_t_;
    throw IntegrationError(what);
  }

  OdeSystem& system_;
  SecondOrderSystem* second_order_;  ///< null: no history block, forces from rhs()
  bool discrete_;
  double dt_;
  int rebuild_every_;
  double t_origin_;                 ///< t = t_origin + n·dt, so that time does not drift by roundoff
  long long n_since_origin_ = 0;
  long long n_steps_ = 0;
  double t_;
  std::vector<double> y_;
  std::vector<double> a_;           ///< ydot at the current state (forces for the next half kick)
  std::vector<double> good_y_;      ///< last state that passed the health check
  double good_t_ = 0.0;
  RunStats stats_;
};

}  // namespace

std::unique_ptr<Integrator> make_verlet_integrator(OdeSystem& system, const IntegratorSettings& settings,
                                                   const NeighborSettings& neighbor, double t0,
                                                   std::vector<double> y0, const ResumeState* resume) {
  return std::make_unique<VelocityVerlet>(system, settings, neighbor, t0, std::move(y0), resume);
}

}  // namespace dem
