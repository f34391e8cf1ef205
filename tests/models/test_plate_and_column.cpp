#define BOOST_TEST_MODULE plate_and_column
#include <boost/test/unit_test.hpp>

// SPEC §10 R2 (grain released onto the plate, E48/E49), R3 (static column, E50) and R7 (grain on a gently
// vibrated plate, E58), integrated with velocity Verlet.
//
// Order: Verlet evaluates the dashpot and the drag at v_{n+½} (SPEC §11), so the trajectories are first order
// in dt. Here the contact starts at t = 0, on the step grid, so there is no onset-phase scatter and the error
// ratio for dt → dt/4 is 4 up to O(dt²); the accepted band [2.5, 6.4] is a fitted order in [0.66, 1.34].

#include <cmath>
#include <vector>

#include <Eigen/Dense>

#include "dem_system.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;

namespace {

constexpr double kOrderRatioLo = 2.5, kOrderRatioHi = 6.4;

void check_order(const char* what, double coarse, double fine, double tol_fine) {
  const double ratio = coarse / fine;
  BOOST_TEST_MESSAGE("    " << what << ": err(dt) " << coarse << " err(dt/4) " << fine << " ratio " << ratio
                            << " (order " << std::log(ratio) / std::log(4.0) << "), tolerance at dt/4 " << tol_fine);
  BOOST_TEST(fine < tol_fine);
  BOOST_TEST(ratio > kOrderRatioLo);
  BOOST_TEST(ratio < kOrderRatioHi);
}

double height(const Run& run, Eigen::Index k) {
  const StateLayout& l = run.model->layout();
  return run.y()[l.x.offset + l.dim * k + (l.dim - 1)];
}

/// Wall damping β = γ_iw/2 of E18 with m_iw = m, K = 1, computed from E10 here.
double wall_beta(double m, double e_n = 0.05) { return -std::log(e_n) / (M_PI * std::sqrt(m)); }

/// R2: max |δ − δ_ref|/δ_s over 0 < t ≤ T for a small grain released at δ = 0, at rest.
double release_error(int dim, double nu, double dt, double T, bool verbose) {
  PhysicsParams p = isolated_physics(dim);
  p.grains.gravity = 1e-4;
  p.fluid.viscosity = nu;
  const double sigma = 1.0, a = 0.5, m = grain_mass(dim, sigma);
  Bed bed = empty_bed(dim);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0), v = Eigen::VectorXd::Zero(dim);
  x[dim - 1] = a;  // δ = 0
  add_grain(bed, sigma, x, v);
  Run run = make_run(p, bed, verlet(dt));
  const double delta_s = m * p.grains.gravity;  // K = 1
  const double omega0 = 1.0 / std::sqrt(m);
  const double beta = wall_beta(m) + p.drag_linear(sigma) / (2 * m);  // β' = β + B1/(2m)
  auto reference = [&](double t) {
    if (beta < omega0) {  // E48
      const double wd = std::sqrt(omega0 * omega0 - beta * beta);
      return delta_s * (1 - std::exp(-beta * t) * (std::cos(wd * t) + beta / wd * std::sin(wd * t)));
    }
    const double s = std::sqrt(beta * beta - omega0 * omega0), r1 = -beta + s, r2 = -beta - s;  // E49
    return delta_s * (1 - (r2 * std::exp(r1 * t) - r1 * std::exp(r2 * t)) / (r2 - r1));
  };
  double err = 0, dmin = 1;
  const long n = std::lround(T / dt);
  for (long s = 1; s <= n; ++s) {
    const double t = s * dt;
    run.integrator->advance_to(t);
    const double delta = a - height(run, 0);
    dmin = std::min(dmin, delta);
    err = std::max(err, std::abs(delta - reference(t)) / delta_s);
  }
  BOOST_TEST(dmin > 0);  // E48/E49: the contact never breaks
  if (verbose)
    BOOST_TEST_MESSAGE("  R2 dim " << dim << " nu " << nu << " beta' " << beta << (beta < omega0 ? " (E48)" : " (E49)")
                                   << " dt " << dt << ": max |delta - ref|/delta_s " << err);
  return err;
}

}  // namespace

// β' = 0.953571 (ν = 0, underdamped) and 1.353571 (2D small grain, ν = 0.1, B1 = 0.8, overdamped); T = 40
// (~4 damped periods). Measured max errors: 2.7e-3 / 6.6e-4 δ_s (ν = 0) and 2.3e-3 / 5.8e-4 δ_s (ν = 0.1) at
// dt = 0.02 / 0.005; tolerance 2e-3 δ_s at dt = 0.005 (3×).
BOOST_AUTO_TEST_CASE(release_onto_plate) {
  BOOST_TEST(wall_beta(1.0) == 0.953571, tt::tolerance(1e-6));  // SPEC §10 R2
  PhysicsParams p2;
  p2.dim = 2;
  BOOST_TEST(p2.drag_linear(1.0) == 0.8, tt::tolerance(1e-6));  // B1 = 0.8 (SPEC §1)
  struct Case { int dim; double nu; };
  for (const Case c : {Case{2, 0.0}, Case{3, 0.0}, Case{2, 0.1}}) {
    const double a = release_error(c.dim, c.nu, 0.02, 40.0, true);
    const double b = release_error(c.dim, c.nu, 0.005, 40.0, true);
    check_order("R2 delta(t)", a, b, 2e-3);
  }
}

// R3: n = 5 equal small grains stacked on the plate, frictionless and μ = 1. E50: δ_wall = n m g'/K and
// δ(k, k+1) = (n − k) m g'/K. An equilibrium is a fixed point of the Verlet map, so the overlaps converge to
// E50 up to the residual force: after S(1e-10) we continue to S(1e-14), where the residual force < 1e-14 gives
// δ errors < 1e-14/K, i.e. < 1e-10 relative to the smallest overlap 1e-4. Tolerance 1e-9 relative (brief);
// roundoff in z ≈ 2.5 is 2.5 eps ≈ 6e-16 per grain, i.e. ~1e-11 relative to 1e-4 for a difference of two
// heights. Measured: 2.0e-11; S(1e-10) at t = 250, S(1e-14) at t = 390 (dt = 0.05).
BOOST_AUTO_TEST_CASE(static_column) {
  for (int dim : {2, 3})
    for (double mu : {0.0, 1.0}) {
      PhysicsParams p = isolated_physics(dim);
      p.grains.gravity = 1e-4;
      p.contact.friction = mu;
      const int n = 5;
      const double a = 0.5, m = grain_mass(dim, 1.0), g = p.grains.gravity;
      Bed bed = empty_bed(dim);
      for (int k = 0; k < n; ++k) {
        Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0);
        x[dim - 1] = a + k * 1.0;  // touching, δ = 0
        add_grain(bed, 1.0, x, Eigen::VectorXd::Zero(dim));
      }
      Run run = make_run(p, bed, verlet(0.05));
      double t = 0, t_rest = -1, t_rest14 = -1;
      while (t < 5000 && t_rest14 < 0) {
        t += 10;  // Δt_chk = 10 (§8.0)
        run.integrator->advance_to(t);
        if (t_rest < 0 && run.model->at_rest(t, run.y(), 1e-10)) t_rest = t;
        if (t_rest >= 0 && run.model->at_rest(t, run.y(), 1e-14)) t_rest14 = t;
      }
      BOOST_TEST_REQUIRE(t_rest > 0);
      BOOST_TEST_REQUIRE(t_rest14 > 0);
      double err = 0;
      err = std::max(err, std::abs((a - height(run, 0)) - n * m * g / 1.0) / (n * m * g));
      for (int k = 1; k < n; ++k) {
        const double delta = 1.0 - (height(run, k) - height(run, k - 1));
        const double ref = (n - k) * m * g;
        err = std::max(err, std::abs(delta - ref) / ref);
      }
      BOOST_TEST_MESSAGE("R3 dim " << dim << " mu " << mu << ": S(1e-10) at t = " << t_rest << ", S(1e-14) at t = "
                                   << t_rest14 << "; max relative overlap error vs E50 " << err);
      BOOST_TEST(err < 1e-9);
    }
}

// R7: small grain resting at δ_s on a plate with z_b = z0 sin(ω_b t), z0 = 1e-5, ω_b = 1 (ν = 0, μ = 0).
// The steady overlap is δ_s plus a harmonic of amplitude A = z0ω_b²/√((ω0² − ω_b²)² + (2βω_b)²) (E58) =
// 5.243447e-6. Here ω_b = ω0 (resonance, lag ϕ = π/2). We fit δ = c0 + c1 sin t + c2 cos t over 2 periods after
// t = 40 (the transient decays as e^(−βt) ≈ 3e-17) and compare A = √(c1² + c2²), c0 = δ_s and the phase.
// Phase convention: δ'' + 2βδ' + ω0²δ = g' + z̈_b = g' − z0ω_b² sin ω_b t, whose steady solution is
// δ = δ_s − A sin(ω_b t − ϕ) (= δ_s + A cos t here): the overlap is largest when the plate accelerates upwards.
// Measured: A relative error 1.9e-2 (dt 0.02), 4.8e-3 (dt 0.005; tolerance 1e-2), |c1|/A = 2.5e-3.
// SPEC E58 prints "+A sin(ω_b t − ϕ)", which matches only with ϕ taken in (π, 2π) — tan ϕ does not fix ϕ.
BOOST_AUTO_TEST_CASE(vibrated_plate) {
  const double z0 = 1e-5;
  const double beta = wall_beta(1.0), A_ref = z0 / std::sqrt(0.0 + 4 * beta * beta);
  BOOST_TEST(A_ref == 5.243447e-6, tt::tolerance(1e-6));
  struct Fit { double c0, A, lag_err; };
  auto run_fit = [&](int dim, double dt) {
    PhysicsParams p = isolated_physics(dim);
    p.grains.gravity = 1e-4;
    p.plate.vibrate = true;
    p.plate.amplitude = z0;
    p.plate.frequency = 1.0;
    p.plate.vibration_end = 1e9;
    Bed bed = empty_bed(dim);
    Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0);
    x[dim - 1] = 0.5 - 1e-4;  // at δ_s
    add_grain(bed, 1.0, x, Eigen::VectorXd::Zero(dim));
    Run run = make_run(p, bed, verlet(dt));
    run.integrator->advance_to(40.0);
    Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    const long n = std::lround(4 * M_PI / dt);
    for (long s = 1; s <= n; ++s) {
      const double t = 40.0 + s * dt;
      run.integrator->advance_to(t);
      const double delta = 0.5 - (height(run, 0) - p.plate.height(t));
      const Eigen::Vector3d phi(1.0, std::sin(t), std::cos(t));
      N += phi * phi.transpose();
      b += phi * delta;
    }
    const Eigen::Vector3d c = N.ldlt().solve(b);
    // expected c1 = 0, c2 = +A (δ_s − A sin(t − π/2)); lag error = |c1|/A
    return Fit{c[0], std::hypot(c[1], c[2]), std::abs(c[1]) / std::hypot(c[1], c[2]) + (c[2] > 0 ? 0.0 : 2.0)};
  };
  for (int dim : {2, 3}) {
    const Fit f1 = run_fit(dim, 0.02), f2 = run_fit(dim, 0.005);
    const double e1 = std::abs(f1.A / A_ref - 1), e2 = std::abs(f2.A / A_ref - 1);
    BOOST_TEST_MESSAGE("R7 dim " << dim << ": A(dt=0.02) " << f1.A << " A(dt=0.005) " << f2.A << " (ref " << A_ref
                                 << "), mean " << f2.c0 << " (delta_s 1e-4), phase error " << f2.lag_err);
    check_order("R7 amplitude (relative)", e1, e2, 1e-2);
    BOOST_TEST(f2.c0 == 1e-4, tt::tolerance(1e-6));  // the mean is δ_s: the response is linear (contact kept)
    BOOST_TEST(f2.lag_err < 1e-2);                   // lag ϕ = π/2 with the sign derived above
  }
}
