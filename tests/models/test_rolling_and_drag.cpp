#define BOOST_TEST_MODULE rolling_and_drag
#include <boost/test/unit_test.hpp>

// SPEC §10 R5 (sliding to rolling on the plate, E52–E53) and R6 (drag relaxation of an isolated grain,
// E54–E57), integrated with velocity Verlet.
//
// Order: Verlet evaluates the drag at v_{n+½} (SPEC §11), so the drag solutions are first order in dt. Every
// run starts on the step grid and the forces are smooth, so the error ratio for dt → dt/4 is 4 up to O(dt²);
// the accepted band [2.5, 6.4] is a fitted order in [0.66, 1.34].

#include <cmath>
#include <vector>

#include "fluid_drag.hpp"
#include "order_check.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;

namespace {

struct G { Eigen::VectorXd x, v, w; };
G grain0(const Run& run) {
  const StateLayout& l = run.model->layout();
  G g;
  g.x = Eigen::Map<const Eigen::VectorXd>(run.y() + l.x.offset, l.dim);
  g.v = Eigen::Map<const Eigen::VectorXd>(run.y() + l.v.offset, l.dim);
  g.w = l.has_spin() ? Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(run.y() + l.w.offset, l.spin_dim))
                     : Eigen::VectorXd(Eigen::VectorXd::Zero(l.spin_dim));
  return g;
}

/// φ of an isolated grain (E22, self term only) and the flow speed u = v_f0 f(φ_self) it feels.
double self_phi(int dim, double sigma, double sigma_l) { return std::pow(sigma / (sigma + sigma_l), dim); }

}  // namespace

// R5: small grain resting at δ_s, v(0) = v0 x̂, ω = 0, μ = 0.5, v0 = 0.01, ν = 0, g' = 1e-4. dt = 0.02.
// Sliding (E52): v = v0 − μg't, aω_y = (ma²/I)μg't until t_r = v0/(μg'k) (57.1 in 3D, 66.7 in 2D). Then the
// grain rolls with an undamped tangential oscillation (ω_t = √(K_t k/m)); its time average, taken from the
// displacement over [t_r + 20, t_r + 420] (≈ 70 oscillation periods), tends to v0(k − 1)/k.
BOOST_AUTO_TEST_CASE(slide_to_roll) {
  for (int dim : {2, 3}) {
    PhysicsParams p = isolated_physics(dim);
    p.grains.gravity = 1e-4;
    p.contact.friction = 0.5;
    const double mu = 0.5, v0 = 0.01, g = 1e-4, a = 0.5;
    const double m = grain_mass(dim, 1.0), I = grain_inertia(dim, m, 1.0), k = 1 + m * a * a / I;
    const double t_r = v0 / (mu * g * k), v_inf = v0 * (k - 1) / k;
    Bed bed = empty_bed(dim);
    Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0), v = Eigen::VectorXd::Zero(dim);
    x[dim - 1] = a - m * g;  // at δ_s
    v[0] = v0;
    add_grain(bed, 1.0, x, v);
    const double dt = 0.02;
    Run run = make_run(p, bed, verlet(dt));
    double err_v = 0, err_w = 0;
    const long n_slide = std::lround(0.95 * t_r / dt);
    for (long s = 1; s <= n_slide; ++s) {
      const double t = s * dt;
      run.integrator->advance_to(t);
      const G gr = grain0(run);
      err_v = std::max(err_v, std::abs(gr.v[0] - (v0 - mu * g * t)) / v0);
      // ω_y is component 0 in 2D and 1 in 3D; rolling sense for +x motion is ω_y > 0 (SPEC §0)
      const double wy = dim == 2 ? gr.w[0] : gr.w[1];
      err_w = std::max(err_w, std::abs(a * wy - (m * a * a / I) * mu * g * t) / v0);
    }
    const double t1 = t_r + 20, t2 = t_r + 420;
    run.integrator->advance_to(t1);
    const double x1 = grain0(run).x[0];
    run.integrator->advance_to(t2);
    const G end = grain0(run);
    const double v_avg = (end.x[0] - x1) / (t2 - t1);
    BOOST_TEST_MESSAGE("R5 dim " << dim << ": sliding max err (/v0) v " << err_v << " a w " << err_w
                                 << "; rolling time-average v/v0 " << v_avg / v0 << " (theory " << v_inf / v0
                                 << ", SPEC measured " << (dim == 3 ? 0.71432 : 0.66669) << "), rel err "
                                 << std::abs(v_avg / v_inf - 1) << "; |v_z| " << std::abs(end.v[dim - 1]));
    // Sliding: the friction force is the constant μKδ_s from the first step on, so v and ω are linear in t up
    // to the one-step start-up (~ μg'dt/v0 = 1e-4) and roundoff. Tolerance 1e-3 v0.
    BOOST_TEST(err_v < 1e-3);
    BOOST_TEST(err_w < 1e-3);
    // Rolling: the oscillation (velocity amplitude ≲ μg'/ω_t ≈ 5e-5 = 5e-3 v0) averages out over the window to
    // ≲ amplitude/(ω_t·400) ≈ 1e-5 v0; tolerance 2e-4 relative (SPEC quotes 0.71432 and 0.66669, i.e. 5e-5).
    // Measured: 0.666668 (2D, 2.7e-6 relative) and 0.714299 (3D, 1.8e-5); sliding errors 5e-5 / 1.25e-4 v0.
    BOOST_TEST(v_avg == v_inf, tt::tolerance(2e-4));
    if (dim == 3) BOOST_TEST(std::abs(end.v[1]) < 1e-15);  // no sideways motion
  }
}

// v_f0 is defined through the Shields number, v_f0 ∝ Θ g' (E27–E28): with g' = 0 there is no flow. "Flow without
// gravity" is therefore run with g' = 1e-12 and Θ scaled up by 1e8 (same v_f0 as Θ = 0.5 at g' = 1e-4); the
// remaining weight changes v by ≤ m g'/B1 ≈ 2e-12, i.e. ≤ 1e-9 of the velocity scales below.
constexpr double kTinyGravity = 1e-12, kShieldsScale = 1e8;

// R6, 2D with flow: Θ = 0.5 (scaled) → v_f0 = 9.375e-5 (E28), far from the plate (z = 50). The grain sees
// u = v_f0 f(φ_self) x̂ with φ_self = (σ/(σ + σ_l))² (E22 self term; f = 18.87 (s), 9.49 (l)). E54 for each
// component (z: u = 0). Errors relative to |v0 − u| (v) and (m/B1)|v0 − u| (x), over 6 drag times.
BOOST_AUTO_TEST_CASE(drag_relaxation_2d_flow) {
  FluidParams fp;
  BOOST_TEST(models::flow_profile(2, fp, self_phi(2, 1.0, 1.4)) == 18.87, tt::tolerance(5e-4));
  BOOST_TEST(models::flow_profile(2, fp, self_phi(2, 1.4, 1.4)) == 9.49, tt::tolerance(5e-4));
  for (double sigma : {1.0, 1.4}) {
    auto run_errors = [&](double dt, double& ev, double& ex) {
      PhysicsParams p = isolated_physics(2);
      p.fluid.viscosity = 0.1;
      p.fluid.shields = 0.5 * kShieldsScale;
      p.grains.gravity = kTinyGravity;
      BOOST_TEST(p.flow_speed() == 9.375e-5, tt::tolerance(1e-9));
      const double m = grain_mass(2, sigma), B1 = p.drag_linear(sigma), tau = m / B1;
      const double u = p.flow_speed() * std::exp(-9.0 * (self_phi(2, sigma, 1.4) - 0.5));  // E25
      BOOST_TEST(u > 8e-4);  // 18.87 (s) or 9.49 (l) × v_f0: the flow is on
      const Eigen::Vector2d uu(u, 0.0), v0(-1e-3, 5e-4), x0(50.0, 50.0);
      Bed bed = empty_bed(2);
      add_grain(bed, sigma, x0, v0);
      Run run = make_run(p, bed, verlet(dt));
      const double scale = (v0 - uu).norm();
      ev = ex = 0;
      const long n = std::lround(6 * tau / dt);
      for (long s = 1; s <= n; ++s) {
        const double t = s * dt;
        run.integrator->advance_to(t);
        const G g = grain0(run);
        const double E = std::exp(-t / tau);
        const Eigen::Vector2d v_ref = uu + (v0 - uu) * E, x_ref = x0 + uu * t + (v0 - uu) * tau * (1 - E);  // E54
        ev = std::max(ev, (g.v - v_ref).norm() / scale);
        ex = std::max(ex, (g.x - x_ref).norm() / (tau * scale));
      }
    };
    double ev1, ex1, ev2, ex2;
    run_errors(0.02, ev1, ex1);
    run_errors(0.005, ev2, ex2);
    BOOST_TEST_MESSAGE("R6 2D flow sigma " << sigma << ": v err " << ev1 << " / " << ev2 << ", x err " << ex1 << " / "
                                           << ex2 << " (dt 0.02 / 0.005)");
    // Measured at dt = 0.005: v 7.4e-4 (s), 5.3e-4 (l); x 2.0e-3, 1.4e-3. Tolerances 2e-3 (v), 5e-3 (x).
    check_first_order("E54 v(t)", ev1, ev2, 2e-3);
    check_first_order("E54 x(t)", ex1, ex2, 5e-3);
  }
}

// R6, 2D settling under gravity only (no flow): E55 with v_T = m g'/B1 = 1.25e-4 (s), 1.75e-4 (l).
BOOST_AUTO_TEST_CASE(drag_settling_2d) {
  for (double sigma : {1.0, 1.4}) {
    auto run_err = [&](double dt, double& v_end) {
      PhysicsParams p = isolated_physics(2);
      p.fluid.viscosity = 0.1;
      p.grains.gravity = 1e-4;
      const double m = grain_mass(2, sigma), B1 = p.drag_linear(sigma), tau = m / B1, vT = m * 1e-4 / B1;
      Bed bed = empty_bed(2);
      add_grain(bed, sigma, vec({50.0, 50.0}), vec({0.0, 0.0}));
      Run run = make_run(p, bed, verlet(dt));
      double err = 0;
      const long n = std::lround(12 * tau / dt);
      for (long s = 1; s <= n; ++s) {
        const double t = s * dt;
        run.integrator->advance_to(t);
        const double vz = grain0(run).v[1];
        err = std::max(err, std::abs(vz - (-vT + vT * std::exp(-t / tau))) / vT);  // E55, v_z0 = 0
        v_end = vz / vT;
      }
      return err;
    };
    double ve1, ve2;
    const double e1 = run_err(0.02, ve1), e2 = run_err(0.005, ve2);
    BOOST_TEST_MESSAGE("R6 2D settling sigma " << sigma << ": max |v_z - E55|/v_T " << e1 << " / " << e2
                                               << " (dt 0.02 / 0.005); final v_z/v_T " << ve2);
    check_first_order("E55 v_z(t)", e1, e2, 2e-3);  // measured 7.4e-4 (s), 5.3e-4 (l) at dt = 0.005
    // after 12 drag times e^(−12) = 6e-6; the discrete terminal velocity of this Verlet is exact (fixed point)
    BOOST_TEST(ve2 == -1.0, tt::tolerance(2e-5));
  }
}

// R6, 3D along r̂_f (α = 30°) without gravity, with B2: E56/E57 with w = u − v, starting at v0 = −0.5 r̂_f
// (w0 ≈ 0.5, so the quadratic drag matters: b2 w0/b1 ≈ 0.08). Θ = 0.5 (scaled, as above) → v_f0 = 6.2499e-5; f_3D self = 19.37 (s),
// 14.51 (l). Errors relative to w0 (v) and w0/b1 (x), over 5 drag times; the motion stays along r̂_f.
BOOST_AUTO_TEST_CASE(drag_relaxation_3d_quadratic) {
  FluidParams fp;
  BOOST_TEST(models::flow_profile(3, fp, self_phi(3, 1.0, 1.2)) == 19.37, tt::tolerance(5e-4));
  BOOST_TEST(models::flow_profile(3, fp, self_phi(3, 1.2, 1.2)) == 14.51, tt::tolerance(5e-4));
  for (double sigma : {1.0, 1.2}) {
    auto run_errors = [&](double dt, double& ev, double& ex, double& side) {
      PhysicsParams p = isolated_physics(3);
      p.fluid.viscosity = 0.1;
      p.fluid.shields = 0.5 * kShieldsScale;
      p.grains.gravity = kTinyGravity;
      BOOST_TEST(p.flow_speed() == 6.2499e-5, tt::tolerance(1e-5));
      p.fluid.flow_angle_deg = 30.0;
      const Eigen::Vector3d r_f(std::cos(M_PI / 6), std::sin(M_PI / 6), 0.0);
      const double m = grain_mass(3, sigma), b1 = p.drag_linear(sigma) / m, b2 = p.drag_quadratic(sigma) / m;
      FluidParams f3;
      const double u = p.flow_speed() * models::flow_profile(3, f3, self_phi(3, sigma, 1.2));
      const double v0 = -0.5, w0 = u - v0;
      const Eigen::Vector3d x0(50.0, 50.0, 50.0);
      Bed bed = empty_bed(3);
      add_grain(bed, sigma, x0, v0 * r_f);
      Run run = make_run(p, bed, verlet(dt));
      ev = ex = side = 0;
      const long n = std::lround(5 / b1 / dt);
      for (long s = 1; s <= n; ++s) {
        const double t = s * dt;
        run.integrator->advance_to(t);
        const G g = grain0(run);
        const double E = std::exp(-b1 * t);
        const double w = b1 * w0 * E / (b1 + b2 * w0 * (1 - E));                    // E56
        const double xs = u * t - std::log(1 + (b2 * w0 / b1) * (1 - E)) / b2;       // E57
        ev = std::max(ev, std::abs(g.v.dot(r_f) - (u - w)) / w0);
        ex = std::max(ex, std::abs((g.x - x0).dot(r_f) - xs) * b1 / w0);
        side = std::max(side, (g.v - g.v.dot(r_f) * r_f).norm() / w0);
      }
    };
    double ev1, ex1, s1, ev2, ex2, s2;
    run_errors(0.02, ev1, ex1, s1);
    run_errors(0.005, ev2, ex2, s2);
    BOOST_TEST_MESSAGE("R6 3D sigma " << sigma << ": v err " << ev1 << " / " << ev2 << ", x err " << ex1 << " / "
                                      << ex2 << " (dt 0.02 / 0.005); sideways " << s2);
    // Measured at dt = 0.005: w 1.2e-3 (s), 8.4e-4 (l); x 3.0e-3, 2.1e-3. Tolerances 3e-3 (w), 7e-3 (x).
    // Without B2 the error would be ≈ b2 w0/b1 ≈ 8%, so the quadratic term is tested.
    check_first_order("E56 w(t)", ev1, ev2, 3e-3);
    check_first_order("E57 x(t)", ex1, ex2, 7e-3);
    BOOST_TEST(s2 < 1e-9);  // off r̂_f only the residual weight (≤ 1e-10 relative to w0) and roundoff
  }
}
