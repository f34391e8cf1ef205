#define BOOST_TEST_MODULE packing_fraction
#include <boost/test/unit_test.hpp>

// SPEC §5: intersection area/volume (E23, E24), the flow profiles f(φ) (E25, E26) and the local packing
// fraction φ_i (E22) seen through the drag of grains at rest.

#include <cmath>
#include <vector>

#include "fluid_drag.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;
using models::circle_intersection_area;
using models::sphere_intersection_volume;

namespace {

/// Independent quadrature along the line of centres: at axial position s the two cross-sections are
/// concentric (chords in 2D, disks in 3D), so their intersection has half-width / radius min(ρ_R, ρ_r).
/// Composite midpoint rule with n points: the integrand is Lipschitz with square-root ends and one kink,
/// so the error is ~ n^(−1.5) relative (≈ 1e-8 for n = 2e5 — measured agreement below ~1e-8).
double quadrature(int dim, double R, double r, double d, int n = 200000) {
  const double lo = std::max(-R, d - r), hi = std::min(R, d + r);
  if (hi <= lo) return 0.0;
  const double h = (hi - lo) / n;
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    const double s = lo + (k + 0.5) * h;
    const double q = std::min(R * R - s * s, r * r - (s - d) * (s - d));
    if (q <= 0) continue;
    sum += dim == 2 ? 2 * std::sqrt(q) : M_PI * q;
  }
  return sum * h;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(intersections)

/// E23's acos (fluid_drag.hpp, fdlibm's algorithm) against libm's: at most 1 ulp over 2·10⁶ points of [−1, 1]
/// (uniform, and dense near ±1 and ±1/2 where its branches meet), exact at ±1, 0, ±1/2; NaN stays NaN.
BOOST_AUTO_TEST_CASE(acos_within_one_ulp) {
  auto ulps = [](double a, double b) {
    return std::fabs(a - b) / (std::nextafter(std::fabs(b), INFINITY) - std::fabs(b));
  };
  double worst = 0.0, worst_x = 0.0;
  long exact = 0, n = 0;
  auto check = [&](double x) {
    const double e = ulps(models::acos_fdlibm(x), std::acos(x));
    exact += e == 0.0 ? 1 : 0, ++n;
    if (e > worst) worst = e, worst_x = x;
  };
  for (int k = 0; k <= 1000000; ++k) check(-1.0 + 2.0 * k / 1000000.0);
  for (double centre : {-1.0, -0.5, 0.5, 1.0})
    for (int k = -250000; k <= 250000; ++k) {
      const double x = centre + k * 1e-12;
      if (x >= -1.0 && x <= 1.0) check(x);
    }
  BOOST_TEST_MESSAGE("acos_fdlibm against libm: " << n << " points, " << exact << " equal, largest " << worst
                                                  << " ulp at x = " << worst_x);
  BOOST_TEST(worst <= 1.0);
  BOOST_TEST(exact > n / 2);  // (mostly the same double: the two are different roundings of the same function)
  for (double x : {-1.0, -0.5, 0.0, 0.5, 1.0}) BOOST_TEST(models::acos_fdlibm(x) == std::acos(x), "x = " << x);
  BOOST_TEST(std::isnan(models::acos_fdlibm(std::nan(""))));
}

BOOST_AUTO_TEST_CASE(closed_cases) {
  for (double R : {1.2, 1.4, 0.5}) {
    for (double r : {0.5, 0.7, 1.3}) {
      const double m = std::min(R, r);
      // d = 0 and d ≤ |R − r|: the smaller body is inside; d ≥ R + r: disjoint. Exact branches.
      BOOST_TEST(circle_intersection_area(R, r, 0.0) == M_PI * m * m, tt::tolerance(1e-15));
      BOOST_TEST(sphere_intersection_volume(R, r, 0.0) == 4.0 / 3 * M_PI * m * m * m, tt::tolerance(1e-15));
      BOOST_TEST(circle_intersection_area(R, r, R + r) == 0.0);
      BOOST_TEST(sphere_intersection_volume(R, r, R + r + 0.1) == 0.0);
      // continuity at the branch switches: a step ε = 1e-9 inside the general branch changes A by O(√ε·ε)
      // near external tangency and by O(ε) near internal tangency (relative tolerance 1e-6 / absolute 1e-12)
      const double eps = 1e-9, din = std::abs(R - r);
      if (din > 0) {
        BOOST_TEST(circle_intersection_area(R, r, din + eps) == M_PI * m * m, tt::tolerance(1e-6));
        BOOST_TEST(sphere_intersection_volume(R, r, din + eps) == 4.0 / 3 * M_PI * m * m * m, tt::tolerance(1e-6));
      }
      // near external tangency the E23 form cancels (acos of ≈ ±1 has a √eps conditioning): 1e-10 absolute
      BOOST_TEST(circle_intersection_area(R, r, R + r - eps) < 1e-10);
      BOOST_TEST(sphere_intersection_volume(R, r, R + r - eps) < 1e-12);
      // symmetry in (R, r), away from tangency (d = 0.95 is in the general branch for every pair here except
      // where it is inside, which is exact)
      BOOST_TEST(circle_intersection_area(R, r, 0.95) == circle_intersection_area(r, R, 0.95), tt::tolerance(1e-13));
      BOOST_TEST(sphere_intersection_volume(R, r, 0.95) == sphere_intersection_volume(r, R, 0.95), tt::tolerance(1e-13));
    }
  }
  // equal radii: the lens is two equal halves; 2D lens area 2r² acos(d/2r) − (d/2)√(4r² − d²), 3D lens volume
  // π(4r + d)(2r − d)²/12; and at d = r... closed forms independent of E23/E24
  for (double d : {0.1, 0.5, 1.0, 1.7}) {
    const double r = 1.0;
    BOOST_TEST(circle_intersection_area(r, r, d) ==
                   2 * r * r * std::acos(d / (2 * r)) - 0.5 * d * std::sqrt(4 * r * r - d * d),
               tt::tolerance(1e-13));
    BOOST_TEST(sphere_intersection_volume(r, r, d) == M_PI * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12,
               tt::tolerance(1e-13));
  }
}

// E23/E24 against the quadrature at the radii that occur (R = 1.2, 1.4 (2D); 1.1, 1.2 (3D); r = 0.5, 0.7, 0.6),
// over the whole range of d. Tolerance 1e-7 relative to the smaller body (quadrature error ~1e-8).
// Internal tangency reached through roundoff: 1.4 − 0.5 = 0.8999999999999999 < 0.9, so d = 0.9 takes the
// general branch of E23 with acos arguments within eps of ±1; the result is π·0.25 only to ~√eps (measured
// 4.4e-8 relative; it even exceeds the smaller disk). Harmless for φ (it enters f through exp(−9φ)), recorded
// here with a 1e-7 bound.
BOOST_AUTO_TEST_CASE(internal_tangency_conditioning) {
  const double A = circle_intersection_area(1.4, 0.5, 0.9), full = M_PI * 0.25;
  BOOST_TEST_MESSAGE("E23 at d = |R - r| via roundoff: A/(pi r^2) - 1 = " << A / full - 1);
  BOOST_TEST(A == full, tt::tolerance(1e-7));
}

BOOST_AUTO_TEST_CASE(against_quadrature) {
  double worst = 0;
  for (int dim : {2, 3}) {
    const std::vector<double> Rs = dim == 2 ? std::vector<double>{1.2, 1.4} : std::vector<double>{1.1, 1.2};
    const std::vector<double> rs = dim == 2 ? std::vector<double>{0.5, 0.7} : std::vector<double>{0.5, 0.6};
    for (double R : Rs)
      for (double r : rs)
        for (int k = 0; k <= 40; ++k) {
          const double d = (R + r) * (k / 40.0) * 1.02;
          const double exact = models::test_region_overlap(dim, R, r, d);
          const double q = quadrature(dim, R, r, d);
          const double body = dim == 2 ? M_PI * r * r : 4.0 / 3 * M_PI * r * r * r;
          worst = std::max(worst, std::abs(exact - q) / body);
        }
  }
  BOOST_TEST_MESSAGE("E23/E24 vs quadrature: max |diff|/body " << worst);
  BOOST_TEST(worst < 1e-7);
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(profiles)

// SPEC §5 reference values, quoted to 3–4 significant digits: tolerance half a unit in the last digit.
BOOST_AUTO_TEST_CASE(reference_values) {
  FluidParams p;
  BOOST_TEST(models::flow_profile(2, p, 0.3) == 6.05, tt::tolerance(1e-3));
  BOOST_TEST(models::flow_profile(2, p, 0.5) == 1.0, tt::tolerance(1e-15));
  BOOST_TEST(models::flow_profile(2, p, 0.8) == 0.0672, tt::tolerance(1e-3));
  BOOST_TEST(models::flow_profile(3, p, 0.3) == 2.597, tt::tolerance(2e-4));
  BOOST_TEST(models::flow_profile(3, p, 0.38) == 1.0, tt::tolerance(1e-14));
  BOOST_TEST(models::flow_profile(3, p, 0.45) == 0.292, tt::tolerance(2e-3));
  BOOST_TEST(std::abs(models::flow_profile(3, p, 0.5)) < 1e-15);
  BOOST_TEST(models::flow_profile(3, p, 0.6) == 0.0);  // clamp (E26)
  FluidParams u = p;
  u.clamp_3d = false;
  BOOST_TEST(models::flow_profile(3, u, 0.6) == -0.31, tt::tolerance(2e-2));
  // self terms (σ_i/(σ_i + σ_l))^d and the isolated-grain f
  auto self = [](int dim, double a, double al) {
    const double R = a + al;
    return models::test_region_overlap(dim, R, a, 0.0) / models::test_region_size(dim, R);
  };
  BOOST_TEST(self(2, 0.5, 0.7) == 0.1736, tt::tolerance(3e-4));
  BOOST_TEST(self(2, 0.7, 0.7) == 0.25, tt::tolerance(1e-14));
  BOOST_TEST(self(3, 0.5, 0.6) == 0.0939, tt::tolerance(6e-4));
  BOOST_TEST(self(3, 0.6, 0.6) == 0.125, tt::tolerance(1e-14));
  BOOST_TEST(models::flow_profile(2, p, self(2, 0.5, 0.7)) == 18.87, tt::tolerance(3e-4));
  BOOST_TEST(models::flow_profile(2, p, self(2, 0.7, 0.7)) == 9.49, tt::tolerance(6e-4));
  BOOST_TEST(models::flow_profile(3, p, self(3, 0.5, 0.6)) == 19.37, tt::tolerance(3e-4));
  BOOST_TEST(models::flow_profile(3, p, self(3, 0.6, 0.6)) == 14.51, tt::tolerance(4e-4));
}

BOOST_AUTO_TEST_SUITE_END()

// φ_i through the drag: with v = 0 and no gravity the acceleration of grain i is (B1 u + B2 u²)/m r̂_f with
// u = v_f0 f(φ_i) (E20). We read it from rhs_terms restricted to the fluid terms (contacts excluded, so
// touching neighbours do not add contact forces) and compare with φ_i summed by hand from E23/E24 (validated
// above). The same formulas in a different order: tolerance 1e-12 relative (roundoff in f = exp(−9φ...) and
// in the sums).
BOOST_AUTO_TEST_SUITE(phi_through_drag)

namespace {

struct Placed {
  double sigma;
  Eigen::VectorXd x;
  bool fixed = false;
};

void check_configuration(int dim, const std::vector<Placed>& grains, const char* name) {
  PhysicsParams p = isolated_physics(dim);
  p.fluid.viscosity = 0.1;
  p.fluid.shields = 0.8;
  p.grains.gravity = 1e-4;  // v_f0 is defined through Θ and g' (E28); the gravity term is masked out below
  BOOST_REQUIRE(p.flow_speed() > 0);
  const double L = p.box_length, sl = p.grains.ratio(dim), al = 0.5 * sl;
  Bed bed = empty_bed(dim);
  for (const Placed& g : grains) add_grain(bed, g.sigma, g.x, Eigen::VectorXd::Zero(dim), g.fixed);
  auto model = DemModel::create(p, bed, ModelOptions{});
  const std::vector<double> y = model->initial_state();
  std::vector<double> ydot(y.size());
  BOOST_REQUIRE_EQUAL(model->rhs_terms(0.0, y.data(), ydot.data(),
                                       kTermFluidForcing | kTermDragQuadratic | kTermDragLinear),
                      0);
  const StateLayout& l = model->layout();
  Eigen::Index k = 0;
  for (std::size_t i = 0; i < grains.size(); ++i) {
    if (grains[i].fixed) continue;
    const double a = 0.5 * grains[i].sigma, R = a + al;  // E22
    double phi = 0;
    for (std::size_t j = 0; j < grains.size(); ++j) {
      Eigen::VectorXd dx = grains[i].x - grains[j].x;
      for (int c = 0; c < dim - 1; ++c) dx[c] -= L * std::round(dx[c] / L);  // minimum image (E19)
      phi += models::test_region_overlap(dim, R, 0.5 * grains[j].sigma, dx.norm());
    }
    phi /= models::test_region_size(dim, R);
    const double u = p.flow_speed() * models::flow_profile(dim, p.fluid, phi);
    const double m = grain_mass(dim, grains[i].sigma);
    const double acc = (p.drag_linear(grains[i].sigma) * u + p.drag_quadratic(grains[i].sigma) * u * u) / m;
    const Eigen::Map<const Eigen::VectorXd> a_num(ydot.data() + l.v.offset + dim * k, dim);
    BOOST_TEST_MESSAGE("  " << name << " (dim " << dim << ") grain " << i << ": phi " << phi << " f "
                            << models::flow_profile(dim, p.fluid, phi) << " accel " << a_num[0] << " expected "
                            << acc);
    BOOST_TEST(a_num[0] == acc, tt::tolerance(1e-12));
    BOOST_TEST(std::abs(a_num.tail(dim - 1).norm()) <= 1e-12 * acc);  // along r̂_f = x̂ (α = 0)
    ++k;
  }
}

}  // namespace

BOOST_AUTO_TEST_CASE(two_dimensional) {
  const double L = 100;
  check_configuration(2, {{1.0, vec({50, 50})}}, "isolated small");
  check_configuration(2, {{1.4, vec({50, 50})}}, "isolated large");
  check_configuration(2, {{1.0, vec({50, 50})}, {1.4, vec({51.5, 50})}}, "s-l apart, d = 1.5");
  check_configuration(2, {{1.0, vec({50, 50})}, {1.4, vec({51.1, 50})}}, "s-l touching, d = 1.1");
  check_configuration(2, {{1.0, vec({50, 50})}, {1.0, vec({52.5, 50})}}, "s-s beyond reach, d = 2.5");
  check_configuration(2, {{1.0, vec({0.3, 50})}, {1.4, vec({L - 0.9, 50.4})}}, "across x = 0");
  check_configuration(2, {{1.0, vec({50, 50})}, {1.4, vec({50.8, 50.9})}, {1.0, vec({49.0, 50.3})},
                          {1.4, vec({50.2, 48.8}), true}},
                      "cluster with a fixed grain");
  // sanity: a neighbour must change φ (the check is not trivially the self term)
  PhysicsParams p = isolated_physics(2);
  p.fluid.viscosity = 0.1, p.fluid.shields = 0.8, p.grains.gravity = 1e-4;
  Bed lone = empty_bed(2), pair = empty_bed(2);
  add_grain(lone, 1.0, vec({50, 50}), vec({0, 0}));
  add_grain(pair, 1.0, vec({0.3, 50}), vec({0, 0}));
  add_grain(pair, 1.4, vec({L - 0.9, 50.4}), vec({0, 0}));
  auto m1 = DemModel::create(p, lone, {}), m2 = DemModel::create(p, pair, {});
  std::vector<double> y1 = m1->initial_state(), y2 = m2->initial_state(), d1(y1.size()), d2(y2.size());
  BOOST_REQUIRE_EQUAL(m1->rhs(0, y1.data(), d1.data()), 0);
  BOOST_REQUIRE_EQUAL(m2->rhs(0, y2.data(), d2.data()), 0);
  BOOST_TEST_MESSAGE("  sanity: accel lone " << d1[m1->layout().v.offset] << " with neighbour across x = 0 "
                                             << d2[m2->layout().v.offset]);
  // the gravity term adds nothing along x
  BOOST_TEST(d1[m1->layout().v.offset] > 0);
  BOOST_TEST(d2[m2->layout().v.offset] < 0.9 * d1[m1->layout().v.offset]);
}

BOOST_AUTO_TEST_CASE(three_dimensional) {
  const double L = 100;
  check_configuration(3, {{1.0, vec({50, 50, 50})}}, "isolated small");
  check_configuration(3, {{1.2, vec({50, 50, 50})}}, "isolated large");
  check_configuration(3, {{1.0, vec({50, 50, 50})}, {1.2, vec({51.0, 50.5, 50.2})}}, "s-l apart");
  check_configuration(3, {{1.0, vec({50, 50, 50})}, {1.2, vec({50.6, 50.5, 50.2})}}, "s-l touching");
  check_configuration(3, {{1.0, vec({0.2, L - 0.3, 50})}, {1.2, vec({L - 0.6, 0.4, 50.3})}}, "across x and y");
  check_configuration(3, {{1.0, vec({50, 50, 50})}, {1.2, vec({50.8, 50.5, 50.9})}, {1.0, vec({49.2, 50.3, 50.4})},
                          {1.2, vec({50.2, 49.2, 49.3}), true}},
                      "cluster with a fixed grain");
}

BOOST_AUTO_TEST_SUITE_END()
