#define BOOST_TEST_MODULE dislodging_trial
#include <boost/test/unit_test.hpp>

// P8 (MODEL.md §8), the DEM minimum dislodging force: the external force of E5 in the model, the trial bed, the
// trials and the bracket/bisection against the analytical F⁰ of frictionless pockets (§9 E41, E42a; R8).

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "dislodging_trial.hpp"
#include "neighbor_list.hpp"
#include "scene.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;
using dem::protocols::DislodgingSettings;
using dem::protocols::DislodgingTrial;
using dem::protocols::TrialOutcome;

namespace {

constexpr double kG = 1e-4;

/// ν = 0.1, gravity, frictionless grains and plate, a 20-wide periodic box.
PhysicsParams pocket_physics(int dim) {
  PhysicsParams p;
  p.dim = dim;
  p.box_length = 20.0;
  p.grains.gravity = kG;
  p.fluid.viscosity = 0.1;
  p.contact.friction = 0.0;
  p.contact.wall_friction = 0.0;
  return p;
}

/// Integrate with Verlet until S(1e-10) holds (checked every 10); the bed at rest, its clock reset to 0.
Bed settle(const PhysicsParams& p, const Bed& bed) {
  IntegratorSettings s = verlet(default_time_step(p));
  Run run = make_run(p, bed, s);
  double t = 0;
  do {
    t += 10;
    run.integrator->advance_past(t, 1e5);
  } while (!run.model->at_rest(run.integrator->time(), run.y(), 1e-10) && t < 1e5);
  BOOST_REQUIRE(run.model->at_rest(run.integrator->time(), run.y(), 1e-10));
  Bed b = run.bed();
  b.time = 0.0;
  return b;
}

Eigen::VectorXd position_of(const Bed& b, std::int64_t id) {
  for (Eigen::Index k = 0; k < b.n_grains(); ++k)
    if (b.grain_id[k] == id) return b.x.col(k);
  BOOST_FAIL("no grain " << id);
  return {};
}

/// R8: F_gc of grain `id` by the P8 driver, against f0; returns F_gc/F⁰ − 1.
double check_bisection(const PhysicsParams& p, const Bed& rest, std::int64_t id, double alpha, double f0) {
  const protocols::DislodgingResult r = protocols::dislodging_force(p, rest, id, alpha, f0);
  const double err = r.force / f0 - 1.0;
  BOOST_TEST_MESSAGE(p.dim << "D alpha " << alpha << ": F0 = " << f0 << ", F_gc = " << r.force << " (F_gc/F0 - 1 = "
                            << err << "), F_lo/F0 - 1 = " << r.lower / f0 - 1 << ", " << r.trials << " trials, "
                            << r.steps << " steps, " << r.wall_seconds << " s (" << r.wall_seconds / r.trials
                            << " s per trial)");
  BOOST_TEST(!r.immovable);
  BOOST_TEST(!r.creep);
  BOOST_TEST(std::abs(err) <= 5e-3);                    // R8: within ±0.5%
  BOOST_TEST(r.force - r.lower <= 1e-3 * r.force * (1 + 1e-12));  // P8 step 3
  BOOST_TEST(r.lower < r.force);
  return err;
}

/// 2D pocket: a small mobile grain (id 7) on a large fixed grain L at (9.3, 0.7) and a small fixed one R at
/// (10.6, 0.5), placed where it touches both (δ = 0) and let settle. Its bottom is at z ≈ 0.94: off the plate.
Bed pocket_2d() {
  Bed b = empty_bed(2);
  const Eigen::Vector2d l(9.3, 0.7), r(10.6, 0.5);
  const double rl = 1.2, rr = 1.0;  // a_g + a_L, a_g + a_R
  const Eigen::Vector2d u = (r - l).normalized();
  const double d = (r - l).norm(), a = (rl * rl - rr * rr + d * d) / (2 * d), h = std::sqrt(rl * rl - a * a);
  const Eigen::Vector2d g = l + a * u + h * Eigen::Vector2d(-u[1], u[0]);  // the intersection above the line
  add_grain(b, 1.4, vec({l[0], l[1]}), vec({0, 0}), true, 3);
  add_grain(b, 1.0, vec({r[0], r[1]}), vec({0, 0}), true, 5);
  add_grain(b, 1.0, vec({g[0], g[1]}), vec({0, 0}), false, 7);
  return b;
}

/// E41 with one downstream contact j: F⁰ = m g' tan β, tan β = (x_j − x_g)·ê_x/(z_g − z_j), from the rest state.
double f0_2d(const Bed& rest, std::int64_t j, double ex) {
  const Eigen::VectorXd xg = position_of(rest, 7), xj = position_of(rest, j);
  return 1.0 * kG * (xj[0] - xg[0]) * ex / (xg[1] - xj[1]);
}

/// 3D pocket: a small mobile grain (id 9) on three fixed large spheres (σ = 1.2, ids 2, 4, 6) centred at z = 0.6,
/// at horizontal distance 0.75 and azimuths 50°, 170°, 290° around it, placed touching all three and let settle.
/// Its bottom is at z ≈ 0.91.
Bed pocket_3d() {
  Bed b = empty_bed(3);
  const double c = 10.0, rho = 0.75, zs = 0.6;
  const double zg = zs + std::sqrt(1.1 * 1.1 - rho * rho);
  std::int64_t id = 2;
  for (double phi : {50.0, 170.0, 290.0}) {
    const double f = phi * M_PI / 180;
    add_grain(b, 1.2, vec({c + rho * std::cos(f), c + rho * std::sin(f), zs}), vec({0, 0, 0}), true, id);
    id += 2;
  }
  add_grain(b, 1.0, vec({c, c, zg}), vec({0, 0, 0}), false, 9);
  return b;
}

/// E42a for the pair of contacts whose directions from the grain (−n_k, horizontal) span the wedge holding ê
/// (T10); with three contacts exactly one pair does (E43). F_jk = m g' [ẑ·(n_j × n_k)]/[ê·(n_j × n_k)].
double f0_3d(const Bed& rest, double alpha_deg) {
  const Eigen::Vector3d xg = position_of(rest, 9);
  const Eigen::Vector3d e(std::cos(alpha_deg * M_PI / 180), std::sin(alpha_deg * M_PI / 180), 0.0);
  std::vector<Eigen::Vector3d> n;
  for (std::int64_t id : {2, 4, 6}) n.push_back((xg - Eigen::Vector3d(position_of(rest, id))).normalized());
  int bracketing = 0;
  double f0 = 0;
  for (int j = 0; j < 3; ++j)
    for (int k = j + 1; k < 3; ++k) {
      Eigen::Matrix2d m;  // ê = a·(−n_j)_xy + b·(−n_k)_xy with a, b ≥ 0
      m << -n[j][0], -n[k][0], -n[j][1], -n[k][1];
      const Eigen::Vector2d ab = m.inverse() * e.head<2>();
      if (ab[0] < 0 || ab[1] < 0) continue;
      ++bracketing;
      const Eigen::Vector3d c = n[j].cross(n[k]);
      f0 = 1.0 * kG * c[2] / e.dot(c);
    }
  BOOST_TEST(bracketing == 1);
  return f0;
}

}  // namespace

// E5: a free small grain on the frictionless plate, pushed by a constant horizontal F_ext (ramp_time 0) against
// the linear drag, reaches the terminal speed F/B1 (2D) — with Verlet (its fixed point is exact) and with ERK and
// IMEX (F_ext in the explicit part). And the ramp: without gravity or drag, a(t) = F·min(1, t/T_r)/m in the rhs,
// in S(tol)'s |F| and, integrated by Verlet (exact for an acceleration linear in t), v(T_r) = F T_r/(2m).
BOOST_AUTO_TEST_CASE(external_force_terminal_speed_and_ramp) {
  const double force = 2e-4;
  PhysicsParams p = pocket_physics(2);
  p.external_force.grain_id = 11;
  p.external_force.magnitude = force;
  p.external_force.direction[0] = 1.0, p.external_force.direction[1] = 0.0;
  p.external_force.ramp_time = 0.0;
  Bed bed = empty_bed(2);
  add_grain(bed, 1.0, vec({10.0, 0.5 - kG}), vec({0, 0}), false, 11);  // at the static overlap m g'/K
  const double b1 = p.drag_linear(1.0), v_t = force / b1;
  struct Case { const char* name; IntegratorSettings s; double tol; };
  IntegratorSettings erk, imex;
  erk.method = IntegratorMethod::Erk, imex.method = IntegratorMethod::Imex;
  for (IntegratorSettings* s : {&erk, &imex}) s->rtol = 1e-8, s->atol_v = 1e-12, s->atol_x = 1e-10;
  for (const Case& c : {Case{"verlet", verlet(default_time_step(p)), 1e-9}, Case{"erk", erk, 1e-6},
                        Case{"imex", imex, 1e-6}}) {
    Run run = make_run(p, bed, c.s);
    run.integrator->advance_to(60.0);  // 48 drag times m/B1
    const Eigen::VectorXd v = run.bed().v.col(0);
    BOOST_TEST_MESSAGE(c.name << ": v_x/(F/B1) - 1 = " << v[0] / v_t - 1 << ", v_z = " << v[1]);
    BOOST_TEST(std::abs(v[0] / v_t - 1) < c.tol);
    BOOST_TEST(std::abs(v[1]) < 1e-10);
  }

  PhysicsParams q = isolated_physics(2);
  q.external_force = p.external_force;
  q.external_force.ramp_time = 100.0;
  q.external_force.start = 0.0;
  Bed free = empty_bed(2);
  add_grain(free, 1.0, vec({10.0, 5.0}), vec({0, 0}), false, 11);
  Run run = make_run(q, free, verlet(default_time_step(q)));
  std::vector<double> ydot(static_cast<std::size_t>(run.model->size()));
  const std::vector<double> y0 = run.model->initial_state();
  for (double t : {-1.0, 0.0, 30.0, 100.0, 150.0}) {
    const double expect = force * std::min(1.0, std::max(0.0, t / 100.0));
    BOOST_TEST(q.external_force.ramp(t) == std::min(1.0, std::max(0.0, t / 100.0)));
    BOOST_TEST(run.model->rhs(t, y0.data(), ydot.data()) == kRhsOk);
    BOOST_TEST(ydot[static_cast<std::size_t>(run.model->layout().v.offset)] == expect, tt::tolerance(1e-15));
    BOOST_TEST(run.model->diagnostics(t, y0.data(), 1e-10).max_force == expect, tt::tolerance(1e-15));
    BOOST_TEST(run.model->at_rest(t, y0.data(), 1e-10) == (t <= 0));
  }
  run.integrator->advance_to(100.0);
  BOOST_TEST(run.bed().v(0, 0) == force * 100.0 / 2.0, tt::tolerance(1e-9));
}

// The trial bed of a frictional pile: exactly one mobile grain (g), the grains within a_g + a_j + σ_l + skin kept
// and fixed at rest, everything else dropped, and g's contact history kept exactly (every other pair's dropped),
// down to the ζ the trial's model starts from.
BOOST_AUTO_TEST_CASE(trial_bed_keeps_one_mobile_grain_and_its_history) {
  const PhysicsParams p = pile_physics(2);
  Run run = make_run(p, pile(2, 3), verlet(default_time_step(p)));
  run.integrator->advance_to(200.0);
  const Bed rest = run.bed();
  // g: the grain with the most contacts whose ζ are non-zero
  std::int64_t g = -1;
  int best = 0;
  for (Eigen::Index k = 0; k < rest.n_grains(); ++k) {
    int n = 0;
    for (Eigen::Index c = 0; c < rest.contacts.size(); ++c) {
      const PairKey& key = rest.contacts.keys[static_cast<std::size_t>(c)];
      if ((key.first == rest.grain_id[k] || key.second == rest.grain_id[k]) && rest.contacts.xi.col(c).norm() > 0)
        ++n;
    }
    if (n > best) best = n, g = rest.grain_id[k];
  }
  BOOST_REQUIRE(best >= 2);
  const DislodgingSettings settings;
  const DislodgingTrial trial(p, rest, g, 0.0, settings);
  const Bed& b = trial.bed();
  BOOST_TEST(b.n_mobile() == 1);
  const Eigen::VectorXd xg = position_of(rest, g);
  const double reach = p.grains.ratio(2) + settings.neighbor.skin;
  Eigen::Index expected = 0;
  double a_g = 0;
  for (Eigen::Index k = 0; k < rest.n_grains(); ++k)
    if (rest.grain_id[k] == g) a_g = rest.radius[k];
  for (Eigen::Index k = 0; k < rest.n_grains(); ++k) {
    Eigen::VectorXd d = rest.x.col(k) - xg;
    d[0] += minimum_image_shift(d[0], p.box_length);
    if (d.norm() < a_g + rest.radius[k] + reach) ++expected;
  }
  BOOST_TEST(b.n_grains() == expected);
  BOOST_TEST(b.n_grains() < rest.n_grains());
  for (Eigen::Index k = 0; k < b.n_grains(); ++k) {
    BOOST_TEST(bool(b.fixed[k]) == (b.grain_id[k] != g));
    if (b.fixed[k]) BOOST_TEST(b.v.col(k).norm() + b.w.col(k).norm() == 0.0);
    BOOST_TEST(b.x.col(k) == position_of(rest, b.grain_id[k]));
  }
  std::vector<PairKey> keys;
  std::vector<Eigen::VectorXd> xi;
  for (Eigen::Index c = 0; c < rest.contacts.size(); ++c) {
    const PairKey& key = rest.contacts.keys[static_cast<std::size_t>(c)];
    if (key.first == g || key.second == g) keys.push_back(key), xi.push_back(rest.contacts.xi.col(c));
  }
  BOOST_TEST(b.contacts.size() == static_cast<Eigen::Index>(keys.size()));
  BOOST_TEST((b.contacts.keys == keys));
  for (std::size_t c = 0; c < keys.size(); ++c) BOOST_TEST(b.contacts.xi.col(static_cast<Eigen::Index>(c)) == xi[c]);
  // the trial's model starts from that ζ (its state holds g's x, v, ω and the ζ of g's slots only)
  const std::unique_ptr<DemModel> model = DemModel::create(trial.physics(1e-4), b, ModelOptions{});
  const Bed start = model->bed_at(0.0, model->initial_state().data());
  BOOST_TEST((start.contacts.keys == keys));
  for (std::size_t c = 0; c < keys.size(); ++c)
    BOOST_TEST(start.contacts.xi.col(static_cast<Eigen::Index>(c)) == xi[c]);
  BOOST_TEST(model->layout().n_mobile == 1);
}

// 2D frictionless pocket, R8: Trial(0.99 F⁰) is held (within σ_l, S(1e-10) after T_r, checked again on a fresh
// model of its final state), Trial(1.01 F⁰) is out (moved ≥ σ_l), and the bisection brackets F⁰ (E41) within ±0.5%
// in both directions (over R with +x, over L with −x).
BOOST_AUTO_TEST_CASE(pocket_2d_threshold) {
  const PhysicsParams p = pocket_physics(2);
  const Bed rest = settle(p, pocket_2d());
  BOOST_TEST(position_of(rest, 7)[1] - 0.5 > 0.9);  // off the plate
  for (const auto& [alpha, j, ex] : {std::tuple{0.0, 5, 1.0}, std::tuple{180.0, 3, -1.0}}) {
    const double f0 = f0_2d(rest, j, ex);
    BOOST_TEST_MESSAGE("2D alpha " << alpha << ": tan beta = " << f0 / kG);
    const DislodgingTrial trial(p, rest, 7, alpha);
    BOOST_TEST(trial.bed().n_grains() == 3);
    Bed end;
    const protocols::TrialResult held = trial.run(0.99 * f0, &end);
    BOOST_TEST_MESSAGE("  Trial(0.99 F0): t = " << held.time << ", displacement " << held.displacement << ", "
                                                << held.steps << " steps, " << held.wall_seconds << " s");
    BOOST_TEST((held.outcome == TrialOutcome::Held));
    BOOST_TEST(!held.creep);
    BOOST_TEST(held.time > 100.0);
    BOOST_TEST(held.displacement < 1e-2);
    const std::unique_ptr<DemModel> check = DemModel::create(trial.physics(0.99 * f0), end, ModelOptions{});
    BOOST_TEST(check->at_rest(end.time, check->initial_state().data(), 1e-10));
    const protocols::TrialResult out = trial.run(1.01 * f0);
    BOOST_TEST_MESSAGE("  Trial(1.01 F0): t = " << out.time << ", displacement " << out.displacement << ", "
                                                << out.steps << " steps, " << out.wall_seconds << " s");
    BOOST_TEST((out.outcome == TrialOutcome::Out));
    BOOST_TEST(out.displacement >= 1.4);
    // the same outcomes with the ARKODE methods
    for (const char* method : {"erk", "imex"}) {
      DislodgingSettings s;
      s.integrator.method = method_named(method);
      const DislodgingTrial other(p, rest, 7, alpha, s);
      const protocols::TrialResult h = other.run(0.99 * f0), o = other.run(1.01 * f0);
      BOOST_TEST_MESSAGE("  " << method << ": Trial(0.99 F0) t = " << h.time << ", Trial(1.01 F0) t = " << o.time
                              << " (" << h.steps + o.steps << " steps, " << h.wall_seconds + o.wall_seconds << " s)");
      BOOST_TEST((h.outcome == TrialOutcome::Held));
      BOOST_TEST(!h.creep);
      BOOST_TEST(h.displacement < 1e-2);
      BOOST_TEST((o.outcome == TrialOutcome::Out));
      BOOST_TEST(std::abs(o.time - out.time) <= 20.0);  // the same escape, to within two checks
    }
    check_bisection(p, rest, 7, alpha, f0);
  }
}

// The 2D pocket with friction (μ = μ_wall = 0.3): rolling over the downstream grain needs no friction (at the
// threshold the upstream contact carries no force, and the grain rolls without slip), so F_gc is still E41's F⁰;
// the trials start from the rest state's ζ (non-zero: the settling loaded the tangential springs).
BOOST_AUTO_TEST_CASE(pocket_2d_threshold_with_friction) {
  PhysicsParams p = pocket_physics(2);
  p.contact.friction = 0.3;
  p.contact.wall_friction = 0.3;
  const Bed rest = settle(p, pocket_2d());
  BOOST_TEST(rest.contacts.size() == 2);
  BOOST_TEST(rest.contacts.xi.norm() > 1e-6);
  BOOST_TEST((DislodgingTrial(p, rest, 7, 0.0).bed().contacts.keys == rest.contacts.keys));
  for (const auto& [alpha, j, ex] : {std::tuple{0.0, 5, 1.0}, std::tuple{180.0, 3, -1.0}})
    check_bisection(p, rest, 7, alpha, f0_2d(rest, j, ex));
}

// 3D frictionless pocket on three spheres, R8: the same for ê = x̂ (over the pair at 50° and 290°) and −x̂ (over the
// pair at 170° and 290°), F⁰ from E42a.
BOOST_AUTO_TEST_CASE(pocket_3d_threshold) {
  const PhysicsParams p = pocket_physics(3);
  const Bed rest = settle(p, pocket_3d());
  BOOST_TEST(position_of(rest, 9)[2] - 0.5 > 0.9);  // off the plate
  for (double alpha : {0.0, 180.0}) {
    const double f0 = f0_3d(rest, alpha);
    BOOST_TEST_MESSAGE("3D alpha " << alpha << ": F0/(m g') = " << f0 / kG);
    const DislodgingTrial trial(p, rest, 9, alpha);
    const protocols::TrialResult held = trial.run(0.99 * f0);
    const protocols::TrialResult out = trial.run(1.01 * f0);
    BOOST_TEST_MESSAGE("  Trial(0.99 F0) t = " << held.time << ", " << held.wall_seconds << " s; Trial(1.01 F0) t = "
                                               << out.time << ", " << out.wall_seconds << " s");
    BOOST_TEST((held.outcome == TrialOutcome::Held));
    BOOST_TEST(held.displacement < 1e-2);
    BOOST_TEST((out.outcome == TrialOutcome::Out));
    BOOST_TEST(out.displacement >= 1.2);
    check_bisection(p, rest, 9, alpha, f0);
  }
}

// P8 step 2: from a low start (F_hi = 1.02·0.1 F⁰) the bracket doubles while held and the bisection still ends
// within ±0.5% of F⁰; with a fixed grain beside g at its height (downstream, n·ẑ = 0: F⁰ = ∞ by E41) and f0 = ∞
// (so F_hi starts at 1.02 m g'), every doubling is held until F_hi > 100 m g': immovable, F_gc = ∞. The trials run
// with IMEX here (any integrator is accepted; its steps are few where the grain creeps out).
BOOST_AUTO_TEST_CASE(bracket_doubling_and_immovable) {
  const PhysicsParams p = pocket_physics(2);
  Bed rest = settle(p, pocket_2d());
  const double f0 = f0_2d(rest, 5, 1.0), weight = 1.0 * kG;
  DislodgingSettings imex;
  imex.integrator.method = IntegratorMethod::Imex;
  const protocols::DislodgingResult low = protocols::dislodging_force(p, rest, 7, 0.0, 0.1 * f0, imex);
  BOOST_TEST_MESSAGE("start at 0.102 F0: F_gc/F0 - 1 = " << low.force / f0 - 1 << ", " << low.trials << " trials, "
                                                         << low.wall_seconds << " s");
  BOOST_TEST(std::abs(low.force / f0 - 1) <= 5e-3);
  BOOST_TEST(low.trials > 14);  // four doublings held before the bracket closes
  const Eigen::VectorXd xg = position_of(rest, 7);
  add_grain(rest, 1.0, vec({xg[0] + 1.0, xg[1]}), vec({0, 0}), true, 8);  // touching at δ = 0
  const protocols::DislodgingResult caged =
      protocols::dislodging_force(p, rest, 7, 0.0, std::numeric_limits<double>::infinity(), imex);
  BOOST_TEST_MESSAGE("caged: F_gc = " << caged.force << ", F_lo/(m g') = " << caged.lower / weight << ", "
                                      << caged.trials << " trials, " << caged.wall_seconds << " s");
  BOOST_TEST(caged.immovable);
  BOOST_TEST(std::isinf(caged.force));
  BOOST_TEST(caged.lower / weight == 1.02 * 64, tt::tolerance(1e-12));  // the last held F_hi: 1.02·2⁶ m g'
  BOOST_TEST(caged.trials == 7);
}
