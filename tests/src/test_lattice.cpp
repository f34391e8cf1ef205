// test_lattice.cpp — SPEC P0: sites, box, species split, no overlaps; seeded velocity noise.
#define BOOST_TEST_MODULE test_lattice
#include <boost/test/unit_test.hpp>

#include <cmath>

#include "config.hpp"
#include "lattice.hpp"

using namespace dem;

namespace {
SceneConfig scene(int dim) {
  SceneConfig c;
  c.physics.dim = dim;
  return c;
}
}  // namespace

BOOST_AUTO_TEST_CASE(p0_lattice_2d_and_3d) {
  for (int dim : {2, 3}) {
    const SceneConfig c = scene(dim);
    const Bed b = make_lattice_bed(c);
    const double sigma_l = dim == 2 ? 1.4 : 1.2, l_c = 1.01 * sigma_l;
    BOOST_TEST(b.n_grains() == 800);
    // SPEC §1: L_x = 200 l_c = 282.8 (2D), 13 l_c = 15.756 (3D)
    BOOST_TEST(lattice_box_length(c) == (dim == 2 ? 200 : 13) * l_c, boost::test_tools::tolerance(1e-15));
    int small = 0;
    for (Eigen::Index k = 0; k < b.n_grains(); ++k) small += b.species[k] == 0 ? 1 : 0;
    BOOST_TEST(small == 400);  // exactly N/2 small (P0)
    // every site is (k + ½) l_c in every component, and no two grains overlap (l_c/2 > a_l)
    double min_gap = 1e9;
    for (Eigen::Index i = 0; i < b.n_grains(); ++i) {
      for (int a = 0; a < dim; ++a) {
        const double k = b.x(a, i) / l_c - 0.5;
        BOOST_TEST(std::abs(k - std::round(k)) < 1e-12);
      }
      for (Eigen::Index j = i + 1; j < b.n_grains(); ++j)
        min_gap = std::min(min_gap, (b.x.col(i) - b.x.col(j)).norm() - b.radius[i] - b.radius[j]);
    }
    BOOST_TEST(min_gap >= l_c - sigma_l - 1e-12);
    // P0 [C, decided]: velocity components uniform in [−s, s], s = 1e-3 by default; s = 0 starts at rest
    const double s = c.bed.velocity_noise;
    BOOST_TEST(s == 1e-3);
    BOOST_TEST(b.v.cwiseAbs().maxCoeff() <= s);
    BOOST_TEST(b.v.cwiseAbs().maxCoeff() > 0.99 * s);            // 800·d draws fill the interval
    BOOST_TEST(std::abs(b.v.mean()) < 0.1 * s);  // centred: the mean of 1600–2400 draws has σ ≈ 0.014 s
    SceneConfig at_rest = c;
    at_rest.bed.velocity_noise = 0.0;
    BOOST_TEST(make_lattice_bed(at_rest).v.isZero(0.0));
  }
}

BOOST_AUTO_TEST_CASE(species_permutation_is_seeded) {
  SceneConfig a = scene(2), b = scene(2);
  b.bed.seed = 2;
  const Bed ba = make_lattice_bed(a), ba2 = make_lattice_bed(a), bb = make_lattice_bed(b);
  BOOST_TEST(ba.species == ba2.species);
  BOOST_TEST(ba.species != bb.species);
}

BOOST_AUTO_TEST_CASE(velocity_noise_is_bounded_and_seeded) {
  SceneConfig c = scene(3);
  c.bed.velocity_noise = 1e-3;
  const Bed b1 = make_lattice_bed(c), b2 = make_lattice_bed(c);
  BOOST_TEST((b1.v - b2.v).isZero(0.0));
  BOOST_TEST(b1.v.cwiseAbs().maxCoeff() <= 1e-3);
  BOOST_TEST(b1.v.cwiseAbs().maxCoeff() > 0.9e-3);        // 2400 uniform draws reach the bound
  BOOST_TEST(std::abs(b1.v.mean()) < 1e-3 / std::sqrt(2400.0) * 4);  // mean ~ 0 (4 standard errors)
}
