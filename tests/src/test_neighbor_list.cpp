// test_neighbor_list.cpp — find_neighbor_pairs (neighbor_list.hpp, E19) against the all-pairs search:
// the same pairs, each once (i < j), with the minimum-image shift, in 2D and 3D, with polydisperse radii, fixed
// grains (fixed–fixed pairs dropped), grains thrown far above the bed, and boxes of 1, 2 and many cells per
// periodic dim (where the neighbour cells of a cell repeat and must be counted once).
#define BOOST_TEST_MODULE test_neighbor_list
#include <boost/test/unit_test.hpp>

#include <map>
#include <random>
#include <utility>

#include "neighbor_list.hpp"

using namespace dem;

namespace {

using PairMap = std::map<std::pair<int, int>, Eigen::Vector3d>;

PairMap brute_force(const NeighborQuery& q, const Eigen::MatrixXd& x, const Eigen::VectorXd& radius,
                    const std::vector<std::uint8_t>& fixed) {
  PairMap pairs;
  const Eigen::Index n = radius.size();
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i + 1; j < n; ++j) {
      if (fixed[i] && fixed[j]) continue;
      Eigen::Vector3d shift = Eigen::Vector3d::Zero();
      double r2 = 0.0;
      for (int k = 0; k < q.dim; ++k) {
        double dk = x(k, i) - x(k, j);
        if (k < q.dim - 1) shift[k] = minimum_image_shift(dk, q.box_length), dk += shift[k];
        r2 += dk * dk;
      }
      const double cut = radius[i] + radius[j] + q.extra + q.skin;
      if (r2 < cut * cut) pairs[{static_cast<int>(i), static_cast<int>(j)}] = shift;
    }
  return pairs;
}

void check(int dim, double box_length, int n, double height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  NeighborQuery q;
  q.dim = dim;
  q.box_length = box_length;
  q.skin = 0.3;
  q.extra = 0.2;
  Eigen::MatrixXd x(dim, n);
  Eigen::VectorXd radius(n);
  std::vector<std::uint8_t> fixed(n, 0);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < dim - 1; ++k) x(k, i) = box_length * (3.0 * u(rng) - 1.0);  // unwrapped: any image
    x(dim - 1, i) = i % 17 == 0 ? 1e6 * u(rng) : height * u(rng);                // a few far above
    radius[i] = 0.5 + 0.5 * u(rng);
    fixed[i] = x(dim - 1, i) < 1.0;  // a floor of fixed grains
  }
  const PairMap expected = brute_force(q, x, radius, fixed);
  const std::vector<NeighborPair> found = find_neighbor_pairs(q, x, radius, fixed);
  PairMap got;
  for (const NeighborPair& p : found) {
    BOOST_TEST(p.i < p.j);
    BOOST_TEST(got.count({p.i, p.j}) == 0u, "pair " << p.i << "," << p.j << " found twice");
    got[{p.i, p.j}] = p.shift;
  }
  BOOST_TEST(got.size() == expected.size());
  BOOST_TEST(!expected.empty());
  for (const auto& [key, shift] : expected) {
    const auto it = got.find(key);
    BOOST_TEST_REQUIRE((it != got.end()), "pair " << key.first << "," << key.second << " missed");
    BOOST_TEST((it->second - shift).norm() == 0.0);
  }
}

}  // namespace

BOOST_AUTO_TEST_CASE(same_pairs_as_all_pairs_2d) {
  for (const double box : {2.5, 5.0, 9.0, 40.0}) check(2, box, 300, 30.0, 1);
}

BOOST_AUTO_TEST_CASE(same_pairs_as_all_pairs_3d) {
  for (const double box : {2.5, 5.0, 9.0, 20.0}) check(3, box, 400, 15.0, 2);
}
