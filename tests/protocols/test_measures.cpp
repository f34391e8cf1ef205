#define BOOST_TEST_MODULE measures
#include <boost/test/unit_test.hpp>

// SPEC §5, §8 P4–P10: the flow direction (E21), packing fractions of a bed (E22), the surface set (P4, E32), the
// flow-response measures (E33–E36), Θ_gc (E37), the mobility and its cosine fit (E38, E39) and the compaction
// (E40), on hand-made beds with known answers.

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "config.hpp"
#include "fluid_drag.hpp"
#include "measures.hpp"
#include "scene.hpp"
#include "state_file.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::protocols;
using dem::test::add_grain;
using dem::test::empty_bed;
using dem::test::vec;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

PhysicsParams flow_physics(int dim, double box_length) {
  PhysicsParams p;
  p.dim = dim;
  p.box_length = box_length;
  p.grains.gravity = 1e-4;
  p.fluid.viscosity = 0.1;
  return p;
}

/// E22 by the definition, all pairs (no cell grid), minimum image along the horizontal axes.
Eigen::VectorXd phi_all_pairs(const Bed& bed, double L, double a_l) {
  const int dim = bed.dim;
  Eigen::VectorXd phi(bed.n_grains());
  for (Eigen::Index i = 0; i < bed.n_grains(); ++i) {
    const double R = bed.radius[i] + a_l;
    double sum = 0;
    for (Eigen::Index j = 0; j < bed.n_grains(); ++j) {
      Eigen::VectorXd d = bed.x.col(i) - bed.x.col(j);
      for (int a = 0; a < dim - 1; ++a) d[a] -= L * std::round(d[a] / L);
      sum += models::test_region_overlap(dim, R, bed.radius[j], d.norm());
    }
    phi[i] = sum / models::test_region_size(dim, R);
  }
  return phi;
}

/// A bed of n random grains (half small, half large, every fifth fixed) in a box L wide and `height` high;
/// overlaps are allowed (only the geometry of E22 matters).
Bed random_bed(int dim, int n, double L, double height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double sl = dim == 2 ? 1.4 : 1.2;
  Bed bed = empty_bed(dim);
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd x(dim);
    for (int a = 0; a < dim - 1; ++a) x[a] = (u(rng) * 3.0 - 1.0) * L;  // unwrapped: anywhere in [−L, 2L)
    x[dim - 1] = 0.5 + u(rng) * height;
    add_grain(bed, k % 2 ? sl : 1.0, x, Eigen::VectorXd::Zero(dim), k % 5 == 0);
  }
  return bed;
}

}  // namespace

BOOST_AUTO_TEST_CASE(flow_direction_e21) {
  BOOST_TEST((flow_direction(2, 0.0) == vec({1, 0})));
  BOOST_TEST((flow_direction(2, 180.0) == vec({-1, 0})));
  BOOST_CHECK_THROW(flow_direction(2, 90.0), std::invalid_argument);
  const Eigen::VectorXd d = flow_direction(3, 30.0);
  BOOST_TEST(d.size() == 3);
  BOOST_TEST(d[0] == std::sqrt(3.0) / 2, tt::tolerance(1e-15));
  BOOST_TEST(d[1] == 0.5, tt::tolerance(1e-15));
  BOOST_TEST(d[2] == 0.0);
}

BOOST_AUTO_TEST_SUITE(packing_fraction_e22)

// An isolated grain sees only itself: φ = (σ_i/(σ_i + σ_l))^d = (1/2.4)² = 0.173611 and (1.4/2.8)² = 0.25 in 2D,
// (1/2.2)³ = 0.0939144 and (1.2/2.4)³ = 0.125 in 3D (small, large).
BOOST_AUTO_TEST_CASE(isolated_grain_self_term) {
  for (int dim : {2, 3}) {
    const double sl = dim == 2 ? 1.4 : 1.2;
    for (double sigma : {1.0, sl}) {
      Bed bed = empty_bed(dim);
      add_grain(bed, sigma, dim == 2 ? vec({5, 5}) : vec({5, 5, 5}), Eigen::VectorXd::Zero(dim), sigma > 1);
      const double phi = packing_fractions(bed, flow_physics(dim, 10.0))[0];
      BOOST_TEST(phi == std::pow(sigma / (sigma + sl), dim), tt::tolerance(1e-14));
    }
  }
  BOOST_TEST(std::pow(1.0 / 2.4, 2) == 0.1736, tt::tolerance(1e-3));  // the numbers quoted in E22
  BOOST_TEST(std::pow(1.0 / 2.2, 3) == 0.0939, tt::tolerance(1e-3));
}

// A pair across the periodic boundary (and, in 3D, across the corner in x and y) gives the same φ as the same
// pair in the middle of the box; a neighbour must raise φ above the self term.
BOOST_AUTO_TEST_CASE(periodic_image_equals_interior_pair) {
  const double L = 12.0;
  Bed in2 = empty_bed(2), across2 = empty_bed(2);
  add_grain(in2, 1.0, vec({6.0, 0.6}), vec({0, 0}));
  add_grain(in2, 1.4, vec({6.9, 1.3}), vec({0, 0}), true);
  // images at x = L − 0.3 and L + 0.6 (the pair straddles x = L), stored unwrapped two boxes apart
  add_grain(across2, 1.0, vec({L - 0.3 + 2 * L, 0.6}), vec({0, 0}));
  add_grain(across2, 1.4, vec({0.6 - L, 1.3}), vec({0, 0}), true);
  const Eigen::VectorXd p_in = packing_fractions(in2, flow_physics(2, L));
  const Eigen::VectorXd p_across = packing_fractions(across2, flow_physics(2, L));
  BOOST_TEST(p_in[0] > 1.2 * std::pow(1.0 / 2.4, 2));
  BOOST_TEST(p_across[0] == p_in[0], tt::tolerance(1e-13));
  BOOST_TEST(p_across[1] == p_in[1], tt::tolerance(1e-13));

  Bed in3 = empty_bed(3), across3 = empty_bed(3);
  add_grain(in3, 1.0, vec({6.0, 6.0, 0.6}), vec({0, 0, 0}));
  add_grain(in3, 1.2, vec({5.4, 6.5, 1.1}), vec({0, 0, 0}));
  add_grain(across3, 1.0, vec({0.2, L - 0.3, 0.6}), vec({0, 0, 0}));
  add_grain(across3, 1.2, vec({0.2 - 0.6 + L, L + 0.2, 1.1}), vec({0, 0, 0}));
  const Eigen::VectorXd q_in = packing_fractions(in3, flow_physics(3, L));
  const Eigen::VectorXd q_across = packing_fractions(across3, flow_physics(3, L));
  BOOST_TEST(q_in[0] > 1.2 * std::pow(1.0 / 2.2, 3));
  BOOST_TEST(q_across[0] == q_in[0], tt::tolerance(1e-13));
  BOOST_TEST(q_across[1] == q_in[1], tt::tolerance(1e-13));
}

// The cell-column search against all pairs on random unwrapped beds: 2D N = 1500 in L = 60 (28 cells), 3D
// N = 1500 in L = 15 (8 × 8 cells), and a narrow 3D box (L = 4, fewer than three cells: the all-pairs branch).
BOOST_AUTO_TEST_CASE(cell_search_equals_all_pairs) {
  struct Case {
    int dim, n;
    double L, height;
  };
  for (const Case& c : {Case{2, 1500, 60.0, 30.0}, Case{3, 1500, 15.0, 8.0}, Case{3, 60, 4.0, 3.0}}) {
    const Bed bed = random_bed(c.dim, c.n, c.L, c.height, 7u + static_cast<unsigned>(c.dim));
    const PhysicsParams p = flow_physics(c.dim, c.L);
    const Eigen::VectorXd fast = packing_fractions(bed, p);
    const Eigen::VectorXd ref = phi_all_pairs(bed, c.L, 0.5 * p.grains.ratio(c.dim));
    BOOST_TEST((fast - ref).lpNorm<Eigen::Infinity>() <= 1e-13);
    BOOST_TEST(ref.maxCoeff() > 2 * ref.minCoeff());  // neighbours matter in these beds
  }
}

// The same φ as the model's drag: on the 50-grain test pile (some grains fixed) at Θ = 0.8, the fluid forcing
// on a grain at rest is B1 u + B2 u² along r̂_f with u = v_f0 f(φ_i) (E20); φ_i from packing_fractions must
// reproduce the model's rhs to rounding.
BOOST_AUTO_TEST_CASE(agrees_with_the_model) {
  for (int dim : {2, 3}) {
    PhysicsParams p = dem::test::pile_physics(dim);
    p.fluid.shields = 0.8;
    Bed bed = dem::test::pile(dim, 5);
    bed.v.setZero();
    for (Eigen::Index g = 0; g < bed.n_grains(); g += 7) bed.fixed[g] = 1;
    const Eigen::VectorXd phi = packing_fractions(bed, p);
    auto model = DemModel::create(p, bed, ModelOptions{});
    const std::vector<double> y = model->initial_state();
    std::vector<double> ydot(y.size());
    BOOST_REQUIRE_EQUAL(model->rhs_terms(0.0, y.data(), ydot.data(), kTermFluidForcing | kTermDragQuadratic), 0);
    const models::FlowProfile f(dim, p.fluid);
    Eigen::Index k = 0;
    for (Eigen::Index g = 0; g < bed.n_grains(); ++g) {
      if (bed.fixed[g]) continue;
      const double sigma = 2 * bed.radius[g], u = p.flow_speed() * f(phi[g]);
      const double acc = (p.drag_linear(sigma) * u + p.drag_quadratic(sigma) * u * u) / bed.mass[g];
      BOOST_TEST(ydot[static_cast<std::size_t>(model->layout().v.offset + dim * k)] == acc, tt::tolerance(1e-12));
      ++k;
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(surface_p4)

// 2D, L = 10 (40 bins of width 0.25): a bottom row of small grains at x = k + ½, z = ½, and a top row (z = 1.5)
// above x = 9.5, 0.5, 1.5 (stored unwrapped at −0.5, 10.5, 11.5: the row straddles the periodic boundary) and a
// fixed top grain above x = 5.5. A grain directly above a bottom grain wins every bin the bottom grain reaches
// (within 0.75 of its centre, at d = 0.625: 1.5 + 0.415 against 0.5 + 0.415), and a bottom grain with nothing
// above it wins the bins near its centre (d = 0.125: 0.5 + 0.740 against at most 0.5 + 0.415 from its
// neighbours). So the surface set is the bottom grains at 2.5, 3.5, 4.5, 6.5, 8.5 and the three mobile top
// grains; bottom 7.5 is fixed, so exposed but not listed, and bottom 5.5 is covered by the fixed top grain,
// which is not listed either.
BOOST_AUTO_TEST_CASE(two_dimensional) {
  const double L = 10.0;
  Bed bed = empty_bed(2);
  for (int k = 0; k < 10; ++k) add_grain(bed, 1.0, vec({k + 0.5, 0.5}), vec({0, 0}), k == 7);  // indices 0..9
  const Eigen::Index t0 = add_grain(bed, 1.0, vec({-0.5, 1.5}), vec({0, 0}));
  const Eigen::Index t1 = add_grain(bed, 1.0, vec({10.5, 1.5}), vec({0, 0}));
  const Eigen::Index t2 = add_grain(bed, 1.0, vec({11.5, 1.5}), vec({0, 0}));
  add_grain(bed, 1.0, vec({5.5, 1.5}), vec({0, 0}), true);
  const std::vector<Eigen::Index> expected = {2, 3, 4, 6, 8, t0, t1, t2};
  BOOST_TEST(surface_grains(bed, L) == expected, tt::per_element());
  // bottom grains 0, 1 and 9 are covered only through the minimum image; shifting every grain by 3L (unwrapped
  // positions far from the box) leaves the set unchanged
  Bed shifted = bed;
  shifted.x.row(0).array() += 3 * L;
  BOOST_TEST(surface_grains(shifted, L) == expected, tt::per_element());
}

// 3D, L = 4 (16 × 16 bins): a bottom layer of 4 × 4 small grains at (i + ½, j + ½, ½); mobile top grains
// (z = 1.5) above (3.5, 0.5) stored at (−0.5, 4.5) — across the corner in x and y — and above (1.5, 1.5); a fixed
// top grain above (2.5, 3.5); bottom grain (0.5, 2.5) fixed. The same argument as in 2D: the surface set is every
// bottom grain except the three covered and the fixed one, plus the two mobile top grains.
BOOST_AUTO_TEST_CASE(three_dimensional) {
  const double L = 4.0;
  Bed bed = empty_bed(3);
  auto site = [](int i, int j) { return static_cast<Eigen::Index>(i + 4 * j); };
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) add_grain(bed, 1.0, vec({i + 0.5, j + 0.5, 0.5}), vec({0, 0, 0}), i == 0 && j == 2);
  const Eigen::Index t0 = add_grain(bed, 1.0, vec({-0.5, 4.5, 1.5}), vec({0, 0, 0}));
  const Eigen::Index t1 = add_grain(bed, 1.0, vec({1.5, 1.5, 1.5}), vec({0, 0, 0}));
  add_grain(bed, 1.0, vec({2.5, 3.5, 1.5}), vec({0, 0, 0}), true);
  std::vector<Eigen::Index> expected;
  for (Eigen::Index g = 0; g < 16; ++g)
    if (g != site(3, 0) && g != site(1, 1) && g != site(2, 3) && g != site(0, 2)) expected.push_back(g);
  expected.push_back(t0), expected.push_back(t1);
  BOOST_TEST(surface_grains(bed, L) == expected, tt::per_element());
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(flow_response)

// E33: displacements 0.5, 1.41, exactly 1.4 (2.0 → 3.4, exact in binary subtraction) and 1.7 across the
// periodic boundary (x 9.8 → 11.5, unwrapped) for the four surface grains, and 5.0 for a grain off the surface:
// f_p = #{> σ_l = 1.4}/4 = 2/4.
BOOST_AUTO_TEST_CASE(displaced_fraction_e33) {
  Bed start = empty_bed(2);
  for (double x : {1.0, 3.0, 5.0, 9.8, 7.0}) add_grain(start, 1.0, vec({x, 2.0}), vec({0, 0}));
  Bed end = start;
  end.x(0, 0) += 0.5;
  end.x(1, 1) += 1.41;
  end.x(1, 2) = 3.4;
  end.x(0, 3) = 11.5;
  end.x(0, 4) += 5.0;
  BOOST_TEST(3.4 - 2.0 == 1.4);
  const std::vector<Eigen::Index> surface = {0, 1, 2, 3};
  BOOST_TEST(displaced_fraction(start, end, surface, 1.4) == 0.5);
  BOOST_TEST(displaced_fraction(start, end, {0, 1, 2, 3, 4}, 1.4) == 0.6);
  BOOST_TEST(std::isnan(displaced_fraction(start, end, {}, 1.4)));
  Bed other = end;
  other.grain_id[2] = 99;
  BOOST_CHECK_THROW(displaced_fraction(start, other, surface, 1.4), std::invalid_argument);
}

// E34/E35 on a constructed motion, 3D, α = 30°: each surface grain moves with v_i(t) = v_i0 + b_i t
// (x_i(T) = x_i0 + v_i0 T + b_i T²/2). E35 from the end displacements must equal the time average of E34,
// computed here by Simpson's rule on the bed's velocities at t = 0, T/2, T (exact for a linear u_g). With b = 0
// (uniform motion) E35 equals E34 at any time. A grain off the surface moves fast and must not count.
BOOST_AUTO_TEST_CASE(mean_surface_velocity_e35) {
  const double T = 5e4;
  const Eigen::VectorXd dir = flow_direction(3, 30.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1e-5, 1e-5);
  Bed start = empty_bed(3);
  std::vector<Eigen::VectorXd> v0, b;
  for (int k = 0; k < 6; ++k) {
    add_grain(start, 1.0, vec({k * 1.1, 0.3 * k, 2.0}), vec({0, 0, 0}));
    v0.push_back(vec({u(rng), u(rng), u(rng)}));
    b.push_back(vec({u(rng) / T, u(rng) / T, u(rng) / T}));
  }
  v0[5] = vec({1.0, 1.0, 0.0});  // grain 5: not on the surface
  const std::vector<Eigen::Index> surface = {0, 1, 2, 3, 4};
  auto at = [&](double t, bool accelerate) {
    Bed s = start;
    for (int k = 0; k < 6; ++k) {
      const Eigen::VectorXd bk = accelerate ? b[k] : Eigen::VectorXd::Zero(3);
      s.x.col(k) = start.x.col(k) + v0[k] * t + 0.5 * bk * t * t;
      s.v.col(k) = v0[k] + bk * t;
    }
    return s;
  };
  for (bool accelerate : {false, true}) {
    const double simpson = (surface_velocity(at(0, accelerate), surface, dir) +
                            4 * surface_velocity(at(T / 2, accelerate), surface, dir) +
                            surface_velocity(at(T, accelerate), surface, dir)) / 6;
    const double mean = mean_surface_velocity(at(0, accelerate), at(T, accelerate), surface, dir, T);
    BOOST_TEST(mean == simpson, tt::tolerance(1e-9));
    if (!accelerate) BOOST_TEST(mean == surface_velocity(at(0.3 * T, false), surface, dir), tt::tolerance(1e-9));
  }
  // E34 by hand for the uniform case: (1/5) Σ v_i0·r̂_f
  double by_hand = 0;
  for (int k = 0; k < 5; ++k) by_hand += v0[k].dot(dir) / 5;
  BOOST_TEST(surface_velocity(at(0, false), surface, dir) == by_hand, tt::tolerance(1e-14));
}

// E36 in 2D with α = 180° (r̂_f = −x̂): v·r̂_f = 2v_f0 (counts), exactly v_f0 (strict: does not), 0.5v_f0, −3v_f0,
// and a grain moving fast vertically (0 along r̂_f): f_e = 1/5. A fast grain off the surface does not count.
BOOST_AUTO_TEST_CASE(entrained_fraction_e36) {
  const double vf = 1.875e-4;
  Bed bed = empty_bed(2);
  for (double vx : {-2 * vf, -vf, -0.5 * vf, 3 * vf, 0.0, -10 * vf}) add_grain(bed, 1.0, vec({0, 1}), vec({vx, 0}));
  bed.v(1, 4) = 100 * vf;
  const Eigen::VectorXd dir = flow_direction(2, 180.0);
  BOOST_TEST(entrained_fraction(bed, {0, 1, 2, 3, 4}, dir, vf) == 0.2);
  BOOST_TEST(entrained_fraction(bed, {0, 1, 2, 3, 4, 5}, dir, vf) == 2.0 / 6);
  BOOST_TEST(entrained_fraction(bed, {0, 1, 2, 3, 4}, flow_direction(2, 0.0), vf) == 0.2);  // only −3v_f0 → +3v_f0
}

// E40: ⟨φ⟩ over the conditioned surface {0, 2} = (0.60 + 0.64)/2 = 0.62, over the control surface {1, 2, 3} =
// (0.50 + 0.55 + 0.60)/3 = 0.55: Δ⟨φ⟩ = +0.07 (compaction).
BOOST_AUTO_TEST_CASE(surface_compaction_e40) {
  const Eigen::VectorXd after = vec({0.60, 0.9, 0.64, 0.1}), control = vec({0.9, 0.50, 0.55, 0.60});
  BOOST_TEST(surface_compaction(after, {0, 2}, control, {1, 2, 3}) == 0.07, tt::tolerance(1e-13));
  BOOST_TEST(surface_compaction(control, {1, 2, 3}, after, {0, 2}) == -0.07, tt::tolerance(1e-13));
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(mobility_p9)

// E37 by hand (g' = 1e-4, ν = 0.1, m_s = 1):
// 2D, large grain σ_i = 1.4, φ_i = 0.8, F_gc = 2e-4: ρ_f = 8/(3π), B1 = 3πρ_fνσ = 0.8σ, so B1_i = 1.12, B1_s = 0.8;
//   f_2D(0.8) = e^(−9·0.3) = 0.0672055127; u* = 2e-4/1.12 = 1.785714e-4; v* = u*/f = 2.65709495e-3;
//   Θ_gc = (2/3)·0.8·v*/1e-4 = 14.1711731 (= (2/3)(σ_s/σ_i)F/(f m_s g')).
// 3D, large grain σ_i = 1.2, φ_i = 0.45, F_gc = 3e-4: ρ_f = 4/π, B1 = 1.2σ, B2 = 0.2σ²: B1_i = 1.44, B2_i = 0.288;
//   u* = 2F/(B1 + √(B1² + 4B2F)) = 2.08324654e-4 (B1 u + B2 u² = 3e-4);
//   f_3D(0.45) = (e^−4.05 − e^−4.5)/(e^−3.42 − e^−4.5) = 0.292239503; v* = 7.12855899e-4;
//   Θ_gc = (2/3)(1.2 v* + 0.2 v*²)/1e-4 = 5.70352474.
BOOST_AUTO_TEST_CASE(critical_shields_e37) {
  const PhysicsParams p2 = flow_physics(2, 10.0), p3 = flow_physics(3, 10.0);
  BOOST_TEST(grain_critical_shields(p2, 1.4, 0.8, 2e-4) == 14.1711731, tt::tolerance(1e-8));
  BOOST_TEST(grain_critical_shields(p3, 1.2, 0.45, 3e-4) == 5.70352474, tt::tolerance(1e-8));
  // the 2D reduced form, and limits: F = ∞, f = 0 (3D φ ≥ φ_m is clamped), F = 0, NaN
  BOOST_TEST(grain_critical_shields(p2, 1.0, 0.7, 3e-5) ==
                 2.0 / 3 * 3e-5 / (models::flow_profile(2, p2.fluid, 0.7) * 1e-4),
             tt::tolerance(1e-13));
  BOOST_TEST(grain_critical_shields(p2, 1.0, 0.7, kInf) == kInf);
  BOOST_TEST(grain_critical_shields(p3, 1.0, 0.6, 1e-5) == kInf);
  BOOST_TEST(grain_critical_shields(p3, 1.0, 0.4, 0.0) == 0.0);
  BOOST_TEST(std::isnan(grain_critical_shields(p3, 1.0, 0.4, std::nan(""))));
  PhysicsParams still = p3;
  still.fluid.viscosity = 0;
  BOOST_CHECK_THROW(grain_critical_shields(still, 1.0, 0.4, 1e-5), std::invalid_argument);
}

// E37 is the inverse of the drag: at Θ = Θ_gc, E28's v_f0 gives a fluid speed u = v_f0 f(φ_i) whose drag on the
// resting grain, B1_i u + B2_i u², is F_gc again (3D, where both B terms matter; small and large grains).
BOOST_AUTO_TEST_CASE(critical_shields_inverts_the_drag) {
  for (int dim : {2, 3}) {
    PhysicsParams p = flow_physics(dim, 10.0);
    for (double sigma : {1.0, p.grains.ratio(dim)})
      for (double F : {1e-6, 5e-5, 1e-3}) {
        const double phi = dim == 2 ? 0.75 : 0.42;
        p.fluid.shields = grain_critical_shields(p, sigma, phi, F);
        const double u = p.flow_speed() * models::flow_profile(dim, p.fluid, phi);
        BOOST_TEST(p.drag_linear(sigma) * u + p.drag_quadratic(sigma) * u * u == F, tt::tolerance(1e-12));
      }
  }
}

// E38: strict ">" (T13): at Θ = 1.0 the grains with Θ_gc = 1.0 are not mobile; ∞ never, NaN never.
BOOST_AUTO_TEST_CASE(mobility_e38) {
  const std::vector<double> t = {0.5, 1.0, 1.0, kInf, std::nan("")};
  BOOST_TEST(mobility(t, 1.0) == 0.2);
  BOOST_TEST(mobility(t, std::nextafter(1.0, 2.0)) == 0.6);
  BOOST_TEST(mobility(t, 0.5) == 0.0);
  BOOST_TEST(mobility(t, 1e300) == 0.6);
  BOOST_TEST(std::isnan(mobility({}, 1.0)));
}

// E39: exact data M = −0.2 cos α + 0.5 on {0, 30, …, 180}° is recovered to rounding. With noise |ε| ≤ 0.01 the
// errors are bounded: |ΔM_ac| = |Σ(c − c̄)ε|/Σ(c − c̄)² ≤ 0.01·Σ|c_k|/Σc_k² = 0.01·4.732/4 = 0.0118 (here c̄ = 0),
// |ΔM_dc| = |ε̄ + ΔM_ac c̄| ≤ 0.01; and the fit equals a generic least-squares solve of [−cos α, 1][M_ac, M_dc]ᵀ = M.
BOOST_AUTO_TEST_CASE(cosine_fit_e39) {
  std::vector<double> alpha, exact, noisy;
  std::mt19937 rng(39);
  std::uniform_real_distribution<double> eps(-0.01, 0.01);
  for (int k = 0; k <= 6; ++k) {
    alpha.push_back(30.0 * k);
    exact.push_back(-0.2 * std::cos(alpha.back() * M_PI / 180) + 0.5);
    noisy.push_back(exact.back() + eps(rng));
  }
  const CosineFit f = fit_mobility_cosine(alpha, exact);
  BOOST_TEST(f.m_ac == 0.2, tt::tolerance(1e-13));
  BOOST_TEST(f.m_dc == 0.5, tt::tolerance(1e-13));
  const CosineFit g = fit_mobility_cosine(alpha, noisy);
  BOOST_TEST(std::abs(g.m_ac - 0.2) <= 0.0119);
  BOOST_TEST(std::abs(g.m_dc - 0.5) <= 0.01);
  BOOST_TEST(std::abs(g.m_ac - 0.2) > 1e-6);  // the noise is really there
  Eigen::MatrixXd A(7, 2);
  Eigen::VectorXd m(7);
  for (int k = 0; k < 7; ++k) A(k, 0) = -std::cos(alpha[k] * M_PI / 180), A(k, 1) = 1, m[k] = noisy[k];
  const Eigen::Vector2d ls = A.colPivHouseholderQr().solve(m);
  BOOST_TEST(g.m_ac == ls[0], tt::tolerance(1e-12));
  BOOST_TEST(g.m_dc == ls[1], tt::tolerance(1e-12));
  // a subset of angles (c̄ ≠ 0) still recovers exact data
  const CosineFit h = fit_mobility_cosine({0, 30, 60}, {exact[0], exact[1], exact[2]});
  BOOST_TEST(h.m_ac == 0.2, tt::tolerance(1e-12));
  BOOST_TEST(h.m_dc == 0.5, tt::tolerance(1e-12));
  BOOST_CHECK_THROW(fit_mobility_cosine({0, 360}, {0.1, 0.2}), std::invalid_argument);
  BOOST_CHECK_THROW(fit_mobility_cosine({0, 30}, {0.1}), std::invalid_argument);
}

BOOST_AUTO_TEST_SUITE_END()

// The settled N = 800 beds of data/beds made control beds by P3 (grains touching the plate fixed):
// - the surface set is about one layer: a row of grains of mean diameter σ̄ = (1 + σ_l)/2 holds 1/σ̄ grains per
//   unit length (0.83 in 2D), a close-packed plane 2/(√3 σ̄²) per unit area (0.95 in 3D); the set must be within
//   a factor 1.5 of that, and hold mobile grains only;
// - the surface is looser than the bulk: ⟨φ⟩ over the surface < ⟨φ⟩ over the other mobile grains;
// - φ_i of packing_fractions drives the model's drag (E20) on the bed at Θ = 0.8 exactly (as on the pile above).
BOOST_AUTO_TEST_CASE(settled_beds) {
  for (int dim : {2, 3}) {
    const std::string path = std::string(DEM_TEST_DATA_DIR) + "/beds/settled_" + std::to_string(dim) + "d.h5";
    StateFileMeta meta;
    Bed bed = read_state_file(path, &meta);
    SceneConfig config = parse_config(meta.config_text, path);
    PhysicsParams p = config.physics;
    p.box_length = resolve_box_length(config, &meta);
    p.fluid.viscosity = 0.1, p.fluid.shields = 0.8;
    bed.v.setZero();
    for (Eigen::Index g = 0; g < bed.n_grains(); ++g) bed.fixed[g] = bed.radius[g] - bed.x(dim - 1, g) > 0;  // P3
    const std::vector<Eigen::Index> surface = surface_grains(bed, p.box_length);
    const double s_bar = 0.5 * (1 + p.grains.ratio(dim));
    const double layer = dim == 2 ? p.box_length / s_bar : p.box_length * p.box_length * 2 / (std::sqrt(3.0) * s_bar * s_bar);
    BOOST_TEST_MESSAGE("  " << dim << "D: " << surface.size() << " surface grains, one layer ~ " << layer);
    BOOST_TEST(surface.size() > layer / 1.5);
    BOOST_TEST(surface.size() < layer * 1.5);
    for (Eigen::Index g : surface) BOOST_TEST(!bed.fixed[g]);

    const Eigen::VectorXd phi = packing_fractions(bed, p);
    std::vector<bool> on_surface(static_cast<std::size_t>(bed.n_grains()), false);
    for (Eigen::Index g : surface) on_surface[g] = true;
    double bulk = 0;
    int n_bulk = 0;
    for (Eigen::Index g = 0; g < bed.n_grains(); ++g)
      if (!bed.fixed[g] && !on_surface[g]) bulk += phi[g], ++n_bulk;
    bulk /= n_bulk;
    double top = 0;
    for (Eigen::Index g : surface) top += phi[g] / static_cast<double>(surface.size());
    BOOST_TEST_MESSAGE("  <phi> surface " << top << ", bulk " << bulk);
    BOOST_TEST(top < bulk);

    auto model = DemModel::create(p, bed, ModelOptions{});
    const std::vector<double> y = model->initial_state();
    std::vector<double> ydot(y.size());
    BOOST_REQUIRE_EQUAL(model->rhs_terms(0.0, y.data(), ydot.data(), kTermFluidForcing | kTermDragQuadratic), 0);
    const models::FlowProfile f(dim, p.fluid);
    Eigen::Index k = 0;
    double worst = 0;
    for (Eigen::Index g = 0; g < bed.n_grains(); ++g) {
      if (bed.fixed[g]) continue;
      const double sigma = 2 * bed.radius[g], u = p.flow_speed() * f(phi[g]);
      const double acc = (p.drag_linear(sigma) * u + p.drag_quadratic(sigma) * u * u) / bed.mass[g];
      const double got = ydot[static_cast<std::size_t>(model->layout().v.offset + dim * k)];
      worst = std::max(worst, std::abs(got - acc) / acc);
      ++k;
    }
    BOOST_TEST(worst <= 1e-12);
  }
}
