// test_mristep.cpp — the multirate method (integrator.method = "mri": MRIStep with an explicit ARKStep inside,
// integrators/arkode_integrator.cpp) on a toy with a closed form and on the DEM model under flow.
//  1. order: a fast damped oscillator (kinematics, a stiff spring ω = 10 and a dashpot) driven by a slow part (a
//     soft spring and a linear drag on the other coordinate, a forcing of the oscillator by it, a constant force),
//     y' = M y + b, exact by the matrix exponential. With the fast part solved to 1e-12, the error at T = 4 falls
//     with the slow step H at the coupling's order: the order observed over H = 0.1, 0.05, 0.025 is within ±0.3 of 3
//     (ARKODE_MIS_KW3, ARKODE_MRI_GARK_ERK33a) and 4 (ARKODE_MRI_GARK_ERK45a).
//  2. stop times and counters on the toy: advance_past ends on t_stop exactly even when it is not a multiple of H
//     (MRIStep cuts its fixed step there), with 2 slow evaluations per MIS_KW3 step plus one at its end.
//  3. recoverable failures: the toy refuses (+1, like the DEM's skin/2 guard) any stage that moved the slow
//     coordinate more than 0.1 from the last accepted state, in the fast part (the inner ARKStep fails) or in the slow part (a slow
//     stage fails); the adapter retries with H/4 and the run stays accurate. A fatal rhs (−1) is not retried.
//  4. the DEM model under flow: a 50-grain 2D pile with Θ = 10, mri against tight ERK over 30 time units through
//     neighbour rebuilds (Resize) and history resets (E14): positions within the stated bound, closer with a
//     smaller slow step, and far fewer slow evaluations than fast ones.
//  5. ConfigErrors naming the key: an unknown or implicit slow_table, slow_step <= 0, root_events, fixed_step,
//     an empty or full slow part, an unknown fast table.
#define BOOST_TEST_MODULE test_mristep
#include <boost/test/unit_test.hpp>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "arkode_integrator.hpp"
#include "config.hpp"
#include "errors.hpp"
#include "integrator.hpp"
#include "ode_system.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;

namespace {

// ---------------------------------------------------------------------------------------------------------
// TwoScaleToy: y = (a, b, v_a, v_b) in the x | v blocks of one 2D grain.
//   fast: kinematics a' = v_a, b' = v_b; normal_spring v_b' −= ω² b; normal_dashpot v_b' −= c v_b
//   slow: fluid_forcing v_a' −= k_s a, v_b' += ε a; drag_quadratic v_a' += −d v_a + g0
// The default slow_terms (fluid_forcing, drag_quadratic) select exactly the slow part.
// ---------------------------------------------------------------------------------------------------------
class TwoScaleToy : public OdeSystem {
 public:
  static constexpr double kOmega2 = 100.0, kDamp = 0.5, kSoft = 1.0, kCouple = 5.0, kDrag = 0.2, kForce = 0.3;

  /// guard > 0: rhs = +1 at a stage where a moved more than guard from the last rebuild() call (the last
  /// accepted step), for the terms in `guarded`; after t_fatal every rhs call returns −1
  explicit TwoScaleToy(double guard = 0.0, TermMask guarded = kTermAll, double t_fatal = HUGE_VAL)
      : guard_(guard), guarded_(guarded), t_fatal_(t_fatal) {
    layout_ = StateLayout::make(2, 1, 0, false);
    last_ = initial_state();
  }

  Eigen::Index size() const override { return layout_.size(); }
  const StateLayout& layout() const override { return layout_; }
  std::uint64_t topology_version() const override { return 0; }
  std::string describe_component(Eigen::Index k) const override { return "component " + std::to_string(k); }
  RebuildResult rebuild(double, std::vector<double>& y, bool) override {
    last_ = y;
    return {false, size(), size()};
  }

  std::vector<double> initial_state() const { return {1.0, 0.1, 0.0, 0.0}; }

  int rhs_terms(double t, const double* y, double* ydot, TermMask mask) override {
    ++calls_[mask];
    if (t > t_fatal_) return kRhsFatal;
    if (guard_ > 0 && (mask & guarded_) && std::fabs(y[0] - last_[0]) > guard_) return kRhsRecoverable;
    return terms(y, ydot, mask);
  }

  /// y(t) from y(0) = initial_state(): z = (y, 1), z' = M z
  std::vector<double> exact(double t) const {
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(5, 5);
    std::vector<double> zero(4, 0.0), out(4);
    terms(zero.data(), out.data(), kTermAll);
    for (int i = 0; i < 4; ++i) m(i, 4) = out[static_cast<std::size_t>(i)];
    for (int j = 0; j < 4; ++j) {
      std::vector<double> unit(4, 0.0);
      unit[static_cast<std::size_t>(j)] = 1.0;
      terms(unit.data(), out.data(), kTermAll);
      for (int i = 0; i < 4; ++i) m(i, j) = out[static_cast<std::size_t>(i)] - m(i, 4);
    }
    Eigen::VectorXd z0(5);
    const std::vector<double> y0 = initial_state();
    z0 << y0[0], y0[1], y0[2], y0[3], 1.0;
    const Eigen::VectorXd z = (m * t).exp() * z0;
    return {z[0], z[1], z[2], z[3]};
  }

  long calls(TermMask mask) const {
    const auto it = calls_.find(mask);
    return it == calls_.end() ? 0 : it->second;
  }

 private:
  static int terms(const double* y, double* ydot, TermMask mask) {
    std::fill(ydot, ydot + 4, 0.0);
    if (mask & kTermKinematics) ydot[0] = y[2], ydot[1] = y[3];
    if (mask & kTermNormalSpring) ydot[3] -= kOmega2 * y[1];
    if (mask & kTermNormalDashpot) ydot[3] -= kDamp * y[3];
    if (mask & kTermFluidForcing) ydot[2] -= kSoft * y[0], ydot[3] += kCouple * y[0];
    if (mask & kTermDragQuadratic) ydot[2] += -kDrag * y[2] + kForce;
    return kRhsOk;
  }

  StateLayout layout_;
  double guard_;
  TermMask guarded_;
  double t_fatal_;
  std::vector<double> last_;
  std::map<TermMask, long> calls_;
};

IntegratorSettings mri(double slow_step, const std::string& coupling, double rtol, const std::string& fast = "") {
  IntegratorSettings s;
  s.method = IntegratorMethod::Mri;
  s.slow_step = slow_step;
  s.slow_table = coupling;
  s.table = fast;
  s.rtol = rtol;
  s.atol_x = s.atol_v = s.atol_w = s.atol_xi = 1e-2 * rtol;
  return s;
}

/// The largest error at t_end (positions only: the fast velocity's error is ω = 10 times its position's, with
/// the phase of the fast oscillation at t_end).
double toy_error(const IntegratorSettings& s, double t_end, RunStats* stats = nullptr, double guard = 0.0,
                 TermMask guarded = kTermAll, bool positions_only = false) {
  TwoScaleToy toy(guard, guarded);
  auto integ = make_integrator(toy, s, NeighborSettings{}, 0.0, toy.initial_state());
  integ->advance_to(t_end);
  BOOST_TEST(integ->time() == t_end);
  if (stats) *stats = integ->stats();
  std::vector<double> y = integ->state(), exact = toy.exact(t_end);
  if (positions_only) y.resize(2), exact.resize(2);
  return max_abs_diff(y, exact);
}

// ---- 1. order in the slow step ----

BOOST_AUTO_TEST_CASE(slow_step_order_on_a_two_scale_toy) {
  struct Case {
    const char* coupling;
    double order;
  };
  const double t_end = 4.0;
  for (const Case& c : {Case{"ARKODE_MIS_KW3", 3.0}, Case{"ARKODE_MRI_GARK_ERK33a", 3.0},
                        Case{"ARKODE_MRI_GARK_ERK45a", 4.0}}) {
    std::vector<double> hs{0.1, 0.05, 0.025}, errs;
    for (double h : hs) {
      RunStats st;
      errs.push_back(toy_error(mri(h, c.coupling, 1e-12, "ARKODE_DORMAND_PRINCE_7_4_5"), t_end, &st));
      BOOST_TEST(st.get("steps") == std::round(t_end / h));
      BOOST_TEST_MESSAGE("  " << c.coupling << " H = " << h << ": error " << errs.back() << ", fast steps "
                              << st.get("fast_steps") << ", slow evaluations " << st.get("rhs_evals_slow"));
    }
    // least-squares slope of log(error) against log(H), and each halving
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (std::size_t k = 0; k < hs.size(); ++k) {
      const double x = std::log(hs[k]), y = std::log(errs[k]);
      sx += x, sy += y, sxx += x * x, sxy += x * y;
    }
    const double n = static_cast<double>(hs.size());
    const double observed = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    const double p01 = std::log2(errs[0] / errs[1]), p12 = std::log2(errs[1] / errs[2]);
    BOOST_TEST_MESSAGE(c.coupling << ": observed order " << observed << " (halvings " << p01 << ", " << p12
                                  << "), expected " << c.order);
    BOOST_TEST(std::fabs(observed - c.order) <= 0.3, c.coupling << " observed order " << observed);
    BOOST_TEST(std::fabs(p12 - c.order) <= 0.3, c.coupling << " order of the last halving " << p12);
    BOOST_TEST(errs.back() > 1e3 * 1e-12);  // the slow coupling's error, not the fast stepper's, is measured
  }
}

// ---- 2. stop times and counters ----

BOOST_AUTO_TEST_CASE(stop_time_cuts_the_fixed_slow_step_and_counters_add_up) {
  TwoScaleToy toy;
  auto integ = make_integrator(toy, mri(0.125, "", 1e-8), NeighborSettings{}, 0.0, toy.initial_state());
  // a check at 1.01 and a stop at 2.05, neither a multiple of H = 0.125
  integ->advance_past(1.01, 2.05);
  BOOST_TEST(integ->time() == 1.125);  // the first step at or after the check (H is a binary fraction: exact)
  integ->advance_to(2.05);
  BOOST_TEST(integ->time() == 2.05);
  const RunStats st = integ->stats();
  BOOST_TEST(st.integrator == "mri:ARKODE_MIS_KW3/fast:ARKODE_BOGACKI_SHAMPINE_4_2_3");
  BOOST_TEST(st.get("steps") == 17);  // 16 of 0.125 and the cut one to 2.05
  // MIS_KW3: 4 stages, the slow part at stages 1 and 2 and at the end of each step, once at the start
  BOOST_TEST(st.get("rhs_evals_slow") == 3 * st.get("steps") + 1);
  BOOST_TEST(st.get("rhs_evals_slow") == toy.calls(kDefaultSlowTerms));
  BOOST_TEST(st.get("rhs_evals_fast") == toy.calls(kTermAll & ~kDefaultSlowTerms));
  BOOST_TEST(st.get("fast_steps") > 3 * st.get("steps"));  // at least one per slow stage
  BOOST_TEST(st.get("fast_attempted_steps") >= st.get("fast_steps"));
  // the slow coupling's error at H = 0.125 (2.7e-5 in a position at T = 4, ×ω = 10 in the fast velocity)
  BOOST_TEST(max_abs_diff(integ->state(), toy.exact(2.05)) < 1e-3);
  // the next fast step is what a checkpoint carries
  const ResumeState r = integ->resume_state();
  BOOST_TEST(r.number("arkode.h_next", 0.0) > 0.0);
  BOOST_TEST(r.number("arkode.h_next", 0.0) < 0.125);
}

// ---- 3. recoverable rhs failures ----

BOOST_AUTO_TEST_CASE(refused_stages_are_retried_with_a_quarter_slow_step) {
  const double t_end = 4.0, h = 0.4, guard = 0.1;  // a moves up to 0.28 in a step of H, 0.07 in one of H/4
  RunStats plain_stats;
  const double plain = toy_error(mri(h, "", 1e-10), t_end, &plain_stats, 0.0, kTermAll, true);
  BOOST_TEST(plain_stats.get("rhs_retries") == 0);
  const TermMask fast = kTermAll & ~kDefaultSlowTerms;
  for (const auto& [what, guarded] : {std::pair<const char*, TermMask>{"fast part", fast},
                                      std::pair<const char*, TermMask>{"slow part", kDefaultSlowTerms}}) {
    RunStats st;
    const double err = toy_error(mri(h, "", 1e-10), t_end, &st, guard, guarded, true);
    BOOST_TEST_MESSAGE("guard on the " << what << ": error " << err << " (unguarded " << plain << "), retries "
                                       << st.get("rhs_retries") << ", slow steps " << st.get("steps"));
    BOOST_TEST(st.get("rhs_retries") > 0, what);
    BOOST_TEST(st.get("steps") > std::round(t_end / h), what);  // the cut steps
    BOOST_TEST(err < 2 * plain, what);  // steps of H and H/4: no worse than the steps of H alone
  }
}

BOOST_AUTO_TEST_CASE(a_fatal_rhs_failure_stops_at_the_last_accepted_step) {
  TwoScaleToy toy(0.0, kTermAll, 1.05);
  auto integ = make_integrator(toy, mri(0.25, "", 1e-8), NeighborSettings{}, 0.0, toy.initial_state());
  BOOST_CHECK_EXCEPTION(integ->advance_to(4.0), IntegrationError, [](const IntegrationError& e) {
    const std::string what = e.what();
    BOOST_TEST_MESSAGE("  " << what);
    return what.find("MRIStepEvolve failed") != std::string::npos && what.find("slow step H = 0.25") != std::string::npos;
  });
  BOOST_TEST(integ->time() == 1.0);  // the last accepted slow step
  BOOST_TEST(integ->stats().get("rhs_retries") == 0);  // −1 is not retried
}

// ---- 4. the DEM model under flow ----

struct PileRun {
  std::map<std::int64_t, Eigen::VectorXd> x;
  RunStats stats;
};

PileRun run_pile(const PhysicsParams& p, const Bed& bed, const IntegratorSettings& s, double t_end,
                 NeighborSettings n = {}) {
  Run r = make_run(p, bed, s, n);
  r.integrator->advance_to(t_end);
  BOOST_TEST(r.integrator->time() == t_end);
  const Bed b = r.bed();
  PileRun out;
  for (Eigen::Index g = 0; g < b.n_grains(); ++g) out.x[b.grain_id[g]] = b.x.col(g);
  out.stats = r.integrator->stats();
  return out;
}

/// Largest position difference over grain ids, x by minimum image.
double max_dx(const PileRun& a, const PileRun& b, double box) {
  BOOST_REQUIRE(a.x.size() == b.x.size());
  double m = 0.0;
  for (const auto& [id, xa] : a.x) {
    Eigen::VectorXd d = xa - b.x.at(id);
    d[0] -= box * std::round(d[0] / box);
    m = std::max(m, d.cwiseAbs().maxCoeff());
  }
  return m;
}

IntegratorSettings adaptive(IntegratorSettings s, double rtol) {
  s.rtol = rtol;
  s.atol_x = rtol;  // positions O(1–10), velocities and the rest O(1e-2) (as in test_arkode_dem)
  s.atol_v = s.atol_w = s.atol_xi = 1e-2 * rtol;
  return s;
}

BOOST_AUTO_TEST_CASE(dem_pile_under_flow_agrees_with_erk) {
  PhysicsParams p = pile_physics(2);
  p.fluid.shields = 10.0;  // v_f0 = 1.9e-3: free grains are carried at ~0.035, the pile's own speeds are ~0.05
  const Bed bed = pile(2, 7);
  const double t_end = 30.0;
  IntegratorSettings erk;
  erk.method = IntegratorMethod::Erk;
  NeighborSettings every_10;  // as test_arkode_dem's ERK runs
  every_10.rebuild_every = 10;
  const PileRun ref = run_pile(p, bed, adaptive(erk, 1e-10), t_end, every_10);
  const PileRun erk_loose = run_pile(p, bed, adaptive(erk, 1e-7), t_end, every_10);
  PhysicsParams still = p;
  still.fluid.shields = 0.0;
  const PileRun no_flow = run_pile(still, bed, adaptive(erk, 1e-10), t_end, every_10);

  std::vector<PileRun> runs;
  const std::vector<double> slow_steps{2.0, 0.5};
  for (double h : slow_steps) runs.push_back(run_pile(p, bed, adaptive(mri(h, "", 0.0), 1e-10), t_end));
  const double d_flow = max_dx(no_flow, ref, p.box_length), d_erk = max_dx(erk_loose, ref, p.box_length);
  BOOST_TEST_MESSAGE("flow on vs off (erk rtol 1e-10): max|dx| " << d_flow << "; erk rtol 1e-7: " << d_erk);
  std::vector<double> d;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const RunStats& st = runs[k].stats;
    d.push_back(max_dx(runs[k], ref, p.box_length));
    BOOST_TEST_MESSAGE("mri H = " << slow_steps[k] << ": max|dx| " << d.back() << " vs erk rtol 1e-10; slow steps "
                                  << st.get("steps") << ", fast steps " << st.get("fast_steps") << ", slow evaluations "
                                  << st.get("rhs_evals_slow") << ", fast evaluations " << st.get("rhs_evals_fast")
                                  << ", resizes " << st.get("resizes") << ", history resets "
                                  << st.get("history_resets") << ", rhs retries " << st.get("rhs_retries"));
    // through neighbour rebuilds (Resize of both steppers) and E14 history resets (Reset of both)
    BOOST_TEST(st.get("resizes") >= 1);
    BOOST_TEST(st.get("history_resets") >= 1);
    BOOST_TEST(st.get("steps") >= t_end / slow_steps[k]);
    // the slow part (φ_i, acos) evaluated far less often than the fast part
    BOOST_TEST(st.get("rhs_evals_slow") > 0);
    BOOST_TEST(st.get("rhs_evals_slow") * 20 < st.get("rhs_evals_fast"));
  }
  BOOST_TEST(d_flow > 1e-2);       // the flow matters on this horizon
  BOOST_TEST(d[0] < 1e-3 * d_flow);  // H = 2: the default slow step, within 1e-3 of the flow's effect
  BOOST_TEST(d[1] < d[0]);           // closer with a smaller slow step
}

// ---- 5. configuration errors ----

/// The exception names the key (as 'key').
struct NamesKey {
  std::string key;
  bool operator()(const ConfigError& e) const {
    const std::string what = e.what();
    BOOST_TEST_MESSAGE("  " << what);
    return what.find("'" + key + "'") != std::string::npos;
  }
};

BOOST_AUTO_TEST_CASE(config_errors_name_the_key) {
  const IntegratorSettings good = mri(2.0, "", 1e-6);
  BOOST_CHECK_NO_THROW(check_integrator_settings(good));
  for (const char* coupling : {"ARKODE_MRI_GARK_ERK33a", "ARKODE_MRI_GARK_ERK45a"}) {
    IntegratorSettings s = good;
    s.slow_table = coupling;
    BOOST_CHECK_NO_THROW(check_integrator_settings(s));
  }
  auto expect = [](IntegratorSettings s, const std::string& key) {
    BOOST_CHECK_EXCEPTION(check_integrator_settings(s), ConfigError, NamesKey{key});
  };
  IntegratorSettings s = good;
  s.slow_table = "ARKODE_NO_SUCH_COUPLING";
  expect(s, "integrator.slow_table");
  s.slow_table = "ARKODE_MRI_GARK_ESDIRK34a";  // implicit: the slow part is explicit here
  expect(s, "integrator.slow_table");
  s = good, s.slow_step = 0.0;
  expect(s, "integrator.slow_step");
  s.slow_step = -1.0;
  expect(s, "integrator.slow_step");
  s = good, s.root_events = true;
  expect(s, "integrator.root_events");
  s = good, s.fixed_step = true, s.dt = 0.1;
  expect(s, "integrator.fixed_step");
  s = good, s.slow_terms = 0;
  expect(s, "integrator.slow_terms");
  s.slow_terms = kTermAll;
  expect(s, "integrator.slow_terms");
  s = good, s.table = "ARKODE_NO_SUCH_TABLE";
  expect(s, "integrator.table");
  s.table = "ARKODE_KNOTH_WOLKE_3_3";  // no embedding: the fast steps are adaptive
  expect(s, "integrator.table");

  // the same through a config, and at integrator construction
  BOOST_CHECK_EXCEPTION(parse_config("[integrator]\nmethod = \"mri\"\nslow_step = 0.0\n"), ConfigError,
                        NamesKey{"integrator.slow_step"});
  // the spectral step bound is for explicit steps (erk, mri's fast ones, a hand-over to erk)
  BOOST_CHECK_EXCEPTION(parse_config("[integrator]\nmethod = \"imex\"\nstability_bound = true\n"), ConfigError,
                        NamesKey{"integrator.stability_bound"});
  BOOST_CHECK_NO_THROW(parse_config("[integrator]\nmethod = \"mri\"\nstability_bound = true\n"));
  BOOST_CHECK_NO_THROW(parse_config("[integrator]\nmethod = \"verlet\"\nhandover_method = \"erk\"\n"
                                    "handover_table = \"ARKODE_BOGACKI_SHAMPINE_4_2_3\"\nstability_bound = true\n"));
  const SceneConfig c = parse_config("[integrator]\nmethod = \"mri\"\nslow_table = \"ARKODE_MRI_GARK_ERK45a\"\n"
                                     "slow_terms = [\"fluid_forcing\"]\nslow_step = 1.5\n");
  BOOST_TEST(c.integrator.method == IntegratorMethod::Mri);
  BOOST_TEST(c.integrator.slow_table == "ARKODE_MRI_GARK_ERK45a");
  BOOST_TEST(c.integrator.slow_terms == static_cast<TermMask>(kTermFluidForcing));
  BOOST_TEST(c.integrator.slow_step == 1.5);
  TwoScaleToy toy;
  s = good, s.root_events = true;
  BOOST_CHECK_EXCEPTION(make_integrator(toy, s, NeighborSettings{}, 0.0, toy.initial_state()), ConfigError,
                        NamesKey{"integrator.root_events"});
}

}  // namespace
