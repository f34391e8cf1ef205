// test_invariance.cpp — contact history survives neighbour-list rebuilds and grain reordering (STYLE §3, §7
// "invariance"). A 50-grain bidisperse pile (2D and 3D, μ = 1, ν = 0.1, g' = 1e-4) starts on a lattice just
// above the plate with overlapping large grains and random velocities, so that within a few hundred Verlet
// steps (dt = t_c,ss/50) it has many active, partly sliding contacts. Then
//  (a) rebuild every step (rebuild_every = 1), every 50 steps and automatically (skin/2 criterion) give the
//      same trajectory: ζ lives in slots keyed by global ids (PairKey) and a rebuild only zeroes the ζ of
//      separated pairs, which Verlet has already zeroed (E14);
//  (b) shuffling the bed arrays (each grain keeping its global id) gives the same trajectory per grain id;
//  (c) both again with verlet_continuous (E13b).
// (e) the Verlet contact pass in SIMD lanes (models/contact_simd.hpp, AVX2 or AVX-512 when the CPU has them) gives
//     the scalar loop's state bit for bit after 400 steps: SPEC and LAMMPS forms, a fixed grain, every third grain
//     fixed, and μ = 0 between grains with μ_wall > 0 (the pairs without tangential term); so results do not
//     depend on the CPU.
// (f) the continuous rhs's pairs in lanes (rate_pairs): ydot bit for bit at Verlet states, with ζ pushed beyond the
//     cap (the E13b sweep and E11's slip branch), an ERK run's final state, and the overlap limit.
//     The rebuild test's largest displacement in lanes equals the scalar one (a wrong one would only show as
//     missed contacts, after enough motion).
// Meaningfulness checks (d): rebuilds happened, some contact sat on the Coulomb cap |ζ| = 3μδ (sliding), the
// pile had many active contacts, and restarting with the history dropped halfway changes the trajectory by far
// more than the tolerance — so a rebuild that lost ζ would fail (a). Measured: all comparisons (a)–(c) are
// bitwise identical (max |dx| = 0): slots are sorted by PairKey, so even the force summation order does not
// depend on the array order.
//
// Tolerance 1e-9 σ_s: the runs evaluate identical floating-point expressions except possibly the order of
// force accumulation after a permutation (roundoff 1e-16 per step, amplified by the pile's contact dynamics
// over ~18 time units). Measured differences are printed.
#define BOOST_TEST_MODULE test_invariance
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <random>

#include "body_simd.hpp"
#include "dem_system.hpp"
#include "simd_width.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;

namespace {

constexpr int kGrains = 50;
constexpr int kSteps = 400;        // 400 × 0.0444 = 17.8 time units
constexpr double kTolerance = 1e-9;

double verlet_dt() { return M_PI * std::sqrt(0.5) / 50.0; }  // t_c,ss/50 = 0.04443

/// The same grains in a random array order; every property travels with its grain (and its id).
Bed permuted(const Bed& b, unsigned seed) {
  std::vector<Eigen::Index> order(static_cast<std::size_t>(b.n_grains()));
  std::iota(order.begin(), order.end(), 0);
  std::mt19937 rng(seed);
  std::shuffle(order.begin(), order.end(), rng);
  return grains_in_order(b, order);
}

struct Trajectory {
  std::vector<std::map<std::int64_t, Eigen::VectorXd>> x;  ///< per step: grain id → position
  double rebuilds = 0;
  int max_active = 0;             ///< largest number of active contacts (grain and plate) at a step
  int max_sliding = 0;            ///< largest number of contacts on the Coulomb cap at a step
  int steps_with_sliding = 0;
};

/// Contacts with δ > 0 on the Coulomb cap: |ζ| ≥ (1 − 1e-6)·3μδ. E13a puts ζ exactly on the cap; under E13b
/// it stays within O(dt²) of it while sliding; a sticking contact this close to the cap is a coincidence.
template <int D>
std::pair<int, int> active_and_sliding(DemSystem<D>& m, double t, const double* y) {
  const StateLayout& l = m.layout();
  const double cap_factor = 3.0 * m.physics().contact.friction;
  int active = 0, sliding = 0;
  for (Eigen::Index s = 0; s < l.n_slots; ++s) {
    const double delta = m.slot_overlap(s, t, y);
    if (delta <= 0) continue;
    ++active;
    const double z = Eigen::Map<const Eigen::Matrix<double, D, 1>>(y + l.xi.offset + D * s).norm();
    if (z >= (1.0 - 1e-6) * cap_factor * delta) ++sliding;
  }
  return {active, sliding};
}

template <int D>
Trajectory run(const Bed& bed, const std::string& method, int rebuild_every, int steps = kSteps) {
  NeighborSettings n;
  n.rebuild_every = rebuild_every;
  Run r = make_run(pile_physics(D), bed, verlet(verlet_dt(), method == "verlet"), n);
  auto& model = dynamic_cast<DemSystem<D>&>(*r.model);
  Trajectory tr;
  const double dt = verlet_dt(), t0 = bed.time;
  for (int k = 1; k <= steps; ++k) {
    r.integrator->advance_to(t0 + k * dt);
    const Bed now = r.bed();
    std::map<std::int64_t, Eigen::VectorXd> xs;
    for (Eigen::Index g = 0; g < now.n_grains(); ++g) xs[now.grain_id[g]] = now.x.col(g);
    tr.x.push_back(std::move(xs));
    const auto [active, sliding] = active_and_sliding<D>(model, r.integrator->time(), r.y());
    tr.max_active = std::max(tr.max_active, active);
    tr.max_sliding = std::max(tr.max_sliding, sliding);
    tr.steps_with_sliding += sliding > 0 ? 1 : 0;
  }
  tr.rebuilds = r.integrator->stats().get("rebuilds");
  return tr;
}

/// Largest |x_a − x_b| over all steps and grain ids.
double max_difference(const Trajectory& a, const Trajectory& b) {
  BOOST_REQUIRE(a.x.size() == b.x.size());
  double m = 0.0;
  for (std::size_t k = 0; k < a.x.size(); ++k) {
    BOOST_REQUIRE(a.x[k].size() == b.x[k].size());
    for (const auto& [id, xa] : a.x[k]) {
      const auto it = b.x[k].find(id);
      BOOST_REQUIRE(it != b.x[k].end());
      m = std::max(m, (xa - it->second).cwiseAbs().maxCoeff());
    }
  }
  return m;
}

template <int D>
void check_invariance(const std::string& method) {
  const Bed bed = pile(D, 7);
  const Trajectory every1 = run<D>(bed, method, 1);
  const Trajectory every50 = run<D>(bed, method, 50);
  const Trajectory automatic = run<D>(bed, method, 0);
  const Trajectory shuffled = run<D>(permuted(bed, 99), method, 0);

  const double d50 = max_difference(every1, every50), dauto = max_difference(every1, automatic);
  const double dperm = max_difference(automatic, shuffled);
  BOOST_TEST_MESSAGE(D << "D " << method << ": rebuilds every1 " << every1.rebuilds << ", every50 "
                        << every50.rebuilds << ", auto " << automatic.rebuilds << "; max active contacts "
                        << every1.max_active << ", max sliding " << every1.max_sliding << " (steps with sliding "
                        << every1.steps_with_sliding << "/" << kSteps << ")");
  BOOST_TEST_MESSAGE(D << "D " << method << ": max |dx| every1 vs every50 " << d50 << ", every1 vs auto " << dauto
                        << ", auto vs permuted " << dperm);

  // (d) the comparison exercises history: rebuilds happened, with many contacts, some of them sliding
  BOOST_TEST(every1.rebuilds == kSteps);
  BOOST_TEST(every50.rebuilds >= kSteps / 50);
  BOOST_TEST(automatic.rebuilds > 0);
  BOOST_TEST(automatic.rebuilds < every50.rebuilds);  // automatic is really a different rebuild schedule
  BOOST_TEST(every1.max_active >= 3 * kGrains / 5);  // many contacts (measured 34 in 2D, 53 in 3D)
  BOOST_TEST(every1.max_sliding > 0);

  // (a), (b)
  BOOST_TEST(d50 <= kTolerance);
  BOOST_TEST(dauto <= kTolerance);
  BOOST_TEST(dperm <= kTolerance);
}

/// Control: restart at mid-horizon from the bed (contact history included) and from the same bed with the
/// history dropped. Keeping it reproduces the straight run; dropping it changes the trajectory by far more than
/// kTolerance, so a rebuild that lost ζ could not pass check_invariance().
template <int D>
void check_history_matters(const std::string& method) {
  const Bed bed = pile(D, 7);
  const int half = kSteps / 2;
  NeighborSettings n;
  Run r = make_run(pile_physics(D), bed, verlet(verlet_dt(), method == "verlet"), n);
  r.integrator->advance_to(half * verlet_dt());
  Bed mid = r.bed();
  BOOST_TEST(mid.contacts.size() > 0);
  Bed forgotten = mid;
  forgotten.contacts.keys.clear();
  forgotten.contacts.xi.resize(D, 0);
  const Trajectory kept = run<D>(mid, method, 0, half), lost = run<D>(forgotten, method, 0, half);
  r.integrator->advance_to(kSteps * verlet_dt());
  const Bed end = r.bed();
  double d_kept = 0.0;
  for (Eigen::Index g = 0; g < end.n_grains(); ++g)
    d_kept = std::max(d_kept, (end.x.col(g) - kept.x.back().at(end.grain_id[g])).cwiseAbs().maxCoeff());
  const double d_lost = max_difference(kept, lost);
  BOOST_TEST_MESSAGE(D << "D " << method << ": restart with history vs straight run " << d_kept
                        << "; with history dropped at t = " << mid.time << " (" << mid.contacts.size()
                        << " stored ζ) vs kept " << d_lost);
  // A Verlet restart is not bitwise: the first force evaluation (integrator constructor) uses v_n in the
  // dashpot and drag where the straight run used v_{n+1/2}, an O(c·dt·|a|·dt) kick (measured 2.3e-6 / 2.8e-6
  // after 200 steps; exactly 0 with e_n = 1 and ν = 0). Bound it with a ~10× margin; dropping ζ must cost
  // at least 100× more.
  BOOST_TEST(d_kept <= 3e-5);
  BOOST_TEST(d_lost > 100.0 * std::max(d_kept, kTolerance));
}

/// The bed with grains first, first + every, … fixed at rest (every third: slots with a held first grain, with a
/// held second one, and between a held grain and a mobile one whose other slots come before and after it)
Bed with_fixed(Bed bed, Eigen::Index first, Eigen::Index every) {
  for (Eigen::Index g = first; g < bed.n_grains(); g += every) {
    bed.fixed[g] = 1;
    bed.v.col(g).setZero(), bed.w.col(g).setZero();
  }
  return bed;
}

/// (e): the final state of kSteps Verlet steps with the vector kernels (contact pass, body forces, rebuild test,
/// kicks: simd_width.hpp) limited to each width, against the scalar loops
template <int D>
void check_vector_kernel(const PhysicsParams& p, const Bed& bed, const std::string& what) {
  auto final_state = [&](int width) {
    set_max_simd_width(width);
    Run r = make_run(p, bed, verlet(verlet_dt()));
    r.integrator->advance_to(bed.time + kSteps * verlet_dt());
    set_max_simd_width(8);
    return r.integrator->state();
  };
  const std::vector<double> scalar = final_state(0);
  for (const int width : {4, 8}) {
    set_max_simd_width(width);
    const int used = simd_width();
    set_max_simd_width(8);
    const std::vector<double> lanes = final_state(width);
    BOOST_TEST_MESSAGE(D << "D " << what << ": vector kernel of " << used << " lanes (0: none on this CPU)");
    BOOST_WARN_MESSAGE(used > 0, "this CPU has no AVX2: the vector kernel was not compared (scalar against scalar)");
    BOOST_TEST_REQUIRE(lanes.size() == scalar.size());
    BOOST_TEST(std::memcmp(lanes.data(), scalar.data(), scalar.size() * sizeof(double)) == 0);
  }
}

template <int D>
void check_vector_kernels() {
  const Bed bed = pile(D, 7);
  PhysicsParams p = pile_physics(D);
  check_vector_kernel<D>(p, bed, "SPEC forms");
  const Bed one_fixed = with_fixed(bed, 3, bed.n_grains()), third_fixed = with_fixed(bed, 0, 3);
  check_vector_kernel<D>(p, one_fixed, "SPEC forms, a fixed grain");
  check_vector_kernel<D>(p, third_fixed, "SPEC forms, every third grain fixed");
  PhysicsParams lammps = p;
  lammps.contact.convention = ContactConvention::Lammps;
  check_vector_kernel<D>(lammps, bed, "LAMMPS forms");
  check_vector_kernel<D>(lammps, one_fixed, "LAMMPS forms, a fixed grain");
  PhysicsParams wall_only = p;
  wall_only.contact.friction = 0.0;
  wall_only.contact.wall_friction = 0.5;
  check_vector_kernel<D>(wall_only, bed, "mu = 0, mu_wall = 0.5");
  // the body forces in lanes only for a fluid at rest with drag (body_simd.hpp); the kicks in lanes always
  PhysicsParams no_drag = p;
  no_drag.fluid.viscosity = 0.0;
  check_vector_kernel<D>(no_drag, bed, "nu = 0");
  PhysicsParams flow = p;
  flow.fluid.shields = 0.5;
  check_vector_kernel<D>(flow, bed, "Shields 0.5");  // (the packing fractions' pair terms in lanes too)
  check_vector_kernel<D>(flow, one_fixed, "Shields 0.5, a fixed grain");
  check_vector_kernel<D>(flow, third_fixed, "Shields 0.5, every third grain fixed");
}

/// (f) the continuous rhs (rhs_terms: ERK, IMEX's implicit part) with its grain–grain slots in lanes
/// (contact_simd.hpp, rate_pairs) against the scalar loop, bit for bit: ydot at states of a Verlet run, the same
/// states with ζ pushed beyond the Coulomb cap (E13b's sweep, outwards and inwards, and E11's slip branch), an
/// ERK run's final state, and an overlap above the limit refused at every width.
template <int D>
void check_rate_kernel(const PhysicsParams& p, const Bed& bed, const std::string& what) {
  auto at_width = [](int width, auto&& body) {
    set_max_simd_width(width);
    body();
    set_max_simd_width(8);
  };
  Run r = make_run(p, bed, verlet(verlet_dt(), false));
  int states = 0, swept = 0, slipping = 0;
  for (int part = 0; part < 4; ++part) {
    r.integrator->advance_to(bed.time + (part + 1) * 100 * verlet_dt());
    auto& model = dynamic_cast<DemSystem<D>&>(*r.model);
    const StateLayout& l = model.layout();
    std::vector<double> y = r.integrator->state();
    for (int push = 0; push < 2; ++push) {
      if (push == 1)  // every other ζ 3× (beyond the cap where it was near it), every third reversed
        for (Eigen::Index k = 0; k < l.xi.size / D; ++k)
          for (int c = 0; c < D; ++c) y[l.xi.offset + D * k + c] *= (k % 2 == 0 ? 3.0 : 1.0) * (k % 3 == 0 ? -1.0 : 1.0);
      for (Eigen::Index k = 0; k < l.n_slots; ++k) {
        const int b = model.slot_branch(k, r.integrator->time(), y.data());
        swept += b >= 0 && (b & 2) ? 1 : 0, slipping += b >= 0 && (b & 1) ? 1 : 0;
      }
      std::vector<double> scalar(y.size()), lanes(y.size());
      int s_status = 0;
      at_width(0, [&] { s_status = model.rhs(r.integrator->time(), y.data(), scalar.data()); });
      for (const int width : {4, 8}) {
        int l_status = -5;
        at_width(width, [&] { l_status = model.rhs(r.integrator->time(), y.data(), lanes.data()); });
        BOOST_TEST(l_status == s_status);
        BOOST_TEST(std::memcmp(lanes.data(), scalar.data(), scalar.size() * sizeof(double)) == 0,
                   D << "D " << what << ": ydot at width " << width << ", state " << states);
      }
      ++states;
    }
  }
  BOOST_TEST_MESSAGE(D << "D " << what << ": " << states << " states, " << swept << " slots swept (E13b), " << slipping
                       << " slipping (E11)");
  if (p.contact.friction > 0.0) {  // the branches were compared
    BOOST_TEST(swept > 0);
    BOOST_TEST(slipping > 0);
  }

  // an ERK run: the final state
  IntegratorSettings erk;
  erk.method = IntegratorMethod::Erk;
  erk.table = "ARKODE_BOGACKI_SHAMPINE_4_2_3";
  erk.rtol = 1e-5;
  std::vector<double> erk_scalar, erk_lanes;
  at_width(0, [&] {
    Run e = make_run(p, bed, erk);
    e.integrator->advance_to(bed.time + 10.0);
    erk_scalar = e.integrator->state();
  });
  for (const int width : {4, 8}) {
    at_width(width, [&] {
      Run e = make_run(p, bed, erk);
      e.integrator->advance_to(bed.time + 10.0);
      erk_lanes = e.integrator->state();
    });
    BOOST_TEST_REQUIRE(erk_lanes.size() == erk_scalar.size());
    BOOST_TEST(std::memcmp(erk_lanes.data(), erk_scalar.data(), erk_scalar.size() * sizeof(double)) == 0,
               D << "D " << what << ": ERK final state at width " << width);
  }

  // an overlap above the limit (the large–large lattice neighbours overlap by 0.1): refused at every width
  ModelOptions tight;
  tight.overlap_limit = 0.05;
  auto model = DemModel::create(p, bed, tight);
  const std::vector<double> y0 = model->initial_state();
  std::vector<double> ydot(y0.size());
  for (const int width : {0, 4, 8})
    at_width(width, [&] { BOOST_TEST(model->rhs(bed.time, y0.data(), ydot.data()) == kRhsRecoverable); });
}

template <int D>
void check_rate_kernels() {
  const Bed bed = pile(D, 7);
  PhysicsParams p = pile_physics(D);
  check_rate_kernel<D>(p, bed, "SPEC forms");
  const Bed one_fixed = with_fixed(bed, 3, bed.n_grains()), third_fixed = with_fixed(bed, 0, 3);
  check_rate_kernel<D>(p, one_fixed, "SPEC forms, a fixed grain");
  check_rate_kernel<D>(p, third_fixed, "SPEC forms, every third grain fixed");
  PhysicsParams wall_only = p;
  wall_only.contact.friction = 0.0;
  wall_only.contact.wall_friction = 0.5;
  check_rate_kernel<D>(wall_only, bed, "mu = 0, mu_wall = 0.5");
  PhysicsParams frictionless = wall_only;
  frictionless.contact.wall_friction = 0.0;
  check_rate_kernel<D>(frictionless, bed, "frictionless (no spins, no ζ)");
  PhysicsParams flow = p;
  flow.fluid.shields = 0.5;
  check_rate_kernel<D>(flow, one_fixed, "Shields 0.5, a fixed grain");
  check_rate_kernel<D>(flow, third_fixed, "Shields 0.5, every third grain fixed");
}

}  // namespace

/// max_k |x_k − x0_k|² in lanes (body_simd.hpp) against the scalar loop, the largest in every grain position
/// (lanes 0–3 of a group and the tail), with a NaN grain (ignored by both)
template <int D>
void check_max_displacement() {
  set_max_simd_width(4);
  const bool lanes = simd_width() >= 4;
  set_max_simd_width(8);
  BOOST_WARN_MESSAGE(lanes, "this CPU has no AVX2: max_displacement2_avx2 not run");
  if (!lanes) return;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 13;
  for (int big = 0; big < n; ++big)
    for (int c = 0; c < D; ++c) {
      std::vector<double> x(D * n), x0(D * n);
      for (int k = 0; k < D * n; ++k) x0[k] = 10.0 * u(rng), x[k] = x0[k] + 0.1 * u(rng);
      x[D * big + c] += 0.5;  // the largest, in component c of grain `big`
      x[D * ((big + 5) % n)] = std::nan("");
      double expected = 0.0;
      for (int k = 0; k < n; ++k) {
        double d2 = 0.0;
        for (int a = 0; a < D; ++a) d2 += (x[D * k + a] - x0[D * k + a]) * (x[D * k + a] - x0[D * k + a]);
        expected = std::max(expected, d2);
      }
      const double got = models::simd::max_displacement2_avx2<D>(x.data(), x0.data(), n);
      BOOST_TEST(got == expected, D << "D, largest in grain " << big << ", component " << c);
    }
}

BOOST_AUTO_TEST_CASE(max_displacement_lanes_2d) { check_max_displacement<2>(); }
BOOST_AUTO_TEST_CASE(max_displacement_lanes_3d) { check_max_displacement<3>(); }

BOOST_AUTO_TEST_CASE(vector_kernel_2d) { check_vector_kernels<2>(); }
BOOST_AUTO_TEST_CASE(vector_kernel_3d) { check_vector_kernels<3>(); }
BOOST_AUTO_TEST_CASE(rate_kernel_2d) { check_rate_kernels<2>(); }
BOOST_AUTO_TEST_CASE(rate_kernel_3d) { check_rate_kernels<3>(); }

BOOST_AUTO_TEST_CASE(invariance_2d_verlet) { check_invariance<2>("verlet"); }
BOOST_AUTO_TEST_CASE(invariance_3d_verlet) { check_invariance<3>("verlet"); }
BOOST_AUTO_TEST_CASE(invariance_2d_verlet_continuous) { check_invariance<2>("verlet_continuous"); }
BOOST_AUTO_TEST_CASE(invariance_3d_verlet_continuous) { check_invariance<3>("verlet_continuous"); }
BOOST_AUTO_TEST_CASE(history_matters_2d) { check_history_matters<2>("verlet"); }
BOOST_AUTO_TEST_CASE(history_matters_3d) { check_history_matters<3>("verlet_continuous"); }
