// test_contact_store.cpp — contact history keyed by global ids (src/contact_store.hpp, STYLE §3):
// canonical PairKey order, the one sign flip elongation_sign_seen_by(), and remap_history()'s merge-join
// (keep ζ of surviving keys, zero new keys, drop vanished keys), including interleaved grain and plate keys.
//
// ζ values are copied, never computed, so every comparison here is exact (==) on purpose.
#define BOOST_TEST_MODULE test_contact_store
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <map>
#include <random>
#include <vector>

#include "contact_store.hpp"

using dem::ContactHistory;
using dem::kPlateId;
using dem::make_grain_pair_key;
using dem::make_plate_key;
using dem::PairKey;
using dem::remap_history;

namespace {

/// A history with the given (sorted) keys and ζ column k = (base + k, −(base + k), …) over dim rows.
ContactHistory history(const std::vector<PairKey>& keys, int dim, double base) {
  ContactHistory h;
  h.keys = keys;
  h.xi.resize(dim, static_cast<Eigen::Index>(keys.size()));
  for (Eigen::Index k = 0; k < h.xi.cols(); ++k)
    for (int a = 0; a < dim; ++a) h.xi(a, k) = (a % 2 == 0 ? 1.0 : -1.0) * (base + static_cast<double>(k)) + 0.25 * a;
  return h;
}

}  // namespace

BOOST_AUTO_TEST_CASE(pair_key_is_canonical) {
  const PairKey a = make_grain_pair_key(7, 3), b = make_grain_pair_key(3, 7);
  BOOST_TEST(a.first == 3);
  BOOST_TEST(a.second == 7);
  BOOST_TEST((a == b));
  BOOST_TEST(!a.is_plate());
  // large ids (int64) keep their order
  const PairKey big = make_grain_pair_key(std::int64_t{1} << 40, 5);
  BOOST_TEST(big.first == 5);
  BOOST_TEST(big.second == (std::int64_t{1} << 40));

  const PairKey p = make_plate_key(12);
  BOOST_TEST(p.first == 12);
  BOOST_TEST(p.second == kPlateId);
  BOOST_TEST(p.is_plate());
  BOOST_TEST((p != make_grain_pair_key(12, 13)));

  // lexicographic order on (first, second); a grain's plate key sorts before its grain pairs (−1 < any id)
  BOOST_TEST((make_plate_key(4) < make_grain_pair_key(4, 5)));
  BOOST_TEST((make_grain_pair_key(3, 9) < make_plate_key(4)));
  BOOST_TEST((make_grain_pair_key(4, 5) < make_grain_pair_key(4, 6)));
  BOOST_TEST(!(make_grain_pair_key(4, 6) < make_grain_pair_key(4, 6)));
}

BOOST_AUTO_TEST_CASE(elongation_sign_flips_only_for_second) {
  const PairKey k = make_grain_pair_key(9, 2);  // {2, 9}
  BOOST_TEST(dem::elongation_sign_seen_by(k, 2) == 1.0);
  BOOST_TEST(dem::elongation_sign_seen_by(k, 9) == -1.0);
  // building the key from the other side gives the same key, hence the same signs
  const PairKey k2 = make_grain_pair_key(2, 9);
  BOOST_TEST(dem::elongation_sign_seen_by(k2, 2) == 1.0);
  BOOST_TEST(dem::elongation_sign_seen_by(k2, 9) == -1.0);
  // the grain of a plate key owns ζ
  BOOST_TEST(dem::elongation_sign_seen_by(make_plate_key(5), 5) == 1.0);
}

BOOST_AUTO_TEST_CASE(remap_keeps_zeros_and_drops) {
  for (int dim : {2, 3}) {
    BOOST_TEST_CONTEXT("dim " << dim) {
      const std::vector<PairKey> old_keys = {{0, 1}, {0, 2}, {1, 3}, {2, 5}};
      const ContactHistory old = history(old_keys, dim, 1.0);
      // {0,2} survives, {0,1}, {1,3} and {2,5} vanish, {0,3}, {1,2}, {4,5} are new
      const std::vector<PairKey> new_keys = {{0, 2}, {0, 3}, {1, 2}, {2, 5}, {4, 5}};
      const Eigen::MatrixXd xi = remap_history(old, new_keys, dim);
      BOOST_TEST(xi.rows() == dim);
      BOOST_TEST(xi.cols() == 5);
      BOOST_TEST((xi.col(0) == old.xi.col(1)));  // {0,2}
      BOOST_TEST(xi.col(1).isZero(0.0));         // {0,3} new
      BOOST_TEST(xi.col(2).isZero(0.0));         // {1,2} new
      BOOST_TEST((xi.col(3) == old.xi.col(3)));  // {2,5}
      BOOST_TEST(xi.col(4).isZero(0.0));         // {4,5} new

      // empty old, empty new
      BOOST_TEST(remap_history(ContactHistory{{}, Eigen::MatrixXd(dim, 0)}, new_keys, dim).isZero(0.0));
      BOOST_TEST(remap_history(old, {}, dim).cols() == 0);
      // identical key sets: identity
      BOOST_TEST((remap_history(old, old_keys, dim) == old.xi));
    }
  }
}

// Random interleaved grain and plate keys: the result must equal a map lookup for every new key.
BOOST_AUTO_TEST_CASE(remap_sorted_merge_interleaved_plate_keys) {
  std::mt19937_64 rng(12345);
  for (int dim : {2, 3}) {
    for (int trial = 0; trial < 50; ++trial) {
      std::vector<PairKey> universe;
      for (std::int64_t a = 0; a < 12; ++a) {
        universe.push_back(make_plate_key(a));
        for (std::int64_t b = a + 1; b < 12; ++b) universe.push_back(make_grain_pair_key(b, a));
      }
      std::sort(universe.begin(), universe.end());
      std::vector<PairKey> old_keys, new_keys;
      std::bernoulli_distribution pick(0.4);
      for (const PairKey& k : universe) {
        if (pick(rng)) old_keys.push_back(k);
        if (pick(rng)) new_keys.push_back(k);
      }
      const ContactHistory old = history(old_keys, dim, 10.0 + trial);
      std::map<std::pair<std::int64_t, std::int64_t>, Eigen::VectorXd> lookup;
      for (Eigen::Index k = 0; k < old.size(); ++k) lookup[{old.keys[k].first, old.keys[k].second}] = old.xi.col(k);

      const Eigen::MatrixXd xi = remap_history(old, new_keys, dim);
      BOOST_REQUIRE(xi.cols() == static_cast<Eigen::Index>(new_keys.size()));
      int kept = 0, plate_kept = 0, zeroed = 0;
      for (std::size_t k = 0; k < new_keys.size(); ++k) {
        const auto it = lookup.find({new_keys[k].first, new_keys[k].second});
        const Eigen::Index c = static_cast<Eigen::Index>(k);
        if (it != lookup.end()) {
          BOOST_TEST((xi.col(c) == it->second), "key (" << new_keys[k].first << ", " << new_keys[k].second << ")");
          ++kept;
          plate_kept += new_keys[k].is_plate() ? 1 : 0;
        } else {
          BOOST_TEST(xi.col(c).isZero(0.0), "new key (" << new_keys[k].first << ", " << new_keys[k].second << ")");
          ++zeroed;
        }
      }
      // the random sets must exercise all three branches (else this trial tests nothing)
      BOOST_TEST(kept > 0);
      BOOST_TEST(zeroed > 0);
      BOOST_TEST(old.size() - kept > 0);  // some dropped
      if (trial == 0) BOOST_TEST_MESSAGE("dim " << dim << ": kept " << kept << " (plate " << plate_kept << "), zeroed "
                                                << zeroed << ", dropped " << old.size() - kept);
    }
  }
}

// Every ζ is nonzero in the old history, so a zero column would expose an off-by-one in the merge.
BOOST_AUTO_TEST_CASE(remap_survivors_around_plate_keys) {
  const int dim = 3;
  const std::vector<PairKey> old_keys = {make_plate_key(0), make_grain_pair_key(0, 1), make_plate_key(1),
                                         make_grain_pair_key(1, 2), make_plate_key(2)};
  const ContactHistory old = history(old_keys, dim, 1.0);
  const std::vector<PairKey> new_keys = {make_grain_pair_key(0, 1), make_plate_key(1), make_plate_key(2),
                                         make_grain_pair_key(2, 3)};
  const Eigen::MatrixXd xi = remap_history(old, new_keys, dim);
  BOOST_TEST((xi.col(0) == old.xi.col(1)));
  BOOST_TEST((xi.col(1) == old.xi.col(2)));
  BOOST_TEST((xi.col(2) == old.xi.col(4)));
  BOOST_TEST(xi.col(3).isZero(0.0));
}
