// test_blowup.cpp — the finiteness invariant inside the integrators, on a toy that overflows by itself:
// x'' = k x (an unstable spring), so x grows by ~(1 + k dt²) per step and reaches inf in a few dozen steps.
//  - Verlet detects the first non-finite step, throws IntegrationError, and state() is the last checked
//    state: finite, also when the toy "rebuilds" after every step (the branch that used to copy the state as
//    good without checking it, issue 9 item 4);
//  - ARKODE fixed-step ERK (no error test) fails on the overflowing step and keeps the last finite state;
//  - find_neighbor_pairs stays defined (UBSan) for NaN, inf and 1e300 positions (item 6).
#define BOOST_TEST_MODULE test_blowup
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <limits>

#include "errors.hpp"
#include "integrator.hpp"
#include "neighbor_list.hpp"

using namespace dem;

namespace {

/// One mobile "grain" in 1D layout terms (dim 2, x and v blocks of 2), x'' = k x. No history block, so Verlet
/// takes its forces from rhs().
class Unstable final : public OdeSystem {
 public:
  Unstable(double k, bool rebuild_every_step) : k_(k), rebuild_(rebuild_every_step) {
    layout_ = StateLayout::make(2, 1, 0, false);
  }
  Eigen::Index size() const override { return layout_.size(); }
  const StateLayout& layout() const override { return layout_; }
  std::uint64_t topology_version() const override { return 0; }
  int rhs_terms(double, const double* y, double* ydot, TermMask) override {
    for (int a = 0; a < 2; ++a) ydot[a] = y[2 + a], ydot[2 + a] = k_ * y[a];
    for (int a = 0; a < 4; ++a)
      if (!std::isfinite(ydot[a])) return kRhsFatal;  // as DemSystem: a non-finite rhs is fatal
    return kRhsOk;
  }
  RebuildResult rebuild(double, std::vector<double>& y, bool) override {
    const auto n = static_cast<Eigen::Index>(y.size());
    ++rebuilds;
    return {rebuild_, n, n};
  }
  std::string describe_component(Eigen::Index k) const override { return "component " + std::to_string(k); }
  int rebuilds = 0;

 private:
  StateLayout layout_;
  double k_;
  bool rebuild_;
};

bool finite(const std::vector<double>& y) {
  for (double v : y)
    if (!std::isfinite(v)) return false;
  return true;
}

/// Advance in unit intervals until the integrator throws; returns the message ("" if it never does).
std::string run_to_failure(Integrator& integrator, double t_end) {
  try {
    for (double t = 1; t <= t_end; t += 1) integrator.advance_to(t);
  } catch (const IntegrationError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

BOOST_AUTO_TEST_CASE(verlet_keeps_the_last_finite_state) {
  for (const bool rebuild : {false, true}) {
    Unstable system(1e4, rebuild);
    IntegratorSettings s;
    s.method = dem::IntegratorMethod::Verlet;
    s.dt = 0.5;  // x grows by ~2500 per step: inf after ~90 steps (t ≈ 45)
    NeighborSettings nb;
    auto verlet = make_integrator(system, s, nb, 0.0, {1.0, 0.0, 0.0, 0.0});
    const std::string what = run_to_failure(*verlet, 1000);
    BOOST_TEST(what.find("non-finite") != std::string::npos, what);
    BOOST_TEST(finite(verlet->state()), "rebuild " << rebuild);
    if (rebuild) {
      // checked at every rebuild: the state handed back is the last step before the overflow, so one more
      // step (×~2500) leaves the double range
      BOOST_TEST(std::abs(verlet->state()[0]) * 2.5e3 > 1e300, verlet->state()[0]);
      BOOST_TEST(verlet->time() > 40.0);
    } else {
      BOOST_TEST(verlet->time() == 0.0);  // no snapshot within the first 1000 steps
    }
  }
}

BOOST_AUTO_TEST_CASE(arkode_fixed_step_fails_on_overflow_with_finite_state) {
  Unstable system(1e4, false);
  IntegratorSettings s;
  s.method = dem::IntegratorMethod::Erk;
  s.fixed_step = true;
  s.dt = 0.5;
  NeighborSettings nb;
  auto erk = make_integrator(system, s, nb, 0.0, {1.0, 0.0, 0.0, 0.0});
  const std::string what = run_to_failure(*erk, 1000);
  BOOST_TEST(!what.empty());
  BOOST_TEST(finite(erk->state()));
  BOOST_TEST(erk->time() > 0.0);
}

BOOST_AUTO_TEST_CASE(neighbor_cells_defined_for_non_finite_positions) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (const int dim : {2, 3}) {
    Eigen::MatrixXd x = Eigen::MatrixXd::Zero(dim, 6);
    const double bad[] = {nan, inf, -inf, 1e300, -1e300, 9.3e18};
    for (int i = 0; i < 6; ++i) x.col(i).setConstant(bad[i]);
    const Eigen::VectorXd radius = Eigen::VectorXd::Constant(6, 0.5);
    NeighborQuery q;
    q.dim = dim;
    q.box_length = 10.0;
    const auto pairs = find_neighbor_pairs(q, x, radius, std::vector<std::uint8_t>(6, 0));
    for (const auto& p : pairs) BOOST_TEST((p.i != 0 && p.j != 0), "a NaN grain is nobody's neighbour");
  }
}
