// test_arkode_toy.cpp — the ARKODE adapters (integrators/arkode_integrator.cpp) on toy OdeSystems with
// known solutions, until the DEM model is available.
//
// Toys (all use StateLayout blocks x | v | w | xi):
//   SpringChain   n masses m_i in 2D between two walls, springs k and dashpots c between neighbours and to
//                 the walls, gravity −g ẑ (explicit term). Linear: y' = A y + b, exact y(t) = y* + e^{At}(y0 − y*),
//                 y* = −A⁻¹b (Eigen's matrix exponential; checked against the closed-form damped oscillator
//                 x(t) = x* + e^{−ζω t}(a cos ω_d t + b sin ω_d t) for n = 1).
//   GrowingToy    one undamped oscillator (x, v), a decaying spin w' = −μ w and slots ξ_j' = −λ ξ_j. A forced
//                 rebuild inserts a slot at the front (new size and slot order), ξ_j(t) = ξ_j(t_j) e^{−λ(t−t_j)}.
//   GuardedDecay  y' = −y. Recoverable mode: like the DEM's skin/2 guard, rhs = +1 at any stage state that
//                 moved more than 0.2 from the state of the last rebuild() call (the last accepted step).
//                 Fatal modes: −1 / an exception after t_fail.
//   FallingBall   free fall onto a spring floor (one slot, δ = −z): contact onset t_c = √(2 z0/g), release
//                 after (2π − 2 acos(g/(kR)))/ω; root functions g_0 = δ.
#define BOOST_TEST_MODULE test_arkode_toy
#include <boost/test/unit_test.hpp>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "arkode_integrator.hpp"
#include "arkode_tables.hpp"
#include "config.hpp"
#include "errors.hpp"
#include "integrator.hpp"
#include "ode_system.hpp"
#include "stability_bound.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using dem::test::max_abs_diff;

namespace {

IntegratorSettings settings_for(const std::string& method, double rtol, const std::string& linear_solver = "klu") {
  IntegratorSettings s;
  s.method = dem::method_named(method);
  s.rtol = rtol;
  s.atol_x = s.atol_v = s.atol_w = s.atol_xi = 1e-3 * rtol;
  s.linear_solver = dem::linear_solver_named(linear_solver);
  return s;
}

/// Shared plumbing of the toys: no rebuilds unless overridden, no Verlet hook.
class ToyBase : public OdeSystem {
 public:
  Eigen::Index size() const override { return layout_.size(); }
  const StateLayout& layout() const override { return layout_; }
  std::uint64_t topology_version() const override { return topology_; }
  RebuildResult rebuild(double, std::vector<double>& y, bool) override {
    const auto n = static_cast<Eigen::Index>(y.size());
    return {false, n, n};
  }
  std::string describe_component(Eigen::Index k) const override { return "component " + std::to_string(k); }
  /// Jv of a linear rhs: f_mask(v) without the constant terms.
  int jacobian_times(double t, const double*, const double* v, TermMask mask, double* jv) override {
    return rhs_terms(t, v, jv, mask & ~constant_terms_);
  }

 protected:
  StateLayout layout_;
  std::uint64_t topology_ = 0;
  TermMask constant_terms_ = kTermGravity;
};

// ---------------------------------------------------------------------------------------------------------
// SpringChain
// ---------------------------------------------------------------------------------------------------------
class SpringChain : public ToyBase {
 public:
  SpringChain(int n, double k, double c, double g, double mass_step = 0.0) : n_(n), k_(k), c_(c), g_(g) {
    layout_ = StateLayout::make(2, n, 0, false);
    for (int i = 0; i < n; ++i) mass_.push_back(1.0 + mass_step * i);
    build_pattern();
  }

  std::vector<double> initial_state() const {
    std::vector<double> y(static_cast<std::size_t>(size()), 0.0);
    for (int i = 0; i < n_; ++i) {
      y[static_cast<std::size_t>(xi(i, 0))] = 0.1 * (i + 1);
      y[static_cast<std::size_t>(xi(i, 1))] = -0.05 * i;
      y[static_cast<std::size_t>(vi(i, 0))] = 0.2;
    }
    return y;
  }

  int rhs_terms(double, const double* y, double* ydot, TermMask mask) override {
    std::fill(ydot, ydot + size(), 0.0);
    for (int i = 0; i < n_; ++i)
      for (int d = 0; d < 2; ++d) {
        if (mask & kTermKinematics) ydot[xi(i, d)] = y[vi(i, d)];
        double f = 0;
        for (int j : {i - 1, i + 1}) {  // neighbours; outside the chain = wall at rest at 0
          const double xj = (j >= 0 && j < n_) ? y[xi(j, d)] : 0.0;
          const double vj = (j >= 0 && j < n_) ? y[vi(j, d)] : 0.0;
          if (mask & kTermNormalSpring) f -= k_ * (y[xi(i, d)] - xj);
          if (mask & kTermNormalDashpot) f -= c_ * (y[vi(i, d)] - vj);
        }
        if ((mask & kTermGravity) && d == 1) f -= mass_[static_cast<std::size_t>(i)] * g_;
        ydot[vi(i, d)] += f / mass_[static_cast<std::size_t>(i)];
      }
    ++rhs_calls_;
    return kRhsOk;
  }

  const CscPattern& jacobian_pattern(TermMask) override { return pattern_; }

  int jacobian_values(double, const double*, TermMask mask, double* values) override {
    // rows of each column: own x (col x: diagonal; col v: kinematics), then v of i−1, i, i+1
    std::int64_t nz = 0;
    for (int col_block = 0; col_block < 2; ++col_block)
      for (int i = 0; i < n_; ++i)
        for (int d = 0; d < 2; ++d) {
          const bool is_v = col_block == 1;
          values[nz++] = (is_v && (mask & kTermKinematics)) ? 1.0 : 0.0;
          for (int r = i - 1; r <= i + 1; ++r) {
            if (r < 0 || r >= n_) continue;
            const double coef = is_v ? ((mask & kTermNormalDashpot) ? c_ : 0.0) : ((mask & kTermNormalSpring) ? k_ : 0.0);
            const double kij = r == i ? -2.0 * coef : coef;  // ∂(−Σ k (x_i − x_j))/∂x
            values[nz++] = kij / mass_[static_cast<std::size_t>(r)];
          }
        }
    return kRhsOk;
  }

  /// Exact state at t from (t0 = 0, y0).
  std::vector<double> exact(const std::vector<double>& y0, double t) {
    const Eigen::Index n = size();
    Eigen::MatrixXd a(n, n);
    Eigen::VectorXd b(n), e(n), col(n);
    std::vector<double> zero(static_cast<std::size_t>(n), 0.0), unit(zero), out(zero);
    rhs_terms(0, zero.data(), out.data(), kTermAll);
    b = Eigen::Map<Eigen::VectorXd>(out.data(), n);
    for (Eigen::Index j = 0; j < n; ++j) {
      unit.assign(static_cast<std::size_t>(n), 0.0);
      unit[static_cast<std::size_t>(j)] = 1.0;
      rhs_terms(0, unit.data(), out.data(), kTermAll & ~kTermGravity);
      a.col(j) = Eigen::Map<Eigen::VectorXd>(out.data(), n);
    }
    const Eigen::VectorXd y_star = -a.fullPivLu().solve(b);
    const Eigen::VectorXd y0v = Eigen::Map<const Eigen::VectorXd>(y0.data(), n);
    const Eigen::VectorXd yt = y_star + (a * t).exp() * (y0v - y_star);
    return std::vector<double>(yt.data(), yt.data() + n);
  }

  long rhs_calls() const { return rhs_calls_; }

 private:
  Eigen::Index xi(int i, int d) const { return layout_.x.offset + 2 * i + d; }
  Eigen::Index vi(int i, int d) const { return layout_.v.offset + 2 * i + d; }

  void build_pattern() {
    pattern_.n = size();
    pattern_.col_ptr = {0};
    for (int col_block = 0; col_block < 2; ++col_block)
      for (int i = 0; i < n_; ++i)
        for (int d = 0; d < 2; ++d) {
          pattern_.row_idx.push_back(xi(i, d));  // x rows precede v rows: sorted
          for (int r = i - 1; r <= i + 1; ++r)
            if (r >= 0 && r < n_) pattern_.row_idx.push_back(vi(r, d));
          pattern_.col_ptr.push_back(static_cast<std::int64_t>(pattern_.row_idx.size()));
        }
  }

  int n_;
  double k_, c_, g_;
  std::vector<double> mass_;
  CscPattern pattern_;
  long rhs_calls_ = 0;
};

// ---------------------------------------------------------------------------------------------------------
// GrowingToy: rebuilds (when forced) insert a slot at the front of xi
// ---------------------------------------------------------------------------------------------------------
class GrowingToy : public ToyBase {
 public:
  static constexpr double kOmega = 2.0, kMu = 0.7, kLambda = 1.3;
  struct Slot {
    double t0, a0, a1;  ///< creation time and ξ at creation
  };

  GrowingToy(int max_slots) : max_slots_(max_slots) {
    slots_.push_back({0.0, 1.0, -0.5});
    relayout();
  }

  std::vector<double> initial_state() const {
    std::vector<double> y(static_cast<std::size_t>(size()), 0.0);
    y[0] = 1.0;   // x
    y[1] = 0.0;
    y[2] = 0.0;   // v
    y[3] = 0.5;
    y[4] = 2.0;   // w
    y[5] = slots_[0].a0;
    y[6] = slots_[0].a1;
    return y;
  }

  int rhs_terms(double, const double* y, double* ydot, TermMask mask) override {
    std::fill(ydot, ydot + size(), 0.0);
    for (int d = 0; d < 2; ++d) {
      if (mask & kTermKinematics) ydot[layout_.x.offset + d] = y[layout_.v.offset + d];
      if (mask & kTermNormalSpring) ydot[layout_.v.offset + d] = -kOmega * kOmega * y[layout_.x.offset + d];
    }
    if (mask & kTermDragLinear) ydot[layout_.w.offset] = -kMu * y[layout_.w.offset];
    if (mask & kTermTangential)
      for (Eigen::Index i = layout_.xi.offset; i < layout_.xi.end(); ++i) ydot[i] = -kLambda * y[i];
    return kRhsOk;
  }

  const CscPattern& jacobian_pattern(TermMask) override { return pattern_; }

  int jacobian_values(double, const double*, TermMask mask, double* values) override {
    std::int64_t nz = 0;
    const Eigen::Index n = size();
    for (Eigen::Index col = 0; col < n; ++col) {
      if (col < 2) {  // x_d: diagonal, then v_d row (spring)
        values[nz++] = 0.0;
        values[nz++] = (mask & kTermNormalSpring) ? -kOmega * kOmega : 0.0;
      } else if (col < 4) {  // v_d: x_d row (kinematics), then diagonal
        values[nz++] = (mask & kTermKinematics) ? 1.0 : 0.0;
        values[nz++] = 0.0;
      } else if (col == 4) {
        values[nz++] = (mask & kTermDragLinear) ? -kMu : 0.0;
      } else {
        values[nz++] = (mask & kTermTangential) ? -kLambda : 0.0;
      }
    }
    return kRhsOk;
  }

  RebuildResult rebuild(double t, std::vector<double>& y, bool force) override {
    const auto old_size = static_cast<Eigen::Index>(y.size());
    if (!force) return {false, old_size, old_size};
    rebuild_times_.push_back(t);
    std::vector<double> xi_old(y.begin() + layout_.xi.offset, y.end());
    if (static_cast<int>(slots_.size()) < max_slots_) {
      // new slot at the front: the old slots move back by one
      const Slot s{t, 0.3 + 0.1 * static_cast<double>(slots_.size()), 1.0};
      slots_.insert(slots_.begin(), s);
      xi_old.insert(xi_old.begin(), {s.a0, s.a1});
    } else {
      // same size, reversed slot order
      std::reverse(slots_.begin(), slots_.end());
      std::vector<double> r;
      for (std::size_t j = xi_old.size() / 2; j-- > 0;) r.insert(r.end(), {xi_old[2 * j], xi_old[2 * j + 1]});
      xi_old = r;
    }
    relayout();
    y.resize(static_cast<std::size_t>(layout_.xi.offset));
    y.insert(y.end(), xi_old.begin(), xi_old.end());
    ++topology_;
    return {true, old_size, static_cast<Eigen::Index>(y.size())};
  }

  std::vector<double> exact(double t) const {
    std::vector<double> y(static_cast<std::size_t>(size()));
    y[0] = std::cos(kOmega * t);
    y[1] = 0.5 / kOmega * std::sin(kOmega * t);
    y[2] = -kOmega * std::sin(kOmega * t);
    y[3] = 0.5 * std::cos(kOmega * t);
    y[4] = 2.0 * std::exp(-kMu * t);
    for (std::size_t j = 0; j < slots_.size(); ++j) {
      const double f = std::exp(-kLambda * (t - slots_[j].t0));
      y[5 + 2 * j] = slots_[j].a0 * f;
      y[6 + 2 * j] = slots_[j].a1 * f;
    }
    return y;
  }

  const std::vector<double>& rebuild_times() const { return rebuild_times_; }

 private:
  void relayout() {
    layout_ = StateLayout::make(2, 1, static_cast<Eigen::Index>(slots_.size()), true);
    pattern_ = CscPattern{};
    pattern_.n = size();
    pattern_.col_ptr = {0};
    for (Eigen::Index col = 0; col < size(); ++col) {
      if (col < 2) {
        pattern_.row_idx.insert(pattern_.row_idx.end(), {col, col + 2});
      } else if (col < 4) {
        pattern_.row_idx.insert(pattern_.row_idx.end(), {col - 2, col});
      } else {
        pattern_.row_idx.push_back(col);
      }
      pattern_.col_ptr.push_back(static_cast<std::int64_t>(pattern_.row_idx.size()));
    }
  }

  int max_slots_;
  std::vector<Slot> slots_;
  CscPattern pattern_;
  std::vector<double> rebuild_times_;
};

// ---------------------------------------------------------------------------------------------------------
// GuardedDecay: y' = −y, with failure modes
// ---------------------------------------------------------------------------------------------------------
class GuardedDecay : public ToyBase {
 public:
  enum class Mode { kRecoverableFarFromLastStep, kFatalAfter, kThrowAfter };
  static constexpr double kMaxMove = 0.2;
  /// guarded: the terms whose evaluation applies the recoverable guard (all by default)
  GuardedDecay(Mode mode, double t_fail = 0.5, TermMask guarded = kTermAll)
      : mode_(mode), t_fail_(t_fail), guarded_(guarded) {
    layout_ = StateLayout::make(1, 1, 0, false);  // x, v: one component each
    constant_terms_ = 0;
    pattern_.n = 2;
    pattern_.col_ptr = {0, 1, 2};
    pattern_.row_idx = {0, 1};
  }

  int rhs_terms(double t, const double* y, double* ydot, TermMask mask) override {
    if (mode_ == Mode::kRecoverableFarFromLastStep && (mask & guarded_) &&
        (std::fabs(y[0] - ref_[0]) > kMaxMove || std::fabs(y[1] - ref_[1]) > kMaxMove)) {
      ++recoverable_returns_;
      return kRhsRecoverable;
    }
    if (mode_ == Mode::kFatalAfter && t > t_fail_) return kRhsFatal;
    if (mode_ == Mode::kThrowAfter && t > t_fail_) throw std::runtime_error("boom from the toy rhs");
    ydot[0] = (mask & kTermKinematics) ? -y[0] : 0.0;
    ydot[1] = (mask & kTermDragLinear) ? -y[1] : 0.0;
    return kRhsOk;
  }
  const CscPattern& jacobian_pattern(TermMask) override { return pattern_; }
  int jacobian_times(double, const double*, const double* v, TermMask mask, double* jv) override {
    jv[0] = (mask & kTermKinematics) ? -v[0] : 0.0;
    jv[1] = (mask & kTermDragLinear) ? -v[1] : 0.0;
    return kRhsOk;
  }
  int jacobian_values(double, const double*, TermMask mask, double* values) override {
    values[0] = (mask & kTermKinematics) ? -1.0 : 0.0;
    values[1] = (mask & kTermDragLinear) ? -1.0 : 0.0;
    return kRhsOk;
  }
  RebuildResult rebuild(double, std::vector<double>& y, bool) override {
    ref_ = y;  // the guard's reference moves only between accepted steps: rhs stays pure within a step
    return {false, 2, 2};
  }
  static std::vector<double> exact(double t) { return {std::exp(-t), std::exp(-t)}; }
  long recoverable_returns() const { return recoverable_returns_; }

 private:
  Mode mode_;
  double t_fail_;
  TermMask guarded_;
  std::vector<double> ref_{1.0, 1.0};  ///< state at the last rebuild (initial state at first)
  CscPattern pattern_;
  long recoverable_returns_ = 0;
};

// ---------------------------------------------------------------------------------------------------------
// RateJump: x' = 0 before t_jump, 1 after (v' = 0). A first step much longer than the distance to the jump fails
// the error test until it ends short of the jump: more failures than ARKODE allows in one step (7) when the step
// is ~1e8 times that distance.
// ---------------------------------------------------------------------------------------------------------
class RateJump : public ToyBase {
 public:
  explicit RateJump(double t_jump) : t_jump_(t_jump) {
    layout_ = StateLayout::make(1, 1, 0, false);
    pattern_.n = 2;
    pattern_.col_ptr = {0, 0, 0};
  }
  int rhs_terms(double t, const double*, double* ydot, TermMask mask) override {
    ydot[0] = (mask & kTermKinematics) && t > t_jump_ ? 1.0 : 0.0;
    ydot[1] = 0.0;
    return kRhsOk;
  }
  const CscPattern& jacobian_pattern(TermMask) override { return pattern_; }
  int jacobian_values(double, const double*, TermMask, double*) override { return kRhsOk; }

 private:
  double t_jump_;
  CscPattern pattern_;
};

// ---------------------------------------------------------------------------------------------------------
// FallingBall: free fall onto a spring floor, contact δ = −z as a root function
// ---------------------------------------------------------------------------------------------------------
class FallingBall : public ToyBase {
 public:
  static constexpr double kG = 1.0, kK = 100.0, kZ0 = 1.0;
  FallingBall() {
    layout_ = StateLayout::make(2, 1, 1, false);  // x = (x, z), v = (vx, vz); one slot, no ξ
    pattern_.n = 4;
    pattern_.col_ptr = {0, 1, 3, 5, 7};
    pattern_.row_idx = {0, 1, 3, 0, 2, 1, 3};
  }
  std::vector<double> initial_state() const { return {0.0, kZ0, 0.25, 0.0}; }

  int rhs_terms(double, const double* y, double* ydot, TermMask mask) override {
    ydot[0] = (mask & kTermKinematics) ? y[2] : 0.0;
    ydot[1] = (mask & kTermKinematics) ? y[3] : 0.0;
    ydot[2] = 0.0;
    ydot[3] = 0.0;
    if ((mask & kTermNormalSpring) && y[1] < 0.0) ydot[3] -= kK * y[1];
    if (mask & kTermGravity) ydot[3] -= kG;
    return kRhsOk;
  }
  const CscPattern& jacobian_pattern(TermMask) override { return pattern_; }
  int jacobian_values(double, const double* y, TermMask mask, double* values) override {
    std::fill(values, values + 7, 0.0);
    values[2] = ((mask & kTermNormalSpring) && y[1] < 0.0) ? -kK : 0.0;  // (vz, z)
    values[3] = (mask & kTermKinematics) ? 1.0 : 0.0;                    // (x, vx)
    values[5] = (mask & kTermKinematics) ? 1.0 : 0.0;                    // (z, vz)
    return kRhsOk;
  }
  int jacobian_times(double, const double* y, const double* v, TermMask mask, double* jv) override {
    jv[0] = (mask & kTermKinematics) ? v[2] : 0.0;
    jv[1] = (mask & kTermKinematics) ? v[3] : 0.0;
    jv[2] = 0.0;
    jv[3] = ((mask & kTermNormalSpring) && y[1] < 0.0) ? -kK * v[1] : 0.0;
    return kRhsOk;
  }
  int n_root_functions() const override { return 1; }
  int root_functions(double, const double* y, double* g) override {
    g[0] = -y[1];
    return kRhsOk;
  }
  RebuildResult rebuild(double t, std::vector<double>& y, bool) override {
    rebuild_calls_.push_back(t);
    const auto n = static_cast<Eigen::Index>(y.size());
    return {false, n, n};
  }

  static double t_contact() { return std::sqrt(2 * kZ0 / kG); }
  static double omega() { return std::sqrt(kK); }
  static double t_release() {
    const double a = kG / kK, b = -std::sqrt(2 * kG * kZ0) / omega(), r = std::hypot(a, b);
    return t_contact() + (2 * M_PI - 2 * std::acos(kG / (kK * r))) / omega();
  }
  /// Exact (z, vz) at t for t < t_release + flight time.
  static std::pair<double, double> exact_z(double t) {
    const double tc = t_contact(), vc = -std::sqrt(2 * kG * kZ0), w = omega();
    if (t <= tc) return {kZ0 - 0.5 * kG * t * t, -kG * t};
    const double tr = t_release();
    if (t <= tr) {
      const double s = t - tc, a = kG / kK, b = vc / w;
      return {-kG / kK + a * std::cos(w * s) + b * std::sin(w * s), -a * w * std::sin(w * s) + b * w * std::cos(w * s)};
    }
    const double s = t - tr;
    return {-vc * s - 0.5 * kG * s * s, -vc - kG * s};
  }
  const std::vector<double>& rebuild_calls() const { return rebuild_calls_; }

 private:
  CscPattern pattern_;
  std::vector<double> rebuild_calls_;
};

/// A model without Jacobian (explicit only).
class NoJacobian : public ToyBase {
 public:
  NoJacobian() { layout_ = StateLayout::make(1, 1, 0, false); }
  int rhs_terms(double, const double* y, double* ydot, TermMask) override {
    ydot[0] = y[1];
    ydot[1] = -y[0];
    return kRhsOk;
  }
  int jacobian_times(double, const double*, const double*, TermMask, double*) override {
    throw std::logic_error("this OdeSystem has no Jacobian-vector product");
  }
};

/// Run a fresh integrator from (0, y0) to t_end, returning the final state.
std::vector<double> run(OdeSystem& sys, const IntegratorSettings& s, std::vector<double> y0, double t_end,
                        RunStats* stats = nullptr, const NeighborSettings& nb = NeighborSettings{}) {
  auto integ = make_integrator(sys, s, nb, 0.0, std::move(y0));
  integ->advance_to(t_end);
  BOOST_TEST(integ->time() == t_end, tt::tolerance(1e-14));
  if (stats) *stats = integ->stats();
  return integ->state();
}

double fitted_order(const std::vector<double>& h, const std::vector<double>& err) {
  // least-squares slope of log err against log h
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(h.size());
  for (std::size_t i = 0; i < h.size(); ++i) {
    const double x = std::log(h[i]), y = std::log(err[i]);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------

BOOST_AUTO_TEST_CASE(reference_solution_matches_closed_form_oscillator) {
  // n = 1: m x'' = −2k x − 2c x' − m g (z) → ω0² = 2k, 2ζω0 = 2c; the x component has no gravity
  const double k = 2.0, c = 0.3;
  SpringChain chain(1, k, c, 1.0);
  const std::vector<double> y0 = chain.initial_state();
  const double w0 = std::sqrt(2 * k), zeta = c / w0, wd = w0 * std::sqrt(1 - zeta * zeta), t = 1.7;
  const double x0 = y0[0], v0 = y0[2];
  const double x_exact = std::exp(-zeta * w0 * t) * (x0 * std::cos(wd * t) + (v0 + zeta * w0 * x0) / wd * std::sin(wd * t));
  BOOST_TEST(chain.exact(y0, t)[0] == x_exact, tt::tolerance(1e-12));
}

BOOST_AUTO_TEST_CASE(error_scales_with_rtol) {
  // moderately stiff chain: ω up to ≈ 2√(k/m) ≈ 20; error at t = 2 vs e^{At}
  SpringChain chain(4, 100.0, 1.0, 1.0, 0.3);
  const std::vector<double> y0 = chain.initial_state();
  const double t_end = 2.0;
  const std::vector<double> ref = chain.exact(y0, t_end);
  struct Case {
    std::string method, ls;
  };
  for (const Case& c : {Case{"erk", "klu"}, Case{"imex", "klu"}, Case{"dirk", "klu"}, Case{"imex", "spgmr"}}) {
    BOOST_TEST_CONTEXT("method " << c.method << "/" << c.ls) {
      std::vector<double> errs;
      for (double rtol : {1e-5, 1e-7, 1e-9}) {
        const double e = max_abs_diff(run(chain, settings_for(c.method, rtol, c.ls), y0, t_end), ref);
        BOOST_TEST_MESSAGE(c.method << "/" << c.ls << " rtol " << rtol << " error " << e);
        errs.push_back(e);
        // tolerance proportionality is loose in ARKODE: allow two decades above rtol (state of order 1)
        BOOST_TEST(e < 100 * rtol);
      }
      // each 100× tighter rtol gains at least 10× (slope ≥ 1/2 in log–log)
      BOOST_TEST(errs[1] < errs[0] / 10);
      BOOST_TEST(errs[2] < errs[1] / 10);
    }
  }
}

BOOST_AUTO_TEST_CASE(erk_tables_observed_order_fixed_step) {
  // smooth, non-stiff oscillator (ω0 = 1, ζ = 0.05) over t = 8; step sizes per table keep the error
  // above round-off (≈ 1e-13) and in the asymptotic range
  SpringChain chain(1, 0.5, 0.05, 1.0);
  const std::vector<double> y0 = chain.initial_state();
  const double t_end = 8.0;
  const std::vector<double> ref = chain.exact(y0, t_end);
  struct Case {
    const char* table;
    double order;
    std::vector<int> n_steps;
  };
  const std::vector<Case> cases = {
      {"ARKODE_HEUN_EULER_2_1_2", 2, {200, 283, 400, 566, 800}},
      {"ARKODE_BOGACKI_SHAMPINE_4_2_3", 3, {80, 113, 160, 226, 320}},
      {"DEMARK_DAMPED_5_2_3", 3, {80, 113, 160, 226, 320}},
      {"ARKODE_ARK436L2SA_ERK_6_3_4", 4, {40, 57, 80, 113, 160}},
      {"ARKODE_CASH_KARP_6_4_5", 5, {20, 28, 40, 57, 80}},
      {"ARKODE_DORMAND_PRINCE_7_4_5", 5, {20, 28, 40, 57, 80}},
      {"ARKODE_VERNER_8_5_6", 6, {16, 20, 25, 32, 40}},
      {"ARKODE_FEHLBERG_13_7_8", 8, {8, 10, 12, 14, 16}},
  };
  for (const Case& c : cases) {
    BOOST_TEST_CONTEXT("table " << c.table) {
      std::vector<double> hs, errs;
      for (int n : c.n_steps) {
        IntegratorSettings s = settings_for("erk", 1e-6);
        s.table = c.table;
        s.fixed_step = true;
        s.dt = t_end / n;
        RunStats st;
        errs.push_back(max_abs_diff(run(chain, s, y0, t_end, &st), ref));
        hs.push_back(s.dt);
        BOOST_TEST(std::fabs(st.get("steps") - n) <= 1);  // tstop may add a round-off step
      }
      const double p = fitted_order(hs, errs);
      BOOST_TEST_MESSAGE(c.table << ": errors " << errs.front() << " … " << errs.back() << ", order " << p);
      BOOST_TEST(std::fabs(p - c.order) <= 0.5, c.table << " fitted order " << p << " vs " << c.order);
    }
  }
}

BOOST_AUTO_TEST_CASE(damped_table_coefficients) {
  // DEMARK_DAMPED_5_2_3 (arkode_tables.cpp): ARKODE's own order check (q = 3, embedding p = 2), FSAL, R(z)'s z⁴
  // coefficient b·A²c = 1/50, and the embedding's one order-3 defect b̂·Ac = 1/6 − 1/48 with b̂·c² = 1/3 exact
  const dem::sundials::ButcherTable table = dem::arkode::load_table("DEMARK_DAMPED_5_2_3", true);
  ARKodeButcherTable t = table.get();
  int q = 0, p = 0;
  ARKodeButcherTable_CheckOrder(t, &q, &p, nullptr);
  BOOST_TEST(q == 3);
  BOOST_TEST(p == 2);
  BOOST_TEST(t->stages == 5);
  const int s = t->stages;
  std::vector<double> ac(s, 0.0), a2c(s, 0.0);
  for (int i = 0; i < s; ++i)
    for (int j = 0; j < s; ++j) ac[i] += t->A[i][j] * t->c[j];
  for (int i = 0; i < s; ++i)
    for (int j = 0; j < s; ++j) a2c[i] += t->A[i][j] * ac[j];
  double b_a2c = 0, d_ac = 0, d_c2 = 0;
  for (int i = 0; i < s; ++i) {
    BOOST_TEST(t->A[s - 1][i] == t->b[i]);  // FSAL: the last stage is the solution
    b_a2c += t->b[i] * a2c[i], d_ac += t->d[i] * ac[i], d_c2 += t->d[i] * t->c[i] * t->c[i];
  }
  BOOST_TEST(t->c[s - 1] == 1.0);
  BOOST_TEST(b_a2c == 1.0 / 50, tt::tolerance(1e-15));
  BOOST_TEST(d_ac == 1.0 / 6 - 1.0 / 48, tt::tolerance(1e-15));
  BOOST_TEST(d_c2 == 1.0 / 3, tt::tolerance(1e-15));
}

BOOST_AUTO_TEST_CASE(erk_stability_interval_on_the_negative_real_axis) {
  // one grain between two dashpots (SpringChain of one mass, no spring, no gravity): v' = −2c v, an eigenvalue
  // λ = −2 on the negative real axis, as the overdamped contact modes of a bed. 30 fixed steps with hλ just inside
  // and just outside each table's interval: |R(hλ)|³⁰ decays or grows by orders of magnitude. R(z) = 1 + z + z²/2
  // + z³/6 + z⁴/50 for DEMARK_DAMPED_5_2_3 (interval 5.42: R(−5.3) = 0.71, R(−5.6) = 1.48), without the z⁴ term
  // for BOGACKI_SHAMPINE_4_2_3 (interval 2.51: R(−2.4) = −0.82, R(−2.6) = −1.15). Both are FSAL: 4 and 3
  // evaluations per step, and one at the start.
  SpringChain grain(1, 0.0, 1.0, 0.0);
  const std::vector<double> y0 = grain.initial_state();
  struct Case {
    const char* table;
    double h_lambda;
    bool stable;
    int evals_per_step;
  };
  for (const Case& c : {Case{"DEMARK_DAMPED_5_2_3", -5.3, true, 4}, Case{"DEMARK_DAMPED_5_2_3", -5.6, false, 4},
                        Case{"ARKODE_BOGACKI_SHAMPINE_4_2_3", -2.4, true, 3},
                        Case{"ARKODE_BOGACKI_SHAMPINE_4_2_3", -2.6, false, 3}}) {
    BOOST_TEST_CONTEXT("table " << c.table << ", hλ = " << c.h_lambda) {
      IntegratorSettings s = settings_for("erk", 1e-6);
      s.table = c.table;
      s.fixed_step = true;
      s.dt = c.h_lambda / -2.0;
      RunStats st;
      const std::vector<double> y = run(grain, s, y0, 30 * s.dt, &st);
      const double speed = std::fabs(y[2]);  // v_x (x components first); |v_x(0)| = 0.2
      if (c.stable) {
        BOOST_TEST(speed < 0.2 * 1e-2);  // measured: 7.9e-6 and 6.0e-4
      } else {
        BOOST_TEST(speed > 0.2 * 1e1);  // measured: 2.5e4 and 13
      }
      BOOST_TEST(st.get("steps") == 30);
      BOOST_TEST(st.get("rhs_evals_explicit") == 30 * c.evals_per_step + 1);
    }
  }
}

BOOST_AUTO_TEST_CASE(real_stability_intervals_of_the_tables) {
  // the first s > 0 with |R(−s)| = 1, the roots of R(−s) = ±1 by numpy: R = 1 + z + z²/2 (Heun–Euler), + z³/6
  // (BS3), + z⁴/50 (DEMARK_DAMPED_5_2_3)
  struct Case {
    const char* table;
    double interval;
  };
  for (const Case& c : {Case{"ARKODE_HEUN_EULER_2_1_2", 2.0}, Case{"ARKODE_BOGACKI_SHAMPINE_4_2_3", 2.5127453266183313},
                        Case{"DEMARK_DAMPED_5_2_3", 5.423647145691733}}) {
    const dem::sundials::ButcherTable t = dem::arkode::load_table(c.table, true);
    BOOST_TEST(dem::arkode::real_stability_interval(t.get()) == c.interval, tt::tolerance(1e-12));
  }
}

/// The overdamped chain's fastest mode (SpringChain, unit masses, walls at both ends): per axis M x'' = −kLx − cLẋ
/// with L = tridiag(−1, 2, −1), so each eigenvalue μ = 2 − 2cos(jπ/(n+1)) of L gives λ² + cμλ + kμ = 0, and
/// ρ = (cμ + √(c²μ² − 4kμ))/2 at the largest μ.
static double chain_spectral_radius(int n, double k, double c) {
  const double mu = 2.0 - 2.0 * std::cos(n * M_PI / (n + 1));
  return 0.5 * (c * mu + std::sqrt(c * c * mu * mu - 4.0 * k * mu));
}

BOOST_AUTO_TEST_CASE(power_iteration_finds_the_chain_spectral_radius) {
  // 10 masses, k = 1, c = 5: ρ = 19.39 and the next mode at 18.2, so the vector converges as 0.94^k and the norm
  // faster; the first estimate (30 products) and the warm ones after it approach ρ from below
  SpringChain chain(10, 1.0, 5.0, 0.0);
  const std::vector<double> y = chain.initial_state();
  const double rho = chain_spectral_radius(10, 1.0, 5.0);
  dem::arkode::SpectralStepBound bound(chain, kTermAll, 2.0);
  BOOST_TEST_REQUIRE(bound.estimate(0.0, y.data(), chain.size()) == 0);
  BOOST_TEST(bound.products() == dem::arkode::SpectralStepBound::kColdIterations);
  const double first = bound.spectral_radius();
  for (int i = 0; i < 40; ++i) BOOST_TEST_REQUIRE(bound.estimate(0.0, y.data(), chain.size()) == 0);
  BOOST_TEST(bound.products() == 30 + 40 * dem::arkode::SpectralStepBound::kWarmIterations);
  const double later = bound.spectral_radius();
  BOOST_TEST_MESSAGE("ρ = " << rho << ": " << first << " after 30 products, " << later << " after 110");
  BOOST_TEST(first / rho > 0.98);
  BOOST_TEST(later / rho > 0.999);
  BOOST_TEST(later / rho < 1.0 + 1e-9);
}

BOOST_AUTO_TEST_CASE(stability_bound_holds_erk_steps_at_the_limit) {
  // the same chain at rtol 1e-2 to t = 50: its slow modes (λ ≈ −k/c = −0.2) allow long steps, its fast one
  // (−19.39) holds them at β/ρ. Without the bound the controller overshoots β/ρ again and again and fails the
  // error test; with it the step is capped there (no fewer steps than t/(0.99 β/ρ)) and the failures go
  SpringChain chain(10, 1.0, 5.0, 0.0);
  const std::vector<double> y0 = chain.initial_state();
  const double t_end = 50.0;
  const std::vector<double> exact = chain.exact(y0, t_end);
  const double rho = chain_spectral_radius(10, 1.0, 5.0);
  for (const char* table : {"ARKODE_BOGACKI_SHAMPINE_4_2_3", "DEMARK_DAMPED_5_2_3"}) {
    BOOST_TEST_CONTEXT("table " << table) {
      const dem::sundials::ButcherTable t = dem::arkode::load_table(table, true);
      const double h_stable = dem::arkode::real_stability_interval(t.get()) / rho;
      IntegratorSettings s = settings_for("erk", 1e-2);
      s.table = table;
      RunStats free, bounded;
      const std::vector<double> y_free = run(chain, s, y0, t_end, &free);
      s.stability_bound = true;
      const std::vector<double> y_bounded = run(chain, s, y0, t_end, &bounded);
      BOOST_TEST_MESSAGE(table << ": without the bound " << free.format() << "with it " << bounded.format()
                                << "t/(β/ρ) = " << t_end / h_stable);
      BOOST_TEST(bounded.get("steps") >= t_end / (dem::arkode::SpectralStepBound::kFraction * h_stable) - 1);
      BOOST_TEST(bounded.get("steps") <= 1.1 * t_end / (dem::arkode::SpectralStepBound::kFraction * h_stable));
      BOOST_TEST(bounded.get("error_test_failures") <= 0.25 * free.get("error_test_failures"));
      BOOST_TEST(bounded.get("rhs_evals_explicit") < free.get("rhs_evals_explicit"));
      BOOST_TEST(bounded.get("stability_jtimes_evals") > 0);
      // at t = 50 the state has decayed to |y| ~ 7e-7, below atol = 1e-5: without the bound the overshooting steps
      // leave the stiff mode there at the absolute tolerance (measured: 26% and 18% of |y|); with it, 3e-5 and 1.4e-4
      const double scale = *std::max_element(exact.begin(), exact.end(), [](double a, double b) {
        return std::fabs(a) < std::fabs(b);
      });
      BOOST_TEST_MESSAGE("errors relative to max|y|: " << max_abs_diff(y_free, exact) / std::fabs(scale) << " and "
                                                       << max_abs_diff(y_bounded, exact) / std::fabs(scale));
      BOOST_TEST(max_abs_diff(y_bounded, exact) < 1e-3 * std::fabs(scale));
      BOOST_TEST(max_abs_diff(y_free, exact) < 10 * s.atol_x);
    }
  }
}

BOOST_AUTO_TEST_CASE(klu_and_spgmr_agree) {
  SpringChain chain(6, 400.0, 2.0, 1.0, 0.2);
  const std::vector<double> y0 = chain.initial_state();
  const double t_end = 1.0;
  const std::vector<double> ref = chain.exact(y0, t_end);
  for (const char* method : {"imex", "dirk"}) {
    BOOST_TEST_CONTEXT("method " << method) {
      RunStats sk, sg;
      const auto yk = run(chain, settings_for(method, 1e-8, "klu"), y0, t_end, &sk);
      const auto yg = run(chain, settings_for(method, 1e-8, "spgmr"), y0, t_end, &sg);
      BOOST_TEST_MESSAGE(sk.format() << sg.format());
      // both solve the same Newton systems to ARKODE's linear tolerance; states of order 1
      BOOST_TEST(max_abs_diff(yk, yg) < 1e-6);
      BOOST_TEST(max_abs_diff(yk, ref) < 1e-6);
      BOOST_TEST(max_abs_diff(yg, ref) < 1e-6);
      BOOST_TEST(sk.get("jac_evals") > 0);
      BOOST_TEST(sk.get("newton_iters") > 0);
      BOOST_TEST(sk.get("lin_setups") > 0);
      BOOST_TEST(sk.get("lin_iters") == 0);  // direct solver
      BOOST_TEST(sg.get("lin_iters") > 0);
      BOOST_TEST(sg.get("jtimes_evals") > 0);
      BOOST_TEST(sg.get("prec_solves") > 0);
      BOOST_TEST(sg.get("jac_evals") > 0);   // J values for the block preconditioner
      BOOST_TEST(sk.get("rhs_evals_implicit") > 0);
      if (std::string(method) == "imex") BOOST_TEST(sk.get("rhs_evals_explicit") > 0);
      if (std::string(method) == "dirk") BOOST_TEST(sk.get("rhs_evals_explicit") == 0);
    }
  }
}

BOOST_AUTO_TEST_CASE(statistics_are_named_and_counted) {
  SpringChain chain(3, 50.0, 0.5, 1.0);
  const std::vector<double> y0 = chain.initial_state();
  for (const char* method : {"erk", "imex", "dirk"}) {
    BOOST_TEST_CONTEXT("method " << method) {
      RunStats st;
      run(chain, settings_for(method, 1e-6), y0, 1.0, &st);
      for (const char* name : {"steps", "attempted_steps", "error_test_failures", "rhs_evals_explicit",
                               "rhs_evals_implicit", "jac_evals", "newton_iters", "newton_conv_failures",
                               "lin_setups", "lin_iters", "resizes", "root_events", "wall_time_s"}) {
        const bool present = std::any_of(st.counters.begin(), st.counters.end(),
                                         [&](const auto& c) { return c.first == name; });
        BOOST_TEST(present, "counter " << name);
      }
      for (const auto& [name, value] : st.counters) BOOST_TEST(value >= 0, name);
      BOOST_TEST(st.get("steps") > 0);
      BOOST_TEST(st.get("attempted_steps") >= st.get("steps"));
      BOOST_TEST(st.get("wall_time_s") > 0);
      BOOST_TEST(st.get("resizes") == 0);
      if (std::string(method) != "dirk") BOOST_TEST(st.get("rhs_evals_explicit") > st.get("steps"));
      if (std::string(method) == "erk") {
        BOOST_TEST(st.integrator == "erk:ARKODE_DORMAND_PRINCE_7_4_5");
      } else {
        BOOST_TEST(st.get("newton_iters") > 0);
        BOOST_TEST(st.get("jac_evals") > 0);
      }
    }
  }
}

BOOST_AUTO_TEST_CASE(stiff_chain_implicit_takes_fewer_steps) {
  // overdamped stiff chain (fast modes ≈ −4c/m = −4000): ERK is stability-limited, DIRK/IMEX are not
  SpringChain chain(4, 1e4, 1e3, 1.0);
  const std::vector<double> y0 = chain.initial_state();
  const double t_end = 5.0;
  const std::vector<double> ref = chain.exact(y0, t_end);
  RunStats se, si, sd;
  const auto ye = run(chain, settings_for("erk", 1e-6), y0, t_end, &se);
  const auto yi = run(chain, settings_for("imex", 1e-6), y0, t_end, &si);
  const auto yd = run(chain, settings_for("dirk", 1e-6), y0, t_end, &sd);
  BOOST_TEST_MESSAGE("steps erk " << se.get("steps") << ", imex " << si.get("steps") << ", dirk " << sd.get("steps"));
  BOOST_TEST(max_abs_diff(ye, ref) < 1e-4);
  BOOST_TEST(max_abs_diff(yi, ref) < 1e-4);
  BOOST_TEST(max_abs_diff(yd, ref) < 1e-4);
  BOOST_TEST(si.get("steps") * 10 < se.get("steps"));
  BOOST_TEST(sd.get("steps") * 10 < se.get("steps"));
}

BOOST_AUTO_TEST_CASE(rebuilds_resize_the_state) {
  struct Case {
    std::string method, ls;
  };
  for (const Case& c : {Case{"erk", "klu"}, Case{"imex", "klu"}, Case{"imex", "spgmr"}, Case{"dirk", "klu"},
                        Case{"dirk", "spgmr"}}) {
    BOOST_TEST_CONTEXT("method " << c.method << "/" << c.ls) {
      GrowingToy toy(5);
      NeighborSettings nb;
      nb.rebuild_every = 7;
      IntegratorSettings s = settings_for(c.method, 1e-8, c.ls);
      auto integ = make_integrator(toy, s, nb, 0.0, toy.initial_state());
      RunStats previous = integ->stats();
      for (double t = 0.5; t <= 3.0 + 1e-12; t += 0.5) {
        integ->advance_to(t);
        // counters accumulate over resizes and re-attached linear solvers: never decrease
        const RunStats now = integ->stats();
        for (const auto& [name, value] : now.counters) BOOST_TEST(value >= previous.get(name), name);
        previous = now;
      }
      const RunStats st = integ->stats();
      if (c.method != "erk") BOOST_TEST(st.get("jac_evals") >= st.get("resizes"));  // new pattern → new J
      BOOST_TEST_MESSAGE(st.format());
      const auto n_rebuilds = static_cast<double>(toy.rebuild_times().size());
      BOOST_TEST(n_rebuilds >= 5);  // 4 growing, at least one same-size reorder
      BOOST_TEST(st.get("resizes") == n_rebuilds);
      // forced every 7 accepted steps, and only then
      BOOST_TEST(n_rebuilds == std::floor(st.get("steps") / 7));
      BOOST_TEST(integ->state().size() == static_cast<std::size_t>(toy.size()));
      BOOST_TEST(toy.size() == 5 + 2 * 5);
      BOOST_TEST(max_abs_diff(integ->state(), toy.exact(integ->time())) < 1e-6);
      BOOST_TEST(st.get("steps") > 0);
      if (c.method != "erk") BOOST_TEST(st.get("newton_iters") > 0);
    }
  }
}

BOOST_AUTO_TEST_CASE(recoverable_rhs_failure_retries_with_smaller_step) {
  // h_init = 20 (cut to 3 by tstop) moves the stages far beyond kMaxMove: the rhs refuses (+1); smaller
  // steps must follow, not an error (ERKStep: the adapter's restart; ARKStep: Newton failures, too)
  struct Case {
    std::string method;
    TermMask guarded;
    bool adapter_retry;  ///< the +1 reaches the adapter (explicit RHS) rather than ARKStep's Newton iteration
  };
  // imex: x' = −x implicit (kinematics), v' = −v explicit (linear drag, moved to the explicit part)
  for (const Case& c : {Case{"erk", kTermAll, true}, Case{"imex", kTermAll, false},
                        Case{"imex", kTermDragLinear, true}, Case{"dirk", kTermAll, false}}) {
    BOOST_TEST_CONTEXT("method " << c.method << ", guarded terms " << c.guarded) {
      GuardedDecay toy(GuardedDecay::Mode::kRecoverableFarFromLastStep, 0.5, c.guarded);
      IntegratorSettings s = settings_for(c.method, 1e-8);
      s.h_init = 20.0;
      s.implicit_terms = kTermKinematics;
      RunStats st;
      std::vector<double> y;
      BOOST_CHECK_NO_THROW(y = run(toy, s, {1.0, 1.0}, 3.0, &st));
      BOOST_TEST_MESSAGE(c.method << ": " << st.format());
      BOOST_TEST(toy.recoverable_returns() > 0);
      if (c.adapter_retry)
        BOOST_TEST(st.get("rhs_retries") > 0);
      else
        BOOST_TEST(st.get("newton_conv_failures") > 0);
      BOOST_TEST(max_abs_diff(y, GuardedDecay::exact(3.0)) < 1e-6);
    }
  }
}

BOOST_AUTO_TEST_CASE(repeated_error_test_failures_restart_with_smaller_step) {
  // ARK_ERR_FAILURE (the error test failed 7 times in one step) in adaptive mode: the adapter restarts from the
  // last accepted state with a step 4× smaller (counted as "failure_retries"), and the run goes on
  RateJump toy(1e-7);
  IntegratorSettings s = settings_for("erk", 1e-8);
  s.h_init = 10.0;
  RunStats st;
  std::vector<double> y;
  try {
    y = run(toy, s, {0.0, 0.0}, 1.0, &st);
  } catch (const std::exception& e) {
    BOOST_ERROR("the run failed: " << e.what());
  }
  BOOST_TEST_MESSAGE(st.format());
  BOOST_TEST(st.get("failure_retries") > 0);
  BOOST_TEST_REQUIRE(y.size() == 2u);
  BOOST_TEST(std::fabs(y[0] - (1.0 - 1e-7)) < 1e-7);
}

BOOST_AUTO_TEST_CASE(recoverable_failure_in_fixed_step_mode_is_an_error) {
  GuardedDecay toy(GuardedDecay::Mode::kRecoverableFarFromLastStep);
  IntegratorSettings s = settings_for("erk", 1e-8);
  s.fixed_step = true;
  s.dt = 20.0;
  auto integ = make_integrator(toy, s, NeighborSettings{}, 0.0, {1.0, 1.0});
  try {
    integ->advance_to(40.0);
    BOOST_FAIL("expected IntegrationError");
  } catch (const IntegrationError& e) {
    const std::string m = e.what();
    BOOST_TEST_MESSAGE(m);
    BOOST_TEST(m.find("ERKStepEvolve") != std::string::npos);
    BOOST_TEST(m.find("fixed-step") != std::string::npos);
    BOOST_TEST(integ->time() == 0.0);
  }
}

BOOST_AUTO_TEST_CASE(fatal_rhs_failure_names_call_and_time_and_keeps_last_accepted_state) {
  struct Case {
    std::string method;
    GuardedDecay::Mode mode;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"erk", GuardedDecay::Mode::kFatalAfter, "ERKStepEvolve"},
      {"imex", GuardedDecay::Mode::kFatalAfter, "ARKStepEvolve"},
      {"dirk", GuardedDecay::Mode::kFatalAfter, "ARKStepEvolve"},
      {"erk", GuardedDecay::Mode::kThrowAfter, "boom from the toy rhs"},
      {"dirk", GuardedDecay::Mode::kThrowAfter, "boom from the toy rhs"},
  };
  for (const Case& c : cases) {
    BOOST_TEST_CONTEXT("method " << c.method << ", expecting '" << c.expected << "'") {
      const double t_fail = 0.5;
      GuardedDecay toy(c.mode, t_fail);
      IntegratorSettings s = settings_for(c.method, 1e-8);
      auto integ = make_integrator(toy, s, NeighborSettings{}, 0.0, {1.0, 1.0});
      integ->advance_to(0.2);
      try {
        integ->advance_to(1.0);
        BOOST_FAIL("expected IntegrationError");
      } catch (const IntegrationError& e) {
        const std::string m = e.what();
        BOOST_TEST_MESSAGE(m);
        BOOST_TEST(m.find(c.expected) != std::string::npos);
        BOOST_TEST(m.find("Evolve failed with ARK_") != std::string::npos);
        BOOST_TEST(m.find("at t = ") != std::string::npos);
        BOOST_TEST(m.find("last step h = ") != std::string::npos);
        // the state is the last accepted step, a real solution point before the failure
        BOOST_TEST(integ->time() >= 0.2);
        BOOST_TEST(integ->time() <= t_fail);
        BOOST_TEST(m.find(error_message("at t = ", integ->time())) != std::string::npos);
        BOOST_TEST(max_abs_diff(integ->state(), GuardedDecay::exact(integ->time())) < 1e-7);
      }
    }
  }
}

BOOST_AUTO_TEST_CASE(root_events_locate_contact_onset_and_release) {
  for (const char* method : {"erk", "imex", "dirk"}) {
    BOOST_TEST_CONTEXT("method " << method) {
      FallingBall ball;
      IntegratorSettings s = settings_for(method, 1e-9);
      s.root_events = true;
      auto integ = make_integrator(ball, s, NeighborSettings{}, 0.0, ball.initial_state());
      const double t_end = FallingBall::t_release() + 0.5;
      for (double t = 0.25; t < t_end; t += 0.25) integ->advance_to(t);
      integ->advance_to(t_end);
      const RunStats st = integ->stats();
      BOOST_TEST_MESSAGE(st.format());
      BOOST_TEST(st.get("root_events") == 2);
      BOOST_TEST(st.get("root_fn_evals") >= st.get("steps"));  // g at every step end at least
      BOOST_TEST(st.get("root_fn_evals") < 10 * st.get("attempted_steps"));
      auto near = [&](double t_event) {
        const auto& calls = ball.rebuild_calls();
        return std::any_of(calls.begin(), calls.end(), [&](double t) { return std::fabs(t - t_event) < 1e-7; });
      };
      // rebuild() runs at every accepted point, including the restart at each located root
      BOOST_TEST(near(FallingBall::t_contact()));
      BOOST_TEST(near(FallingBall::t_release()));
      const auto [z, vz] = FallingBall::exact_z(t_end);
      BOOST_TEST(integ->state()[1] == z, tt::tolerance(1e-6));
      BOOST_TEST(integ->state()[3] == vz, tt::tolerance(1e-6));
      BOOST_TEST(integ->state()[0] == 0.25 * t_end, tt::tolerance(1e-9));
    }
  }
}

BOOST_AUTO_TEST_CASE(unknown_table_is_a_config_error) {
  SpringChain chain(1, 1.0, 0.1, 1.0);
  for (const char* method : {"erk", "imex", "dirk"}) {
    BOOST_TEST_CONTEXT("method " << method) {
      IntegratorSettings s = settings_for(method, 1e-6);
      s.table = "ARKODE_NO_SUCH_TABLE_9_9_9";
      try {
        make_integrator(chain, s, NeighborSettings{}, 0.0, chain.initial_state());
        BOOST_FAIL("expected ConfigError");
      } catch (const ConfigError& e) {
        const std::string m = e.what();
        BOOST_TEST(m.find("integrator.table") != std::string::npos);
        BOOST_TEST(m.find("ARKODE_NO_SUCH_TABLE_9_9_9") != std::string::npos);
      }
    }
  }
  // an ERK table without embedding needs fixed steps
  IntegratorSettings s = settings_for("erk", 1e-6);
  s.table = "ARKODE_KNOTH_WOLKE_3_3";
  BOOST_CHECK_THROW(make_integrator(chain, s, NeighborSettings{}, 0.0, chain.initial_state()), ConfigError);
  s.fixed_step = true;
  s.dt = 0.01;
  BOOST_CHECK_NO_THROW(make_integrator(chain, s, NeighborSettings{}, 0.0, chain.initial_state()));
}

BOOST_AUTO_TEST_CASE(named_tables_are_accepted) {
  SpringChain chain(2, 10.0, 0.5, 1.0);
  const std::vector<double> y0 = chain.initial_state();
  const std::vector<double> ref = chain.exact(y0, 1.0);
  struct Case {
    const char *method, *table, *label;
  };
  for (const Case& c : {Case{"imex", "ARK548L2SAb", "imex:ARK548L2SAb/klu"},
                        Case{"imex", "ARKODE_ARK324L2SA", "imex:ARK324L2SA/klu"},
                        Case{"dirk", "ARKODE_SDIRK_5_3_4", "dirk:ARKODE_SDIRK_5_3_4/klu"},
                        Case{"dirk", "ARK437L2SA", "dirk:ARKODE_ARK437L2SA_DIRK_7_3_4/klu"},
                        Case{"dirk", "", "dirk:ARKODE_ARK436L2SA_DIRK_6_3_4/klu"},
                        Case{"imex", "", "imex:ARK436L2SA/klu"},
                        Case{"erk", "ARKODE_VERNER_8_5_6", "erk:ARKODE_VERNER_8_5_6"}}) {
    BOOST_TEST_CONTEXT(c.method << " " << c.table) {
      IntegratorSettings s = settings_for(c.method, 1e-8);
      s.table = c.table;
      RunStats st;
      BOOST_TEST(max_abs_diff(run(chain, s, y0, 1.0, &st), ref) < 1e-6);
      BOOST_TEST(st.integrator == c.label);
    }
  }
}

BOOST_AUTO_TEST_CASE(missing_model_capabilities_fail_at_setup) {
  NoJacobian sys;
  BOOST_CHECK_THROW(make_integrator(sys, settings_for("imex", 1e-6, "klu"), NeighborSettings{}, 0.0, {1.0, 0.0}),
                    ConfigError);
  BOOST_CHECK_THROW(make_integrator(sys, settings_for("dirk", 1e-6, "spgmr"), NeighborSettings{}, 0.0, {1.0, 0.0}),
                    ConfigError);
  BOOST_CHECK_THROW(make_integrator(sys, settings_for("dirk", 1e-6, "lu"), NeighborSettings{}, 0.0, {1.0, 0.0}),
                    ConfigError);
  IntegratorSettings bounded = settings_for("erk", 1e-6);
  bounded.stability_bound = true;  // (needs jacobian_times)
  try {
    make_integrator(sys, bounded, NeighborSettings{}, 0.0, {1.0, 0.0});
    BOOST_ERROR("stability_bound without a Jacobian-vector product was accepted");
  } catch (const ConfigError& e) {
    BOOST_TEST(std::string(e.what()).find("'integrator.stability_bound'") != std::string::npos, e.what());
  }
  IntegratorSettings s = settings_for("erk", 1e-6);
  s.root_events = true;  // no root functions: n_root_functions() = 0, nothing to locate
  RunStats st;
  run(sys, s, {1.0, 0.0}, 1.0, &st);
  BOOST_TEST(st.get("root_events") == 0);
}

BOOST_AUTO_TEST_CASE(max_steps_limits_one_advance_call) {
  SpringChain chain(1, 1.0, 0.1, 1.0);
  IntegratorSettings s = settings_for("erk", 1e-10);
  s.max_steps = 5;
  auto integ = make_integrator(chain, s, NeighborSettings{}, 0.0, chain.initial_state());
  try {
    integ->advance_to(100.0);
    BOOST_FAIL("expected IntegrationError");
  } catch (const IntegrationError& e) {
    const std::string m = e.what();
    BOOST_TEST(m.find("integrator.max_steps") != std::string::npos);
    BOOST_TEST(m.find("ARK_TOO_MUCH_WORK") != std::string::npos);
    BOOST_TEST(integ->stats().get("steps") == 5);
    BOOST_TEST(integ->time() > 0.0);
  }
}

// ---------------------------------------------------------------------------------------------------------
// Velocity Verlet on systems without a history block: forces come from rhs(), every status is checked

// undamped spring chain (no ζ, so no SecondOrderSystem needed): kick–drift–kick is second order
BOOST_AUTO_TEST_CASE(verlet_without_history_block_is_second_order) {
  SpringChain chain(4, 1.0, 0.0, 0.0);
  const std::vector<double> y0 = chain.initial_state();
  const std::vector<double> exact = chain.exact(y0, 5.0);
  double err[2];
  for (int k = 0; k < 2; ++k) {
    IntegratorSettings s;
    s.method = dem::IntegratorMethod::Verlet;
    s.dt = k == 0 ? 0.02 : 0.01;
    auto integ = make_integrator(chain, s, NeighborSettings{}, 0.0, y0);
    integ->advance_to(5.0);
    err[k] = max_abs_diff(integ->state(), exact);
  }
  BOOST_TEST_MESSAGE("Verlet on the chain: err(0.02) " << err[0] << ", err(0.01) " << err[1]);
  BOOST_TEST(err[0] / err[1] > 3.6);  // order 2: ratio 4
  BOOST_TEST(err[0] / err[1] < 4.4);
}

// a failed force evaluation ends the Verlet run with the call's status and time, at a healthy state before it
BOOST_AUTO_TEST_CASE(verlet_checks_the_force_status) {
  GuardedDecay toy(GuardedDecay::Mode::kFatalAfter, 0.5);
  IntegratorSettings s;
  s.method = dem::IntegratorMethod::Verlet;
  s.dt = 0.01;
  auto integ = make_integrator(toy, s, NeighborSettings{}, 0.0, {1.0, 1.0});
  BOOST_CHECK_EXCEPTION(integ->advance_to(1.0), IntegrationError, [](const IntegrationError& e) {
    const std::string m = e.what();
    BOOST_TEST_MESSAGE(m);
    return m.find("Verlet: the force evaluation at t = 0.51") != std::string::npos &&
           m.find("returned -1 (fatal") != std::string::npos;
  });
  BOOST_TEST(integ->time() <= 0.5);
}
