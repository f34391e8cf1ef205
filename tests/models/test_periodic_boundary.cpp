#define BOOST_TEST_MODULE periodic_boundary
#include <boost/test/unit_test.hpp>

// E19: a colliding pair straddling the periodic boundary (x = 0 / x = L, and y in 3D) follows the same relative
// trajectory (r_ij, v, ω, ζ) as the same pair in the interior of the box. Oblique impact with μ = 1 and spins,
// so the normal, tangential and rolling terms and the ζ history all take part. Velocity Verlet, dt = 0.01.
//
// Tolerance: the two runs differ only by roundoff in the positions, which are ~L = 100 near the boundary and
// ~50 inside: each drift x += h v rounds x by up to ulp(100)/2 ≈ 7e-15. In free flight the same increment h·v
// is added at every step, so these roundings add up coherently: N·7e-15 ≈ 7e-12 for the N = 1000 steps here
// (a first version with 2500 steps measured 1.6e-11, as predicted). The contact dynamics pass this on to v, ω
// and ζ without amplification (K = 1, O(1) time scales). Measured: |Δr| ≈ 1e-12, |Δv|/v0 ≈ 0.6–1.1e-12,
// a|Δω|/v0 ≈ 1–2.6e-12, |Δζ| ≈ 4e-13 (σ_s). Bounds: 3e-12 on |Δr_ij| and |Δζ| (σ_s) and on |Δv|/v0; 5e-12 on
// a|Δω|/v0.

#include <cmath>
#include <vector>

#include "dem_system.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;

namespace {

struct Sample {
  Eigen::VectorXd r, va, vb, wa, wb, zeta;
  bool contact = false;
};

std::vector<Sample> trajectory(int dim, const Eigen::VectorXd& xa, const Eigen::VectorXd& xb, double& zeta_max) {
  PhysicsParams p = isolated_physics(dim);
  p.contact.friction = 1.0;
  const double L = p.box_length;
  Bed bed = empty_bed(dim);
  const Eigen::VectorXd va = dim == 2 ? vec({0.12, 0.02}) : vec({0.12, 0.05, 0.02});
  add_grain(bed, 1.0, xa, va);
  add_grain(bed, dim == 2 ? 1.4 : 1.2, xb, Eigen::VectorXd::Zero(dim));
  if (dim == 2) bed.w(0, 0) = 0.05, bed.w(0, 1) = -0.04;
  else bed.w.col(0) = vec({0.05, -0.02, 0.04}), bed.w.col(1) = vec({-0.01, 0.03, 0.02});
  const double dt = 0.01;
  Run run = make_run(p, bed, verlet(dt));
  const int S = dim == 2 ? 1 : 3;
  std::vector<Sample> out;
  zeta_max = 0;
  for (int s = 1; s <= 1000; ++s) {  // t = 10: onset at t ≈ 1.5, release at t ≈ 8
    run.integrator->advance_to(s * dt);
    const StateLayout& l = run.model->layout();
    const double* y = run.y();
    Sample q;
    const Eigen::Map<const Eigen::VectorXd> x1(y + l.x.offset, dim), x2(y + l.x.offset + dim, dim);
    q.r = x1 - x2;
    for (int c = 0; c < dim - 1; ++c) q.r[c] -= L * std::round(q.r[c] / L);  // minimum image (E19)
    q.va = Eigen::Map<const Eigen::VectorXd>(y + l.v.offset, dim);
    q.vb = Eigen::Map<const Eigen::VectorXd>(y + l.v.offset + dim, dim);
    q.wa = Eigen::Map<const Eigen::VectorXd>(y + l.w.offset, S);
    q.wb = Eigen::Map<const Eigen::VectorXd>(y + l.w.offset + S, S);
    q.zeta = Eigen::VectorXd::Zero(dim);
    const auto& keys = dim == 2 ? dynamic_cast<DemSystem<2>&>(*run.model).slot_keys()
                                : dynamic_cast<DemSystem<3>&>(*run.model).slot_keys();
    for (Eigen::Index k = 0; k < l.n_slots; ++k)
      if (!keys[static_cast<std::size_t>(k)].is_plate())
        q.zeta = Eigen::Map<const Eigen::VectorXd>(y + l.xi.offset + dim * k, dim);
    q.contact = q.r.norm() < 0.5 * (1.0 + (dim == 2 ? 1.4 : 1.2));
    zeta_max = std::max(zeta_max, q.zeta.norm());
    out.push_back(q);
  }
  return out;
}

void compare(int dim, const Eigen::VectorXd& xa_in, const Eigen::VectorXd& xa_edge) {
  const double L = 100.0;
  const Eigen::VectorXd r0 = dim == 2 ? vec({1.4, 0.5}) : vec({1.3, 0.4, 0.3});  // x_b − x_a
  Eigen::VectorXd xb_edge = xa_edge + r0;
  for (int c = 0; c < dim - 1; ++c)
    if (xb_edge[c] >= L) xb_edge[c] -= L;  // the partner sits on the other side of the boundary
  double zi = 0, ze = 0;
  const std::vector<Sample> a = trajectory(dim, xa_in, xa_in + r0, zi);
  const std::vector<Sample> b = trajectory(dim, xa_edge, xb_edge, ze);
  double dr = 0, dv = 0, dw = 0, dz = 0, rmin = 1e9;
  int in_contact = 0;
  const double v0 = 0.12, a_s = 0.5;
  for (std::size_t k = 0; k < a.size(); ++k) {
    dr = std::max(dr, (a[k].r - b[k].r).norm());
    dv = std::max(dv, std::max((a[k].va - b[k].va).norm(), (a[k].vb - b[k].vb).norm()) / v0);
    dw = std::max(dw, a_s * std::max((a[k].wa - b[k].wa).norm(), (a[k].wb - b[k].wb).norm()) / v0);
    dz = std::max(dz, (a[k].zeta - b[k].zeta).norm());
    rmin = std::min(rmin, a[k].r.norm());
    in_contact += a[k].contact && b[k].contact ? 1 : 0;
  }
  BOOST_TEST_MESSAGE("dim " << dim << ": steps in contact " << in_contact << ", min |r| " << rmin << ", max |zeta| "
                            << zi << " / " << ze << " | max diffs: r " << dr << " v/v0 " << dv << " a w/v0 " << dw
                            << " zeta " << dz);
  BOOST_TEST(in_contact > 100);  // the pair did collide in both runs
  BOOST_TEST(zi > 1e-3);         // and the tangential spring was loaded
  BOOST_TEST(dr < 3e-12);
  BOOST_TEST(dv < 3e-12);
  BOOST_TEST(dw < 5e-12);
  BOOST_TEST(dz < 3e-12);
}

}  // namespace

BOOST_AUTO_TEST_CASE(across_x_2d) { compare(2, vec({50.0, 50.0}), vec({100.0 - 0.3, 50.0})); }

BOOST_AUTO_TEST_CASE(across_x_and_y_3d) {
  compare(3, vec({50.0, 50.0, 50.0}), vec({100.0 - 0.3, 100.0 - 0.2, 50.0}));
}
