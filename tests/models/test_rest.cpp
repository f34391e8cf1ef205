#define BOOST_TEST_MODULE rest
#include <boost/test/unit_test.hpp>

// Beds that come to rest: the rotational drag T_f = −B3 ω, B3 = B1 σ²/3 (E20b), against closed forms with every
// integrator, and the diagnostics that say why a bed is not at rest (contacts at the Coulomb cap, slip speed,
// grains spinning about their only contact's normal, the grains farthest from S(tol)) on hand-made states.
//
// Verlet evaluates the drag at the half-step spin (SPEC §11), so it is first order in dt there: its errors are
// checked by the ratio for dt → dt/4 (order_check.hpp).

#include <cmath>
#include <vector>

#include <unsupported/Eigen/MatrixFunctions>

#include "contact_store.hpp"
#include "order_check.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;

namespace {

constexpr double kG = 1e-4, kNu = 0.1;

/// ν = 0.1, fluid at rest, gravity, μ = 1 (spins and ζ in the state).
PhysicsParams rest_physics(int dim, RotationalDrag rotational) {
  PhysicsParams p = isolated_physics(dim);
  p.grains.gravity = kG;
  p.fluid.viscosity = kNu;
  p.contact.friction = 1.0;
  p.fluid.rotational_drag = rotational;
  return p;
}

/// A small grain (σ = 1) resting on the plate at the static overlap δ_s = m g'/K, with velocity v and spin w.
Bed grain_on_plate(int dim, const Eigen::VectorXd& v, const Eigen::VectorXd& w) {
  Bed bed = empty_bed(dim);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(dim, 50.0);
  x[dim - 1] = 0.5 - grain_mass(dim, 1.0) * kG;
  const Eigen::Index g = add_grain(bed, 1.0, x, v);
  bed.w.col(g) = w;
  return bed;
}

Eigen::VectorXd spin_of(const Run& r) {
  const StateLayout& l = r.model->layout();
  return Eigen::Map<const Eigen::VectorXd>(r.y() + l.w.offset, l.spin_dim);
}

IntegratorSettings arkode(const char* method) {
  IntegratorSettings s;
  s.method = dem::method_named(method);
  s.rtol = 1e-9;
  s.atol_x = 1e-12, s.atol_v = 1e-14, s.atol_w = 1e-14, s.atol_xi = 1e-14;
  return s;
}

}  // namespace

// E20b on a 3D grain resting on the plate and spinning about z: the contact makes no slip (ω ∥ n), so the only
// torque is the drag and ω_z(t) = ω0 exp(−B3 t/I), B3 = 1.2/3 = 0.4, I = 0.1 (rate 4). Checked at t = 0.25, 0.5,
// 1 (relative error). ARKODE at rtol 1e-9: within 1e-7 (measured 1.6e-8). Verlet (drag at the half-step spin):
// first order, relative error ≈ rate²·dt·t/2 = 0.02 at dt = 0.0025, t = 1 (measured 0.0199); bound 0.025.
BOOST_AUTO_TEST_CASE(spin_about_the_contact_normal_decays) {
  const double w0 = 1e-3, rate = (1.2 / 3.0) / 0.1;
  const Bed bed = grain_on_plate(3, vec({0, 0, 0}), vec({0, 0, w0}));
  const PhysicsParams p = rest_physics(3, RotationalDrag::Auto);
  auto error_of = [&](IntegratorSettings s) {
    Run r = make_run(p, bed, s);
    double err = 0;
    for (double t : {0.25, 0.5, 1.0}) {
      r.integrator->advance_to(t);
      const Eigen::VectorXd w = spin_of(r);
      err = std::max(err, std::abs(w[2] / (w0 * std::exp(-rate * t)) - 1.0));
      BOOST_TEST(std::abs(w[0]) + std::abs(w[1]) == 0.0);  // no slip at the contact: nothing else acts
    }
    return err;
  };
  for (const char* m : {"erk", "imex", "dirk"}) {
    const double err = error_of(arkode(m));
    BOOST_TEST_MESSAGE("  " << m << ": max relative error " << err);
    BOOST_TEST(err < 1e-7, m);
  }
  for (bool discrete : {true, false}) check_first_order(discrete ? "verlet" : "verlet_continuous",
                                                  error_of(verlet(0.01, discrete)), error_of(verlet(0.0025, discrete)),
                                                  0.025);
}

// Without E20b ("off", the paper's literal model) that spin is a mode nothing damps: bitwise constant.
// "auto" in 2D is off as well: an isolated 2D grain keeps its spin; "on" makes it decay with B3 = 0.8/3, I = 1/8.
BOOST_AUTO_TEST_CASE(rotational_drag_switch) {
  {
    const double w0 = 5e-4;
    Run r = make_run(rest_physics(3, RotationalDrag::Off), grain_on_plate(3, vec({0, 0, 0}), vec({0, 0, w0})),
                     verlet(0.05));
    r.integrator->advance_to(1000.0);
    BOOST_TEST(spin_of(r)[2] == w0);
  }
  for (RotationalDrag mode : {RotationalDrag::Auto, RotationalDrag::On}) {
    PhysicsParams p = rest_physics(2, mode);
    p.grains.gravity = 0.0;
    Bed bed = empty_bed(2);
    add_grain(bed, 1.0, vec({50, 50}), vec({0, 0}));
    bed.w(0, 0) = 1e-3;
    Run r = make_run(p, bed, arkode("erk"));
    r.integrator->advance_to(2.0);
    const double expected = mode == RotationalDrag::On ? 1e-3 * std::exp(-(0.8 / 3.0) / 0.125 * 2.0) : 1e-3;
    BOOST_TEST(spin_of(r)[0] == expected, tt::tolerance(1e-7));
  }
}

// A grain rolling on the plate with drag (2D with E20b "on", so that every term is linear: B2 = 0 in 2D). While the
// contact sticks (K_t|ζ| < μKδ_s, checked on the reference), (v_x, ω_y, ζ_x) obey the linear system
//   m v' = −B1 v − K_t ζ,   I ω' = −B3 ω + a K_t ζ,   ζ' = v − a ω     (E5, E6, E11, E12, E18, E20, E20b)
// from v = v0, ω = 0, ζ = 0; reference: exp(A t) (Eigen's matrix exponential). The tangential spring makes a
// damped oscillation on top of the rolling decay v ∝ exp(−λt), λ = (B1 + B3/a²)/(m + I/a²) (1.24 in 2D, 2.0 in 3D).
// 3D with auto drag: the same system plus the quadratic drag B2|w|w (B2 v0/B1 ≈ 2e-6), so 3D is bounded by 2e-6
// (measured 3.9e-7) and 2D by 1e-7 (measured 3e-9) at rtol 1e-9. Verlet: first order, 1.4e-3 at dt = 0.005.
BOOST_AUTO_TEST_CASE(rolling_with_drag_relaxes_to_the_linear_solution) {
  for (int dim : {2, 3}) {
    const double v0 = 1e-5, a = 0.5, m = grain_mass(dim, 1.0), I = grain_inertia(dim, m, 1.0);
    const double b1 = 3 * M_PI * (2.0 / 3.0) * (dim == 2 ? 4 / M_PI : 6 / M_PI) * kNu, b3 = b1 / 3.0, kt = 1.0 / 3;
    Eigen::Matrix3d A;
    A << -b1 / m, 0, -kt / m, 0, -b3 / I, a * kt / I, 1, -a, 0;
    const Eigen::Vector3d y0(v0, 0, 0);
    const Eigen::Index iy = dim == 2 ? 0 : 1;  // ω_y
    const PhysicsParams p = rest_physics(dim, dim == 2 ? RotationalDrag::On : RotationalDrag::Auto);
    Eigen::VectorXd v = Eigen::VectorXd::Zero(dim);
    v[0] = v0;
    const Bed bed = grain_on_plate(dim, v, Eigen::VectorXd::Zero(dim == 2 ? 1 : 3));
    const double cap = 1.0 * m * kG;  // μKδ_s
    auto error_of = [&](IntegratorSettings s) {
      Run r = make_run(p, bed, s);
      double err = 0;
      for (int k = 1; k <= 20; ++k) {
        const double t = 0.5 * k;
        r.integrator->advance_to(t);
        const Eigen::Vector3d ref = (A * t).exp() * y0;
        BOOST_REQUIRE(kt * std::abs(ref[2]) < 0.5 * cap);  // sticks: the linear system holds
        const StateLayout& l = r.model->layout();
        const double vx = r.y()[l.v.offset], wy = r.y()[l.w.offset + iy], xi = r.y()[l.xi.offset];
        err = std::max({err, std::abs(vx - ref[0]) / v0, std::abs(a * wy - a * ref[1]) / v0,
                        std::abs(xi - ref[2]) / v0});
      }
      return err;
    };
    const double tol = dim == 2 ? 1e-7 : 2e-6;
    for (const char* method : {"erk", "imex", "dirk"}) {
      const double err = error_of(arkode(method));
      BOOST_TEST_MESSAGE("  " << dim << "D " << method << ": max error / v0 " << err);
      BOOST_TEST(err < tol, dim << "D " << method);
    }
    check_first_order(dim == 2 ? "2D verlet" : "3D verlet", error_of(verlet(0.02)), error_of(verlet(0.005)), 3e-3);
  }
}

// The rest report on a hand-made 3D state (ν = 0, so nothing moves it before it is looked at). Grains, on the
// plate at δ_s unless said otherwise:
//   A spins about z at 1e-3 (its only contact is the plate): one single-contact spinner;
//   B has ζ = ρ x̂ exactly at the cap (ρ = 3μδ_s): at the cap, |F| = μKδ_s = 1e-4, |T| = a·1e-4;
//   C has ζ = ρ/2 x̂: below the cap, |F| = 5e-5;
//   D slides along x at 2e-3 with ω = 0: the largest slip speed, |v| = 2e-3;
//   E rests (|F| ~ 1e-17): not a blocker;
//   F on the plate (overlap 2δ_s) with G resting on it (δ = δ_s; two contacts) spins about z: not counted.
BOOST_AUTO_TEST_CASE(rest_report_counts) {
  PhysicsParams p = rest_physics(3, RotationalDrag::Auto);
  p.fluid.viscosity = 0.0;
  Bed bed = empty_bed(3);
  const double dz = 0.5 - kG, rho = 3.0 * kG;
  auto at = [&](double x, const Eigen::VectorXd& v) { return add_grain(bed, 1.0, vec({x, 50, dz}), v); };
  const Eigen::Index A = at(10, vec({0, 0, 0})), B = at(20, vec({0, 0, 0})), C = at(30, vec({0, 0, 0}));
  const Eigen::Index D = at(40, vec({2e-3, 0, 0}));
  at(50, vec({0, 0, 0}));
  const Eigen::Index F = add_grain(bed, 1.0, vec({60, 50, 0.5 - 2 * kG}), vec({0, 0, 0}));
  add_grain(bed, 1.0, vec({60, 50, 0.5 - 2 * kG + 1 - kG}), vec({0, 0, 0}));  // G on F, both in equilibrium
  bed.w(2, A) = 1e-3;
  bed.w(2, F) = 1e-3;
  bed.contacts.keys = {make_plate_key(bed.grain_id[B]), make_plate_key(bed.grain_id[C])};
  bed.contacts.xi.resize(3, 2);
  bed.contacts.xi.col(0) = vec({rho, 0, 0});
  bed.contacts.xi.col(1) = vec({0.5 * rho, 0, 0});
  std::unique_ptr<DemModel> model = DemModel::create(p, bed, ModelOptions{});
  const std::vector<double> y = model->initial_state();
  const BedDiagnostics d = model->diagnostics(0.0, y.data(), 1e-10);
  BOOST_TEST(d.n_plate_contacts == 6);
  BOOST_TEST(d.n_contacts == 1);
  BOOST_TEST(d.n_at_cap == 1);
  BOOST_TEST(d.max_slip_speed == 2e-3, tt::tolerance(1e-12));
  BOOST_TEST(d.n_single_contact_spinners == 1);
  BOOST_REQUIRE(d.blockers.size() >= 4);
  BOOST_TEST(d.blockers[0].grain_id == bed.grain_id[D]);
  BOOST_TEST(std::string(d.blockers[0].quantity) == "|v|");
  BOOST_TEST(d.blockers[1].value == 1e-3);  // A or F, both spinning at 1e-3 (|w|)
  BOOST_TEST(std::string(d.blockers[1].quantity) == "|w|");
  BOOST_TEST(std::string(d.blockers[2].quantity) == "|w|");
  BOOST_TEST(d.blockers[3].grain_id == bed.grain_id[B]);
  BOOST_TEST(d.blockers[3].value == 1e-4, tt::tolerance(1e-9));
  BOOST_TEST(!model->at_rest(0.0, y.data(), 1e-10));
}

// 2D: ω is normal to the plane, so no grain can spin about a contact normal; the cap count works the same.
BOOST_AUTO_TEST_CASE(rest_report_counts_2d) {
  PhysicsParams p = rest_physics(2, RotationalDrag::Auto);
  p.fluid.viscosity = 0.0;
  Bed bed = empty_bed(2);
  const double dz = 0.5 - kG, rho = 3.0 * kG;
  const Eigen::Index B = add_grain(bed, 1.0, vec({20, dz}), vec({0, 0}));
  const Eigen::Index A = add_grain(bed, 1.0, vec({10, dz}), vec({0, 0}));
  bed.w(0, A) = 1e-3;
  bed.contacts.keys = {make_plate_key(bed.grain_id[B])};
  bed.contacts.xi = vec({-1.5 * rho, 0});  // over the cap: slip branch, counted as at the cap
  std::unique_ptr<DemModel> model = DemModel::create(p, bed, ModelOptions{});
  const std::vector<double> y = model->initial_state();
  const BedDiagnostics d = model->diagnostics(0.0, y.data(), 1e-10);
  BOOST_TEST(d.n_at_cap == 1);
  BOOST_TEST(d.n_single_contact_spinners == 0);
  BOOST_TEST(d.max_slip_speed == 0.5 * 1e-3, tt::tolerance(1e-12));  // A rolls in place: slip a|ω|
}
