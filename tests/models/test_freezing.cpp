// test_freezing.cpp — integrator.freeze_speed (MODEL.md §11): quiet grains held out of the state.
//  - with some grains frozen, the rhs of the others is the whole bed's (frozen grains at rest where they are), with
//    and without flow (E22's φ sums over frozen neighbours), and the bed given back holds every ζ (the parked ones);
//  - a grain landing on a frozen pile thaws what it reaches, which freezes again once quiet; the positions stay
//    within v_q·T of the unfrozen run's (what grains slower than v_q move in T), and a bed with frozen grains is
//    never judged at rest;
//  - the rebuilds that keep the last neighbour search miss no pair: every pair closer than σ + 0.2·skin has a slot;
//  - free flight is the closed form;
//  - a hand-over (here to Verlet) gives every grain back.
#define BOOST_TEST_MODULE freezing
#include <boost/test/unit_test.hpp>

#include <map>
#include <set>

#include "dem_system.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;

namespace {

IntegratorSettings erk(double freeze_speed, double rtol = 1e-6) {
  IntegratorSettings s;
  s.method = IntegratorMethod::Erk;
  s.table = "ARKODE_BOGACKI_SHAMPINE_4_2_3";
  s.rtol = rtol;
  s.freeze_speed = freeze_speed;
  return s;
}

double max_speed(const Bed& b) {
  double v = 0.0;
  for (Eigen::Index g = 0; g < b.n_grains(); ++g) v = std::max(v, b.v.col(g).norm());
  return v;
}

template <int D>
void check_rhs_with_frozen_grains(bool flow) {
  PhysicsParams p = pile_physics(D);
  if (flow) p.fluid.shields = 0.2;
  Bed bed;
  // 10 sites per row in both directions (3D: 200 grains in two layers), so that grains two neighbour layers away
  // from a moving column exist
  p.box_length = 13.0;
  {  // contacts with history: 20 time units of the falling pile
    Run r = make_run(p, pile(D, 3, D == 2 ? 50 : 200, 10), erk(0.0));
    r.integrator->advance_to(20.0);
    bed = r.bed();
  }
  // every grain quiet at v_q = 10 except those of the last two columns (x > 0.75 L), which move at 20: frozen are
  // the grains more than two neighbour layers away from them
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g) {
    bed.v.col(g).setZero(), bed.w.col(g).setZero();
    if (bed.x(0, g) > 0.75 * p.box_length) bed.v(D - 1, g) = 20.0;
  }
  DemSystem<D> frozen(p, bed, ModelOptions{});
  std::vector<double> y = frozen.initial_state();
  BOOST_TEST(frozen.set_freeze_speed(10.0));
  frozen.rebuild(bed.time, y, true);
  const Eigen::Index n_frozen = frozen.n_frozen();
  BOOST_TEST_MESSAGE(D << "D" << (flow ? " flow" : "") << ": " << n_frozen << " of " << bed.n_grains() << " frozen");
  BOOST_TEST(n_frozen > bed.n_grains() / 10);
  BOOST_TEST(n_frozen < bed.n_grains() / 2);
  BOOST_TEST(!frozen.at_rest(bed.time, y.data(), 1e300));  // not judged while grains are frozen

  const Bed given_back = frozen.bed_at(bed.time, y.data());
  DemSystem<D> whole(p, given_back, ModelOptions{});
  const std::vector<double> y_whole = whole.initial_state();
  BOOST_TEST_REQUIRE(whole.layout().n_mobile == bed.n_grains());
  // the bed given back is the bed: every ζ of the original model, the parked ones included
  BOOST_TEST(given_back.contacts.size() == bed.contacts.size());
  const Bed again = whole.bed_at(bed.time, y_whole.data());
  BOOST_TEST((again.x.array() == given_back.x.array()).all());
  BOOST_TEST_REQUIRE(again.contacts.size() == given_back.contacts.size());
  BOOST_TEST((again.contacts.xi.array() == given_back.contacts.xi.array()).all());

  std::vector<double> f(y.size()), f_whole(y_whole.size());
  BOOST_TEST_REQUIRE(frozen.rhs(bed.time, y.data(), f.data()) == kRhsOk);
  BOOST_TEST_REQUIRE(whole.rhs(bed.time, y_whole.data(), f_whole.data()) == kRhsOk);
  const StateLayout& a = frozen.layout();
  const StateLayout& b = whole.layout();
  double scale = 0.0;
  for (const double v : f_whole) scale = std::max(scale, std::abs(v));
  const double tol = 1e-12 * scale;
  double worst = 0.0;
  for (Eigen::Index k = 0; k < a.n_mobile; ++k) {
    const Eigen::Index g = frozen.mobile_grains()[k];  // the whole model's index of grain g is g (no basal grains)
    for (int c = 0; c < D; ++c) {
      worst = std::max(worst, std::abs(f[a.x.offset + D * k + c] - f_whole[b.x.offset + D * g + c]));
      worst = std::max(worst, std::abs(f[a.v.offset + D * k + c] - f_whole[b.v.offset + D * g + c]));
    }
    for (int c = 0; c < a.spin_dim; ++c)
      worst = std::max(worst, std::abs(f[a.w.offset + a.spin_dim * k + c] - f_whole[b.w.offset + b.spin_dim * g + c]));
  }
  std::map<PairKey, Eigen::Index> slot_of;
  for (std::size_t s = 0; s < whole.slot_keys().size(); ++s)
    slot_of[whole.slot_keys()[s]] = static_cast<Eigen::Index>(s);
  for (std::size_t s = 0; s < frozen.slot_keys().size(); ++s) {
    const auto it = slot_of.find(frozen.slot_keys()[s]);
    BOOST_TEST_REQUIRE((it != slot_of.end()));
    for (int c = 0; c < D; ++c)
      worst = std::max(worst, std::abs(f[a.xi.offset + D * s + c] - f_whole[b.xi.offset + D * it->second + c]));
  }
  BOOST_TEST(worst <= tol,
             D << "D" << (flow ? " flow" : "") << ": largest difference " << worst << ", scale " << scale);
}

}  // namespace

BOOST_AUTO_TEST_CASE(rhs_with_frozen_grains_2d) { check_rhs_with_frozen_grains<2>(false); }
BOOST_AUTO_TEST_CASE(rhs_with_frozen_grains_3d) { check_rhs_with_frozen_grains<3>(false); }
BOOST_AUTO_TEST_CASE(rhs_with_frozen_grains_flow_2d) { check_rhs_with_frozen_grains<2>(true); }
BOOST_AUTO_TEST_CASE(rhs_with_frozen_grains_flow_3d) { check_rhs_with_frozen_grains<3>(true); }

BOOST_AUTO_TEST_CASE(a_landing_grain_thaws_what_it_reaches) {
  const PhysicsParams p = pile_physics(2);
  Bed bed;
  {  // the 2D pile settled until every grain is slower than 1e-8
    Run r = make_run(p, pile(2, 7), erk(0.0, 1e-5));
    for (int k = 0; k < 200 && max_speed(r.bed()) >= 1e-8; ++k) r.integrator->advance_to(r.integrator->time() + 500.0);
    bed = r.bed();
    BOOST_TEST_REQUIRE(max_speed(bed) < 1e-8);
  }
  Eigen::Index highest = 0;
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g)
    if (bed.x(1, g) + bed.radius[g] > bed.x(1, highest) + bed.radius[highest]) highest = g;
  const double top = bed.x(1, highest) + bed.radius[highest];
  // a small grain 0.4 above the highest one (beyond the skin: it starts in free flight), thrown down at 0.6: the
  // drag (τ = m/B1 = 1.25) brings it in at ~0.3
  add_grain(bed, 1.0, vec({bed.x(0, highest), top + 0.9}), vec({0.0, -0.6}), false, 5000);
  const double t0 = bed.time, span = 400.0, vq = 1e-6;

  Run frozen = make_run(p, bed, erk(vq));
  const auto& model = dynamic_cast<const DemSystem<2>&>(*frozen.model);
  const Eigen::Index n_start = frozen.model->n_frozen();
  Eigen::Index n_least = n_start;
  const std::uint64_t builds0 = model.topology_version(), searches0 = model.neighbor_searches();
  // the pairs that need a slot: a grain in the state, closer than σ + 0.2·skin (within σ + skin at the last
  // search, as every grain is within 0.4·skin of its place then)
  const double margin = 0.2 * NeighborSettings{}.skin * (1.0 - 1e-9);
  Eigen::Index missed = 0, checked = 0;
  for (double t = t0 + 1.0; t <= t0 + span; t += 1.0) {
    frozen.integrator->advance_to(t);
    n_least = std::min(n_least, frozen.model->n_frozen());
    const Bed now = frozen.bed();
    std::vector<std::uint8_t> in_state(static_cast<std::size_t>(now.n_grains()), 0);
    for (const std::int32_t g : model.mobile_grains()) in_state[g] = 1;
    const std::set<PairKey> slots(model.slot_keys().begin(), model.slot_keys().end());
    for (Eigen::Index i = 0; i < now.n_grains(); ++i)
      for (Eigen::Index j = i + 1; j < now.n_grains(); ++j) {
        if (!in_state[i] && !in_state[j]) continue;
        Eigen::Vector2d r = now.x.col(i) - now.x.col(j);
        r[0] -= p.box_length * std::round(r[0] / p.box_length);  // (periodic in x)
        if (r.norm() >= now.radius[i] + now.radius[j] + margin) continue;
        ++checked;
        missed += slots.count(make_grain_pair_key(now.grain_id[i], now.grain_id[j])) == 0 ? 1 : 0;
      }
  }
  const std::uint64_t builds = model.topology_version() - builds0, searches = model.neighbor_searches() - searches0;
  BOOST_TEST_MESSAGE("landing: " << builds << " builds, " << searches << " neighbour searches; " << checked
                                 << " close pairs checked, " << missed << " without a slot");
  BOOST_TEST(searches < builds / 2);  // most builds kept the search
  BOOST_TEST(checked > 1000);
  BOOST_TEST(missed == 0);
  // then until most of the pile is frozen again (the impact sets it creeping at 1e-6–1e-5 for ~2e4 time units)
  while (frozen.model->n_frozen() < 40 && frozen.integrator->time() < t0 + 100 * span)
    frozen.integrator->advance_to(frozen.integrator->time() + 50.0);
  const double t_end = frozen.integrator->time();
  BOOST_TEST_MESSAGE("frozen: " << n_start << " at the start, " << n_least << " at the fewest, "
                                << frozen.model->n_frozen() << " at t0 + " << t_end - t0 << ", of " << bed.n_grains());
  BOOST_TEST(n_start == 50);                    // the settled pile (the falling grain is the one left in the state)
  BOOST_TEST(n_least < n_start - 3);            // the landing thawed grains
  BOOST_TEST(frozen.model->n_frozen() >= 40);   // and they froze again
  BOOST_TEST(!frozen.model->at_rest(t_end, frozen.y(), 1e300));  // a bed with frozen grains is not judged
  Run plain = make_run(p, bed, erk(0.0));
  plain.integrator->advance_to(t_end);
  const Bed a = plain.bed(), b = frozen.bed();
  double dx = 0.0;
  for (Eigen::Index g = 0; g < a.n_grains(); ++g) dx = std::max(dx, (a.x.col(g) - b.x.col(g)).norm());
  BOOST_TEST_MESSAGE("largest position difference to the unfrozen run: " << dx);
  BOOST_TEST(dx <= vq * (t_end - t0));
  BOOST_TEST(b.x(1, bed.n_grains() - 1) < top + 0.5);  // it landed (its centre is below the top + its radius)

  // a hand-over to a method without freezing (here Verlet) gives every grain back
  auto verlet_run =
      make_integrator(*frozen.model, verlet(0.04), {}, frozen.integrator->time(), frozen.integrator->state());
  BOOST_TEST(frozen.model->n_frozen() == 0);
  BOOST_TEST(static_cast<Eigen::Index>(verlet_run->state().size()) == frozen.model->size());
}

BOOST_AUTO_TEST_CASE(free_flight_is_the_closed_form) {
  // two grains far apart, no plate within reach: one leaves the state (one always stays) and flies by the exact
  // solution of m dv/dt = −B1 v − m g' ẑ and I dω/dt = −B3 ω, through rebuilds every 0.4·skin of its motion
  PhysicsParams p = pile_physics(2);
  p.box_length = 40.0;
  Bed bed = empty_bed(2);
  add_grain(bed, 1.0, vec({5.0, 400.0}), vec({0.0, 0.0}));
  const Eigen::Index g = add_grain(bed, 1.4, vec({25.0, 300.0}), vec({0.03, 0.02}));
  bed.w(0, g) = 0.2;
  const double span = 3000.0;
  Run plain = make_run(p, bed, erk(0.0, 1e-10));
  plain.integrator->advance_to(span);
  IntegratorSettings flying = erk(1e-6, 1e-10);
  Run r = make_run(p, bed, flying);
  BOOST_TEST(r.model->n_frozen() == 1);
  BOOST_TEST(r.model->size() == 5);  // x, v, ω of the grain that stays, no slot
  r.integrator->advance_to(span);
  const Bed b = r.bed(), a = plain.bed();
  const double m = bed.mass[g], b1 = p.drag_linear(1.4), tau = m / b1, v_t = -p.grains.gravity * tau;
  const double e = std::exp(-span / tau);
  const double x = 25.0 + 0.03 * tau * (1 - e), z = 300.0 + v_t * span + (0.02 - v_t) * tau * (1 - e);
  const double w =
      p.fluid.rotational_drag_on(2) ? 0.2 * std::exp(-span * p.drag_rotational(1.4) / bed.inertia[g]) : 0.2;
  BOOST_TEST_MESSAGE("flight: z = " << b.x(1, g) << ", closed form " << z << ", ERK (no flight) " << a.x(1, g));
  BOOST_TEST(std::abs(b.x(0, g) - x) < 1e-12 * 25.0);
  BOOST_TEST(std::abs(b.x(1, g) - z) < 1e-12 * 300.0);
  BOOST_TEST(std::abs(b.v(1, g) - (v_t + (0.02 - v_t) * e)) < 1e-15);
  BOOST_TEST(std::abs(b.w(0, g) - w) < 1e-14);
  BOOST_TEST(std::abs(b.x(1, g) - a.x(1, g)) < 1e-7);  // ERK's own error at rtol 1e-10
  BOOST_TEST(std::abs(b.x(1, 0) - a.x(1, 0)) < 1e-7);  // and the grain in the state
}
