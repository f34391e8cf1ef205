#define BOOST_TEST_MODULE test_arkode_closed_forms
#include <boost/test/unit_test.hpp>
#include <boost/test/data/test_case.hpp>

// test_arkode_closed_forms.cpp — SPEC §10 closed-form problems R1, R2, R3, R5, R6, R7 integrated with the ARKODE
// adapters (erk Dormand–Prince, imex ARK436L2SA + KLU, dirk ARK436L2SA_DIRK + KLU, imex + SPGMR), and the
// observed order of each ERK table in fixed-step mode on R2 with the contact held throughout.
//
// Tolerances: atol = rtol × the scale of each block (R1: δ_max ≈ 0.03 → 1e-2, v0 = 0.1; wall problems: δ_s = 1e-4
// for every block; drag: 1e-3). Every problem runs at rtol = 1e-6 and 1e-9 and asserts err < k·rtol and a
// shrink factor err(1e-6)/err(1e-9) ≥ r. k and r are set from the measured values printed by each case (the
// measurements are in the comments; bounds leave ≥ 3× on k and ≥ 2× on r against the worst method), so a
// regression of the error control, the Jacobian, the FSAL workaround or the root handling shows up.
// Errors are relative: R1 δ to δ_max and the rebound to e·v0 (e = 0.05, restitution=exact); R2/R7 δ to δ_s
// (R7 amplitude to A); R5 to v0 and v∞; R6 to |v0 − u| (v), τ|v0 − u| (x), v_T (E55).
// Positions are absolute (z ≈ 0.5, x ≈ 1–50), so rtol·|x| dominates atol_x in ARKODE's weights; the measured
// errors are still ~1–50·rtol in the δ_s units, i.e. ARKODE's local error estimate is conservative here.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "dem_system.hpp"
#include "errors.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
namespace bdata = boost::unit_test::data;
using namespace dem;
using namespace dem::test;

namespace {

struct MethodSpec {
  const char* label;
  const char* method;
  const char* table;
  const char* linear_solver;
};
const MethodSpec kMethods[] = {{"erk:DORMAND_PRINCE_7_4_5", "erk", "ARKODE_DORMAND_PRINCE_7_4_5", "klu"},
                               {"imex:ARK436L2SA/klu", "imex", "", "klu"},
                               {"dirk:ARK436L2SA_DIRK/klu", "dirk", "", "klu"},
                               {"imex:ARK436L2SA/spgmr", "imex", "", "spgmr"}};
constexpr int kNumMethods = 4;

struct Scales { double x, v, w, xi; };

/// Adaptive settings for method m: rtol, atol_block = rtol × sc.block, optional root events on δ.
IntegratorSettings tight(const MethodSpec& m, double rtol, Scales sc, bool roots = false) {
  IntegratorSettings s;
  s.method = dem::method_named(m.method);
  s.table = m.table;
  s.linear_solver = dem::linear_solver_named(m.linear_solver);
  s.rtol = rtol;
  s.atol_x = rtol * sc.x, s.atol_v = rtol * sc.v, s.atol_w = rtol * sc.w, s.atol_xi = rtol * sc.xi;
  s.root_events = roots;
  return s;
}

double comp(const Run& run, int block_offset, Eigen::Index k, int a) {
  return run.y()[block_offset + run.model->layout().dim * k + a];
}
double height(const Run& run, Eigen::Index k) {
  const StateLayout& l = run.model->layout();
  return comp(run, static_cast<int>(l.x.offset), k, l.dim - 1);
}
double wall_beta(double m, double e_n = 0.05) { return -std::log(e_n) / (M_PI * std::sqrt(m)); }

// ---- R1 -------------------------------------------------------------------------------------------------

struct R1Errors { double history = 0, delta_max = 0, rebound = 0; RunStats stats; };

/// R1 head-on collision of a small grain and one of diameter s2 (approach speed 0.1 along a skew ê).
R1Errors r1(int dim, double s2, const IntegratorSettings& s) {
  PhysicsParams p = isolated_physics(dim);
  p.contact.restitution = Restitution::Exact;
  const double v0 = 0.1, t0 = 1.0 + 1.0 / 3.0;
  Eigen::VectorXd e_hat = dim == 2 ? vec({3.0, 2.0}) : vec({3.0, 1.0, 2.0});
  e_hat.normalize();
  const double m1 = grain_mass(dim, 1.0), m2 = grain_mass(dim, s2), M = m1 + m2;
  const double sigma_ij = 0.5 * (1.0 + s2);
  Bed bed = empty_bed(dim);
  const Eigen::VectorXd xa = Eigen::VectorXd::Constant(dim, 1.0), xb = xa + (sigma_ij + v0 * t0) * e_hat;
  add_grain(bed, 1.0, xa, (m2 / M) * v0 * e_hat);
  add_grain(bed, s2, xb, -(m1 / M) * v0 * e_hat);
  const HeadOn h(m1 * m2 / M, 0.05, Restitution::Exact);
  Run run = make_run(p, bed, s);
  const StateLayout& l = run.model->layout();
  auto x = [&](Eigen::Index k) {
    Eigen::VectorXd r(dim);
    for (int a = 0; a < dim; ++a) r[a] = comp(run, static_cast<int>(l.x.offset), k, a);
    return r;
  };
  auto v = [&](Eigen::Index k) {
    Eigen::VectorXd r(dim);
    for (int a = 0; a < dim; ++a) r[a] = comp(run, static_cast<int>(l.v.offset), k, a);
    return r;
  };
  R1Errors err;
  const double dm = h.delta_max_per_v0 * v0;
  std::vector<double> taus;
  for (int k = 1; k < 16; ++k) taus.push_back(k * h.t_d / 16);
  taus.push_back(h.t_m);
  std::sort(taus.begin(), taus.end());
  for (double tau : taus) {
    run.integrator->advance_to(t0 + tau);
    const double delta = sigma_ij - (x(1) - x(0)).norm();
    err.history = std::max(err.history, std::abs(delta - h.delta(tau, v0)) / dm);
    if (tau == h.t_m) err.delta_max = std::abs(delta - dm) / dm;
  }
  run.integrator->advance_to(t0 + h.t_d + 2.0);
  const double v_sep = (v(1) - v(0)).dot(e_hat);
  err.rebound = std::abs(v_sep - h.e * v0) / (h.e * v0);
  err.stats = run.integrator->stats();
  return err;
}

// ---- R2 -------------------------------------------------------------------------------------------------
/// δ(t) for a wall contact with δ(0) = δ0, δ'(0) = 0, equilibrium δ_s (E48/E49 generalised to δ0 ≠ 0).
double r2_reference(double t, double delta_s, double delta0, double beta, double omega0) {
  const double c = delta_s - delta0;
  if (beta < omega0) {
    const double wd = std::sqrt(omega0 * omega0 - beta * beta);
    return delta_s - c * std::exp(-beta * t) * (std::cos(wd * t) + beta / wd * std::sin(wd * t));
  }
  const double q = std::sqrt(beta * beta - omega0 * omega0), r1 = -beta + q, r2 = -beta - q;
  return delta_s - c * (r2 * std::exp(r1 * t) - r1 * std::exp(r2 * t)) / (r2 - r1);
}

/// R2: max |δ − E48/E49|/δ_s at t = 0.5, 1, …, 40 for a small grain released at δ = 0, at rest.
double r2(int dim, double nu, const IntegratorSettings& s, RunStats* st = nullptr) {
  PhysicsParams p = isolated_physics(dim);
  p.grains.gravity = 1e-4;
  p.fluid.viscosity = nu;
  const double m = grain_mass(dim, 1.0), a = 0.5;
  Bed bed = empty_bed(dim);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0);
  x[dim - 1] = a;
  add_grain(bed, 1.0, x, Eigen::VectorXd::Zero(dim));
  Run run = make_run(p, bed, s);
  const double delta_s = m * 1e-4, omega0 = 1 / std::sqrt(m), beta = wall_beta(m) + p.drag_linear(1.0) / (2 * m);
  double err = 0;
  for (int k = 1; k <= 80; ++k) {
    const double t = 0.5 * k;
    run.integrator->advance_to(t);
    err = std::max(err, std::abs((a - height(run, 0)) - r2_reference(t, delta_s, 0.0, beta, omega0)) / delta_s);
  }
  if (st) *st = run.integrator->stats();
  return err;
}

// ---- R3 -------------------------------------------------------------------------------------------------
struct R3Result { double t_rest = -1, err = 0; };
/// R3: time of S(1e-10) and the max relative overlap error against E50 for a column of 5 small grains.
R3Result r3(int dim, double mu, const IntegratorSettings& s) {
  PhysicsParams p = isolated_physics(dim);
  p.grains.gravity = 1e-4;
  p.contact.friction = mu;
  const int n = 5;
  const double a = 0.5, m = grain_mass(dim, 1.0), g = 1e-4;
  Bed bed = empty_bed(dim);
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0);
    x[dim - 1] = a + k * 1.0;
    add_grain(bed, 1.0, x, Eigen::VectorXd::Zero(dim));
  }
  Run run = make_run(p, bed, s);
  R3Result r;
  for (double t = 10; t <= 5000 && r.t_rest < 0; t += 10) {
    run.integrator->advance_to(t);
    if (run.model->at_rest(t, run.y(), 1e-10)) r.t_rest = t;
  }
  r.err = std::abs((a - height(run, 0)) - n * m * g) / (n * m * g);
  for (int k = 1; k < n; ++k) {
    const double ref = (n - k) * m * g;
    r.err = std::max(r.err, std::abs(1.0 - (height(run, k) - height(run, k - 1)) - ref) / ref);
  }
  return r;
}

// ---- R5 -------------------------------------------------------------------------------------------------
struct R5Result { double slide = 0, roll = 0; RunStats stats; };
/// R5: max sliding error (/v0) and |v_avg/v∞ − 1| over whole tangential periods after rolling starts.
R5Result r5(int dim, const IntegratorSettings& s) {
  PhysicsParams p = isolated_physics(dim);
  p.grains.gravity = 1e-4;
  p.contact.friction = 0.5;
  const double mu = 0.5, v0 = 0.01, g = 1e-4, a = 0.5;
  const double m = grain_mass(dim, 1.0), I = grain_inertia(dim, m, 1.0), k = 1 + m * a * a / I;
  const double t_r = v0 / (mu * g * k), v_inf = v0 * (k - 1) / k;
  const double omega_t = std::sqrt(p.contact.tangential_stiffness * k / m);
  // E52 assumes the full friction force μKδ_s from t = 0; the Cundall–Strack spring first has to load to its
  // cap ρ = μKδ_s/K_t at the slip speed ≈ v0 (t_load = ρ/v0 = 0.015), during which the force ramps linearly,
  // so the sliding solution is E52 delayed by t_load/2 (the v and aω offsets of ~1e-4 v0 otherwise seen).
  const double t_shift = 0.5 * (mu * m * g / p.contact.tangential_stiffness) / v0;
  Bed bed = empty_bed(dim);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0), v = Eigen::VectorXd::Zero(dim);
  x[dim - 1] = a - m * g;
  v[0] = v0;
  add_grain(bed, 1.0, x, v);
  Run run = make_run(p, bed, s);
  const StateLayout& l = run.model->layout();
  R5Result r;
  for (int j = 1; j <= 9; ++j) {
    const double t = 0.1 * j * t_r;
    run.integrator->advance_to(t);
    const double vx = comp(run, static_cast<int>(l.v.offset), 0, 0);
    const double wy = run.y()[l.w.offset + (dim == 2 ? 0 : 1)];
    r.slide = std::max(r.slide, std::abs(vx - (v0 - mu * g * (t - t_shift))) / v0);
    r.slide = std::max(r.slide, std::abs(a * wy - (m * a * a / I) * mu * g * (t - t_shift)) / v0);
  }
  const double t1 = t_r + 20, t2 = t1 + 70 * 2 * M_PI / omega_t;  // whole periods of the tangential oscillation
  run.integrator->advance_to(t1);
  const double x1 = comp(run, static_cast<int>(l.x.offset), 0, 0);
  run.integrator->advance_to(t2);
  const double v_avg = (comp(run, static_cast<int>(l.x.offset), 0, 0) - x1) / (t2 - t1);
  r.roll = std::abs(v_avg / v_inf - 1);
  r.stats = run.integrator->stats();
  return r;
}

// ---- R6 -------------------------------------------------------------------------------------------------
constexpr double kTinyGravity = 1e-12, kShieldsScale = 1e8;
struct R6Result { double v = 0, x = 0; };
/// R6 with flow (E54): max errors of v and x of an isolated 2D grain over 6 drag times.
R6Result r6(double sigma, const IntegratorSettings& s) {
  PhysicsParams p = isolated_physics(2);
  p.fluid.viscosity = 0.1;
  p.fluid.shields = 0.5 * kShieldsScale;
  p.grains.gravity = kTinyGravity;
  const double m = grain_mass(2, sigma), B1 = p.drag_linear(sigma), tau = m / B1;
  const double phi = std::pow(sigma / (sigma + 1.4), 2);
  const double u = p.flow_speed() * std::exp(-9.0 * (phi - 0.5));
  const Eigen::Vector2d uu(u, 0.0), v0(-1e-3, 5e-4), x0(5.0, 5.0);
  Bed bed = empty_bed(2);
  add_grain(bed, sigma, x0, v0);
  Run run = make_run(p, bed, s);
  const StateLayout& l = run.model->layout();
  const double scale = (v0 - uu).norm();
  R6Result r;
  for (int j = 1; j <= 24; ++j) {
    const double t = 0.25 * j * tau;
    run.integrator->advance_to(t);
    const Eigen::Vector2d xv(comp(run, static_cast<int>(l.x.offset), 0, 0), comp(run, static_cast<int>(l.x.offset), 0, 1));
    const Eigen::Vector2d vv(comp(run, static_cast<int>(l.v.offset), 0, 0), comp(run, static_cast<int>(l.v.offset), 0, 1));
    const double E = std::exp(-t / tau);
    r.v = std::max(r.v, (vv - (uu + (v0 - uu) * E)).norm() / scale);
    r.x = std::max(r.x, (xv - (x0 + uu * t + (v0 - uu) * tau * (1 - E))).norm() / (tau * scale));
  }
  return r;
}

/// E55: 2D grain settling from rest (no flow), max |v_z − E55|/v_T over 12 drag times.
double r6_settling(const IntegratorSettings& s) {
  PhysicsParams p = isolated_physics(2);
  p.fluid.viscosity = 0.1;
  p.grains.gravity = 1e-4;
  const double m = 1.0, B1 = p.drag_linear(1.0), tau = m / B1, vT = m * 1e-4 / B1;
  Bed bed = empty_bed(2);
  add_grain(bed, 1.0, vec({5.0, 5.0}), vec({0.0, 0.0}));
  Run run = make_run(p, bed, s);
  const StateLayout& l = run.model->layout();
  double err = 0;
  for (int j = 1; j <= 48; ++j) {
    const double t = 0.25 * j * tau;
    run.integrator->advance_to(t);
    err = std::max(err, std::abs(comp(run, static_cast<int>(l.v.offset), 0, 1) + vT * (1 - std::exp(-t / tau))) / vT);
  }
  return err;
}

// ---- R7 -------------------------------------------------------------------------------------------------
/// R7: |(c1, c2) − (0, A)|/A of the harmonic fit of the steady overlap (E58).
double r7(int dim, const IntegratorSettings& s) {
  const double z0 = 1e-5, beta = wall_beta(1.0), A_ref = z0 / std::sqrt(4 * beta * beta);
  PhysicsParams p = isolated_physics(dim);
  p.grains.gravity = 1e-4;
  p.plate.vibrate = true;
  p.plate.amplitude = z0;
  p.plate.frequency = 1.0;
  p.plate.vibration_end = 1e9;
  Bed bed = empty_bed(dim);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0);
  x[dim - 1] = 0.5 - 1e-4;
  add_grain(bed, 1.0, x, Eigen::VectorXd::Zero(dim));
  Run run = make_run(p, bed, s);
  run.integrator->advance_to(40.0);
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  const int n = 64;
  for (int j = 1; j <= n; ++j) {
    const double t = 40.0 + j * 4 * M_PI / n;
    run.integrator->advance_to(t);
    const double delta = 0.5 - (height(run, 0) - p.plate.height(t));
    const Eigen::Vector3d phi(1.0, std::sin(t), std::cos(t));
    N += phi * phi.transpose();
    b += phi * delta;
  }
  const Eigen::Vector3d c = N.ldlt().solve(b);
  // expected δ = δ_s + A cos t: error of (c1, c2) against (0, A), relative to A
  return std::hypot(c[1], c[2] - A_ref) / A_ref;
}


std::string steps(const RunStats& st) {
  return " [steps " + std::to_string(static_cast<long>(st.get("steps"))) + ", error-test fails " +
         std::to_string(static_cast<long>(st.get("error_test_failures"))) + ", root events " +
         std::to_string(static_cast<long>(st.get("root_events"))) + "]";
}

/// err(rtol = 1e-6) < k·1e-6, err(1e-9) < k·1e-9 and err(1e-6)/err(1e-9) ≥ min_ratio (min_ratio 0: no check).
void check_scaling(const std::string& what, double e6, double e9, double k, double min_ratio) {
  BOOST_TEST_MESSAGE("    " << what << ": err(rtol 1e-6) " << e6 << ", err(rtol 1e-9) " << e9 << ", ratio " << e6 / e9
                            << " (bound " << k << "·rtol, ratio >= " << min_ratio << ")");
  BOOST_TEST(e6 < k * 1e-6);
  BOOST_TEST(e9 < k * 1e-9);
  if (min_ratio > 0) BOOST_TEST(e6 / e9 >= min_ratio);
}

const double kRtols[2] = {1e-6, 1e-9};
const Scales kWall{1e-4, 1e-4, 1e-4, 1e-4};  // δ_s, δ_s ω0, δ_s ω0/a, ρ ≈ 1.5 δ_s

}  // namespace

// R1, restitution=exact (e = 0.05; paper mode's e v0 ≈ 5e-6 is a near-total cancellation), 3D s–s and 2D s–l,
// onset at t0 = 4/3, with and without root_events. Sampled at 15 times in [0, t_d] and at t_m (E46).
// Without root events (max over methods; rtol 1e-6 / 1e-9): history 2.1e-4 / 1.5e-7 (≤ 210·rtol), δ_max the same,
// rebound (/e v0) 1.1e-2 / 1.5e-5; the kinks at onset/release are passed by step rejection (ERK: 16–37
// error-test failures per collision) and the errors still shrink ≥ 133× (history) and ≥ 138× (rebound) per
// 1000× rtol. Bounds 1e3·rtol (history, δ_max), 5e4·rtol (rebound, i.e. 2.5e3·rtol relative to v0), ratio ≥ 30.
// With root events the adapter re-integrates to the numerical crossing (protocol 2 in arkode_integrator.cpp)
// instead of restarting from ARKODE's interpolated y(t_root) (that gave rebound errors 1.7e-4–1.2e-2 / 7.3e-8–
// 3.2e-5, mostly worse than without events). Measured: history 3.8e-6 / 3.7e-8 (≤ 37·rtol, ratios 64–176), δ_max
// 5.5e-7 / 1.4e-9 (≤ 1.4·rtol, ratios 166–710), rebound 2.9e-4 (ERK 3D; 1.7e-6–2.3e-6 otherwise) / 2.0e-7
// (≤ 290·rtol; at 1e-9 ERK 2.0e-8–3.7e-8, imex/dirk 2D and spgmr 1.2e-8–1.3e-8, imex/dirk 3D 2.0e-7). Rebound
// ratios 53–13900 except imex/dirk 3D, 9.8: its rtol-1e-6 error is only 2·rtol, and its rtol-1e-9 one depends
// on the step sequence (1.3e-8–1.6e-8 with the crossing step 10× shorter or longer). Bounds with events:
// history 150·rtol, ratio ≥ 30; δ_max 5·rtol, ratio ≥ 50; rebound 1e3·rtol (50·rtol relative to v0), ratio ≥ 4.
BOOST_DATA_TEST_CASE(r1_head_on, bdata::xrange(kNumMethods), mi) {
  const MethodSpec& M = kMethods[mi];
  for (bool roots : {false, true})
    for (int dim : {3, 2}) {
      R1Errors e[2];
      for (int r = 0; r < 2; ++r) {
        e[r] = r1(dim, dim == 3 ? 1.0 : 1.4, tight(M, kRtols[r], {1e-2, 1e-1, 1e-1, 1e-2}, roots));
        BOOST_TEST_MESSAGE(M.label << " R1 dim " << dim << " rtol " << kRtols[r] << " root_events " << roots
                                   << steps(e[r].stats));
      }
      check_scaling("history", e[0].history, e[1].history, roots ? 150 : 1e3, 30);
      check_scaling("delta_max", e[0].delta_max, e[1].delta_max, roots ? 5 : 1e3, roots ? 50 : 30);
      check_scaling("rebound", e[0].rebound, e[1].rebound, roots ? 1e3 : 5e4, roots ? 4 : 30);
    }
}

// R2 released at δ = 0, at rest, T = 40, sampled every 0.5: 3D ν = 0 (E48) and 2D ν = 0.1 (E49).
// Measured: ≤ 1.4e-6 / 5.1e-9 δ_s (≤ 5.1·rtol), ratios 96–420. Bounds 20·rtol, ratio ≥ 50.
BOOST_DATA_TEST_CASE(r2_release, bdata::xrange(kNumMethods), mi) {
  const MethodSpec& M = kMethods[mi];
  double a[2], b[2];
  for (int r = 0; r < 2; ++r) {
    RunStats sa, sb;
    a[r] = r2(3, 0.0, tight(M, kRtols[r], kWall), &sa);
    b[r] = r2(2, 0.1, tight(M, kRtols[r], kWall), &sb);
    BOOST_TEST_MESSAGE(M.label << " R2 rtol " << kRtols[r] << ": 3D nu=0" << steps(sa) << "; 2D nu=0.1" << steps(sb));
  }
  check_scaling("E48 3D nu=0 (/delta_s)", a[0], a[1], 20, 50);
  check_scaling("E49 2D nu=0.1 (/delta_s)", b[0], b[1], 20, 50);
}

// R3: 5 small grains on the wall, 3D, μ = 0.5, checked every Δt_chk = 10 until S(1e-10). Measured: S at
// t = 240–250 for every method; overlap errors 1.9e-7–7.1e-7 relative, independent of rtol (an equilibrium is a
// fixed point of every RK map; what is left is the residual force allowed by S). Bound: |F| < 1e-10 per grain
// gives a contact-force error ≤ 5·1e-10 (sum over the grains above), i.e. ≤ 5e-10/K relative to the smallest
// overlap 1e-4: 5e-6.
BOOST_DATA_TEST_CASE(r3_column, bdata::xrange(kNumMethods), mi) {
  const MethodSpec& M = kMethods[mi];
  for (double rtol : kRtols) {
    const R3Result c = r3(3, 0.5, tight(M, rtol, kWall));
    BOOST_TEST_MESSAGE(M.label << " R3 rtol " << rtol << ": S(1e-10) at t = " << c.t_rest
                               << ", max relative overlap error vs E50 " << c.err);
    BOOST_TEST(c.t_rest > 0);
    BOOST_TEST(c.err < 5e-6);
  }
}

// R5, μ = 0.5, v0 = 0.01, 3D and 2D. Sliding: v and aω vs E52 (with the spring-loading delay t_load/2, see
// r5()) at 0.1…0.9 t_r; measured ≤ 1.3e-7 v0 (ERK 3D at rtol 1e-6), 1.4e-9–2.1e-9 otherwise at both rtols
// (the remaining error of the linear-ramp loading model, not of the integrator): bound 1e-6, no ratio.
// Rolling: time average over 70 whole periods of the undamped tangential oscillation (ω_t = √(K_t k/m)), so the
// oscillation averages out exactly and v_avg = v∞ up to integration error. Measured 2.4e-9–1.6e-7 / 1.1e-11–
// 8.7e-11 (≤ 0.16·rtol), ratios 189–14400. Bounds 1·rtol, ratio ≥ 30.
BOOST_DATA_TEST_CASE(r5_slide_to_roll, bdata::xrange(kNumMethods), mi) {
  const MethodSpec& M = kMethods[mi];
  for (int dim : {3, 2}) {
    R5Result q[2];
    for (int r = 0; r < 2; ++r) {
      q[r] = r5(dim, tight(M, kRtols[r], kWall));
      BOOST_TEST_MESSAGE(M.label << " R5 dim " << dim << " rtol " << kRtols[r] << ": sliding max err (/v0) "
                                 << q[r].slide << steps(q[r].stats));
      BOOST_TEST(q[r].slide < 1e-6);
    }
    check_scaling("rolling v_avg/v_inf - 1", q[0].roll, q[1].roll, 1, 30);
  }
}

// R6, 2D small grain. Flow (E54): v_f0 from Θ with tiny g' (trick of test_rolling_and_drag.cpp), 6 drag times.
// Measured v ≤ 3.5e-7 / 1.3e-9, x ≤ 3.5e-7 / 2.4e-9 (≤ 2.4·rtol); x ratio 19 for ERK (98–280 otherwise).
// Bounds 10·rtol, ratio ≥ 10. dirk puts every term in f_I, and the fluid forcing has no Jacobian (it depends on x
// through φ_i), so the klu setup refuses it with a ConfigError (checked). Settling under gravity without flow
// (E55, 12 drag times) runs with all four: measured ≤ 5.4e-7 / 2.3e-9, ratios 226–274; same bounds.
BOOST_DATA_TEST_CASE(r6_drag, bdata::xrange(kNumMethods), mi) {
  const MethodSpec& M = kMethods[mi];
  const Scales drag{1e-3, 1e-3, 1e-3, 1e-3};
  if (std::string(M.method) == "dirk") {
    BOOST_CHECK_THROW(r6(1.0, tight(M, 1e-6, drag)), ConfigError);
  } else {
    R6Result d[2];
    for (int r = 0; r < 2; ++r) d[r] = r6(1.0, tight(M, kRtols[r], drag));
    BOOST_TEST_MESSAGE(M.label << " R6 flow (E54)");
    check_scaling("E54 v (/|v0 - u|)", d[0].v, d[1].v, 10, 10);
    check_scaling("E54 x (/(tau |v0 - u|))", d[0].x, d[1].x, 10, 10);
  }
  double e[2];
  for (int r = 0; r < 2; ++r) e[r] = r6_settling(tight(M, kRtols[r], kWall));
  BOOST_TEST_MESSAGE(M.label << " R6 settling (E55)");
  check_scaling("E55 v_z (/v_T)", e[0], e[1], 10, 10);
}

// R7, 3D, z0 = 1e-5, ω_b = ω0 = 1 (resonance, lag π/2; sign convention as in test_plate_and_column.cpp: the
// steady overlap is δ_s + A cos t). Fit of δ = c0 + c1 sin t + c2 cos t over 2 periods after t = 40 (64 samples);
// error |(c1, c2) − (0, A)|/A. Measured 1.0e-6–8.0e-6 / 4.5e-9–4.3e-8 (≤ 43·rtol), ratios 153–222.
// Bounds 200·rtol, ratio ≥ 50.
BOOST_DATA_TEST_CASE(r7_vibrated, bdata::xrange(kNumMethods), mi) {
  const MethodSpec& M = kMethods[mi];
  const double e6 = r7(3, tight(M, 1e-6, kWall)), e9 = r7(3, tight(M, 1e-9, kWall));
  BOOST_TEST_MESSAGE(M.label << " R7");
  check_scaling("E58 (c1, c2) vs (0, A), /A", e6, e9, 200, 50);
}

namespace {

// ---- ERK orders -----------------------------------------------------------------------------------------
/// max |δ − ref|/δ_s at t = 2, 4, 6, 8 for a 3D small grain started at rest at δ0 = δ_s/2 (ν = 0), fixed step h.
double r2_fixed(const std::string& table, double h) {
  PhysicsParams p = isolated_physics(3);
  p.grains.gravity = 1e-2;
  const double delta_s = 1e-2, a = 0.5;
  Bed bed = empty_bed(3);
  add_grain(bed, 1.0, vec({50.0, 50.0, a - 0.5 * delta_s}), vec({0.0, 0.0, 0.0}));
  IntegratorSettings s;
  s.method = dem::IntegratorMethod::Erk;
  s.table = table;
  s.fixed_step = true;
  s.dt = h;
  Run run = make_run(p, bed, s);
  double err = 0;
  for (int k = 1; k <= 4; ++k) {
    const double t = 2.0 * k;
    run.integrator->advance_to(t);
    err = std::max(err, std::abs((a - height(run, 0)) - r2_reference(t, delta_s, 0.5 * delta_s, wall_beta(1.0), 1.0)) /
                            delta_s);
  }
  return err;
}

}  // namespace

// Observed order of each ERK table, fixed step, on R2 started at δ0 = δ_s/2 at rest (3D, ν = 0, β' = 0.9536 < ω0 = 1):
// the overlap oscillates in [δ_s/2, 1.5 δ_s] and decays, so the contact never opens and the RHS is smooth. Here
// g' = 1e-2 (δ_s = 1e-2) instead of 1e-4: the problem is linear, so the relative error in δ/δ_s is the same, but
// the roundoff floor, eps·z/δ_s, drops from ≈ 2.5e-12 (measured with g' = 1e-4, where Verner and Fehlberg
// flattened below h = 1/8 and 1/5) to ≈ 2.5e-14. Error = max over t = 2, 4, 6, 8 of |δ − ref|/δ_s; the step
// sizes h = 2/n keep every sample on the step grid, and each range is where the local slopes have settled
// (Cash–Karp from h = 0.5 gave 4.50, pre-asymptotic; Dormand–Prince from h = 0.5 gave 5.47), with the
// smallest error ≥ 1.9e-12, ~75× the floor. Least-squares slope of log err vs log h within ±0.5 of the design
// order. Measured: 2.02, 3.08, 3.06 (DEMARK_DAMPED_5_2_3), 4.07, 4.84, 5.28, 5.82, 8.29.
BOOST_AUTO_TEST_CASE(erk_orders) {
  struct T { const char* name; int order; std::vector<int> n; };
  const T tables[] = {{"ARKODE_HEUN_EULER_2_1_2", 2, {16, 20, 32, 64, 128}},
                      {"ARKODE_BOGACKI_SHAMPINE_4_2_3", 3, {16, 20, 32, 64, 128}},
                      {"DEMARK_DAMPED_5_2_3", 3, {16, 20, 32, 64, 128}},
                      {"ARKODE_ARK436L2SA_ERK_6_3_4", 4, {8, 10, 12, 16, 20, 32}},
                      {"ARKODE_CASH_KARP_6_4_5", 5, {8, 10, 12, 16, 20}},
                      {"ARKODE_DORMAND_PRINCE_7_4_5", 5, {8, 10, 12, 16, 20, 24}},
                      {"ARKODE_VERNER_8_5_6", 6, {12, 16, 20, 24}},
                      {"ARKODE_FEHLBERG_13_7_8", 8, {4, 5, 6, 7, 8}}};
  for (const T& t : tables) {
    std::string line;
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (int n : t.n) {
      const double h = 2.0 / n, e = r2_fixed(t.name, h);
      char buf[64];
      std::snprintf(buf, sizeof buf, " h=%.4g:%.3e", h, e);
      line += buf;
      sx += std::log(h), sy += std::log(e), sxx += std::log(h) * std::log(h), sxy += std::log(h) * std::log(e);
    }
    const double k = static_cast<double>(t.n.size());
    const double slope = (k * sxy - sx * sy) / (k * sxx - sx * sx);
    BOOST_TEST_MESSAGE(t.name << " fitted order " << slope << " (design " << t.order << "):" << line);
    BOOST_TEST(std::abs(slope - t.order) <= 0.5);
  }
}
