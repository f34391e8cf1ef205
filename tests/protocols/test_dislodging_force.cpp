#define BOOST_TEST_MODULE dislodging_force
#include <boost/test/unit_test.hpp>

// SPEC §9: the analytical minimum dislodging force F⁰ (E41–E43) against an independent force balance: the
// feasibility of Σ N_k n_k = W ẑ − F ê with N ≥ 0, decided by a non-negative least-squares solve written here
// (Lawson–Hanson), and F⁰ found by bisection on F. The code under test enumerates cone subsets and LP vertices
// instead, so the two share no algorithm.

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "config.hpp"
#include "dislodging_force.hpp"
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

/// Lawson–Hanson NNLS: argmin |A x − b| subject to x ≥ 0. Returns x.
Eigen::VectorXd nnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  const Eigen::Index n = A.cols();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  std::vector<bool> passive(static_cast<std::size_t>(n), false);
  const double tol = 1e-14 * b.norm();
  for (int outer = 0; outer < 10 * static_cast<int>(n) + 10; ++outer) {
    const Eigen::VectorXd w = A.transpose() * (b - A * x);
    Eigen::Index t = -1;
    for (Eigen::Index j = 0; j < n; ++j)
      if (!passive[j] && w[j] > tol && (t < 0 || w[j] > w[t])) t = j;
    if (t < 0) break;
    passive[t] = true;
    for (int inner = 0; inner < 10 * static_cast<int>(n) + 10; ++inner) {
      std::vector<Eigen::Index> p;
      for (Eigen::Index j = 0; j < n; ++j)
        if (passive[j]) p.push_back(j);
      Eigen::MatrixXd Ap(A.rows(), static_cast<Eigen::Index>(p.size()));
      for (std::size_t c = 0; c < p.size(); ++c) Ap.col(static_cast<Eigen::Index>(c)) = A.col(p[c]);
      const Eigen::VectorXd zp = Ap.colPivHouseholderQr().solve(b);
      Eigen::VectorXd z = Eigen::VectorXd::Zero(n);
      for (std::size_t c = 0; c < p.size(); ++c) z[p[c]] = zp[static_cast<Eigen::Index>(c)];
      bool positive = true;
      for (Eigen::Index j : p) positive = positive && z[j] > 0;
      if (positive) {
        x = z;
        break;
      }
      double alpha = 1.0;
      for (Eigen::Index j : p)
        if (z[j] <= 0) alpha = std::min(alpha, x[j] / (x[j] - z[j]));
      x += alpha * (z - x);
      for (Eigen::Index j : p)
        if (x[j] <= 1e-15) passive[j] = false, x[j] = 0.0;
    }
  }
  return x;
}

/// Σ N_k n_k = W ẑ − F ê has a solution N ≥ 0 (residual 1e-11 relative to |W ẑ − F ê|; the NNLS stops at
/// gradients of 1e-14, so a feasible point leaves a residual of ~1e-14 and the bisection below locates F⁰ to
/// ~1e-11 relative).
bool feasible(const Eigen::MatrixXd& n, const Eigen::VectorXd& e, double W, double F) {
  Eigen::VectorXd b = -F * e;
  b[b.size() - 1] += W;
  b /= b.norm();
  if (n.cols() == 0) return false;
  return (n * nnls(n, b) - b).norm() <= 1e-11;
}

/// F⁰ by the definition E43: NaN if F = 0 is infeasible, ∞ if F = 1e6 W is feasible, else bisection.
double brute_force(const Eigen::MatrixXd& n, const Eigen::VectorXd& e, double W) {
  if (!feasible(n, e, W, 0.0)) return std::numeric_limits<double>::quiet_NaN();
  if (feasible(n, e, W, 1e6 * W)) return kInf;
  double lo = 0.0, hi = 1e6 * W;
  for (int k = 0; k < 200 && hi - lo > 1e-13 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (feasible(n, e, W, mid) ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// Both NaN, both ∞, or equal to tol relative to max(F, W). For F ≫ W the bisection meets the boundary of
/// the cone at the grazing angle ~W/F, so its relative error (~1e-11 F/W) grows with F/W: tol is widened by
/// F/(100 W) there.
bool same_force(double a, double b, double W, double tol) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  if (std::isinf(a) || std::isinf(b)) return a == b;
  const double scale = std::max({std::abs(a), std::abs(b), W});
  return std::abs(a - b) <= tol * std::max(1.0, scale / (100 * W)) * scale;
}

Eigen::Vector2d n2(double theta) { return {std::sin(theta), std::cos(theta)}; }  // θ from +ẑ, towards +x̂
Eigen::Vector3d n3(double psi, double xi) {
  return {std::sin(psi) * std::cos(xi), std::sin(psi) * std::sin(xi), std::cos(psi)};  // polar Ψ, azimuth ξ
}
Eigen::Matrix2Xd cols2(const std::vector<Eigen::Vector2d>& v) {
  Eigen::Matrix2Xd m(2, static_cast<Eigen::Index>(v.size()));
  for (std::size_t k = 0; k < v.size(); ++k) m.col(static_cast<Eigen::Index>(k)) = v[k];
  return m;
}
Eigen::Matrix3Xd cols3(const std::vector<Eigen::Vector3d>& v) {
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(v.size()));
  for (std::size_t k = 0; k < v.size(); ++k) m.col(static_cast<Eigen::Index>(k)) = v[k];
  return m;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(two_dimensional)

// E41 on a grain resting on two contacts, one on each side (θ_up ∈ (0, 85°) upstream for a push along +x̂,
// θ_down ∈ (−85°, 0) downstream): F⁰ = W tan|θ_down| for +x̂ and W tan θ_up for −x̂ (β_k is the angle of r̂_ki
// from −ẑ), and both equal the brute-force balance.
BOOST_AUTO_TEST_CASE(two_contacts_random) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(1e-3, 85.0 * M_PI / 180.0);
  const double W = 1.96e-4;
  for (int trial = 0; trial < 500; ++trial) {
    const double up = u(rng), down = -u(rng);
    const Eigen::Matrix2Xd n = cols2({n2(up), n2(down)});
    const double fp = analytic_dislodging_force_2d(n, W, +1), fm = analytic_dislodging_force_2d(n, W, -1);
    BOOST_TEST(fp == W * std::tan(-down), tt::tolerance(1e-12));
    BOOST_TEST(fm == W * std::tan(up), tt::tolerance(1e-12));
    BOOST_TEST(same_force(fp, brute_force(n, vec({1, 0}), W), W, 1e-8));
    BOOST_TEST(same_force(fm, brute_force(n, vec({-1, 0}), W), W, 1e-8));
  }
}

// Random 1–4 contacts anywhere within 120° of +ẑ, the plate (ẑ) added in a third of the draws: the code and
// the brute-force balance agree on the class (NaN, ∞, finite) and on the value. Every class must occur.
BOOST_AUTO_TEST_CASE(random_pockets_against_balance) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> ang(-120.0 * M_PI / 180.0, 120.0 * M_PI / 180.0);
  const double W = 1e-4;
  int n_nan = 0, n_inf = 0, n_finite = 0, n_positive = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::vector<Eigen::Vector2d> v;
    const int m = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < m; ++k) v.push_back(n2(ang(rng)));
    if (rng() % 3 == 0) v.push_back({0, 1});
    const Eigen::Matrix2Xd n = cols2(v);
    for (int s : {+1, -1}) {
      const double f = analytic_dislodging_force_2d(n, W, s), ref = brute_force(n, vec({double(s), 0}), W);
      BOOST_TEST(same_force(f, ref, W, 1e-8), "trial " << trial << " sign " << s << ": " << f << " vs " << ref << " rel " << (f - ref) / f);
      n_nan += std::isnan(f), n_inf += std::isinf(f), n_finite += std::isfinite(f), n_positive += f > 0 && f < kInf;
    }
  }
  BOOST_TEST_MESSAGE("  NaN " << n_nan << ", inf " << n_inf << ", finite " << n_finite << " (> 0: " << n_positive << ")");
  BOOST_TEST(n_nan > 100);
  BOOST_TEST(n_inf > 100);
  BOOST_TEST(n_positive > 100);
}

// The symmetric pocket: a small grain (a = 0.5) on two touching large fixed grains (b = 0.7) at (x₀ ± 0.7, 0.7):
// sin β = b/(a + b), so F⁰ = m g' tan β = 1e-4 · 0.7/√(1.2² − 0.7²) = 7.18185e-5, in either direction. The left
// support straddles the periodic boundary (stored at x = 9.4 + 10, its image is at x₀ − 0.7 = −0.6), so
// contact_normals must use the minimum image. Centre height from (a + b)² = b² + h², lowered by 1e-9 so both
// contacts have δ > 0 (changes tan β by ~1e-9).
BOOST_AUTO_TEST_CASE(symmetric_pocket_closed_form) {
  const double L = 10.0, x0 = 0.1, h = std::sqrt(1.2 * 1.2 - 0.7 * 0.7);
  Bed bed = empty_bed(2);
  add_grain(bed, 1.4, vec({x0 - 0.7 + 2 * L, 0.7}), vec({0, 0}), true);
  add_grain(bed, 1.4, vec({x0 + 0.7, 0.7}), vec({0, 0}), true);
  const Eigen::Index g = add_grain(bed, 1.0, vec({x0, 0.7 + h - 1e-9}), vec({0, 0}));
  BOOST_TEST(contact_normals(bed, L, g).cols() == 2);
  const double expected = 1e-4 * 0.7 / h;
  BOOST_TEST(analytic_dislodging_force(bed, L, 1e-4, g, 0.0) == expected, tt::tolerance(1e-8));
  BOOST_TEST(analytic_dislodging_force(bed, L, 1e-4, g, 180.0) == expected, tt::tolerance(1e-8));
  BOOST_CHECK_THROW(analytic_dislodging_force(bed, L, 1e-4, g, 90.0), std::invalid_argument);
  // without the minimum image the left support would be missed and the grain would be unstable
  BOOST_TEST(std::isnan(analytic_dislodging_force(bed, 1e3, 1e-4, g, 0.0)));
}

// ∞: a grain on the plate with a neighbour level with its centre on the downstream side (n = −ê, E41's
// n·ẑ ≤ 0 rule); pushed the other way only the plate holds it and F⁰ = 0. A grain floating above the plate with
// one oblique support is undefined (NaN), as is a grain with no contact.
BOOST_AUTO_TEST_CASE(infinite_zero_and_undefined) {
  const double L = 20.0;
  Bed bed = empty_bed(2);
  const Eigen::Index g = add_grain(bed, 1.0, vec({5.0, 0.5 - 1e-6}), vec({0, 0}));  // on the plate
  add_grain(bed, 1.0, vec({5.0 + 1.0 - 1e-6, 0.5 - 1e-6}), vec({0, 0}), true);      // downstream for +x̂
  BOOST_TEST(contact_normals(bed, L, g).cols() == 2);
  BOOST_TEST(analytic_dislodging_force(bed, L, 1e-4, g, 0.0) == kInf);
  BOOST_TEST(analytic_dislodging_force(bed, L, 1e-4, g, 180.0) == 0.0);

  Bed lone = empty_bed(2);
  const Eigen::Index h = add_grain(lone, 1.0, vec({5.0, 3.0}), vec({0, 0}));
  BOOST_TEST(std::isnan(analytic_dislodging_force(lone, L, 1e-4, h, 0.0)));  // no contact
  add_grain(lone, 1.0, vec({5.0 + 0.6, 3.0 - 0.8 + 1e-6}), vec({0, 0}), true);  // one support, 37° off vertical
  BOOST_TEST(contact_normals(lone, L, h).cols() == 1);
  BOOST_TEST(std::isnan(analytic_dislodging_force(lone, L, 1e-4, h, 0.0)));
  BOOST_TEST(std::isnan(analytic_dislodging_force(lone, L, 1e-4, h, 180.0)));
}

// A jam E41's literal ∞ rule misses: a downstream contact below the centre, n_d = (−0.995, 0.0995), together
// with an upstream contact above it, n_u = (0.447, −0.894), and the plate. Rolling over the downstream contact
// would move the centre along (0.0995, 0.995), straight into the upper contact, so F⁰ = ∞ (−ê ∈ cone{n_k});
// the max of tan β alone would give 10 W.
BOOST_AUTO_TEST_CASE(jam_by_an_upstream_contact_above) {
  const Eigen::Matrix2Xd n = cols2({Eigen::Vector2d(-1.0, 0.1).normalized(), Eigen::Vector2d(0.5, -1.0).normalized(),
                                    Eigen::Vector2d(0.0, 1.0)});
  BOOST_TEST(brute_force(n, vec({1, 0}), 1e-4) == kInf);
  BOOST_TEST(analytic_dislodging_force_2d(n, 1e-4, +1) == kInf);
  // pushed along −x̂ the upper contact (up and to the left of the centre) is downstream and above: E41's ∞
  BOOST_TEST(analytic_dislodging_force_2d(n, 1e-4, -1) == kInf);
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(three_dimensional)

// E42a against a direct 3×3 solve of N_j n_j + N_k n_k + F ê = W ẑ (lower-hemisphere contacts); symmetry in
// j ↔ k; E42b (the angle form, written out here) equals E42a; and T10's bracketing of ξ_g by the azimuths of
// r̂_ji, r̂_ki holds exactly when that solution has N_j, N_k, F ≥ 0.
BOOST_AUTO_TEST_CASE(pair_formula_and_bracketing) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> psi(5.0 * M_PI / 180.0, 85.0 * M_PI / 180.0), xi(-M_PI, M_PI);
  const double W = 1.728e-4;
  int n_bracket = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const double pj = psi(rng), pk = psi(rng), xj = xi(rng), xk = xi(rng), xg = xi(rng);
    const Eigen::Vector3d nj = n3(pj, xj), nk = n3(pk, xk), e(std::cos(xg), std::sin(xg), 0);
    Eigen::Matrix3d M;
    M << nj, nk, e;
    if (std::abs(M.determinant()) < 1e-6) continue;
    const Eigen::Vector3d sol = M.fullPivLu().solve(W * Eigen::Vector3d::UnitZ());
    const double f = pair_dislodging_force(nj, nk, e, W);
    BOOST_TEST(f == sol[2], tt::tolerance(1e-8));
    BOOST_TEST(pair_dislodging_force(nk, nj, e, W) == f, tt::tolerance(1e-14));
    const double e42b = W * std::sin(pj) * std::sin(pk) * std::sin(xk - xj) /
                        (std::sin(pk) * std::cos(pj) * std::sin(xg - xk) - std::sin(pj) * std::cos(pk) * std::sin(xg - xj));
    BOOST_TEST(e42b == f, tt::tolerance(1e-8));
    const bool signs = sol.minCoeff() >= 0;
    BOOST_TEST(pair_brackets(nj, nk, xg) == signs, "trial " << trial);
    BOOST_TEST(pair_brackets(nk, nj, xg) == signs);
    n_bracket += signs;
  }
  BOOST_TEST(n_bracket > 1000);  // both outcomes are exercised
}

// Two contacts: a generic pair of lower contacts cannot hold a frictionless grain (ẑ is not in their plane):
// NaN. A pair in the vertical x–z plane is the 2D pocket: pushed along ±x̂ it gives the 2D value; pushed along ŷ
// (perpendicular to the plane) it rolls over the level saddle: F⁰ = 0. A single oblique contact: NaN; a grain on
// the plate alone: 0.
BOOST_AUTO_TEST_CASE(one_and_two_contacts) {
  const double W = 1e-4;
  BOOST_TEST(std::isnan(analytic_dislodging_force_3d(cols3({n3(0.5, 0.3), n3(0.6, 2.5)}), W, 0.0)));
  BOOST_TEST(std::isnan(analytic_dislodging_force_3d(cols3({n3(0.5, 0.3)}), W, 0.0)));
  BOOST_TEST(std::isnan(analytic_dislodging_force_3d(Eigen::Matrix3Xd(3, 0), W, 0.0)));
  BOOST_TEST(analytic_dislodging_force_3d(cols3({Eigen::Vector3d::UnitZ()}), W, 1.0) == 0.0);
  const double up = 0.4, down = -0.7;  // angles from +ẑ towards +x̂
  const Eigen::Matrix3Xd planar = cols3({n3(up, 0.0), n3(-down, M_PI)});
  const Eigen::Matrix2Xd flat = cols2({n2(up), n2(down)});
  BOOST_TEST(analytic_dislodging_force_3d(planar, W, 0.0) == analytic_dislodging_force_2d(flat, W, +1),
             tt::tolerance(1e-12));
  BOOST_TEST(analytic_dislodging_force_3d(planar, W, M_PI) == analytic_dislodging_force_2d(flat, W, -1),
             tt::tolerance(1e-12));
  // 0 up to the rounding of cos(π/2) ≈ 6e-17 in ê
  BOOST_TEST(std::abs(analytic_dislodging_force_3d(planar, W, M_PI / 2)) <= 1e-15 * W);
  BOOST_TEST(std::abs(analytic_dislodging_force_3d(planar, W, -M_PI / 2)) <= 1e-15 * W);
}

// Three lower contacts forming a stable pocket (ẑ strictly inside their cone): exactly one pair brackets ξ_g
// (T10), its F_jk is F⁰, and F⁰ equals the brute-force balance.
BOOST_AUTO_TEST_CASE(three_contacts_one_bracketing_pair) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> psi(10.0 * M_PI / 180.0, 75.0 * M_PI / 180.0), xi(-M_PI, M_PI);
  const double W = 1e-4;
  int pockets = 0;
  while (pockets < 1000) {
    const std::vector<Eigen::Vector3d> v = {n3(psi(rng), xi(rng)), n3(psi(rng), xi(rng)), n3(psi(rng), xi(rng))};
    const Eigen::Matrix3Xd n = cols3(v);
    const Eigen::Vector3d support = Eigen::Matrix3d(n).fullPivLu().solve(Eigen::Vector3d::UnitZ());
    if (support.minCoeff() <= 1e-3) continue;  // not a stable pocket
    ++pockets;
    const double xg = xi(rng);
    const Eigen::Vector3d e(std::cos(xg), std::sin(xg), 0);
    int bracketing = 0;
    double f_pair = 0;
    for (int j = 0; j < 3; ++j)
      for (int k = j + 1; k < 3; ++k)
        if (pair_brackets(v[j], v[k], xg)) ++bracketing, f_pair = pair_dislodging_force(v[j], v[k], e, W);
    BOOST_TEST(bracketing == 1);
    const double f = analytic_dislodging_force_3d(n, W, xg);
    BOOST_TEST(f == f_pair, tt::tolerance(1e-12));
    const double ref = brute_force(n, e, W);
    BOOST_TEST(same_force(f, ref, W, 1e-8), f << " vs " << ref << " diff " << (f - ref) / W);
  }
}

// Random 1–5 contacts over the sphere (mostly below the centre), the plate added in a third of the draws: class
// and value agree with the brute-force balance; every class occurs.
BOOST_AUTO_TEST_CASE(random_pockets_against_balance) {
  std::mt19937 rng(32);
  std::uniform_real_distribution<double> psi(0.0, 110.0 * M_PI / 180.0), xi(-M_PI, M_PI);
  const double W = 1e-4;
  int n_nan = 0, n_inf = 0, n_positive = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    std::vector<Eigen::Vector3d> v;
    const int m = 1 + static_cast<int>(rng() % 5);
    for (int k = 0; k < m; ++k) v.push_back(n3(psi(rng), xi(rng)));
    if (rng() % 3 == 0) v.push_back(Eigen::Vector3d::UnitZ());
    const Eigen::Matrix3Xd n = cols3(v);
    const double xg = xi(rng);
    const double f = analytic_dislodging_force_3d(n, W, xg);
    const double ref = brute_force(n, vec({std::cos(xg), std::sin(xg), 0}), W);
    BOOST_TEST(same_force(f, ref, W, 1e-8), "trial " << trial << ": " << f << " vs " << ref);
    n_nan += std::isnan(f), n_inf += std::isinf(f), n_positive += f > 0 && f < kInf;
  }
  BOOST_TEST_MESSAGE("  NaN " << n_nan << ", inf " << n_inf << ", finite > 0 " << n_positive);
  BOOST_TEST(n_nan > 100);
  BOOST_TEST(n_inf > 50);
  BOOST_TEST(n_positive > 100);
}

// A bed: a small grain in the pocket of three fixed large grains (a tetrahedral pocket, one support across the
// periodic corner), the value against the brute force on the same normals; then a grain on the plate with a
// neighbour level with its centre at azimuth 30°: ∞ for the flow at α = 30° (the neighbour is straight
// downstream), 0 at α = 150° (the neighbour is upstream of the push, n·ê = cos 60° > 0; the plate alone holds
// the grain).
BOOST_AUTO_TEST_CASE(bed_normals) {
  const double L = 8.0, r = 1.1 - 1e-7;  // centre distance of a small and a large grain, slightly overlapping
  Bed bed = empty_bed(3);
  const Eigen::Vector3d c(0.2, 0.3, 0.6 + 0.8);  // the small grain
  std::vector<Eigen::Vector3d> supports;
  for (double az : {0.3, 2.4, 4.4}) supports.push_back(c - r * n3(0.75, az));
  supports[1] += Eigen::Vector3d(L, -L, 0);  // stored one box away in x and y
  for (const auto& s : supports) add_grain(bed, 1.2, s, vec({0, 0, 0}), true);
  const Eigen::Index g = add_grain(bed, 1.0, c, vec({0, 0, 0}));
  const Eigen::MatrixXd n = contact_normals(bed, L, g);
  BOOST_TEST(n.cols() == 3);
  for (double alpha : {0.0, 30.0, 90.0, 180.0}) {
    const double a = alpha * M_PI / 180.0;
    const double f = analytic_dislodging_force(bed, L, 1e-4, g, alpha);
    BOOST_TEST(std::isfinite(f));
    BOOST_TEST(f > 0);
    BOOST_TEST(same_force(f, brute_force(n, vec({std::cos(a), std::sin(a), 0}), 1e-4), 1e-4, 1e-8));
  }

  Bed flat = empty_bed(3);
  const Eigen::Index h = add_grain(flat, 1.0, vec({4.0, 4.0, 0.5 - 1e-6}), vec({0, 0, 0}));
  const double az = 30.0 * M_PI / 180.0;
  add_grain(flat, 1.0, vec({4.0 + (1 - 1e-6) * std::cos(az), 4.0 + (1 - 1e-6) * std::sin(az), 0.5 - 1e-6}),
            vec({0, 0, 0}), true);
  // the contact normal points from the neighbour towards h, i.e. along the azimuth 210° = −ê(30°)
  BOOST_TEST(contact_normals(flat, L, h).cols() == 2);
  BOOST_TEST(analytic_dislodging_force(flat, L, 1e-4, h, 30.0) == kInf);
  BOOST_TEST(analytic_dislodging_force(flat, L, 1e-4, h, 150.0) == 0.0);
}

BOOST_AUTO_TEST_SUITE_END()

// The settled N = 800 beds of data/beds (P2 with μ = 1), turned into control beds by P3 (every grain touching
// the plate fixed): for every surface grain (P4) and direction, F⁰ from the bed equals the brute-force balance
// on the same contact normals, and the counts of the classes are reported. In 2D the jams that E41's printed
// rule (a downstream contact with n·ẑ ≤ 0) does not see are counted too: the code's cone test finds them.
BOOST_AUTO_TEST_SUITE(settled_beds)

BOOST_AUTO_TEST_CASE(surface_grains_against_balance) {
  for (int dim : {2, 3}) {
    const std::string path = std::string(DEM_TEST_DATA_DIR) + "/beds/settled_" + std::to_string(dim) + "d.h5";
    StateFileMeta meta;
    Bed bed = read_state_file(path, &meta);
    const SceneConfig config = parse_config(meta.config_text, path);
    const double L = resolve_box_length(config, &meta), gravity = config.physics.grains.gravity;
    BOOST_REQUIRE(bed.dim == dim);
    for (Eigen::Index g = 0; g < bed.n_grains(); ++g) bed.fixed[g] = bed.radius[g] - bed.x(dim - 1, g) > 0;  // P3
    const std::vector<Eigen::Index> surface = surface_grains(bed, L);
    int n_nan = 0, n_inf = 0, n_zero = 0, n_positive = 0, n_hidden_jam = 0;
    std::vector<double> ratio;  // F⁰/(m g') of the finite, positive cases
    for (Eigen::Index g : surface) {
      const Eigen::MatrixXd n = contact_normals(bed, L, g);
      const double W = bed.mass[g] * gravity;
      for (double alpha : dim == 2 ? std::vector<double>{0, 180} : std::vector<double>{0, 60, 120, 180}) {
        const double a = alpha * M_PI / 180;
        const double f = analytic_dislodging_force(bed, L, gravity, g, alpha);
        const Eigen::VectorXd e = dim == 2 ? vec({std::cos(a), 0}) : vec({std::cos(a), std::sin(a), 0});
        const double ref = brute_force(n, e, W);
        BOOST_TEST(same_force(f, ref, W, 1e-8), "dim " << dim << " grain " << g << " alpha " << alpha << ": " << f
                                                        << " vs " << ref);
        if (dim == 2 && std::isinf(f)) {
          bool printed_rule = false;
          for (Eigen::Index k = 0; k < n.cols(); ++k) printed_rule = printed_rule || (n(1, k) <= 0 && n.col(k).dot(e) < 0);
          n_hidden_jam += !printed_rule;
        }
        if (std::isnan(f)) ++n_nan;
        else if (std::isinf(f)) ++n_inf;
        else if (f == 0) ++n_zero;
        else ++n_positive, ratio.push_back(f / W);
      }
    }
    std::sort(ratio.begin(), ratio.end());
    BOOST_TEST_MESSAGE("  " << dim << "D: " << surface.size() << " surface grains; F0 NaN " << n_nan << ", inf "
                            << n_inf << ", 0 " << n_zero << ", > 0 " << n_positive << "; median F0/(m g') "
                            << (ratio.empty() ? 0.0 : ratio[ratio.size() / 2]));
    if (dim == 2) BOOST_TEST_MESSAGE("  2D jams E41's printed rule misses: " << n_hidden_jam);
    BOOST_TEST(n_positive > 0);
  }
}

BOOST_AUTO_TEST_SUITE_END()
