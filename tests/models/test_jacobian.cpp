#define BOOST_TEST_MODULE test_jacobian
#include <boost/test/unit_test.hpp>

// The analytic Jacobian of DemSystem (jacobian_pattern / jacobian_values / jacobian_times) against central
// finite differences of rhs_terms with the same mask, on a 50-grain pile in 2D and 3D (STYLE §7 "Jacobian").
//
// Scene: a tight lattice (spacing σ − 1e-3 with ±2e-4 jitter, so every lattice contact has δ ∈ [6e-4, 1.4e-3]),
// periodic in x (and y), bottom layer on the plate (δ ≈ 1e-3), one fixed grain in the bottom layer, and every
// other top-layer grain lifted by 0.05 so that some slots are not in contact (gap ≥ 0.045). μ = 1, ν = 0.1
// (linear drag on, fluid at rest), gravity on, random v, ω and ζ. ζ of each slot is set to a random tangential
// direction plus a small normal part, with |ζ_t| ∈ [0.2, 0.8]ρ (stick) or [1.2, 2]ρ (over the cap, slip; the
// E13b sweep is active or not depending on the sign of ζ̂·u − ρ̇), ρ = 3μδ.
//
// Tolerance. Central differences with h_k = 1e-7·max(1, |y_k|) for x, v, ω and h = 1e-8 for ζ (|ζ| ~ 1e-3; the
// ζ-dependence varies on the scale |ζ_t|), with the effective step (y_k + h) − (y_k − h) so that the
// representation error of y ± h does not enter. The error is h²/6·|f'''| + eps·|f|/h. Here |f| ≤ ~0.2 (u contains
// a_i ω ~ 0.05; forces Kδ ~ 1e-3 over masses ~ 0.5–0.8, torques over I ~ 0.05), so eps·|f|/h ≤ ~2e-9 for ζ and
// ~2e-10 otherwise. The largest third derivatives are those of the E11 slip force and of the E13b sweep in ζ,
// ~ |u|/|ζ_t|³ ≤ 0.2/(7e-4)³ ≈ 6e8 (times 1/I ≈ 20 for torques: ~1e10), giving h²/6·1e10 ≈ 2e-7 at worst at
// h = 1e-8 (typical slots are far smaller); in x and v they are O(1)–O(100). Entries reach ~50 (∂u/∂ζ ~ |u|/|ζ_t|),
// so the test allows 1e-7 + 1e-7·|J|; the measured maximum and the largest error/tolerance ratio are printed.
// Branch switches: the scene keeps every slot ≥ 1e-4 (relative) from a switch by construction except the sweep
// condition ζ̂·u > ρ̇, whose margin is random. The test therefore checks that every slot takes the same branch
// (DemSystem::slot_branch) at y ± h e_k for every column k and requires that no column is skipped.

#include <cmath>
#include <random>
#include <vector>

#include "dem_system.hpp"
#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;

namespace {

constexpr double kFdRelStep = 1e-7, kFdXiStep = 1e-8;
constexpr double kTolAbs = 1e-7, kTolRel = 1e-7;  // see the header comment

struct Pile {
  PhysicsParams physics;
  Bed bed;
};

/// 50 grains: 10 × 5 in 2D, 5 × 5 × 2 in 3D (see the header comment).
Pile make_pile(int dim, std::mt19937& rng, double shields = 0.0, RotationalDrag rotational = RotationalDrag::Auto,
               ContactConvention convention = ContactConvention::Spec) {
  Pile p;
  p.physics = isolated_physics(dim);
  p.physics.contact.convention = convention;
  p.physics.fluid.rotational_drag = rotational;  // E20b: auto = on in 3D
  p.physics.grains.gravity = PhysicsParams().grains.gravity;
  p.physics.fluid.viscosity = 0.1;
  p.physics.fluid.shields = shields;
  p.physics.contact.friction = 1.0;
  p.bed = compressed_lattice_pile(dim, rng, true, &p.physics.box_length);
  return p;
}

/// Random ζ per slot in the stick or the slip range (see the header comment). Grain ids are bed indices.
template <int D>
void randomise_history(const DemSystem<D>& m, const Pile& p, std::vector<double>& y, std::mt19937& rng) {
  using Vec = Eigen::Matrix<double, D, 1>;
  const StateLayout& l = m.layout();
  std::uniform_real_distribution<double> u01(0.0, 1.0), normal_part(-1e-4, 1e-4);
  std::normal_distribution<double> gauss;
  const double L = p.physics.box_length;
  for (Eigen::Index k = 0; k < l.n_slots; ++k) {
    const PairKey& key = m.slot_keys()[k];
    Vec n = Vec::Zero();
    n[D - 1] = 1.0;
    if (!key.is_plate()) {
      Vec r = p.bed.x.col(key.first) - p.bed.x.col(key.second);
      for (int a = 0; a < D - 1; ++a) r[a] -= L * std::round(r[a] / L);  // minimum image (E19)
      n = r.normalized();
    }
    Vec t;
    for (int a = 0; a < D; ++a) t[a] = gauss(rng);
    t -= t.dot(n) * n;
    t.normalize();
    const double delta = m.slot_overlap(k, 0.0, y.data());
    double rho = 3.0 * p.physics.contact.friction * std::max(delta, 1e-3);  // ρ = μKδ/K_t
    if (p.physics.contact.convention == ContactConvention::Lammps && delta > 0.0) {
      // ρ = μ|Kδ − c v_n|/K_t (MODEL.md §3a); unit grains: m_ij = 0.5, or 1 against the plate or the fixed grain
      const bool wall = key.is_plate() || p.bed.fixed[key.first] || p.bed.fixed[key.second];
      Vec v_ij = p.bed.v.col(key.first);
      if (!key.is_plate()) v_ij -= p.bed.v.col(key.second);
      const double f_n = delta - p.physics.contact.dashpot(wall ? 1.0 : 0.5) * v_ij.dot(n);
      rho = 3.0 * p.physics.contact.friction * std::abs(f_n);
    }
    const bool stick = u01(rng) < 0.5;
    const double size = (stick ? 0.2 + 0.6 * u01(rng) : 1.2 + 0.8 * u01(rng)) * rho;
    const Vec z = size * t + normal_part(rng) * n;
    for (int a = 0; a < D; ++a) y[l.xi.offset + D * k + a] = z[a];
  }
}

/// Dense J from the CSC pattern and values.
Eigen::MatrixXd dense(const CscPattern& p, const std::vector<double>& values) {
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(p.n, p.n);
  for (Eigen::Index c = 0; c < p.n; ++c)
    for (std::int64_t q = p.col_ptr[c]; q < p.col_ptr[c + 1]; ++q) J(p.row_idx[q], c) = values[q];
  return J;
}

struct FdResult {
  Eigen::MatrixXd J;
  std::vector<Eigen::Index> skipped;  ///< columns where some slot changed branch within ±h
};

/// Central differences of rhs_terms(mask); columns flagged in skip_columns (if given) are left at 0.
template <int D>
FdResult fd_jacobian(DemSystem<D>& m, double t, const std::vector<double>& y, TermMask mask,
                     const std::vector<bool>* skip_columns = nullptr) {
  const Eigen::Index n = m.size(), ns = m.layout().n_slots;
  FdResult r;
  r.J = Eigen::MatrixXd::Zero(n, n);
  std::vector<int> branch(static_cast<std::size_t>(ns));
  for (Eigen::Index k = 0; k < ns; ++k) branch[k] = m.slot_branch(k, t, y.data());
  std::vector<double> yp = y, ym = y, fp(static_cast<std::size_t>(n)), fm(static_cast<std::size_t>(n));
  for (Eigen::Index c = 0; c < n; ++c) {
    if (skip_columns && (*skip_columns)[c]) continue;
    const bool xi = c >= m.layout().xi.offset;
    const double h = xi ? kFdXiStep : kFdRelStep * std::max(1.0, std::abs(y[c]));
    yp[c] = y[c] + h, ym[c] = y[c] - h;
    bool same = true;
    for (Eigen::Index k = 0; k < ns && same; ++k)
      same = m.slot_branch(k, t, yp.data()) == branch[k] && m.slot_branch(k, t, ym.data()) == branch[k];
    if (!same) r.skipped.push_back(c);
    BOOST_REQUIRE_EQUAL(m.rhs_terms(t, yp.data(), fp.data(), mask), 0);
    BOOST_REQUIRE_EQUAL(m.rhs_terms(t, ym.data(), fm.data(), mask), 0);
    const double step = yp[c] - ym[c];
    for (Eigen::Index i = 0; i < n; ++i) r.J(i, c) = (fp[i] - fm[i]) / step;
    yp[c] = y[c], ym[c] = y[c];
  }
  return r;
}

template <int D>
struct Fixture {
  std::mt19937 rng;
  Pile pile;
  DemSystem<D> model;
  std::vector<double> y;
  explicit Fixture(unsigned seed = D == 2 ? 20240611u : 777u, double shields = 0.0,
                   RotationalDrag rotational = RotationalDrag::Auto,
                   ContactConvention convention = ContactConvention::Spec)
      : rng(seed), pile(make_pile(D, rng, shields, rotational, convention)), model(pile.physics, pile.bed, ModelOptions{}),
        y(model.initial_state()) {
    randomise_history(model, pile, y, rng);
  }
};

/// Analytic vs FD for one mask, plus pattern, diagonal and jvp checks. Returns the max discrepancy over the
/// columns not flagged in skip_columns.
template <int D>
double check_mask(Fixture<D>& f, TermMask mask, const std::vector<bool>* skip_columns = nullptr) {
  DemSystem<D>& m = f.model;
  const double t = 0.0;
  const CscPattern& p = m.jacobian_pattern(mask);
  BOOST_REQUIRE_EQUAL(p.n, m.size());
  BOOST_REQUIRE_EQUAL(static_cast<Eigen::Index>(p.col_ptr.size()), p.n + 1);
  std::vector<double> values(static_cast<std::size_t>(p.nnz()));
  BOOST_REQUIRE_EQUAL(m.jacobian_values(t, f.y.data(), mask, values.data()), 0);
  BOOST_TEST(&m.jacobian_pattern(mask) == &p);  // cached, fixed between rebuilds
  const Eigen::MatrixXd J = dense(p, values);

  // diagonal stored, rows strictly increasing within each column
  Eigen::Index missing_diag = 0, unsorted = 0;
  for (Eigen::Index c = 0; c < p.n; ++c) {
    bool diag = false;
    for (std::int64_t q = p.col_ptr[c]; q < p.col_ptr[c + 1]; ++q) {
      diag = diag || p.row_idx[q] == c;
      if (q > p.col_ptr[c] && !(p.row_idx[q] > p.row_idx[q - 1])) ++unsorted;
    }
    if (!diag) ++missing_diag;
  }
  BOOST_TEST(missing_diag == 0);
  BOOST_TEST(unsorted == 0);

  const FdResult fd = fd_jacobian(m, t, f.y, mask, skip_columns);
  BOOST_TEST(fd.skipped.empty(), fd.skipped.size() << " columns within h of a branch switch");
  std::vector<bool> in_pattern(static_cast<std::size_t>(p.n * p.n), false);
  for (Eigen::Index c = 0; c < p.n; ++c)
    for (std::int64_t q = p.col_ptr[c]; q < p.col_ptr[c + 1]; ++q) in_pattern[c * p.n + p.row_idx[q]] = true;
  double max_err = 0.0, max_rel = 0.0;
  Eigen::Index n_bad = 0, n_outside = 0, r_max = 0, c_max = 0;
  for (Eigen::Index c = 0; c < p.n; ++c) {
    if (skip_columns && (*skip_columns)[c]) continue;
    for (Eigen::Index r = 0; r < p.n; ++r) {
      const double err = std::abs(J(r, c) - fd.J(r, c));
      if (err > max_err) max_err = err, r_max = r, c_max = c;
      max_rel = std::max(max_rel, err / (kTolAbs + kTolRel * std::abs(J(r, c))));
      if (err > kTolAbs + kTolRel * std::abs(J(r, c)) && n_bad++ < 10)
        BOOST_ERROR("J(" << m.describe_component(r) << ", " << m.describe_component(c) << ") = " << J(r, c)
                         << ", FD " << fd.J(r, c));
      if (std::abs(fd.J(r, c)) > kTolAbs && !in_pattern[c * p.n + r]) ++n_outside;
    }
  }
  BOOST_TEST(n_bad == 0);
  BOOST_TEST(n_outside == 0, n_outside << " FD nonzeros outside the pattern");

  // jvp = J v for random v: both are sums of O(1) products over ≤ ~70 entries per row, rounding ~ 1e-14
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd v(p.n);
  for (Eigen::Index k = 0; k < p.n; ++k) v[k] = u(f.rng);
  Eigen::VectorXd jv(p.n);
  BOOST_REQUIRE_EQUAL(m.jacobian_times(t, f.y.data(), v.data(), mask, jv.data()), 0);
  const Eigen::VectorXd ref = J * v;
  BOOST_TEST((jv - ref).template lpNorm<Eigen::Infinity>() <= 1e-12 * (1.0 + ref.template lpNorm<Eigen::Infinity>()));
  BOOST_TEST_MESSAGE("dim " << D << " mask 0x" << std::hex << mask << std::dec << ": n = " << p.n << ", nnz = "
                            << p.nnz() << ", max |J - J_fd| = " << max_err << " at J(" << m.describe_component(r_max)
                            << ", " << m.describe_component(c_max) << ") = " << J(r_max, c_max)
                            << "; max error / tolerance = " << max_rel);
  return max_err;
}

/// Branch census of the scene: the test is only meaningful if every branch occurs.
template <int D>
void check_branches(Fixture<D>& f) {
  int apart = 0, stick = 0, slip = 0, swept = 0, plate = 0, stick_plate = 0;
  for (Eigen::Index k = 0; k < f.model.layout().n_slots; ++k) {
    const int b = f.model.slot_branch(k, 0.0, f.y.data());
    if (b < 0) ++apart;
    else if (b == 0) ++stick;
    else if (b == 1) ++slip;
    else ++swept;
    if (b >= 0 && f.model.slot_keys()[k].is_plate()) ++plate, stick_plate += b == 0;
  }
  BOOST_TEST_MESSAGE("dim " << D << ": slots " << f.model.layout().n_slots << ", apart " << apart << ", stick "
                            << stick << ", slip " << slip << ", slip+sweep " << swept << ", plate contacts " << plate
                            << " (" << stick_plate << " sticking)");
  BOOST_TEST(apart >= 3);
  BOOST_TEST(stick >= 10);
  BOOST_TEST(slip >= 5);
  BOOST_TEST(swept >= 5);
  BOOST_TEST(plate >= 5);
  BOOST_TEST(f.model.layout().n_mobile == 49);  // one fixed grain
}

}  // namespace

BOOST_AUTO_TEST_CASE(default_implicit_mask_2d) {
  Fixture<2> f;
  check_branches(f);
  check_mask(f, kDefaultImplicitTerms);
}

BOOST_AUTO_TEST_CASE(default_implicit_mask_3d) {
  Fixture<3> f;
  check_branches(f);
  check_mask(f, kDefaultImplicitTerms);
}

// fluid at rest: the forcing is identically 0, quadratic drag (3D only) has its exact Jacobian
BOOST_AUTO_TEST_CASE(all_terms_2d) {
  Fixture<2> f;
  check_mask(f, kTermAll);
}

BOOST_AUTO_TEST_CASE(all_terms_3d) {
  Fixture<3> f;
  check_mask(f, kTermAll);
}

BOOST_AUTO_TEST_CASE(single_terms) {
  Fixture<2> f2;
  Fixture<3> f3;
  for (TermMask mask : {unsigned(kTermKinematics), unsigned(kTermNormalSpring), unsigned(kTermNormalDashpot),
                        unsigned(kTermTangential), unsigned(kTermGravity), unsigned(kTermDragLinear),
                        unsigned(kTermDragQuadratic), unsigned(kTermDragRotational),
                        unsigned(kTermNormalSpring | kTermTangential)}) {
    check_mask(f2, mask);
    check_mask(f3, mask);
  }
}

// E20b: the rotational drag −B3 ω/I sits on the ω diagonal (3D auto, 2D "on"); "off" (and 2D auto) has none
BOOST_AUTO_TEST_CASE(rotational_drag_term) {
  Fixture<2> on2(20240611u, 0.0, RotationalDrag::On), off2(20240611u, 0.0, RotationalDrag::Auto);
  Fixture<3> on3, off3(777u, 0.0, RotationalDrag::Off);
  auto w_diagonal = [](auto& f) {  // the largest |J_kk| over the ω components, from the analytic values
    auto& m = f.model;
    const CscPattern& p = m.jacobian_pattern(kTermDragRotational);
    std::vector<double> values(static_cast<std::size_t>(p.nnz()));
    BOOST_REQUIRE_EQUAL(m.jacobian_values(0.0, f.y.data(), kTermDragRotational, values.data()), 0);
    double largest = 0, smallest = 1e300;
    for (Eigen::Index k = m.layout().w.offset; k < m.layout().w.end(); ++k)
      for (std::int64_t q = p.col_ptr[k]; q < p.col_ptr[k + 1]; ++q)
        if (p.row_idx[q] == k) largest = std::max(largest, -values[q]), smallest = std::min(smallest, -values[q]);
    return std::make_pair(smallest, largest);
  };
  // unit spheres and disks of this pile: B3/I = (B1 σ²/3)/(m σ²/10) = 1.2·10/3 = 4 (3D), (0.8/3)·8 = 2.133 (2D)
  BOOST_TEST(w_diagonal(on3).first == 4.0, tt::tolerance(1e-12));
  BOOST_TEST(w_diagonal(on3).second == 4.0, tt::tolerance(1e-12));
  BOOST_TEST(w_diagonal(on2).first == 0.8 / 3 * 8, tt::tolerance(1e-12));
  BOOST_TEST(w_diagonal(off3).second == 0.0);
  BOOST_TEST(w_diagonal(off2).second == 0.0);
  check_mask(on2, kTermDragRotational);
  check_mask(on2, kDefaultImplicitTerms);
  check_mask(on3, kTermDragRotational);
}

// contact.convention = "lammps" (MODEL.md §3a): dashpot γ_n m_ij, Coulomb bound μ|F_n| (which depends on v_n and
// takes ∓ at the sign of F_n), lever arms a_i; the same FD check over every branch, all terms and each term alone
BOOST_AUTO_TEST_CASE(lammps_convention) {
  Fixture<2> f2(20240611u, 0.0, RotationalDrag::Auto, ContactConvention::Lammps);
  Fixture<3> f3(777u, 0.0, RotationalDrag::Auto, ContactConvention::Lammps);
  check_branches(f2);
  check_branches(f3);
  for (TermMask mask : {unsigned(kDefaultImplicitTerms), unsigned(kTermAll), unsigned(kTermTangential),
                        unsigned(kTermNormalDashpot), unsigned(kTermNormalSpring | kTermTangential)}) {
    check_mask(f2, mask);
    check_mask(f3, mask);
  }
}

// under flow the fluid forcing has no Jacobian; quadratic drag ignores ∂φ/∂x, so only its v columns are checked
BOOST_AUTO_TEST_CASE(flow_terms_3d) {
  Fixture<3> f(99u, 0.5);
  DemSystem<3>& m = f.model;
  BOOST_CHECK_THROW(m.jacobian_pattern(kTermAll), std::logic_error);
  BOOST_CHECK_THROW(m.jacobian_pattern(kTermFluidForcing), std::logic_error);
  BOOST_CHECK_NO_THROW(m.jacobian_pattern(kDefaultImplicitTerms));
  std::vector<double> values(static_cast<std::size_t>(m.jacobian_pattern(kDefaultImplicitTerms).nnz()));
  BOOST_TEST(m.jacobian_values(0.0, f.y.data(), kTermAll, values.data()) < 0);  // fails by code, never throws
  check_mask(f, kDefaultImplicitTerms);

  std::vector<bool> skip(static_cast<std::size_t>(m.size()), true);
  for (Eigen::Index k = m.layout().v.offset; k < m.layout().v.end(); ++k) skip[k] = false;
  check_mask(f, kTermDragQuadratic, &skip);
}

// a non-finite entry in an evaluation's output is a fatal failure of that evaluation (the integrators keep
// the last finite state): a NaN position of a grain in contact reaches the rhs, the Jacobian values and J·v
template <int D>
void check_non_finite_is_fatal() {
  Fixture<D> f;
  DemSystem<D>& m = f.model;
  std::vector<double> out(static_cast<std::size_t>(m.size()));
  BOOST_REQUIRE_EQUAL(m.rhs_terms(0.0, f.y.data(), out.data(), kTermAll), 0);
  std::vector<double> bad = f.y;
  bad[m.layout().x.offset + D * 2 + DemSystem<D>::kUp] = std::nan("");  // grain 2's height
  BOOST_TEST(m.rhs_terms(0.0, bad.data(), out.data(), kTermAll) < 0);
  const CscPattern& p = m.jacobian_pattern(kDefaultImplicitTerms);
  std::vector<double> values(static_cast<std::size_t>(p.nnz()));
  BOOST_TEST(m.jacobian_values(0.0, f.y.data(), kDefaultImplicitTerms, values.data()) == 0);
  BOOST_TEST(m.jacobian_values(0.0, bad.data(), kDefaultImplicitTerms, values.data()) < 0);
  std::vector<double> v(static_cast<std::size_t>(m.size()), 1e-3), jv(v.size());
  BOOST_TEST(m.jacobian_times(0.0, f.y.data(), v.data(), kDefaultImplicitTerms, jv.data()) == 0);
  v[m.layout().v.offset + D * 2] = std::nan("");
  BOOST_TEST(m.jacobian_times(0.0, f.y.data(), v.data(), kDefaultImplicitTerms, jv.data()) < 0);
}

BOOST_AUTO_TEST_CASE(non_finite_evaluations_are_fatal) {
  check_non_finite_is_fatal<2>();
  check_non_finite_is_fatal<3>();
}

BOOST_AUTO_TEST_CASE(roots_and_rebuild) {
  Fixture<3> f;
  DemSystem<3>& m = f.model;
  BOOST_REQUIRE_EQUAL(m.n_root_functions(), static_cast<int>(m.layout().n_slots));
  std::vector<double> g(static_cast<std::size_t>(m.n_root_functions()));
  BOOST_REQUIRE_EQUAL(m.root_functions(0.0, f.y.data(), g.data()), 0);
  Eigen::Index mismatch = 0;
  for (Eigen::Index k = 0; k < m.layout().n_slots; ++k) mismatch += g[k] != m.slot_overlap(k, 0.0, f.y.data());
  BOOST_TEST(mismatch == 0);  // the same function: bitwise

  // a pattern reference stays valid while other masks are asked for (until the next rebuild)
  const CscPattern* held = &m.jacobian_pattern(kDefaultImplicitTerms);
  for (TermMask mask : {unsigned(kTermAll), unsigned(kTermKinematics), unsigned(kTermTangential)}) m.jacobian_pattern(mask);
  BOOST_TEST(held == &m.jacobian_pattern(kDefaultImplicitTerms));

  // a rebuild bumps the topology version, and the pattern is rebuilt for the new slot set
  const std::uint64_t version = m.topology_version();
  f.y[m.layout().x.offset] += 0.2;  // beyond skin/2: the slot set changes
  m.rebuild(0.0, f.y, true);
  BOOST_TEST(m.topology_version() > version);
  BOOST_TEST(m.jacobian_pattern(kDefaultImplicitTerms).n == m.size());
  check_mask(f, kDefaultImplicitTerms);
}
