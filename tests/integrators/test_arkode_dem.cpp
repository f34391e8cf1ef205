// test_arkode_dem.cpp — the ARKODE adapters on the DEM model (SPEC §11; STYLE §7 "equivalence",
// "invariance", §8), on a 50-grain bidisperse pile (the builder of tests/models/test_invariance.cpp).
//  1. agreement: Verlet (E13b, dt → 0), ERK and IMEX/KLU (rtol → 0) converge to one trajectory of the
//     same ODE, in 2D and 3D, μ = 1, ν = 0.1, g' = 1e-4, over 50 time units; the differences to the
//     tightest ERK shrink monotonically along each sequence. E13a Verlet converges to it as well.
//  2. resize invariance: on a vibrated plate, fixed-step ERK with a rebuild + Resize after every step gives
//     the trajectory of a rebuild every 20 steps (bitwise for μ = 0; μ = 1 is a known failure, see below).
//  3. failure: `demark run` with a huge fixed step exits with status 2, names the failing ARKODE call, the
//     time and the step size, leaves run.output untouched and writes a readable <output>.failed.h5.
#define BOOST_TEST_MODULE test_arkode_dem
#include <boost/test/unit_test.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "dem_system.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;
namespace fs = std::filesystem;

namespace {

constexpr int kGrains = 50;

double contact_time() { return M_PI * std::sqrt(0.5); }  // t_c,ss = π√(m_ss/K), m_ss = 1/2

/// Positions, velocities and spins by grain id.
struct Snapshot {
  double t = 0.0;
  std::map<std::int64_t, Eigen::VectorXd> x, v, w;
  RunStats stats;
  double wall_s = 0.0;
};

Snapshot snapshot(const Run& r) {
  const Bed b = r.bed();
  Snapshot s;
  s.t = r.integrator->time();
  for (Eigen::Index g = 0; g < b.n_grains(); ++g) {
    s.x[b.grain_id[g]] = b.x.col(g);
    s.v[b.grain_id[g]] = b.v.col(g);
    s.w[b.grain_id[g]] = b.w.col(g);
  }
  s.stats = r.integrator->stats();
  return s;
}

/// Largest component-wise difference over grain ids; positions by minimum image along the periodic axes
/// (x in 2D, x and y in 3D), so a grain that crossed the box edge in one run only is not a difference of L.
double max_dx(const Snapshot& a, const Snapshot& b, double box) {
  BOOST_REQUIRE(a.x.size() == b.x.size());
  double m = 0.0;
  for (const auto& [id, xa] : a.x) {
    const auto it = b.x.find(id);
    BOOST_REQUIRE(it != b.x.end());
    Eigen::VectorXd d = xa - it->second;
    for (Eigen::Index k = 0; k + 1 < d.size(); ++k) d[k] -= box * std::round(d[k] / box);
    m = std::max(m, d.cwiseAbs().maxCoeff());
  }
  return m;
}

double max_dv(const Snapshot& a, const Snapshot& b) {
  double m = 0.0;
  for (const auto& [id, va] : a.v) m = std::max(m, (va - b.v.at(id)).cwiseAbs().maxCoeff());
  return m;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Snapshot run_to(const PhysicsParams& p, const Bed& bed, const IntegratorSettings& s, double t_end,
                NeighborSettings n = {}) {
  const auto t0 = std::chrono::steady_clock::now();
  Run r = make_run(p, bed, s, n);
  r.integrator->advance_to(t_end);
  Snapshot snap = snapshot(r);
  snap.wall_s = seconds_since(t0);
  return snap;
}

/// Adaptive ARKODE settings with every absolute tolerance tied to rtol: positions are O(1–10) σ_s, so
/// atol_x = rtol; velocities, spins and ζ are O(1e-2), so their atol is rtol·1e-2 (a fixed atol would
/// dominate the error test once rtol is small and stop the sequence from converging).
IntegratorSettings adaptive(const std::string& method, double rtol) {
  IntegratorSettings s;
  s.method = dem::method_named(method);
  s.rtol = rtol;
  s.atol_x = rtol;
  s.atol_v = s.atol_w = s.atol_xi = 1e-2 * rtol;
  s.linear_solver = dem::LinearSolver::Klu;
  return s;
}

struct Sequence {
  std::string name;
  std::vector<std::string> labels;
  std::vector<Snapshot> runs;
};

// ---- 1. cross-integrator agreement ----

constexpr double kHorizon = 50.0;

template <int D>
void check_agreement(std::vector<double> imex_rtols, double imex_bound) {
  const PhysicsParams p = pile_physics(D);
  const Bed bed = pile(D, 7);
  const double tc = contact_time();
  // ARKODE runs rebuild every 10 steps: with the automatic rule (rebuild once a displacement exceeds skin/2)
  // ERK stops with "step size cut to 2.6e-15 below round-off" at t = 3.39 (2D, rtol 1e-5): the stage test
  // (+1 beyond skin/2) and the rebuild test use the same bound, so accepted steps approach it from below,
  // each shorter than the last, and the rebuild never fires (reported).
  NeighborSettings every_step;
  every_step.rebuild_every = 10;

  Sequence verlet_c{"verlet_continuous", {}, {}}, verlet_d{"verlet", {}, {}}, erk{"erk", {}, {}}, imex{"imex/klu", {}, {}};
  for (int div : {50, 100, 200, 400}) {
    verlet_c.labels.push_back("dt = t_c/" + std::to_string(div));
    verlet_c.runs.push_back(run_to(p, bed, verlet(tc / div, false), kHorizon));
    verlet_d.labels.push_back("dt = t_c/" + std::to_string(div));
    verlet_d.runs.push_back(run_to(p, bed, verlet(tc / div, true), kHorizon));
  }
  for (double rtol : {1e-5, 1e-7, 1e-9}) {
    std::ostringstream l;
    l << "rtol = " << rtol;
    erk.labels.push_back(l.str());
    erk.runs.push_back(run_to(p, bed, adaptive("erk", rtol), kHorizon, every_step));
  }
  for (double rtol : imex_rtols) {
    std::ostringstream l;
    l << "rtol = " << rtol;
    imex.labels.push_back(l.str());
    imex.runs.push_back(run_to(p, bed, adaptive("imex", rtol), kHorizon, every_step));
  }
  const Snapshot& ref = erk.runs.back();
  // (values first: a BOOST_REQUIRE inside a BOOST_TEST_MESSAGE expression swallows the message)
  for (const Sequence* s : {&verlet_c, &verlet_d, &erk, &imex})
    for (std::size_t k = 0; k < s->runs.size(); ++k) {
      const Snapshot& r = s->runs[k];
      const double dx = max_dx(r, ref, p.box_length), dv = max_dv(r, ref);
      BOOST_TEST_MESSAGE(D << "D " << s->name << " " << s->labels[k] << ": max|dx| " << dx << ", max|dv| " << dv
                            << " vs erk rtol 1e-9; steps " << r.stats.get("steps") << ", rebuilds "
                            << r.stats.get("rebuilds") << ", resizes " << r.stats.get("resizes") << ", wall " << r.wall_s << " s");
    }
  for (std::size_t k = 0; k < verlet_c.runs.size(); ++k) {
    const double dx = max_dx(verlet_d.runs[k], verlet_c.runs[k], p.box_length), dv = max_dv(verlet_d.runs[k], verlet_c.runs[k]);
    BOOST_TEST_MESSAGE(D << "D verlet vs verlet_continuous " << verlet_c.labels[k] << ": max|dx| " << dx << ", max|dv| " << dv);
  }
  const double d_ie = max_dx(imex.runs.back(), ref, p.box_length);
  BOOST_TEST_MESSAGE(D << "D tightest imex vs erk rtol 1e-9: max|dx| " << d_ie);

  // monotone convergence of every sequence to the reference
  auto to_ref = [&](const Sequence& s, std::size_t k) { return max_dx(s.runs[k], ref, p.box_length); };
  for (const Sequence* s : {&verlet_c, &verlet_d, &imex})
    for (std::size_t k = 0; k + 1 < s->runs.size(); ++k)
      BOOST_TEST(to_ref(*s, k + 1) < to_ref(*s, k), s->name << " " << s->labels[k + 1]);
  BOOST_TEST(to_ref(erk, 1) < to_ref(erk, 0));
  // E13b Verlet is first order (v_{n+1/2} in the dashpot): dt/8 must gain ≥ 8^0.8 ≈ 5.3 (measured 8.9 in 2D,
  // 8.1 in 3D)
  BOOST_TEST(to_ref(verlet_c, 0) / to_ref(verlet_c, 3) >= 5.3);
  // tightest Verlet: measured 1.8e-4 (2D), 2.3e-4 (3D) = first-order error of t_c/400; margin ~2×
  BOOST_TEST(to_ref(verlet_c, 3) <= 5e-4);
  // ERK rtol 1e-7 vs 1e-9: measured 2.5e-6 (2D), 9.9e-6 (3D); bound 5e-5
  BOOST_TEST(to_ref(erk, 1) <= 5e-5);
  // tightest imex vs tightest ERK: without root finding the contact onsets (dashpot jump) limit both to
  // about the rtol·(onsets) level; measured 3.4e-8 (2D, rtol 1e-9); 3D uses imex_rtols (see below)
  BOOST_TEST(d_ie <= imex_bound);
  // E13a vs E13b Verlet is a model difference that vanishes as dt → 0 (not monotone step to step: measured
  // 7.1e-4, 1.7e-4, 1.8e-4, 7.4e-5 in 2D): t_c/400 must be ≥ 4× closer than t_c/50
  const double dd0 = max_dx(verlet_d.runs.front(), verlet_c.runs.front(), p.box_length);
  const double dd3 = max_dx(verlet_d.runs.back(), verlet_c.runs.back(), p.box_length);
  BOOST_TEST(dd3 * 4 <= dd0);
}

// ---- 2. resize invariance on a vibrated plate ----

struct VibratedRun {
  std::vector<Snapshot> steps;
  int contact_changes = 0;  ///< steps at which the number of active contacts changed
  Eigen::Index min_active = 1 << 30, max_active = 0;
  double max_speed = 0.0;
};

template <int D>
PhysicsParams vibrated_physics(double mu) {
  PhysicsParams p = pile_physics(D);
  p.contact.friction = mu;
  p.fluid.viscosity = 0.0;  // SPEC P1: no fluid while vibrating
  p.grains.gravity = 0.01;  // Γ = z0ω²/g = 5: the pile leaves the plate and lands within each period
  p.plate.vibrate = true;
  p.plate.amplitude = 0.05;
  p.plate.frequency = 1.0;
  p.plate.vibration_end = 1e6;
  return p;
}

template <int D>
VibratedRun vibrated(const std::string& method, int rebuild_every, int steps, double dt, double mu) {
  IntegratorSettings s = adaptive(method, 1e-6);
  s.fixed_step = true;
  s.dt = dt;
  NeighborSettings n;
  n.rebuild_every = rebuild_every;
  // skin/2 = 0.5 bounds the displacement over 20 steps (a stage beyond it is a fatal +1 in fixed-step mode)
  n.skin = 1.0;
  Run r = make_run(vibrated_physics<D>(mu), pile(D, 11), s, n);
  VibratedRun out;
  Eigen::Index last_active = -1;
  for (int k = 1; k <= steps; ++k) {
    r.integrator->advance_to(k * s.dt);
    out.steps.push_back(snapshot(r));
    const Eigen::Index active = r.model->active_contacts(r.integrator->time(), r.y());
    if (last_active >= 0 && active != last_active) ++out.contact_changes;
    last_active = active;
    out.min_active = std::min(out.min_active, active);
    out.max_active = std::max(out.max_active, active);
    out.max_speed = std::max(out.max_speed, r.model->diagnostics(r.integrator->time(), r.y(), 1e-10).max_speed);
  }
  return out;
}

template <int D>
void check_resize_invariance(const std::string& method, int steps, double dt, double mu) {
  const VibratedRun every = vibrated<D>(method, 1, steps, dt, mu), every20 = vibrated<D>(method, 20, steps, dt, mu);
  const double box = vibrated_physics<D>(mu).box_length;
  double dx = 0.0;
  for (int k = 0; k < steps; ++k) dx = std::max(dx, max_dx(every.steps[k], every20.steps[k], box));
  const RunStats& s1 = every.steps.back().stats;
  const RunStats& s20 = every20.steps.back().stats;
  BOOST_TEST_MESSAGE(D << "D fixed-step " << method << ", mu = " << mu << ", " << steps << " steps: max|dx| every step vs every 20 " << dx
                        << "; resizes " << s1.get("resizes") << " vs " << s20.get("resizes") << "; active contacts "
                        << every.min_active << "–" << every.max_active << ", changed at " << every.contact_changes
                        << " steps; max speed " << every.max_speed);
  // Tolerance 1e-9: slots are sorted by PairKey, separated slots add no force and their ζ is deleted at the
  // end of the step in which they separated whatever the rebuild schedule (E14, delete_separated_history),
  // so both runs evaluate the same expressions; only summation order inside a Resize can differ (roundoff).
  BOOST_TEST(dx <= 1e-9);
  BOOST_TEST(s1.get("resizes") >= steps - 1);  // a Resize after every step (the first one may be a no-op)
  BOOST_TEST(s20.get("resizes") <= steps / 20 + 1);
  BOOST_TEST(every.contact_changes >= steps / 10);  // contacts open and close throughout
}

}  // namespace

// μ = 0 (no ζ): Resize after every step is exact — measured max|dx| = 0 (bitwise) in 2D and 3D.
BOOST_AUTO_TEST_CASE(resize_invariance_2d_erk_frictionless) { check_resize_invariance<2>("erk", 400, contact_time() / 50, 0.0); }
BOOST_AUTO_TEST_CASE(resize_invariance_3d_erk_frictionless) { check_resize_invariance<3>("erk", 400, contact_time() / 50, 0.0); }
// μ = 1: measured max|dx| = 0 (2D) and 2.9e-14 (3D). Before ζ of separated pairs was deleted at the end of
// each step (it used to wait for the next rebuild) this was 1.1e-3 and 9.6e-4: the test does catch it.
BOOST_AUTO_TEST_CASE(resize_invariance_2d_erk_friction) {
  check_resize_invariance<2>("erk", 400, contact_time() / 50, 1.0);
}
BOOST_AUTO_TEST_CASE(resize_invariance_3d_erk_friction) {
  check_resize_invariance<3>("erk", 400, contact_time() / 50, 1.0);
}
// (imex fixed-step is not included: it stops with ARK_CONV_FAILURE at t = 1.3329 for dt = t_c/50 and t_c/200
// alike on this scene, μ = 0; reported.)

// ---- 3. a deliberately failing CLI run ----

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int shell_status(const std::string& cmd) {
  const int raw = std::system(cmd.c_str());
  return (raw != -1 && WIFEXITED(raw)) ? WEXITSTATUS(raw) : -1;
}

BOOST_AUTO_TEST_CASE(huge_fixed_step_fails_cleanly) {
  const fs::path dir = fs::temp_directory_path() / ("demark_test_arkode_dem_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string out = (dir / "out.h5").string(), err = (dir / "stderr").string();
  { std::ofstream(out) << "sentinel"; }
  // 40 grains on the lattice; checks never cut a step (SPEC §8.0), so the first step is the whole h = 50,
  // whose stage at t = 40 is refused by the rhs (+1), fatal in fixed-step mode: the last accepted state is t = 0
  const std::string cmd = std::string("'") + DEM_BINARY +
                          "' run --set bed.n_grains=40 --set bed.sites_x=10 --set integrator.method=erk"
                          " --set integrator.fixed_step=true --set integrator.dt=50 --set run.t_end=1000"
                          " --set 'run.output=\"" + out + "\"' --quiet >/dev/null 2>'" + err + "'";
  const int status = shell_status(cmd);
  const std::string text = read_text(err);
  BOOST_TEST_MESSAGE("status " << status << ", stderr:\n" << text);
  BOOST_TEST(status == 2);
  BOOST_TEST(text.find("ERKStepEvolve failed with ARK_UNREC_RHSFUNC_ERR") != std::string::npos);
  BOOST_TEST(text.find("recoverable RHS failure in fixed-step mode") != std::string::npos);
  BOOST_TEST(text.find("at t = 0 (last accepted; ARKODE at t = 40)") != std::string::npos);
  BOOST_TEST(text.find("attempted step h = 50") != std::string::npos);
  BOOST_TEST(read_text(out) == "sentinel");  // the output is left untouched
  BOOST_TEST(fs::exists(out + ".failed.h5"));
  const int inspect = shell_status(std::string("'") + DEM_BINARY + "' inspect '" + out + ".failed.h5' >'" +
                                   (dir / "inspect").string() + "' 2>&1");
  const std::string shown = read_text((dir / "inspect").string());
  BOOST_TEST(inspect == 0);
  BOOST_TEST(shown.find("time             0\n") != std::string::npos, shown);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

BOOST_AUTO_TEST_CASE(agreement_2d) { check_agreement<2>({1e-5, 1e-7, 1e-9}, 3e-7); }
// 3D imex/KLU costs ~12 ms per step here (KLU refactor every step), 176 s at rtol 1e-9: the 3D sequence
// stops at 1e-6 (9 + 17 + 28 s loaded). Measured 3D imex rtol 1e-6 vs ref 3.3e-5 (1e-7: 4.1e-6); bound 3×.
BOOST_AUTO_TEST_CASE(agreement_3d) { check_agreement<3>({1e-4, 1e-5, 1e-6}, 1e-4); }

