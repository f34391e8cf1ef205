// order_check.hpp — the first-order check of the Verlet tests: the error ratio for dt → dt/4.
#pragma once

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <string>

namespace dem::test {

/// Verlet evaluates the velocity-dependent terms at the half-step velocity (SPEC §11), so it is first order in
/// them: for dt → dt/4 the error ratio is 4 up to O(dt²). The accepted band [2.5, 6.4] is a fitted order in
/// [0.66, 1.34]; the error at dt/4 must also be below tol_fine.
inline void check_first_order(const std::string& what, double coarse, double fine, double tol_fine) {
  const double ratio = coarse / fine;
  BOOST_TEST_MESSAGE("    " << what << ": err(dt) " << coarse << " err(dt/4) " << fine << " ratio " << ratio
                            << " (order " << std::log(ratio) / std::log(4.0) << "), tolerance at dt/4 " << tol_fine);
  BOOST_TEST(fine < tol_fine, what);
  BOOST_TEST(ratio > 2.5, what);
  BOOST_TEST(ratio < 6.4, what);
}

}  // namespace dem::test
