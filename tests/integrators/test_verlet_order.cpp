// test_verlet_order.cpp — convergence order of velocity Verlet (integrators/velocity_verlet.cpp, SPEC §11),
// fitted by least squares of log(error) on log(dt) over 6–8 step sizes dt = t_c,ss/50 · 2^−k.
//  (a) a contact held throughout: one small grain (m = 1, a = 0.5) on the plate, pressed by gravity g' and
//      released from rest at δ = δ_s + A (A = δ_s/2, so δ stays in [δ_s/2, 3δ_s/2] and the contact never
//      opens), frictionless, ν = 0. The exact solution of δ'' + 2βδ' + ω0²(δ − δ_s) = 0 (R2, E48 shifted):
//        x = δ − δ_s = A e^(−βt) (cos ω_d t + (β/ω_d) sin ω_d t),  x' = −A e^(−βt) (ω0²/ω_d) sin ω_d t.
//      - γ = 0 (e_n = 1): the right-hand side is smooth and v-independent, so Verlet is second order.
//      - e_n = 0.05 (paper γ, β = 0.953571): the dashpot sees v_{n+½} instead of v_{n+1} (SPEC §11: "velocity-
//        dependent terms are first order"), an O(dt) force error each step: first order.
//  (b) across contact onset and release: R1 head-on collision of two small grains (exact restitution, e = 0.05,
//      and paper γ, e = 4.786826e-5). The force jumps by c|v_n| at onset and release; neither is aligned with a
//      step, and the dashpot half-step lag adds to it: the error in e is first order (SPEC §10).
// Error measure in (a): max over sample times (every t_c,ss/50) of √(Δz² + (Δv_z/ω0)²), which does not depend
// on the phase of the oscillation at the end time. Order tolerance ±0.3 (the brief; STYLE §7 asks ≥ expected − 0.5).
#define BOOST_TEST_MODULE test_verlet_order
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <sstream>
#include <vector>

#include "test_support.hpp"

using namespace dem;
using namespace dem::test;

namespace {

double base_dt() { return M_PI * std::sqrt(0.5) / 50.0; }  // t_c,ss/50 = 0.04443
constexpr int kLevels = 6;

/// Least-squares slope of log(err) against log(dt).
double fitted_order(const std::vector<double>& dt, const std::vector<double>& err) {
  const std::size_t n = dt.size();
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double x = std::log(dt[k]), y = std::log(err[k]);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

std::string table(const std::vector<double>& dt, const std::vector<double>& err) {
  std::ostringstream os;
  os.precision(4);
  for (std::size_t k = 0; k < dt.size(); ++k) os << "  dt " << dt[k] << " err " << err[k] << "\n";
  return os.str();
}

// ---- (a) grain held on the plate ----

struct Held {
  double gravity = 1e-3;   // δ_s = m g'/K = 1e-3: large enough that errors stay far above roundoff of z ≈ 0.5
  double restitution = 1.0;
  double end_time = 0.0;
};

/// Max phase-space error over the samples, and the smallest overlap seen (must stay > 0).
std::pair<double, double> held_error(const Held& h, double dt) {
  PhysicsParams p = isolated_physics(2);
  p.grains.gravity = h.gravity;
  p.contact.restitution_coefficient = h.restitution;
  const double m = 1.0, a = 0.5, k_n = p.contact.stiffness;
  const double delta_s = m * h.gravity / k_n, amp = 0.5 * delta_s;
  const double omega0 = std::sqrt(k_n / m), beta = 0.5 * p.contact.dashpot(m) / m;
  const double omega_d = std::sqrt(omega0 * omega0 - beta * beta);
  Bed bed = empty_bed(2);
  add_grain(bed, 1.0, vec({0.0, a - delta_s - amp}), vec({0.0, 0.0}));
  Run r = make_run(p, bed, verlet(dt));
  double err = 0.0, min_delta = 1e300;
  const int n_samples = static_cast<int>(std::lround(h.end_time / base_dt()));
  for (int k = 1; k <= n_samples; ++k) {
    const double t = k * base_dt();
    r.integrator->advance_to(t);
    const Bed b = r.bed();
    const double e = std::exp(-beta * t);
    const double x = amp * e * (std::cos(omega_d * t) + beta / omega_d * std::sin(omega_d * t));
    const double xdot = -amp * e * (omega0 * omega0 / omega_d) * std::sin(omega_d * t);
    const double z = a - delta_s - x, vz = -xdot;
    err = std::max(err, std::hypot(b.x(1, 0) - z, (b.v(1, 0) - vz) / omega0));
    min_delta = std::min(min_delta, a - b.x(1, 0));
  }
  return {err, min_delta};
}

double held_order(const Held& h, const std::string& label) {
  std::vector<double> dts, errs;
  double min_delta = 1e300;
  for (int k = 0; k < kLevels; ++k) {
    const double dt = base_dt() / std::pow(2.0, k);
    const auto [err, md] = held_error(h, dt);
    dts.push_back(dt), errs.push_back(err);
    min_delta = std::min(min_delta, md);
  }
  const double order = fitted_order(dts, errs);
  BOOST_TEST_MESSAGE(label << ": fitted order " << order << ", smallest overlap " << min_delta << "\n"
                           << table(dts, errs));
  BOOST_TEST(min_delta > 0.0);  // the contact never opened: the window is smooth
  return order;
}

// ---- (b) head-on collision ----

/// Restitution of a head-on collision of two small grains approaching at v0 (R1), and the exact e (E31).
std::pair<double, double> collision_restitution(Restitution mode, double dt) {
  PhysicsParams p = isolated_physics(2);
  p.contact.restitution = mode;
  const double v0 = 0.1;
  // onset at t_on = gap/v0 = 0.7361: not a multiple of any dt used (≈ 16.57 base steps)
  const double gap = 0.07361;
  Bed bed = empty_bed(2);
  add_grain(bed, 1.0, vec({0.0, 5.0}), vec({0.5 * v0, 0.0}));
  add_grain(bed, 1.0, vec({1.0 + gap, 5.0}), vec({-0.5 * v0, 0.0}));
  Run r = make_run(p, bed, verlet(dt));
  const double m_ij = 0.5, c = p.contact.dashpot(m_ij);
  const double beta = 0.5 * c / m_ij, omega0 = std::sqrt(1.0 / m_ij);
  const double omega_d = std::sqrt(omega0 * omega0 - beta * beta);
  const double t_d = M_PI / omega_d;
  r.integrator->advance_to(gap / v0 + t_d + 3.0);  // released, then 3 time units apart
  const Bed b = r.bed();
  BOOST_TEST(b.x(0, 1) - b.x(0, 0) > 1.0, "released at dt " << dt);  // the contact has ended
  const double e_num = (b.v(0, 1) - b.v(0, 0)) / v0;
  const double e_exact = std::exp(-beta / omega_d * M_PI);
  return {e_num, e_exact};
}

void collision_order(Restitution mode, int k_first, int k_last, const std::string& label) {
  std::vector<double> dts, errs;
  double e_exact = 0.0;
  std::ostringstream os;
  for (int k = k_first; k <= k_last; ++k) {
    const double dt = base_dt() / std::pow(2.0, k);
    const auto [e_num, e_ex] = collision_restitution(mode, dt);
    e_exact = e_ex;
    dts.push_back(dt), errs.push_back(std::abs(e_num - e_ex));
    os << "  dt " << dt << " e " << e_num << "\n";
  }
  const double order = fitted_order(dts, errs);
  BOOST_TEST_MESSAGE(label << ": exact e " << e_exact << ", fitted order of |e - e_exact| " << order << "\n"
                           << os.str() << table(dts, errs));
  BOOST_TEST(std::abs(order - 1.0) <= 0.3, "order " << order);
  // at the default step the error is a small fraction of e (else the fit would measure something else)
  BOOST_TEST(errs.front() < 0.5 * e_exact);
}

}  // namespace

BOOST_AUTO_TEST_CASE(held_contact_undamped_is_second_order) {
  Held h;
  h.restitution = 1.0;  // γ = 0
  h.end_time = 20.0;    // ~3 periods of 2π/ω0
  const double order = held_order(h, "held contact, gamma = 0");
  BOOST_TEST(std::abs(order - 2.0) <= 0.3, "order " << order);
}

BOOST_AUTO_TEST_CASE(held_contact_damped_is_first_order) {
  Held h;
  h.restitution = 0.05;  // paper γ: β = 0.953571, x decays as e^(−βt)
  h.end_time = 10.0;
  const double order = held_order(h, "held contact, e_n = 0.05");
  BOOST_TEST(std::abs(order - 1.0) <= 0.3, "order " << order);  // measured 0.997
}

BOOST_AUTO_TEST_CASE(collision_restitution_is_first_order_exact_gamma) {
  // the error is first order on average but not monotone: its coefficient depends on where onset and release
  // fall inside a step (t_on/dt = 16.57, 33.14, 66.27, …), so fit over 8 levels (measured 1.09; 12 levels 1.1)
  collision_order(Restitution::Exact, 0, 7, "R1 exact gamma");
}

BOOST_AUTO_TEST_CASE(collision_restitution_is_first_order_paper_gamma) {
  // e = 4.8e-5 is below the error at the default step (Verlet gives e = 1.1e-6, and the grains have barely
  // separated after 3 time units): the asymptotic range starts at dt ≈ t_c/400, so fit over 2^−3 … 2^−8
  collision_order(Restitution::Paper, 3, 8, "R1 paper gamma");
}
