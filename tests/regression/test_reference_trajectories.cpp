#define BOOST_TEST_MODULE regression_trajectories
#include <boost/test/unit_test.hpp>

// Regression against the stored trajectories in data/regression/<scene>.h5 (written by
// `bench_accuracy --scene <scene> --write-regression data/regression/<scene>.h5`, see data/README.md): R1,
// Walton, the oblique stick-slip collision and the 2D/3D μ = 1 piles over 14 t_c (benchmarks/accuracy_scenes.hpp,
// the same scenes as the work-precision benchmark). Each file holds a reference (ERK Verner 8(5)6, rtol 1e-11), its
// check (rtol 1e-10) and the runs of Verlet dt = t_c/50, ERK Dormand–Prince 5(4) rtol 1e-6 and IMEX ARK436L2SA
// (KLU) rtol 1e-6. The test reruns those three and asserts, per method:
//  (a) reproduction: the rerun equals the stored run of the same method to kRepro (max over outputs of the RMS
//      position difference, and the same for velocities). This is what catches a change that moves
//      trajectories. Same code and build give exactly 0 (measured). kRepro = 1e-12 leaves room for roundoff-level
//      differences of Verlet (a fixed-step map: μ = 1 → 1 + 1e-8 moves the 2D pile by 1e-10 σ_s, rebuilding
//      every step by 0) and still sees that change; for adaptive ARKODE runs any change, even roundoff, can
//      flip a step decision and move the trajectory by about the method's error (see the last test case).
//  (b) accuracy: the rerun's error against the reference stays below kAccuracyFactor (3) × the error measured
//      when the file was written (the stored run against the stored reference), so the test still says
//      something physical if the files are regenerated after an intended change; and (c) for R1 and Walton the
//      closed forms (E44, E31; E51) hold to 3× the measured error of each method (numbers in the table below).
// The references themselves are checked converged: reference vs check < 1e-8 σ_s (measured 1e-10...7e-10).

#include <cmath>
#include <string>
#include <vector>

#include "../../benchmarks/accuracy_scenes.hpp"

using namespace dem;
using namespace dem::accuracy;

namespace {

constexpr double kRepro = 1e-12;          // σ_s (positions) and velocity units; see (a)
constexpr double kAccuracyFactor = 3.0;   // see (b)
constexpr double kReferenceAgree = 1e-8;  // σ_s

std::string file_of(const std::string& scene) { return std::string(DEM_TEST_DATA_DIR) + "/regression/" + scene + ".h5"; }

double velocity_difference(const Trajectory& a, const Trajectory& b, int dim) {
  double e = 0;
  const Eigen::Index n = b.v.cols() / dim;
  for (Eigen::Index k = 0; k < std::min(a.v.rows(), b.v.rows()); ++k)
    e = std::max(e, std::sqrt((a.v.row(k) - b.v.row(k)).squaredNorm() / static_cast<double>(n)));
  return e;
}

/// Closed-form bounds for (c): err1, err2 per method (3× the measured values quoted).
struct ClosedBound { double e1, e2; };
ClosedBound closed_bound(const std::string& scene, const std::string& method) {
  // Measured (code a76d52d, data/regression written with it): R1 δ(t)/δ_max: Verlet 2.13e-2, ERK 1.64e-5, IMEX
  // 6.2e-6; e relative: Verlet 4.28e-2, ERK 1.94e-4, IMEX 1.48e-5. Walton (Δv_t, aΔω)/μ(1+e)v0: Verlet 9.66e-3,
  // ERK 8.7e-6, IMEX 1.59e-6; rebound /(e v0): Verlet 5.30e-2, ERK 4.6e-5, IMEX 6.1e-5. Bounds 3× those.
  if (scene == "r1") {
    if (method == "verlet") return {6.4e-2, 1.3e-1};
    if (method == "erk") return {4.9e-5, 5.8e-4};
    return {1.9e-5, 4.4e-5};
  }
  if (method == "verlet") return {2.9e-2, 1.6e-1};
  if (method == "erk") return {2.6e-5, 1.4e-4};
  return {4.8e-6, 1.8e-4};
}

void check_scene(const std::string& name) {
  const Scene sc = make_scene(name);
  const std::string path = file_of(name);
  const Trajectory ref = read_trajectory(path, "reference"), check = read_trajectory(path, "reference_check");
  BOOST_REQUIRE_EQUAL(ref.t.size(), sc.outputs.size());
  const double agree = position_error(check, ref, sc.bed.dim);
  BOOST_TEST_MESSAGE(name << ": reference vs check (rtol 1e-11 vs 1e-10): " << agree << " sigma_s");
  BOOST_TEST(agree < kReferenceAgree);
  for (const auto& [method, settings] : regression_runs(sc)) {
    if (method == "reference" || method == "reference_check") continue;
    const Trajectory stored = read_trajectory(path, method);
    const PointResult r = run_point(sc, settings);
    BOOST_REQUIRE_MESSAGE(r.status == "ok", name << " " << method << ": " << r.status << " " << r.failure);
    const double dx = position_error(r.traj, stored, sc.bed.dim), dv = velocity_difference(r.traj, stored, sc.bed.dim);
    const double err = position_error(r.traj, ref, sc.bed.dim), err_stored = position_error(stored, ref, sc.bed.dim);
    BOOST_TEST_MESSAGE("  " << method << ": |rerun - stored| x " << dx << " v " << dv << "; error vs reference "
                            << err << " (stored run: " << err_stored << ")");
    BOOST_TEST(dx < kRepro, name << " " << method << ": trajectory moved by " << dx << " sigma_s");
    BOOST_TEST(dv < kRepro, name << " " << method << ": velocities moved by " << dv);
    BOOST_TEST(err < kAccuracyFactor * err_stored + 1e-14);
    BOOST_TEST(err > 100 * agree);  // the method's error is resolved by the reference (not at its floor)
    if (sc.closed_form && !sc.reference_primary) {
      const auto e = sc.closed_form(r.traj);
      const ClosedBound b = closed_bound(name, method);
      BOOST_TEST_MESSAGE("    closed form: " << sc.err1_name << " " << e.first << " " << sc.err2_name << " " << e.second);
      BOOST_TEST(e.first < b.e1);
      BOOST_TEST(e.second < b.e2);
      // the reference itself satisfies the closed form far better than any method tested
      const auto er = sc.closed_form(ref);
      BOOST_TEST_MESSAGE("    reference closed form: " << er.first << " " << er.second);
      BOOST_TEST(er.first < 1e-8);  // measured 3.6e-11 (R1), 1.7e-11 (Walton)
      BOOST_TEST(er.second < 1e-7);  // measured 1.5e-9, 1.5e-10
    }
  }
}

}  // namespace

BOOST_AUTO_TEST_CASE(r1_head_on) { check_scene("r1"); }
BOOST_AUTO_TEST_CASE(walton_sliding_impact) { check_scene("walton"); }
BOOST_AUTO_TEST_CASE(oblique_stick_slip) { check_scene("oblique"); }
BOOST_AUTO_TEST_CASE(pile_2d_mu1) { check_scene("pile2d_mu1"); }
BOOST_AUTO_TEST_CASE(pile_3d_mu1) { check_scene("pile3d_mu1"); }

// The oblique scene is what it claims: the contact sticks first (K_t|ζ_t| < μKδ while loaded) and then slips
// (at the Coulomb cap) before it opens. Sampled every t_c/50 with ERK DP5 at rtol 1e-8.
BOOST_AUTO_TEST_CASE(oblique_goes_from_stick_to_slip) {
  const Scene sc = make_scene("oblique");
  test::Run run = test::make_run(sc.physics, sc.bed, adaptive(sc, "erk", "ARKODE_DORMAND_PRINCE_7_4_5", 1e-8));
  int stick = 0, slip_after_stick = 0, contact = 0;
  for (int k = 1; k <= 450; ++k) {
    const double t = k * kTc / 50;
    if (t > sc.outputs.back()) break;
    run.integrator->advance_to(t);
    const BedDiagnostics d = run.model->diagnostics(t, run.y(), 1e-10);
    if (d.n_contacts == 0) continue;
    ++contact;
    if (d.n_at_cap == 0) ++stick;
    else if (stick > 0) ++slip_after_stick;
  }
  BOOST_TEST_MESSAGE("oblique: samples in contact " << contact << ", sticking " << stick << ", slipping after sticking "
                                                    << slip_after_stick);
  BOOST_TEST(stick >= 5);
  BOOST_TEST(slip_after_stick >= 5);
}

// The regression check can fail: a small physical change (μ = 1 → 1 + 1e-8 on the 2D pile) moves every method's
// trajectory by more than 10 kRepro. For Verlet, rebuilding the neighbour list every step (a pure roundoff-level
// reordering) moves nothing (measured 0). Under ARKODE a rebuild resizes and restarts the integrator, so rebuild
// timing, like any change at all, moves an adaptive trajectory by about its own error (measured 1e-5 σ_s for
// rebuild-every-step and for μ + 1e-9): adaptive step decisions are discontinuous in the data. Hence (a) is a
// same-build check: another compiler can flip a step decision, make (a) fail while (b) still holds, and then
// the files are to be regenerated (data/README.md).
BOOST_AUTO_TEST_CASE(regression_sees_small_changes) {
  Scene sc = make_scene("pile2d_mu1");
  const std::string path = file_of(sc.name);
  Scene perturbed = sc;
  perturbed.physics.contact.friction = 1.0 + 1e-8;
  for (const auto& [method, settings] : regression_runs(sc)) {
    if (method == "reference" || method == "reference_check") continue;
    const Trajectory stored = read_trajectory(path, method);
    const PointResult p = run_point(perturbed, settings);
    BOOST_REQUIRE(p.status == "ok");
    const double dp = position_error(p.traj, stored, 2);
    BOOST_TEST_MESSAGE("pile2d_mu1 " << method << ": mu + 1e-8 moves it by " << dp << " sigma_s");
    BOOST_TEST(dp > 10 * kRepro);
    if (method == "verlet") {
      NeighborSettings every_step;
      every_step.rebuild_every = 1;
      const PointResult q = run_point(sc, settings, every_step);
      BOOST_REQUIRE(q.status == "ok");
      const double dq = position_error(q.traj, stored, 2);
      BOOST_TEST_MESSAGE("  verlet, rebuild every step: " << dq << " sigma_s");
      BOOST_TEST(dq < kRepro);
    }
  }
}
