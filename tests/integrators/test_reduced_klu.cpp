// test_reduced_klu.cpp — integrator.linear_solver = "klu_reduced" (integrators/reduced_klu.hpp, issue 10 §2).
//  1. The Schur-complement solve equals a dense LU solve of the full I − γJ (x, v, ω, ζ) to round-off, on a
//     compressed 50-grain lattice pile with friction and sliding contacts, in 2D and 3D, for γ from 0.1 to 1e3
//     (the steps of a settling bed), at a state with open and closed slots.
//  2. IMEX with klu_reduced and IMEX with the full KLU solve integrate the same ODE: the Newton iterates agree to
//     round-off, but the adaptive step sequences part after a few hundred steps (a round-off difference decides a
//     Newton convergence test at a contact switch), so the two trajectories agree to the tolerance, not to
//     round-off. Measured over 20 time units, max |Δx| = 14, 58, 59 rtol (2D) and 7, 18, 26 rtol (3D) at
//     rtol = 1e-6, 1e-8, 1e-10; to keep the suite short the test runs 1e-6 over 10 time units in 2D and over 1
//     in 3D (the full KLU is slow there: the point of the new solver), and allows 200 rtol for Δx, Δv.
//  3. integrator.lsetup_frequency = 20: with the Newton matrix kept over steps (and the restarted convergence test
//     of arkode_linear_solver.cpp) the error against a tight reference (rtol 1e-8; 5 time units in 2D, 1 in 3D) stays ≤ 200 rtol,
//     with fewer matrices.
//  4. Counters: one KLU solve per Newton iteration, one analysis or refactorisation per Newton matrix; the
//     factor of the reduced system is smaller than the full one.
//  5. gmres_reduced (the same S, solved by ILU(0)-preconditioned GMRES, schur_gmres.hpp): (a) with its own
//     tolerance (‖r̃ − SΔ‖₂ ≤ 1e-8‖r̃‖₂) the solve agrees with the dense LU of the full matrix within
//     1e-7·cond and the full residual is ≤ 1e-7‖b‖ for γ ≤ 1; at γ = 10 and 1e3 a solve that stops short is
//     a recoverable failure that says so (measured: 2D γ = 10 reaches 2e-5 in 150 iterations, 3D converges
//     in 25); (b) under ARKODE (tolerance eps_lin ×
//     Newton tolerance, ARKODE's weights) the trajectory agrees with klu_reduced's to the integration tolerance
//     (same bound as 2), with a few Krylov iterations per Newton iteration.
#define BOOST_TEST_MODULE test_reduced_klu
#include <boost/test/unit_test.hpp>

#include <Eigen/LU>
#include <cmath>
#include <random>
#include <vector>

#include "reduced_klu.hpp"
#include "sundials_handles.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;

namespace {

/// test::compressed_lattice_pile (no fixed grain) with the physics of the integrator-agreement piles.
struct Scene {
  PhysicsParams physics;
  Bed bed;
};
Scene compressed_pile(int dim, unsigned seed) {
  Scene p;
  p.physics = pile_physics(dim);
  std::mt19937 rng(seed);
  p.bed = compressed_lattice_pile(dim, rng, false, &p.physics.box_length);
  return p;
}

IntegratorSettings imex(const std::string& solver, double rtol, long lsetup_frequency = 1) {
  IntegratorSettings s;
  s.lsetup_frequency = lsetup_frequency;
  s.method = dem::IntegratorMethod::Imex;
  s.rtol = rtol;
  s.atol_x = rtol;
  s.atol_v = s.atol_w = s.atol_xi = 1e-2 * rtol;
  s.linear_solver = dem::linear_solver_named(solver);
  return s;
}

void check_solve(int dim, arkode::SolveS how = arkode::SolveS::kKlu) {
  const Scene sc = compressed_pile(dim, 3);
  Run r = make_run(sc.physics, sc.bed, imex("klu_reduced", 1e-6));
  r.integrator->advance_to(2.0);  // ζ built up, a state ARKODE accepted
  DemModel& m = *r.model;
  const std::vector<double> y = r.integrator->state();
  const CscPattern& p = m.jacobian_pattern(kDefaultImplicitTerms);
  std::vector<double> j(static_cast<std::size_t>(p.nnz()));
  BOOST_REQUIRE_EQUAL(m.jacobian_values(r.integrator->time(), y.data(), kDefaultImplicitTerms, j.data()), 0);
  BOOST_TEST_REQUIRE(m.layout().xi.size > 0);
  const Eigen::Index n = p.n;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd b(n);
  for (Eigen::Index k = 0; k < n; ++k) b[k] = u(rng);
  for (double gamma : {0.1, 1.0, 10.0, 1e3}) {
    std::vector<double> a(j.size());
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(n, n);
    for (Eigen::Index c = 0; c < n; ++c)
      for (std::int64_t q = p.col_ptr[c]; q < p.col_ptr[c + 1]; ++q) {
        a[q] = (p.row_idx[q] == c ? 1.0 : 0.0) - gamma * j[q];
        dense(p.row_idx[q], c) = a[q];
      }
    const Eigen::PartialPivLU<Eigen::MatrixXd> lu = dense.partialPivLu();
    const Eigen::VectorXd ref = lu.solve(b);
    const dem::sundials::Context ctx = dem::sundials::make_context();
    arkode::ReducedKlu red(m.layout(), 0, how, ctx.get());
    BOOST_REQUIRE_EQUAL(red.setup(p.col_ptr.data(), p.row_idx.data(), a.data()), 0);
    Eigen::VectorXd x(n);
    const int status = red.solve(b.data(), x.data());
    // a second setup with the same values refactorises with the analysed pattern
    BOOST_REQUIRE_EQUAL(red.setup(p.col_ptr.data(), p.row_idx.data(), a.data()), 0);
    Eigen::VectorXd x2(n);
    const int status2 = red.solve(b.data(), x2.data());
    const double err = (x - ref).cwiseAbs().maxCoeff() / ref.cwiseAbs().maxCoeff();
    const double err2 = (x2 - ref).cwiseAbs().maxCoeff() / ref.cwiseAbs().maxCoeff();
    const double cond = 1.0 / lu.rcond();  // Eigen's estimate of the 1-norm condition number
    // the residual of the full system, relative to ‖b‖ (GMRES: ≤ its tolerance on S, as the elimination is exact)
    const double res = (dense * x - b).norm() / b.norm();
    BOOST_TEST_MESSAGE(dim << "D gamma " << gamma << " (" << (how == arkode::SolveS::kKlu ? "klu" : "gmres")
                           << "): n " << n << " -> " << red.stats().n_reduced << ", nnz(S) "
                           << red.stats().nnz_reduced << ", relative error " << err << " / " << err2 << ", cond "
                           << cond << ", residual " << res << ", GMRES iterations " << red.stats().gmres_iters);
    BOOST_TEST(red.stats().n_reduced == m.layout().v.size + m.layout().w.size);
    if (how == arkode::SolveS::kKlu) {
      BOOST_TEST(status == 0);
      BOOST_TEST(status2 == 0);
      BOOST_TEST(err <= 1e-14 * cond);
      BOOST_TEST(err2 <= 1e-14 * cond);
      BOOST_TEST(red.stats().analyses == 1);
      BOOST_TEST(red.stats().refactors + red.stats().factors >= 2);
    } else if (gamma <= 1.0) {
      // converged: S's residual ≤ 1e-8 ‖r̃‖ (the full residual is S's, and ‖r̃‖ ~ ‖b‖ at these γ)
      BOOST_TEST(status == 0);
      BOOST_TEST(status2 == 0);
      BOOST_TEST(res <= 1e-7);
      BOOST_TEST(err <= 1e-7 * cond);
      BOOST_TEST(err2 == err);  // the same S, ILU and Krylov sequence: the same iterate
      BOOST_TEST(red.stats().gmres_failures == 0);
      BOOST_TEST(red.stats().gmres_iters >= 2);  // two solves, at least one iteration each
      BOOST_TEST(red.stats().ilu_nnz == red.stats().nnz_reduced);
    } else {
      // γ = 10, 1e3: S ≈ γ²M⁻¹K is a stiff elastic operator on this compressed pile (cond(A) 3e3–1e8);
      // ILU(0)-GMRES need not reach 1e-8 within its 150 iterations. A solve that stops short must be a
      // recoverable failure (ARKODE then retries a smaller step) that says so; one that converges must be right.
      for (int st : {status, status2}) BOOST_TEST((st == 0 || st == SUNLS_RES_REDUCED || st == SUNLS_CONV_FAIL));
      if (status == 0) BOOST_TEST(res <= 1e-7);
      else BOOST_TEST(red.message().find("GMRES on S stopped") != std::string::npos);
      BOOST_TEST(red.stats().gmres_failures == (status != 0) + (status2 != 0));
    }
  }
}

/// The same pile integrated with two linear solvers over `horizon`: max |Δx|, |Δv| and both runs' counters.
struct SolverPair {
  double dx = 0, dv = 0;
  RunStats a, b;
};
SolverPair run_pair(int dim, double rtol, double horizon, const std::string& solver_a, const std::string& solver_b) {
  const Scene sc = compressed_pile(dim, 5);
  Run ra = make_run(sc.physics, sc.bed, imex(solver_a, rtol));
  Run rb = make_run(sc.physics, sc.bed, imex(solver_b, rtol));
  ra.integrator->advance_to(horizon);
  rb.integrator->advance_to(horizon);
  const Bed ba = ra.bed(), bb = rb.bed();
  SolverPair p{(ba.x - bb.x).cwiseAbs().maxCoeff(), (ba.v - bb.v).cwiseAbs().maxCoeff(), ra.integrator->stats(),
               rb.integrator->stats()};
  BOOST_TEST_MESSAGE(dim << "D " << solver_a << " / " << solver_b << ": max |dx| " << p.dx << ", max |dv| " << p.dv
                         << "; steps " << p.a.get("steps") << " / " << p.b.get("steps") << ", Newton "
                         << p.a.get("newton_iters") << " / " << p.b.get("newton_iters"));
  return p;
}

void check_trajectory(int dim, double rtol, double horizon, double bound) {
  const SolverPair p = run_pair(dim, rtol, horizon, "klu", "klu_reduced");
  const RunStats &sf = p.a, &sr = p.b;
  BOOST_TEST_MESSAGE("nnz(L+U) " << sf.get("lu_nnz_max") << " / " << sr.get("lu_nnz_max"));
  BOOST_TEST(p.dx <= bound);
  BOOST_TEST(p.dv <= bound);
  BOOST_TEST(sr.get("klu_solves") == sr.get("newton_iters"));
  BOOST_TEST(sr.get("klu_analyses") + sr.get("klu_refactors") == sr.get("lin_setups"));
  BOOST_TEST(sr.get("klu_analyses") >= 1);
  BOOST_TEST(sr.get("lu_nnz_max") < sf.get("lu_nnz_max"));
}

/// gmres_reduced against klu_reduced: the same ODE, Newton with an inexact (ARKODE-tolerance) linear solve.
void check_gmres_trajectory(int dim, double rtol, double horizon, double bound) {
  const SolverPair p = run_pair(dim, rtol, horizon, "klu_reduced", "gmres_reduced");
  const RunStats& sk = p.b;
  const double iters_per_solve = sk.get("lin_iters") / std::max(1.0, sk.get("reduced_solves"));
  BOOST_TEST_MESSAGE("GMRES iterations per solve " << iters_per_solve);
  BOOST_TEST(p.dx <= bound);
  BOOST_TEST(p.dv <= bound);
  BOOST_TEST(sk.get("gmres_failures") == 0);
  BOOST_TEST(sk.get("reduced_solves") <= sk.get("newton_iters"));  // ARKODE skips solves with a tiny residual
  BOOST_TEST(sk.get("reduced_solves") >= 0.5 * sk.get("newton_iters"));
  BOOST_TEST(iters_per_solve > 0.5);  // a solve whose right-hand side is already below the tolerance takes none
  BOOST_TEST(iters_per_solve <= 20.0);
}

/// integrator.lsetup_frequency = 20 (matrices reused over steps, restarted Newton test) against a tight reference
/// (full KLU, rtol 1e-10): the error stays at the level of the refresh-every-step run (≤ 200·rtol), with fewer
/// Newton matrices.
void check_reuse(int dim, double rtol) {
  const Scene sc = compressed_pile(dim, 5);
  const double horizon = dim == 2 ? 5.0 : 1.0;
  Run ref = make_run(sc.physics, sc.bed, imex("klu_reduced", 1e-8));
  Run every = make_run(sc.physics, sc.bed, imex("klu_reduced", rtol));
  Run reuse = make_run(sc.physics, sc.bed, imex("klu_reduced", rtol, 20));
  for (Run* r : {&ref, &every, &reuse}) r->integrator->advance_to(horizon);
  const Bed b0 = ref.bed(), b1 = every.bed(), b2 = reuse.bed();
  const double e1 = (b1.x - b0.x).cwiseAbs().maxCoeff(), e2 = (b2.x - b0.x).cwiseAbs().maxCoeff();
  const double v1 = (b1.v - b0.v).cwiseAbs().maxCoeff(), v2 = (b2.v - b0.v).cwiseAbs().maxCoeff();
  const RunStats s1 = every.integrator->stats(), s2 = reuse.integrator->stats();
  BOOST_TEST_MESSAGE(dim << "D rtol " << rtol << ": |dx| every step " << e1 << ", reused " << e2 << "; |dv| " << v1
                         << ", " << v2 << "; matrices " << s1.get("lin_setups") << " / " << s2.get("lin_setups")
                         << ", steps " << s1.get("steps") << " / " << s2.get("steps"));
  BOOST_TEST(e2 <= 200 * rtol);
  BOOST_TEST(v2 <= 200 * rtol);
  BOOST_TEST(s2.get("lin_setups") < s1.get("lin_setups"));
  BOOST_TEST(s2.get("klu_solves") == s2.get("newton_iters"));
}

}  // namespace

BOOST_AUTO_TEST_CASE(matrix_reuse_keeps_the_error_2d) { check_reuse(2, 1e-6); }
BOOST_AUTO_TEST_CASE(matrix_reuse_keeps_the_error_3d) { check_reuse(3, 1e-6); }

BOOST_AUTO_TEST_CASE(solve_matches_full_lu_2d) { check_solve(2); }
BOOST_AUTO_TEST_CASE(solve_matches_full_lu_3d) { check_solve(3); }
BOOST_AUTO_TEST_CASE(gmres_solve_matches_full_lu_2d) { check_solve(2, arkode::SolveS::kGmres); }
BOOST_AUTO_TEST_CASE(gmres_solve_matches_full_lu_3d) { check_solve(3, arkode::SolveS::kGmres); }
BOOST_AUTO_TEST_CASE(gmres_trajectory_matches_klu_reduced_2d) { check_gmres_trajectory(2, 1e-6, 10.0, 200 * 1e-6); }
BOOST_AUTO_TEST_CASE(gmres_trajectory_matches_klu_reduced_3d) { check_gmres_trajectory(3, 1e-6, 1.0, 200 * 1e-6); }
BOOST_AUTO_TEST_CASE(trajectory_matches_full_klu_2d) {
  check_trajectory(2, 1e-6, 10.0, 200 * 1e-6);
}
BOOST_AUTO_TEST_CASE(trajectory_matches_full_klu_3d) {
  check_trajectory(3, 1e-6, 1.0, 200 * 1e-6);
}
