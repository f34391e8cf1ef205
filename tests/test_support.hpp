// test_support.hpp — small beds and runners shared by the tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "bed.hpp"
#include "dem_model.hpp"
#include "integrator.hpp"
#include "params.hpp"

namespace dem::test {

/// max_i |a_i − b_i| of two state vectors; +∞ if their sizes differ (so that any "< tolerance" check fails).
/// (No Boost here: the benchmarks include this header too.)
inline double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return std::numeric_limits<double>::infinity();
  double e = 0;
  for (std::size_t i = 0; i < a.size(); ++i) e = std::max(e, std::fabs(a[i] - b[i]));
  return e;
}

/// Physics with no gravity, no fluid, frictionless, large periodic box (isolated few-grain problems).
inline PhysicsParams isolated_physics(int dim) {
  PhysicsParams p;
  p.dim = dim;
  p.box_length = 100.0;
  p.grains.gravity = 0.0;
  p.fluid.viscosity = 0.0;
  p.contact.friction = 0.0;
  return p;
}

/// An empty bed of the given dimension; add grains with add_grain().
inline Bed empty_bed(int dim) {
  Bed b;
  b.dim = dim;
  b.radius.resize(0), b.mass.resize(0), b.inertia.resize(0);
  b.x.resize(dim, 0), b.v.resize(dim, 0), b.w.resize(dim == 2 ? 1 : 3, 0);
  b.contacts.xi.resize(dim, 0);
  return b;
}

/// Append a grain of diameter sigma (mass and inertia from SPEC §1) at x with velocity v; returns its index.
inline Eigen::Index add_grain(Bed& b, double sigma, const Eigen::VectorXd& x, const Eigen::VectorXd& v,
                              bool fixed = false, std::int64_t id = -1) {
  const Eigen::Index n = b.n_grains();
  b.grain_id.push_back(id >= 0 ? id : n);
  b.species.push_back(sigma > 1.0 ? 1 : 0);
  b.fixed.push_back(fixed ? 1 : 0);
  b.radius.conservativeResize(n + 1), b.mass.conservativeResize(n + 1), b.inertia.conservativeResize(n + 1);
  b.radius[n] = 0.5 * sigma;
  b.mass[n] = grain_mass(b.dim, sigma);
  b.inertia[n] = grain_inertia(b.dim, b.mass[n], sigma);
  b.x.conservativeResize(b.dim, n + 1), b.v.conservativeResize(b.dim, n + 1);
  b.w.conservativeResize(b.spin_dim(), n + 1);
  b.x.col(n) = x, b.v.col(n) = v, b.w.col(n).setZero();
  return n;
}

/// Vector helper: vec({1, 2}) or vec({1, 2, 3}).
inline Eigen::VectorXd vec(std::initializer_list<double> c) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(c.size()));
  Eigen::Index k = 0;
  for (double x : c) v[k++] = x;
  return v;
}

/// A model plus an integrator on it.
struct Run {
  std::unique_ptr<DemModel> model;
  std::unique_ptr<Integrator> integrator;
  const double* y() const { return integrator->state().data(); }
  Bed bed() const { return model->bed_at(integrator->time(), y()); }
};

inline Run make_run(const PhysicsParams& p, const Bed& bed, IntegratorSettings s, NeighborSettings n = {},
                    ModelOptions o = {}) {
  Run r;
  o.skin = n.skin;
  r.model = DemModel::create(p, bed, o);
  r.integrator = make_integrator(*r.model, s, n, bed.time, r.model->initial_state());
  return r;
}

inline IntegratorSettings verlet(double dt, bool discrete = true) {
  IntegratorSettings s;
  s.method = discrete ? IntegratorMethod::Verlet : IntegratorMethod::VerletContinuous;
  s.dt = dt;
  return s;
}

/// The 50-grain pile of the invariance and integrator-agreement tests: μ = 1, ν = 0.1, g′ = 1e-4.
inline PhysicsParams pile_physics(int dim) {
  PhysicsParams p;
  p.dim = dim;
  p.grains.gravity = 1e-4;
  p.fluid.viscosity = 0.1;
  p.contact.friction = 1.0;
  p.box_length = dim == 2 ? 13.0 : 6.5;  // 10 sites per row (2D); 5 × 5 sites per layer (3D)
  return p;
}

/// n_grains (default 50) on a square lattice of spacing 1.3 from the plate up (large–large neighbours overlap by 0.1,
/// large grains in the bottom row touch the plate by 0.05), random species, random velocities of size ~0.05
/// biased downwards, random spins. Ids are 1000 + 7k so that they differ from the array indices. per_row sites
/// per row (0: 10 in 2D, 5 in 3D, pile_physics()'s box; else the box is 1.3·per_row).
inline Bed pile(int dim, unsigned seed, int n_grains = 50, int per_row = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double spacing = 1.3;
  if (per_row == 0) per_row = dim == 2 ? 10 : 5;
  Bed b = empty_bed(dim);
  for (int k = 0; k < n_grains; ++k) {
    const double sigma = (rng() % 2) ? 1.4 : 1.0;
    Eigen::VectorXd x(dim), v(dim);
    if (dim == 2) {
      x << (k % per_row + 0.5) * spacing, 0.65 + (k / per_row) * spacing;
      v << 0.05 * u(rng), 0.03 * u(rng) - 0.03;
    } else {
      const int layer = k / (per_row * per_row), in_layer = k % (per_row * per_row);
      x << (in_layer % per_row + 0.5) * spacing, (in_layer / per_row + 0.5) * spacing, 0.65 + layer * spacing;
      v << 0.05 * u(rng), 0.05 * u(rng), 0.03 * u(rng) - 0.03;
    }
    const Eigen::Index g = add_grain(b, sigma, x, v, false, 1000 + 7 * k);
    for (int a = 0; a < b.spin_dim(); ++a) b.w(a, g) = 0.05 * u(rng);
  }
  return b;
}

/// 50 small grains on a lattice of spacing σ − 1e-3 (every lattice neighbour in contact), the bottom layer on the
/// plate, every other top grain lifted by 0.05 (separated slots), positions jittered by ±2e-4, random v (±1e-2)
/// and ω (±0.1): 10 × 5 in 2D, 5 × 5 × 2 in 3D; *box_length = the periodic length, one row of sites. With
/// one_fixed, the bottom grain at site (2, 1) is fixed (at rest). Draws from rng grain by grain.
inline Bed compressed_lattice_pile(int dim, std::mt19937& rng, bool one_fixed, double* box_length) {
  std::uniform_real_distribution<double> jitter(-2e-4, 2e-4), vel(-1e-2, 1e-2);
  const double s = 1.0 - 1e-3;
  const int nx = dim == 2 ? 10 : 5, ny = dim == 2 ? 1 : 5, nz = dim == 2 ? 5 : 2;
  *box_length = nx * s;
  Bed bed = empty_bed(dim);
  for (int kz = 0; kz < nz; ++kz)
    for (int ky = 0; ky < ny; ++ky)
      for (int kx = 0; kx < nx; ++kx) {
        Eigen::VectorXd x(dim), v(dim);
        x[0] = (kx + 0.5) * s + jitter(rng);
        if (dim == 3) x[1] = (ky + 0.5) * s + jitter(rng);
        x[dim - 1] = 0.5 - 1e-3 + kz * s + jitter(rng);
        if (kz == nz - 1 && (kx + ky) % 2 == 1) x[dim - 1] += 0.05;  // separated slots
        for (int a = 0; a < dim; ++a) v[a] = vel(rng);
        const bool fixed = one_fixed && kz == 0 && kx == 2 && ky == 1 % ny;
        const Eigen::Index g = add_grain(bed, 1.0, x, fixed ? Eigen::VectorXd(Eigen::VectorXd::Zero(dim)) : v, fixed);
        if (!fixed)
          for (int a = 0; a < bed.spin_dim(); ++a) bed.w(a, g) = 10.0 * vel(rng);
      }
  return bed;
}

/// R1 closed form (MODEL.md E30, E31, E44–E46) for reduced mass m_ij and stiffness K, computed here from E10
/// directly (not through ContactParams::dashpot, so the tests check it). Shared by the tests and benchmarks.
struct HeadOn {
  double omega0, beta, omega_d, zeta, t_d, e, t_m, delta_max_per_v0;
  HeadOn(double m_ij, double e_n, Restitution mode, double K = 1.0) {
    const double ln_e = std::log(e_n);
    const double t_c = M_PI * std::sqrt(m_ij / K);
    double gamma = -2.0 * ln_e / t_c;  // E10
    if (mode == Restitution::Exact) gamma *= M_PI / std::sqrt(M_PI * M_PI + ln_e * ln_e);  // E31b
    omega0 = std::sqrt(K / m_ij);
    beta = 0.5 * gamma;
    zeta = beta / omega0;
    omega_d = omega0 * std::sqrt(1.0 - zeta * zeta);
    t_d = M_PI / omega_d;
    e = std::exp(-zeta * M_PI / std::sqrt(1.0 - zeta * zeta));  // E31
    t_m = std::atan(omega_d / beta) / omega_d;
    delta_max_per_v0 = std::exp(-(zeta / std::sqrt(1 - zeta * zeta)) * std::atan(std::sqrt(1 - zeta * zeta) / zeta)) /
                       omega0;  // E46
  }
  double delta(double t, double v0) const { return v0 / omega_d * std::exp(-beta * t) * std::sin(omega_d * t); }  // E44
  double delta_dot(double t, double v0) const {
    return v0 * std::exp(-beta * t) * (std::cos(omega_d * t) - beta / omega_d * std::sin(omega_d * t));  // E45
  }
};

}  // namespace dem::test
