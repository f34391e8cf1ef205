#define BOOST_TEST_MODULE binary_collision
#include <boost/test/unit_test.hpp>

// SPEC §10 R1 (head-on collision, E44–E47), R4 (momentum, angular momentum, energy) and the Walton sliding
// impact on the plate (E51), integrated with velocity Verlet.
//
// Order of the errors: the dashpot makes the contact force jump by c|v·n| at contact onset (and by c·e|v0| at
// release), and Verlet evaluates the dashpot at v_{n+½}; both make Verlet first order in dt (SPEC §10, §11).
// The onset error depends on where the onset falls inside a step (its "phase"). The runs below use dt and
// dt/4 with the onset time t0 = (k + 1/3)·dt, which has the same phase 1/3 for both steps (t0/(dt/4) =
// 4k + 1 + 1/3), so the leading O(dt) coefficient is the same and the error ratio is 4 up to O(dt²) terms.
// The accepted band for the ratio is [2.5, 6.4], i.e. a fitted order log4(ratio) in [0.66, 1.34]
// (first order ± 1/3, leaving room for the O(dt²) remainder and the release phase, which is not aligned).

#include <cmath>

#include <Eigen/Geometry>  // cross products (angular momentum)
#include <string>
#include <vector>

#include "dem_system.hpp"
#include "order_check.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;

namespace {



Eigen::VectorXd direction(int dim) {
  Eigen::VectorXd d = dim == 2 ? vec({3.0, 2.0}) : vec({3.0, 1.0, 2.0});
  return d.normalized();
}
Eigen::VectorXd centre(int dim) { return dim == 2 ? vec({40.0, 50.0}) : vec({40.0, 45.0, 50.0}); }

struct HeadOnErrors {
  double history = 0, delta_max = 0, duration = 0, rebound = 0, velocity = 0, momentum = 0;
  double e_measured = 0, t_d_measured = 0;  // signed measured values
};

/// Head-on collision of grains of diameters s1, s2 with approach speed v0 along ê, starting with a gap
/// g = v0·t0. Samples every step and compares with E44–E47.
HeadOnErrors run_head_on(int dim, double s1, double s2, Restitution mode, double dt, double t0, bool verbose) {
  PhysicsParams p = isolated_physics(dim);
  p.contact.restitution = mode;
  const double v0 = 0.1;
  const Eigen::VectorXd e_hat = direction(dim);
  Bed bed = empty_bed(dim);
  const double m1 = grain_mass(dim, s1), m2 = grain_mass(dim, s2), M = m1 + m2, m_ij = m1 * m2 / M;
  const double sigma_ij = 0.5 * (s1 + s2);
  const Eigen::VectorXd xa = centre(dim), xb = xa + (sigma_ij + v0 * t0) * e_hat;
  add_grain(bed, s1, xa, (m2 / M) * v0 * e_hat);
  add_grain(bed, s2, xb, -(m1 / M) * v0 * e_hat);
  const Eigen::VectorXd p0 = m1 * bed.v.col(0) + m2 * bed.v.col(1);
  const Eigen::VectorXd v_cm = p0 / M;
  const HeadOn h(m_ij, p.contact.restitution_coefficient, mode);

  Run run = make_run(p, bed, verlet(dt));
  const int D = dim;
  auto get = [&](int block_offset, int k) {
    Eigen::VectorXd r(D);
    for (int a = 0; a < D; ++a) r[a] = run.y()[block_offset + D * k + a];
    return r;
  };
  const StateLayout& l = run.model->layout();
  HeadOnErrors err;
  const double t_end = t0 + 2.0 * h.t_d + 2.0;  // room for the O(dt) late release in paper mode
  const long n_steps = std::lround(t_end / dt);
  double prev_t = 0, prev_delta = sigma_ij - (xb - xa).norm();
  double t_on = -1, t_off = -1, dmax = 0;
  for (long s = 1; s <= n_steps; ++s) {
    const double t = s * dt;
    run.integrator->advance_to(t);
    const Eigen::VectorXd x1 = get(l.x.offset, 0), x2 = get(l.x.offset, 1);
    const Eigen::VectorXd v1 = get(l.v.offset, 0), v2 = get(l.v.offset, 1);
    const double delta = sigma_ij - (x2 - x1).norm();
    err.momentum = std::max(err.momentum, (m1 * v1 + m2 * v2 - p0).norm() / (m1 * v0));
    if (t_on < 0 && prev_delta <= 0 && delta > 0) t_on = prev_t + (t - prev_t) * (-prev_delta) / (delta - prev_delta);
    if (t_on >= 0 && t_off < 0 && prev_delta > 0 && delta <= 0)
      t_off = prev_t + (t - prev_t) * prev_delta / (prev_delta - delta);
    dmax = std::max(dmax, delta);
    const double tau = t - t0;
    if (tau >= 0 && tau <= h.t_d) {
      err.history = std::max(err.history, std::abs(delta - h.delta(tau, v0)) / (h.delta_max_per_v0 * v0));
      // E47 with n = n_12 = (x1 − x2)/|x1 − x2| = −ê
      const double dd = h.delta_dot(tau, v0);
      const Eigen::VectorXd v1_ref = v_cm + (m2 / M) * dd * e_hat, v2_ref = v_cm - (m1 / M) * dd * e_hat;
      err.velocity = std::max(err.velocity, std::max((v1 - v1_ref).norm(), (v2 - v2_ref).norm()) / v0);
    }
    prev_t = t, prev_delta = delta;
  }
  BOOST_REQUIRE_MESSAGE(t_on >= 0 && t_off > t_on, "the contact must start and end within the run");
  err.delta_max = std::abs(dmax - h.delta_max_per_v0 * v0) / (h.delta_max_per_v0 * v0);
  err.duration = std::abs((t_off - t_on) - h.t_d) / h.t_d;
  const Eigen::VectorXd v1 = get(l.v.offset, 0), v2 = get(l.v.offset, 1);
  const double v_sep = (v2 - v1).dot(e_hat);  // separating speed, +e v0 expected
  err.rebound = std::abs(v_sep - h.e * v0) / v0;
  err.e_measured = v_sep / v0;
  err.t_d_measured = t_off - t_on;
  if (verbose)
    BOOST_TEST_MESSAGE("  dim " << dim << " sigma " << s1 << "-" << s2
                                << (mode == Restitution::Paper ? " paper" : " exact") << " dt " << dt
                                << ": e_theory " << h.e << " t_d " << h.t_d << " dmax/v0 " << h.delta_max_per_v0
                                << " | measured e " << v_sep / v0 << " t_d " << (t_off - t_on) << " dmax/v0 "
                                << dmax / v0 << " | rel errors: history " << err.history << " delta_max "
                                << err.delta_max << " t_d " << err.duration << " rebound/v0 " << err.rebound
                                << " velocity/v0 " << err.velocity << " momentum " << err.momentum);
  return err;
}


}  // namespace

BOOST_AUTO_TEST_SUITE(head_on)

// Closed-form constants against SPEC §10 (independent check of the test's own derivation).
BOOST_AUTO_TEST_CASE(closed_form_constants) {
  const HeadOn p(0.5, 0.05, Restitution::Paper), x(0.5, 0.05, Restitution::Exact);
  // SPEC quotes 6–7 significant digits
  BOOST_TEST(p.omega_d == 0.425915, tt::tolerance(2e-6));
  BOOST_TEST(p.t_d == 7.376095, tt::tolerance(1e-6));
  BOOST_TEST(p.e == 4.786826e-5, tt::tolerance(1e-6));
  BOOST_TEST(p.t_m == 0.718258, tt::tolerance(2e-6));
  BOOST_TEST(p.delta_max_per_v0 == 0.268425, tt::tolerance(2e-6));
  BOOST_TEST(x.beta == 0.975958, tt::tolerance(2e-6));
  BOOST_TEST(x.t_d == 3.069529, tt::tolerance(1e-6));
  BOOST_TEST(x.e == 0.05, tt::tolerance(1e-12));  // E31b inverts E31 exactly
  BOOST_TEST(x.delta_max_per_v0 == 0.326879, tt::tolerance(2e-6));
  // E46 against the direct evaluation of E44 at t_m
  BOOST_TEST(p.delta(p.t_m, 1.0) == p.delta_max_per_v0, tt::tolerance(1e-12));
}

// Each measurement is averaged over 8 onset phases t0 = 1 + ((k + ½)/8)·dt: the O(dt) error coefficient of a
// single run depends on where onset and release fall inside a step, and the release phase cannot be aligned
// for both dt and dt/4. The phase-averaged error is C̄·dt + O(dt²), so its ratio is 4 for dt → dt/4.
// Steps: exact mode dt = 0.02 ≈ t_c,ss/111 and 0.005. Paper mode dt = 0.005 and 0.00125: its rebound e·v0 ≈
// 4.8e-6 is the residue of an almost complete cancellation and is in the asymptotic O(dt) range only for
// dt ≲ 0.005 (measured ratios 1.2, 1.6, 2.0, 1.9, 1.9, 2.0 per halving from dt = 0.04 down to 6.25e-4).
struct Averaged {
  HeadOnErrors mean_abs, max_abs;
};
Averaged averaged(int dim, double s1, double s2, Restitution mode, double dt) {
  Averaged r;
  const int n = 8;
  for (int k = 0; k < n; ++k) {
    const HeadOnErrors a = run_head_on(dim, s1, s2, mode, dt, 1.0 + (k + 0.5) / n * dt, k == 0);
    auto acc = [&](double HeadOnErrors::*f) {
      r.mean_abs.*f += a.*f / n;
      r.max_abs.*f = std::max(r.max_abs.*f, a.*f);
    };
    for (auto f : {&HeadOnErrors::history, &HeadOnErrors::delta_max, &HeadOnErrors::duration, &HeadOnErrors::rebound,
                   &HeadOnErrors::velocity, &HeadOnErrors::momentum, &HeadOnErrors::e_measured,
                   &HeadOnErrors::t_d_measured})
      acc(f);
  }
  return r;
}

BOOST_AUTO_TEST_CASE(head_on_vs_closed_form) {
  struct Case { int dim; double s1, s2; Restitution mode; };
  const Case cases[] = {{2, 1.0, 1.0, Restitution::Paper}, {2, 1.0, 1.4, Restitution::Paper},
                        {2, 1.0, 1.0, Restitution::Exact}, {2, 1.0, 1.4, Restitution::Exact},
                        {3, 1.0, 1.0, Restitution::Paper}, {3, 1.0, 1.2, Restitution::Paper},
                        {3, 1.0, 1.0, Restitution::Exact}, {3, 1.0, 1.2, Restitution::Exact}};
  for (const Case& c : cases) {
    const bool paper = c.mode == Restitution::Paper;
    const double dt = paper ? 0.005 : 0.02;
    const double m1 = grain_mass(c.dim, c.s1), m2 = grain_mass(c.dim, c.s2);
    const HeadOn h(m1 * m2 / (m1 + m2), 0.05, c.mode);
    BOOST_TEST_MESSAGE("case dim " << c.dim << " sigma " << c.s1 << "-" << c.s2 << (paper ? " paper" : " exact")
                                   << " e = " << h.e << ", t_d = " << h.t_d);
    const Averaged a = averaged(c.dim, c.s1, c.s2, c.mode, dt);
    const Averaged b = averaged(c.dim, c.s1, c.s2, c.mode, dt / 4);
    // Tolerances at dt/4 (max over phases), each ~1.5–2.5× the measured value printed:
    //  history |δ − E44|/δ_max: mean over phases 1.6–1.8e-3 (paper, dt/4 = 0.00125) and 4.7–5.4e-3 (exact,
    //  dt/4 = 0.005), max 3.1e-3 / 8.9e-3 → 3e-3 / 8e-3 (mean) and 6e-3 / 1.5e-2 (max). δ_max: 1.3–1.4e-3 /
    //  3.4–3.9e-3 → 3e-3 / 8e-3. E47 velocities (/v0): 5–6e-4 / 1.5–1.7e-3 → 1e-3 / 3e-3.
    //  t_d: exact ≈ 2e-4 → 5e-4. Paper ≈ 7e-3 → 1.5e-2: near release δ' = −e v0 ≈ −5e-6, so an overlap error ε
    //  moves the zero crossing by ε/(e v0); the duration is ill-conditioned by 1/e.
    //  rebound |v_sep − e v0|/v0: exact ≈ 7e-4 → 1.5e-3 (3% of e v0); paper ≈ 4e-6 → 1e-5.
    check_first_order("history E44 (/delta_max)", a.mean_abs.history, b.mean_abs.history, paper ? 3e-3 : 8e-3);
    BOOST_TEST(b.max_abs.history < (paper ? 6e-3 : 1.5e-2));
    check_first_order("t_d (relative)", a.mean_abs.duration, b.mean_abs.duration, paper ? 1.5e-2 : 5e-4);
    BOOST_TEST(b.max_abs.duration < (paper ? 1.5e-2 : 5e-4));
    check_first_order("rebound |v_sep - e v0|/v0", a.mean_abs.rebound, b.mean_abs.rebound, paper ? 1e-5 : 1.5e-3);
    BOOST_TEST(b.max_abs.rebound < (paper ? 1e-5 : 1.5e-3));
    check_first_order("velocities E47 (/v0)", a.mean_abs.velocity, b.mean_abs.velocity, paper ? 1e-3 : 3e-3);
    BOOST_TEST(b.max_abs.velocity < (paper ? 1e-3 : 3e-3));
    check_first_order("delta_max E46 (relative)", a.mean_abs.delta_max, b.mean_abs.delta_max, paper ? 3e-3 : 8e-3);
    // Richardson extrapolation of the phase-averaged signed values removes the O(dt) term: what remains is
    // O(dt²) plus the phase-average scatter. Measured: e 0.8–1.1% (paper), 3–5e-4 (exact); t_d 4–5e-4 (paper),
    // 2e-5 (exact). Bounds ~2–5× those.
    const double e_R = (4 * b.mean_abs.e_measured - a.mean_abs.e_measured) / 3;
    const double td_R = (4 * b.mean_abs.t_d_measured - a.mean_abs.t_d_measured) / 3;
    BOOST_TEST_MESSAGE("    Richardson: e " << e_R << " (rel err " << std::abs(e_R / h.e - 1) << "), t_d " << td_R
                                            << " (rel err " << std::abs(td_R / h.t_d - 1) << ")");
    BOOST_TEST(e_R == h.e, tt::tolerance(paper ? 2e-2 : 2e-3));
    BOOST_TEST(td_R == h.t_d, tt::tolerance(paper ? 2e-3 : 1e-4));
    // momentum is conserved to roundoff (equal and opposite forces); |p| ~ v0, eps ~ 1e-16 per step
    BOOST_TEST(b.max_abs.momentum < 1e-13);
  }
}

BOOST_AUTO_TEST_SUITE_END()

// ---------------------------------------------------------------------------------------------------------
// R4: conservation laws in an oblique collision with friction and spins.

namespace {

struct GrainState {
  Eigen::VectorXd x, v, w;
};
std::vector<GrainState> grains(const Run& run) {
  const StateLayout& l = run.model->layout();
  const int D = l.dim, S = l.spin_dim;
  std::vector<GrainState> g(static_cast<std::size_t>(l.n_mobile));
  for (Eigen::Index k = 0; k < l.n_mobile; ++k) {
    GrainState& s = g[static_cast<std::size_t>(k)];
    s.x = Eigen::Map<const Eigen::VectorXd>(run.y() + l.x.offset + D * k, D);
    s.v = Eigen::Map<const Eigen::VectorXd>(run.y() + l.v.offset + D * k, D);
    s.w = l.has_spin() ? Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(run.y() + l.w.offset + S * k, S))
                       : Eigen::VectorXd(Eigen::VectorXd::Zero(S));
  }
  return g;
}
/// x × v as a spin: (x × v)_y = z v_x − x v_z in 2D (x–z plane, SPEC §0), the 3D product otherwise.
Eigen::VectorXd cross_spin(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  if (a.size() == 2) return vec({a[1] * b[0] - a[0] * b[1]});
  return Eigen::Vector3d(a[0], a[1], a[2]).cross(Eigen::Vector3d(b[0], b[1], b[2]));
}

/// Oblique collision of a small and a large grain with spins, far from the plate and the periodic images.
Bed oblique_pair(int dim, double sigma_b) {
  Bed bed = empty_bed(dim);
  if (dim == 2) {
    add_grain(bed, 1.0, vec({40.0, 50.0}), vec({0.15, 0.03}));
    add_grain(bed, sigma_b, vec({41.5, 50.6}), vec({0.0, 0.0}));
    bed.w(0, 0) = 0.05, bed.w(0, 1) = -0.03;
  } else {
    add_grain(bed, 1.0, vec({40.0, 45.0, 50.0}), vec({0.15, 0.03, 0.02}));
    add_grain(bed, sigma_b, vec({41.5, 45.3, 50.4}), vec({0.0, 0.0, 0.0}));
    bed.w.col(0) = vec({0.05, -0.02, 0.04});
    bed.w.col(1) = vec({0.0, 0.03, -0.01});
  }
  return bed;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(conservation)

// Verlet conserves Σ m v and Σ(m x × v + Iω) to roundoff: the kicks add equal and opposite forces, and the
// torques T_i + T_j = F^t × r_ij cancel r_ij × F^t exactly (E15–E16); the drift adds h Σ m v × v = 0.
// Tolerance 1e-13 relative: each step adds roundoff ~ |x||v| eps ≈ 50·0.15·1e-16 ≈ 1e-15 to L (|L| ≈ 4–8);
// 2000 steps → ≲ 1e-13 even if they add up coherently, ~1e-14 as a random walk.
BOOST_AUTO_TEST_CASE(momentum_and_angular_momentum) {
  for (int dim : {2, 3}) {
    PhysicsParams p = isolated_physics(dim);
    p.contact.friction = 0.5;
    const Bed bed = oblique_pair(dim, dim == 2 ? 1.4 : 1.2);
    Run run = make_run(p, bed, verlet(0.01));
    auto totals = [&](Eigen::VectorXd& P, Eigen::VectorXd& L) {
      const std::vector<GrainState> g = grains(run);
      P = Eigen::VectorXd::Zero(dim), L = Eigen::VectorXd::Zero(dim == 2 ? 1 : 3);
      for (std::size_t k = 0; k < g.size(); ++k) {
        P += bed.mass[k] * g[k].v;
        L += bed.mass[k] * cross_spin(g[k].x, g[k].v) + bed.inertia[k] * g[k].w;
      }
    };
    Eigen::VectorXd P0, L0, P, L;
    totals(P0, L0);
    double dP = 0, dL = 0, dmax = 0;
    auto* sys2 = dynamic_cast<DemSystem<2>*>(run.model.get());
    auto* sys3 = dynamic_cast<DemSystem<3>*>(run.model.get());
    for (int s = 1; s <= 2000; ++s) {
      run.integrator->advance_to(0.01 * s);
      totals(P, L);
      dP = std::max(dP, (P - P0).norm() / P0.norm());
      dL = std::max(dL, (L - L0).norm() / L0.norm());
      const Eigen::Index n = run.model->layout().n_slots;
      for (Eigen::Index k = 0; k < n; ++k)
        dmax = std::max(dmax, sys2 ? sys2->slot_overlap(k, run.integrator->time(), run.y())
                                   : sys3->slot_overlap(k, run.integrator->time(), run.y()));
    }
    const std::vector<GrainState> g = grains(run);
    const double dw0 = (g[0].w - bed.w.col(0)).norm(), dw1 = (g[1].w - bed.w.col(1)).norm();
    BOOST_TEST_MESSAGE("R4 dim " << dim << ": |P0| " << P0.norm() << " |L0| " << L0.norm() << " max overlap "
                                 << dmax << " |dw| " << dw0 << ", " << dw1 << " | max rel |dP| " << dP
                                 << " |dL| " << dL);
    BOOST_TEST(dmax > 1e-3);                   // the grains did collide
    BOOST_TEST(std::min(dw0, dw1) > 1e-3);     // friction changed both spins (not a trivially true check)
    BOOST_TEST(dP < 1e-13);
    BOOST_TEST(dL < 1e-13);
  }
}

// γ = 0 (e_n = 1) and μ = 1e6 (never slides): E = Σ(½mv² + ½Iω²) + ½Kδ² + ½K_t|ζ|² is conserved during
// contact (E12 with W_ij, SPEC R4). 3D, σ 1.0 vs 1.2, spinning grains.
BOOST_AUTO_TEST_CASE(energy_elastic_sticking) {
  struct Result { double dE = 0, zeta_max = 0; };
  auto run_energy = [](double dt, const std::string& method, RollingTerm term) {
    PhysicsParams p = isolated_physics(3);
    p.contact.friction = 1e6;
    p.contact.restitution_coefficient = 1.0;  // ln e = 0 → γ = 0
    p.contact.rolling_term = term;
    const Bed bed = oblique_pair(3, 1.2);
    IntegratorSettings s = verlet(dt);
    s.method = dem::method_named(method);
    Run run = make_run(p, bed, s);
    auto* sys = dynamic_cast<DemSystem<3>*>(run.model.get());
    BOOST_REQUIRE(sys);
    double E0 = 0;
    for (Eigen::Index k = 0; k < 2; ++k)
      E0 += 0.5 * bed.mass[k] * bed.v.col(k).squaredNorm() + 0.5 * bed.inertia[k] * bed.w.col(k).squaredNorm();
    Result r;
    const long n = std::lround(15.0 / dt);
    for (long st = 1; st <= n; ++st) {
      const double t = st * dt;
      run.integrator->advance_to(t);
      const StateLayout& l = run.model->layout();
      const std::vector<GrainState> g = grains(run);
      double E = 0, delta = 0;
      for (std::size_t k = 0; k < 2; ++k)
        E += 0.5 * bed.mass[k] * g[k].v.squaredNorm() + 0.5 * bed.inertia[k] * g[k].w.squaredNorm();
      for (Eigen::Index k = 0; k < l.n_slots; ++k) {
        const double d = sys->slot_overlap(k, t, run.y());
        if (d <= 0) continue;
        delta = d;
        const Eigen::Vector3d z = Eigen::Map<const Eigen::Vector3d>(run.y() + l.xi.offset + 3 * k);
        const Eigen::Vector3d nn = (g[0].x - g[1].x).normalized();
        const Eigen::Vector3d zt = z - z.dot(nn) * nn;
        E += 0.5 * d * d + 0.5 * p.contact.tangential_stiffness * zt.squaredNorm();
        r.zeta_max = std::max(r.zeta_max, zt.norm());
      }
      if (delta > 0) r.dE = std::max(r.dE, std::abs(E - E0) / E0);
    }
    return r;
  };
  const Result a = run_energy(4e-3, "verlet", RollingTerm::Weighted);
  const Result b = run_energy(1e-3, "verlet", RollingTerm::Weighted);
  const Result c = run_energy(1e-3, "verlet_continuous", RollingTerm::Weighted);
  const Result m = run_energy(1e-3, "verlet", RollingTerm::Mean);
  BOOST_TEST_MESSAGE("R4 energy (3D, 1.0 vs 1.2, gamma = 0, mu = 1e6): max |dE|/E during contact: dt 4e-3 "
                     << a.dE << ", dt 1e-3 " << b.dE << " (ratio " << a.dE / b.dE << "), verlet_continuous dt 1e-3 "
                     << c.dE << "; rolling_term=mean dt 1e-3 " << m.dE << "; max |zeta| " << b.zeta_max);
  BOOST_TEST(b.zeta_max > 1e-3);  // the tangential spring is loaded (energy is stored in it)
  // Measured max |ΔE|/E: 5.0e-6 (dt 4e-3), 6.4e-7 (dt 1e-3; ratio 7.9, order ≈ 1.5), identical for
  // verlet_continuous (same ODE: the cap 3μδ is never reached). Bound 2e-6 at dt = 1e-3 (3× the measured,
  // well inside the expected ≲ 1e-4). The ½(ω_i + ω_j) rolling term does not conserve energy for unequal sizes
  // (3e-3 measured): the check must see that difference.
  BOOST_TEST(b.dE < 2e-6);
  BOOST_TEST(c.dE < 2e-6);
  BOOST_TEST(m.dE > 100 * b.dE);
  BOOST_TEST(a.dE > b.dE);  // the error shrinks with dt
}

BOOST_AUTO_TEST_SUITE_END()

// ---------------------------------------------------------------------------------------------------------
// Walton sliding impact on the plate (E51).

namespace {

struct WaltonErrors {
  double dvt = 0, spin = 0, rebound = 0;
};

/// A small grain hits the plate with normal speed v0 and tangential speed v_t0 along t̂ (ω = 0), starting a
/// height v0·t0 above contact. Returns the errors of E51 relative to μ(1 + e)v0 and (for the rebound) v0.
WaltonErrors run_walton(int dim, Restitution mode, double dt, double t0, double mu) {
  PhysicsParams p = isolated_physics(dim);
  p.contact.friction = mu;
  p.contact.restitution = mode;
  const double v0 = 0.1, a = 0.5;
  const double m = grain_mass(dim, 1.0), I = grain_inertia(dim, m, 1.0), k = 1 + m * a * a / I;
  const HeadOn h(m, p.contact.restitution_coefficient, mode);  // m_iw = m
  const double vt0 = 1.5 * mu * v0 * (3 + k * (1 + h.e));        // E51 condition with a margin of 1.5
  Eigen::VectorXd t_hat = dim == 2 ? vec({1.0, 0.0}) : vec({std::cos(0.5), std::sin(0.5), 0.0});
  Eigen::VectorXd x = dim == 2 ? vec({50.0, 0.0}) : vec({50.0, 50.0, 0.0});
  Eigen::VectorXd v = vt0 * t_hat;
  x[dim - 1] = a + v0 * t0;
  v[dim - 1] = -v0;
  Bed bed = empty_bed(dim);
  add_grain(bed, 1.0, x, v);
  Run run = make_run(p, bed, verlet(dt));
  run.integrator->advance_to(t0 + 1.5 * h.t_d + 2.0);
  const GrainState g = grains(run)[0];
  const double J = mu * (1 + h.e) * v0;  // tangential impulse per unit mass (E51)
  Eigen::VectorXd t_part = g.v;
  t_part[dim - 1] = 0;
  WaltonErrors err;
  err.dvt = std::abs((t_part - vt0 * t_hat).dot(t_hat) + J) / J;
  err.dvt += (t_part - t_part.dot(t_hat) * t_hat).norm() / J;  // no sideways deflection
  // rolling sense: ω ∥ ẑ × t̂ (a ω_y > 0 for motion along +x, in 2D and 3D)
  Eigen::VectorXd w_ref;
  if (dim == 2) w_ref = vec({1.0});
  else w_ref = vec({-t_hat[1], t_hat[0], 0.0});
  w_ref *= (m * a * a / I) * J / a;
  err.spin = (g.w - w_ref).norm() / w_ref.norm();
  err.rebound = std::abs(g.v[dim - 1] - h.e * v0) / v0;
  return err;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(walton)

// Phase-averaged (8 onset phases) first-order convergence, as for R1 above. μ = 0.5, v_t0 = 1.5× the E51 bound.
// Measured (mean over phases at dt/4): Δv_t and aΔω 3.9e-3 (exact, dt/4 = 0.005) and 1.2e-3 (paper,
// dt/4 = 0.00125) relative to μ(1 + e)v0; rebound 4.7e-4 v0 (exact) and 3.1e-6 v0 (paper). Tolerances ~2–3×.
BOOST_AUTO_TEST_CASE(sliding_impact_on_plate) {
  for (int dim : {2, 3})
    for (Restitution mode : {Restitution::Exact, Restitution::Paper}) {
      const bool paper = mode == Restitution::Paper;
      const double dt = paper ? 0.005 : 0.02;
      WaltonErrors A, B, Bmax;
      for (int q = 0; q < 8; ++q) {
        const double ph = (q + 0.5) / 8;
        const WaltonErrors a = run_walton(dim, mode, dt, 1.0 + ph * dt, 0.5);
        const WaltonErrors b = run_walton(dim, mode, dt / 4, 1.0 + ph * dt, 0.5);
        A.dvt += a.dvt / 8, A.spin += a.spin / 8, A.rebound += a.rebound / 8;
        B.dvt += b.dvt / 8, B.spin += b.spin / 8, B.rebound += b.rebound / 8;
        Bmax.dvt = std::max(Bmax.dvt, b.dvt), Bmax.spin = std::max(Bmax.spin, b.spin);
        Bmax.rebound = std::max(Bmax.rebound, b.rebound);
      }
      BOOST_TEST_MESSAGE("Walton dim " << dim << (paper ? " paper" : " exact") << " dt " << dt << " / " << dt / 4
                                       << ": max err at dt/4: dv_t " << Bmax.dvt << " a dw " << Bmax.spin
                                       << " rebound/v0 " << Bmax.rebound);
      check_first_order("Walton dv_t (/mu(1+e)v0)", A.dvt, B.dvt, 1e-2);
      check_first_order("Walton a dw (relative)", A.spin, B.spin, 1e-2);
      check_first_order("Walton rebound (/v0)", A.rebound, B.rebound, paper ? 1e-5 : 2e-3);
    }
}

BOOST_AUTO_TEST_SUITE_END()
