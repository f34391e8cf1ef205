// accuracy_scenes.hpp — the scenes of the work-precision benchmark (issue 8) and of tests/regression, built in
// code like the tests (tests/test_support.hpp), a runner that samples a trajectory at fixed output times, the
// error measures (closed forms of MODEL.md §10 or a reference trajectory), and HDF5 I/O of trajectories.
//
// Shared by benchmarks/bench_accuracy.cpp and tests/regression/*.cpp, so the benchmark and the regression
// tests run exactly the same scenes.
//
// Output times are multiples of t_c/5 (t_c = π√(1/2), the s–s contact time, MODEL.md §11), so every Verlet step
// of the grid dt = t_c/k, k ∈ {5, 10, 20, 50, 100, 200, 500}, lands on them and Verlet is never shortened to
// hit an output (apart from roundoff-sized remainders).
#pragma once

#include <hdf5.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "../tests/test_support.hpp"
#include "config.hpp"
#include "errors.hpp"
#include "scene.hpp"
#include "state_file.hpp"

#ifndef DEM_DATA_DIR  // data/ of the source tree (the tests define DEM_TEST_DATA_DIR)
#define DEM_DATA_DIR DEM_TEST_DATA_DIR
#endif

namespace dem::accuracy {

inline const double kTc = M_PI * std::sqrt(0.5);  // s–s contact time t_c (undamped half period), MODEL.md §11

/// Positions, velocities and spins of every grain at the output times (rows), flattened grain by grain.
struct Trajectory {
  std::vector<double> t;
  Eigen::MatrixXd x, v, w;  // samples × (N·d), samples × (N·d), samples × (N·s)
};

/// Closed-form errors of a trajectory: (primary, secondary), both relative / in the scene's units.
using ClosedForm = std::function<std::pair<double, double>(const Trajectory&)>;

struct Scene {
  std::string name, description;
  PhysicsParams physics;
  Bed bed;
  std::vector<double> outputs;  ///< increasing, > 0
  double atol_scale = 1e-2;     ///< ARKODE absolute tolerances = rtol × atol_scale (every block)
  ClosedForm closed_form;       ///< empty: errors against a reference trajectory
  bool reference_primary = false;  ///< err1 against a reference trajectory, err2 from closed_form (R5)
  double ke_slack = 1e-6;       ///< "blow-up" = kinetic energy above 10× its start + ke_slack
  std::string err1_name, err2_name;
  /// err2 against a reference trajectory (scenes without a closed form; R5 uses closed_form's err2 instead)
  std::function<double(const Trajectory& a, const Trajectory& ref)> reference_err2;
};

inline double kinetic_energy(const Bed& b) {
  double e = 0;
  for (Eigen::Index i = 0; i < b.n_grains(); ++i)
    e += 0.5 * b.mass[i] * b.v.col(i).squaredNorm() + 0.5 * b.inertia[i] * b.w.col(i).squaredNorm();
  return e;
}

// ---- secondary errors against a reference, at the last output ----

/// the final (v, aω) of every grain relative to its norm (a = 0.5, the small grain's radius)
inline double final_velocity_error(const Trajectory& a, const Trajectory& ref) {
  const Eigen::Index last = ref.x.rows() - 1;
  Eigen::VectorXd u(a.v.cols() + a.w.cols()), uref(u.size());
  u << a.v.row(last).transpose(), 0.5 * a.w.row(last).transpose();
  uref << ref.v.row(last).transpose(), 0.5 * ref.w.row(last).transpose();
  return (u - uref).norm() / uref.norm();
}

/// the final kinetic energy of `bed`'s grains (masses and inertias from it), relative
inline auto final_kinetic_energy_error(const Bed& bed) {
  return [bed](const Trajectory& a, const Trajectory& ref) {
    const Eigen::Index last = ref.x.rows() - 1;
    auto ke = [&](const Trajectory& t) {
      Bed b = bed;
      const int d = b.dim, sd = b.spin_dim();
      for (Eigen::Index i = 0; i < b.n_grains(); ++i) {
        for (int c = 0; c < d; ++c) b.v(c, i) = t.v(last, d * i + c);
        for (int c = 0; c < sd; ++c) b.w(c, i) = t.w(last, sd * i + c);
      }
      return kinetic_energy(b);
    };
    const double kr = ke(ref);
    return std::abs(ke(a) - kr) / kr;
  };
}

/// ⟨u_g⟩, the final mean grain velocity along x (the flow direction, α = 0), relative
inline auto final_mean_flow_velocity_error(int dim) {
  return [dim](const Trajectory& a, const Trajectory& ref) {
    const Eigen::Index last = ref.x.rows() - 1, n = ref.v.cols() / dim;
    auto mean_ux = [&](const Trajectory& t) {
      double u = 0;
      for (Eigen::Index i = 0; i < n; ++i) u += t.v(last, dim * i);
      return u / static_cast<double>(n);
    };
    const double ur = mean_ux(ref);
    return std::abs(mean_ux(a) - ur) / std::abs(ur);
  };
}

// ---- closed-form helpers (MODEL.md E30, E31, E44–E46: test::HeadOn in tests/test_support.hpp) ----

using test::HeadOn;


/// Multiples of t_c/5 from first to last (inclusive, rounded outwards).
inline std::vector<double> grid_times(double first, double last) {
  std::vector<double> t;
  const double h = kTc / 5;
  for (long k = std::max(1L, static_cast<long>(std::floor(first / h))); k * h <= last + h; ++k) t.push_back(k * h);
  return t;
}
inline double round_up_to_grid(double t) { return std::ceil(t / (kTc / 5)) * (kTc / 5); }

/// R1: head-on s–s collision in 2D, restitution "exact" (e = 0.05, so the rebound is a measurable number),
/// v0 = 0.1 along ê = (3, 2)/√13, first touch at t0 = 1 + 1/3. Errors: δ(t) against E44 at the output times
/// inside the contact, relative to δ_max (E46); the rebound e relative to e.
inline Scene r1() {
  Scene s;
  s.name = "r1";
  s.description = "R1 head-on s-s collision, 2D, exact restitution e = 0.05, v0 = 0.1";
  s.physics = test::isolated_physics(2);
  s.physics.contact.restitution = Restitution::Exact;
  const double v0 = 0.1, t0 = 1.0 + 1.0 / 3.0;
  const Eigen::VectorXd e_hat = test::vec({3.0, 2.0}).normalized();
  s.bed = test::empty_bed(2);
  const Eigen::VectorXd xa = test::vec({40.0, 50.0}), xb = xa + (1.0 + v0 * t0) * e_hat;
  test::add_grain(s.bed, 1.0, xa, 0.5 * v0 * e_hat);
  test::add_grain(s.bed, 1.0, xb, -0.5 * v0 * e_hat);
  const HeadOn h(0.5, 0.05, Restitution::Exact);
  // samples every t_c/5 inside the contact and one at the end (free flight is not sampled, so that output
  // stops do not cap the ARKODE step there)
  for (double t : grid_times(t0, t0 + h.t_d))
    if (t >= t0 && t <= t0 + h.t_d) s.outputs.push_back(t);
  s.outputs.push_back(round_up_to_grid(t0 + h.t_d + 2.0));
  s.err1_name = "delta_traj_rel";
  s.err2_name = "restitution_rel";
  s.closed_form = [h, v0, t0, e_hat](const Trajectory& tr) {
    double e1 = 0;
    for (std::size_t k = 0; k < tr.t.size(); ++k) {
      const double tau = tr.t[k] - t0;
      if (tau < 0 || tau > h.t_d) continue;
      const Eigen::Vector2d d(tr.x(k, 2) - tr.x(k, 0), tr.x(k, 3) - tr.x(k, 1));
      const double delta = 1.0 - d.norm();
      e1 = std::max(e1, std::abs(delta - h.delta(tau, v0)) / (h.delta_max_per_v0 * v0));
    }
    const Eigen::Index last = static_cast<Eigen::Index>(tr.t.size()) - 1;
    const Eigen::Vector2d dv(tr.v(last, 2) - tr.v(last, 0), tr.v(last, 3) - tr.v(last, 1));
    const double e_meas = dv.dot(Eigen::Vector2d(e_hat[0], e_hat[1])) / v0;
    return std::make_pair(e1, std::abs(e_meas - h.e) / h.e);
  };
  return s;
}

/// R4 Walton sliding impact (E51), 2D small grain on the plate, μ = 0.5, exact restitution, v0 = 0.1, v_t0 1.5×
/// the sliding bound. Errors: max of |Δv_t − E51| and |aΔω − E51| relative to μ(1 + e)v0; rebound |v_z − e v0|
/// relative to e v0.
inline Scene walton() {
  Scene s;
  s.name = "walton";
  s.description = "R4 Walton sliding impact on the plate, 2D, mu = 0.5, exact restitution, v0 = 0.1";
  s.physics = test::isolated_physics(2);
  s.physics.contact.friction = 0.5;
  s.physics.contact.restitution = Restitution::Exact;
  const double mu = 0.5, v0 = 0.1, a = 0.5, t0 = 1.0 + 1.0 / 3.0;
  const double m = grain_mass(2, 1.0), I = grain_inertia(2, m, 1.0), k = 1 + m * a * a / I;
  const HeadOn h(m, 0.05, Restitution::Exact);
  const double vt0 = 1.5 * mu * v0 * (3 + k * (1 + h.e));
  s.bed = test::empty_bed(2);
  test::add_grain(s.bed, 1.0, test::vec({50.0, a + v0 * t0}), test::vec({vt0, -v0}));
  s.outputs = {round_up_to_grid(t0 + 1.5 * h.t_d + 2.0)};  // only the end state enters E51
  s.err1_name = "dvt_adw_rel";
  s.err2_name = "rebound_rel";
  s.closed_form = [=](const Trajectory& tr) {
    const Eigen::Index last = static_cast<Eigen::Index>(tr.t.size()) - 1;
    const double J = mu * (1 + h.e) * v0;
    const double e_vt = std::abs((tr.v(last, 0) - vt0) + J) / J;
    const double e_w = std::abs(a * tr.w(last, 0) - (m * a * a / I) * J) / J;  // rolling sense ω_y > 0
    return std::make_pair(std::max(e_vt, e_w), std::abs(tr.v(last, 1) - h.e * v0) / (h.e * v0));
  };
  return s;
}

/// R5 slide-to-roll (E52–E53), 3D small sphere at δ_s on the plate, v0 = 0.01 x̂, μ = 0.5, g′ = 1e-4, ν = 0.
/// Errors: err1 = the position error against a reference trajectory (σ_s): the only thing an integrator can get
/// wrong here is the slip→stick switch at t_r and the undamped tangential oscillation after it, because while
/// sliding the force is constant and every method follows E52 to roundoff (measured 1e-13 v0 for Verlet and
/// ERK, once the ζ start-up is removed); err2 =
/// the rolling speed, the time average over [t_r + 20, t_r + 420], against v∞ = 5/7 v0 relative (this average
/// carries the tangential oscillation's residue, ~1e-5 (MODEL.md R5), so it bottoms out there).
inline Scene r5() {
  Scene s;
  s.name = "r5";
  s.description = "R5 slide-to-roll, 3D sphere on the plate, mu = 0.5, v0 = 0.01, g' = 1e-4";
  s.physics = test::isolated_physics(3);
  s.physics.grains.gravity = 1e-4;
  s.physics.contact.friction = 0.5;
  const double mu = 0.5, v0 = 0.01, g = 1e-4, a = 0.5;
  const double m = grain_mass(3, 1.0), I = grain_inertia(3, m, 1.0), k = 1 + m * a * a / I;
  const double t_r = v0 / (mu * g * k), v_inf = v0 * (k - 1) / k;
  s.bed = test::empty_bed(3);
  test::add_grain(s.bed, 1.0, test::vec({50.0, 50.0, a - m * g}), test::vec({v0, 0.0, 0.0}));
  const double t1 = round_up_to_grid(t_r + 20), t2 = round_up_to_grid(t_r + 420);
  s.outputs = grid_times(0, 0.95 * t_r);
  s.outputs.push_back(t1);
  s.outputs.push_back(t2);
  s.atol_scale = 1e-4;  // δ_s = 1e-4 sets every scale on the plate
  s.err1_name = "pos_rms_max";
  s.err2_name = "rolling_speed_rel";
  s.reference_primary = true;  // see the comment in the closed form
  s.closed_form = [=](const Trajectory& tr) {
    // E52's slope, from the first output (t_c) on: the start-up (ζ loads from 0 to the Coulomb cap within
    // ~μδ_s K/(K_t v0) = 0.015 time units) offsets v and ω by ~1e-4 v0, which is model, not integrator, error.
    double e1 = 0;
    const std::size_t n = tr.t.size();
    const double ta = tr.t[0];
    for (std::size_t k2 = 1; k2 + 2 < n; ++k2) {
      const double t = tr.t[k2] - ta;
      const Eigen::Index r = static_cast<Eigen::Index>(k2);
      e1 = std::max(e1, std::abs((tr.v(r, 0) - tr.v(0, 0)) + mu * g * t) / v0);
      e1 = std::max(e1, std::abs(a * (tr.w(r, 1) - tr.w(0, 1)) - (m * a * a / I) * mu * g * t) / v0);
    }
    const Eigen::Index r1 = static_cast<Eigen::Index>(n) - 2, r2 = r1 + 1;
    const double v_avg = (tr.x(r2, 0) - tr.x(r1, 0)) / (tr.t[n - 1] - tr.t[n - 2]);
    return std::make_pair(e1, std::abs(v_avg / v_inf - 1));
  };
  return s;
}

/// An oblique 2D collision of a small and a large grain (σ 1.0 and 1.4, μ = 0.5, paper restitution, spinning):
/// the contact sticks while loaded and slips as δ falls (checked in bench_accuracy --check-stick-slip). No
/// closed form: errors against a reference trajectory; secondary error: the final (v, aω) of both grains
/// relative to their norm.
inline Scene oblique() {
  Scene s;
  s.name = "oblique";
  s.description = "oblique s-l collision, 2D, mu = 0.5, stick then slip";
  s.physics = test::isolated_physics(2);
  s.physics.contact.friction = 0.5;
  s.bed = test::empty_bed(2);
  test::add_grain(s.bed, 1.0, test::vec({40.0, 50.0}), test::vec({0.15, 0.03}));
  test::add_grain(s.bed, 1.4, test::vec({41.5, 50.6}), test::vec({0.0, 0.0}));
  s.bed.w(0, 0) = 0.05, s.bed.w(0, 1) = -0.03;
  s.outputs = grid_times(0, 20.0);
  s.err1_name = "pos_rms_max";
  s.err2_name = "final_vel_rel";
  s.reference_err2 = final_velocity_error;
  return s;
}

/// The 50-grain piles of tests/test_support.hpp (seed 3) settling onto the plate: ν = 0.1, g′ = 1e-4, paper
/// restitution, μ = 0 or 1, horizon t = 14 t_c ≈ 31, outputs every t_c. Errors against a reference trajectory:
/// max over outputs of the RMS position error (σ_s); the final kinetic energy relative.
inline Scene pile_scene(int dim, double mu) {
  Scene s;
  s.name = std::string("pile") + (dim == 2 ? "2d" : "3d") + (mu > 0 ? "_mu1" : "_mu0");
  s.description = std::string(dim == 2 ? "2D" : "3D") + " 50-grain pile settling, mu = " + (mu > 0 ? "1" : "0") +
                  ", t = 0..14 t_c";
  s.physics = test::pile_physics(dim);
  s.physics.contact.friction = mu;
  s.bed = test::pile(dim, 3);
  for (int k = 1; k <= 14; ++k) s.outputs.push_back(k * kTc);
  s.err1_name = "pos_rms_max";
  s.err2_name = "final_ke_rel";
  s.reference_err2 = final_kinetic_energy_error(s.bed);
  return s;
}

/// The settled N = 800 beds of data/beds/ (2D: P0 → P2 at t = 1e6, still creeping; 3D: at rest, S(1e-10) at
/// t = 729,150; see data/README.md) under flow at Θ = 0.5, below the paper's Θ_c range, from the moment the
/// flow is switched on (t reset to 0) for 20 t_c ≈ 44, outputs every t_c. The top grains speed up towards the
/// flow and settle into new contacts. Errors against a reference trajectory: max over outputs of the RMS
/// position error (σ_s); ⟨u_g⟩ = the mean grain velocity along the flow at the end, relative.
inline Scene flow_scene(int dim) {
  Scene s;
  s.name = dim == 2 ? "flow2d" : "flow3d";
  s.description = std::string(dim == 2 ? "2D" : "3D") + " settled N = 800 bed under flow at Theta = 0.5, t = 0..20 t_c";
  const std::string path = std::string(DEM_DATA_DIR) + "/beds/settled_" + (dim == 2 ? "2d" : "3d") + ".h5";
  StateFileMeta meta;
  s.bed = read_state_file(path, &meta);
  SceneConfig config = parse_config(meta.config_text, path + ":/config");
  config.physics.box_length = resolve_box_length(config, &meta);
  s.physics = config.physics;
  s.physics.fluid.shields = 0.5;
  s.bed.time = 0.0;  // the plate is static, so only the time origin moves
  for (int k = 1; k <= 20; ++k) s.outputs.push_back(k * kTc);
  double mass = 0;
  for (Eigen::Index i = 0; i < s.bed.n_grains(); ++i) mass += s.bed.mass[i];
  const double vf = s.physics.flow_speed();
  s.ke_slack = 10 * 0.5 * mass * vf * vf;  // the flow may bring every grain up to v_f0
  s.err1_name = "pos_rms_max";
  s.err2_name = "final_ug_rel";
  s.reference_err2 = final_mean_flow_velocity_error(dim);
  return s;
}

inline std::vector<std::string> scene_names() {
  return {"r1", "walton", "r5", "oblique", "pile2d_mu0", "pile2d_mu1", "pile3d_mu0", "pile3d_mu1", "flow2d", "flow3d"};
}

inline Scene make_scene(const std::string& name) {
  if (name == "r1") return r1();
  if (name == "walton") return walton();
  if (name == "r5") return r5();
  if (name == "oblique") return oblique();
  if (name == "pile2d_mu0") return pile_scene(2, 0.0);
  if (name == "pile2d_mu1") return pile_scene(2, 1.0);
  if (name == "pile3d_mu0") return pile_scene(3, 0.0);
  if (name == "pile3d_mu1") return pile_scene(3, 1.0);
  if (name == "flow2d") return flow_scene(2);
  if (name == "flow3d") return flow_scene(3);
  throw std::invalid_argument("unknown scene '" + name + "'");
}

// ---- running a point ----

struct PointResult {
  Trajectory traj;
  RunStats stats;
  std::string status = "ok";  ///< ok | blow-up | non-finite | newton-failure | too-much-work | through |
                              ///< rhs-refused | error-test-failure | error
  std::string failure;        ///< exception text or what was detected
  double wall_s = 0;          ///< wall time of the advance calls only
  double max_overlap = 0;     ///< largest δ seen at the output times
  long n_done = 0;            ///< outputs reached
};

/// Largest overlap (grain–grain with the periodic minimum image in x (and y), and with the plate at z = 0).
inline double max_overlap(const Bed& b, double box) {
  double m = 0;
  const int d = b.dim;
  for (Eigen::Index i = 0; i < b.n_grains(); ++i) {
    m = std::max(m, b.radius[i] - b.x(d - 1, i));
    for (Eigen::Index j = i + 1; j < b.n_grains(); ++j) {
      Eigen::VectorXd r = b.x.col(j) - b.x.col(i);
      for (int a = 0; a < d - 1; ++a) r[a] -= box * std::round(r[a] / box);
      m = std::max(m, b.radius[i] + b.radius[j] - r.norm());
    }
  }
  return m;
}

inline std::string classify(const std::string& what) {
  auto has = [&](const char* s) { return what.find(s) != std::string::npos; };
  if (has("non-finite") || has("nan") || has("inf ")) return "non-finite";
  if (has("TOO_MUCH_WORK") || has("too much work") || has("max_steps") || has("mxstep")) return "too-much-work";
  if (has("CONV_FAIL") || has("Newton") || has("nonlinear") || has("NLS") || has("LSETUP") || has("LSOLVE"))
    return "newton-failure";
  // the rhs refuses (recoverable) a stage with an overlap above 0.5 σ_s or a grain moved more than skin/2 since
  // the last rebuild; fixed-step ARKODE cannot cut the step, so the run stops
  if (has("RHSFUNC") || has("recoverable")) return "rhs-refused";
  if (has("ERR_FAIL") || has("error test")) return "error-test-failure";
  return "error";
}

/// Run scene with settings, sampling at every output time. A failure (exception, non-finite state, overlap
/// above 0.5 σ_s, kinetic energy above 10× its start) stops the run and is reported in status/failure.
inline PointResult run_point(const Scene& sc, const IntegratorSettings& settings, NeighborSettings nb = {}) {
  PointResult r;
  const Eigen::Index n = sc.bed.n_grains();
  const int d = sc.bed.dim, sd = sc.bed.spin_dim();
  const Eigen::Index m = static_cast<Eigen::Index>(sc.outputs.size());
  r.traj.t = sc.outputs;
  r.traj.x.setConstant(m, n * d, NAN), r.traj.v.setConstant(m, n * d, NAN), r.traj.w.setConstant(m, n * sd, NAN);
  const double ke0 = kinetic_energy(sc.bed);
  test::Run run;
  std::chrono::steady_clock::time_point interval_start{};
  try {
    run = test::make_run(sc.physics, sc.bed, settings, nb);
    for (Eigen::Index k = 0; k < m; ++k) {
      interval_start = std::chrono::steady_clock::now();
      run.integrator->advance_to(sc.outputs[static_cast<std::size_t>(k)]);
      r.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - interval_start).count();
      interval_start = {};
      const Bed b = run.bed();
      for (Eigen::Index i = 0; i < n; ++i) {
        for (int a = 0; a < d; ++a) r.traj.x(k, d * i + a) = b.x(a, i), r.traj.v(k, d * i + a) = b.v(a, i);
        for (int a = 0; a < sd; ++a) r.traj.w(k, sd * i + a) = b.w(a, i);
      }
      r.n_done = k + 1;
      r.stats = run.integrator->stats();
      if (!r.traj.x.row(k).allFinite() || !r.traj.v.row(k).allFinite() || !r.traj.w.row(k).allFinite()) {
        r.status = "non-finite", r.failure = "non-finite state at t = " + std::to_string(b.time);
        break;
      }
      r.max_overlap = std::max(r.max_overlap, max_overlap(b, sc.physics.box_length));
      if (r.max_overlap > 0.5) {
        r.status = "through", r.failure = "overlap " + std::to_string(r.max_overlap) + " > 0.5 (grains through each other)";
        break;
      }
      if (kinetic_energy(b) > 10 * ke0 + sc.ke_slack) {
        r.status = "blow-up", r.failure = "kinetic energy above 10x its initial value";
        break;
      }
    }
  } catch (const std::exception& e) {
    r.failure = e.what();
    r.status = classify(r.failure);
    if (run.integrator) r.stats = run.integrator->stats();  // the cost spent until the failure
    if (interval_start != std::chrono::steady_clock::time_point{})
      r.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - interval_start).count();
  }
  return r;
}

/// Max over common output times of the RMS (over grains) position error, in σ_s.
inline double position_error(const Trajectory& a, const Trajectory& ref, int dim) {
  double e = 0;
  const Eigen::Index n = ref.x.cols() / dim;
  for (Eigen::Index k = 0; k < std::min(a.x.rows(), ref.x.rows()); ++k) {
    const double ss = (a.x.row(k) - ref.x.row(k)).squaredNorm();
    e = std::max(e, std::sqrt(ss / static_cast<double>(n)));
  }
  return e;
}

/// Secondary error against a reference: the scene's reference_err2, or for R5 the difference of closed_form's err2.
inline double secondary_error(const Scene& sc, const Trajectory& a, const Trajectory& ref) {
  if (sc.reference_primary) return std::abs(sc.closed_form(a).second - sc.closed_form(ref).second);
  return sc.reference_err2(a, ref);
}

/// (primary, secondary) error of a trajectory: closed form, or against ref.
/// Sparse mode (stability maps): only the final time is sampled, so that output stops do not cap large steps.
/// err1 is then the closed form's err2 (R1: restitution) or the position error at the final time.
inline Scene sparse(Scene sc) {
  sc.outputs = {sc.outputs.back()};
  sc.name += "";
  return sc;
}
inline Trajectory last_row(const Trajectory& r) {
  Trajectory l;
  const Eigen::Index k = r.x.rows() - 1;
  l.t = {r.t.back()};
  l.x = r.x.row(k), l.v = r.v.row(k), l.w = r.w.row(k);
  return l;
}

inline std::pair<double, double> errors(const Scene& sc, const Trajectory& tr, const Trajectory* ref) {
  if (tr.t.size() == 1 && ref && ref->t.size() > 1) {
    const Trajectory l = last_row(*ref);
    return errors(sc, tr, &l);
  }
  if (tr.t.size() == 1 && sc.closed_form && !sc.reference_primary && sc.name == "r1") {
    const double e = sc.closed_form(tr).second;
    return {e, e};
  }
  if (sc.closed_form && !sc.reference_primary) return sc.closed_form(tr);
  if (!ref) throw std::invalid_argument("scene '" + sc.name + "' needs a reference trajectory (--ref)");
  if (sc.reference_primary) return {position_error(tr, *ref, sc.bed.dim), sc.closed_form(tr).second};
  return {position_error(tr, *ref, sc.bed.dim), secondary_error(sc, tr, *ref)};
}

// ---- settings ----

/// ARKODE settings: rtol, atol = rtol × atol_scale in every block.
inline IntegratorSettings adaptive(const Scene& sc, const std::string& method, const std::string& table, double rtol,
                                   bool roots = false, const std::string& linsol = "klu") {
  IntegratorSettings s;
  s.method = method_named(method);
  s.table = table;
  s.rtol = rtol;
  s.atol_x = s.atol_v = s.atol_w = s.atol_xi = rtol * sc.atol_scale;
  s.root_events = roots;
  s.linear_solver = linear_solver_named(linsol);
  s.max_steps = 200000;  // per output interval: beyond, "too much work"
  return s;
}

/// The reference of a scene without closed form: Verner 8(5)6 at rtol 1e-11; a check reference at 1e-10 (1e-12 fails the error test at a stick–slip switch of the 2D μ = 1 pile).
inline IntegratorSettings reference_settings(const Scene& sc, double rtol) {
  IntegratorSettings s = adaptive(sc, "erk", "ARKODE_VERNER_8_5_6", rtol);
  s.max_steps = 100000000;
  return s;
}

/// The runs stored in data/regression/<scene>.h5 (bench_accuracy --write-regression) and rerun by
/// tests/regression: the reference, its check, and Verlet dt = t_c/50, ERK Dormand–Prince 5(4) and IMEX
/// ARK436L2SA (KLU) at rtol 1e-6.
inline std::vector<std::pair<std::string, IntegratorSettings>> regression_runs(const Scene& sc) {
  IntegratorSettings v;
  v.method = IntegratorMethod::Verlet, v.dt = kTc / 50;
  return {{"reference", reference_settings(sc, 1e-11)},
          {"reference_check", reference_settings(sc, 1e-10)},
          {"verlet", v},
          {"erk", adaptive(sc, "erk", "ARKODE_DORMAND_PRINCE_7_4_5", 1e-6)},
          {"imex", adaptive(sc, "imex", "ARK436L2SA", 1e-6)}};
}

// ---- HDF5 trajectories: group with datasets t (n), x, v, w (n × ·) and string attributes ----

namespace h5 {

inline void check(herr_t st, const std::string& what) {
  if (st < 0) throw std::runtime_error("HDF5: " + what);
}
inline hid_t ok(hid_t id, const std::string& what) {
  if (id < 0) throw std::runtime_error("HDF5: " + what);
  return id;
}

inline void write_matrix(hid_t loc, const char* name, const Eigen::MatrixXd& m) {
  const hsize_t dims[2] = {static_cast<hsize_t>(m.rows()), static_cast<hsize_t>(m.cols())};
  const hid_t space = ok(H5Screate_simple(2, dims, nullptr), "space");
  const hid_t ds = ok(H5Dcreate2(loc, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), name);
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = m;
  check(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, rm.data()), name);
  H5Dclose(ds), H5Sclose(space);
}
inline Eigen::MatrixXd read_matrix(hid_t loc, const char* name) {
  const hid_t ds = ok(H5Dopen2(loc, name, H5P_DEFAULT), std::string("no dataset ") + name);
  const hid_t space = H5Dget_space(ds);
  hsize_t dims[2] = {0, 1};
  const int rank = H5Sget_simple_extent_dims(space, dims, nullptr);
  if (rank == 1) dims[1] = 1;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm(dims[0], dims[1]);
  check(H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, rm.data()), name);
  H5Sclose(space), H5Dclose(ds);
  return rm;
}
inline void write_attr(hid_t loc, const char* name, const std::string& value) {
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, value.size() + 1);
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t at = ok(H5Acreate2(loc, name, type, space, H5P_DEFAULT, H5P_DEFAULT), name);
  check(H5Awrite(at, type, value.c_str()), name);
  H5Aclose(at), H5Sclose(space), H5Tclose(type);
}
inline std::string read_attr(hid_t loc, const char* name) {
  const hid_t at = ok(H5Aopen(loc, name, H5P_DEFAULT), std::string("no attribute ") + name);
  const hid_t type = H5Aget_type(at);
  std::string s(H5Tget_size(type), '\0');
  check(H5Aread(at, type, s.data()), name);
  H5Tclose(type), H5Aclose(at);
  return s.c_str();
}

}  // namespace h5

/// Write trajectories into file (created/truncated), one group per name, each with attributes.
struct NamedTrajectory {
  std::string name;
  Trajectory traj;
  std::vector<std::pair<std::string, std::string>> attrs;
};

inline void write_trajectories(const std::string& path, const std::vector<NamedTrajectory>& items,
                               const std::vector<std::pair<std::string, std::string>>& file_attrs) {
  const hid_t f = h5::ok(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), "cannot create " + path);
  for (const auto& a : file_attrs) h5::write_attr(f, a.first.c_str(), a.second);
  for (const auto& it : items) {
    const hid_t g = h5::ok(H5Gcreate2(f, it.name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), it.name);
    h5::write_matrix(g, "t", Eigen::Map<const Eigen::VectorXd>(it.traj.t.data(), static_cast<Eigen::Index>(it.traj.t.size())));
    h5::write_matrix(g, "x", it.traj.x);
    h5::write_matrix(g, "v", it.traj.v);
    h5::write_matrix(g, "w", it.traj.w);
    for (const auto& a : it.attrs) h5::write_attr(g, a.first.c_str(), a.second);
    H5Gclose(g);
  }
  h5::check(H5Fclose(f), "closing " + path);
}

inline Trajectory read_trajectory(const std::string& path, const std::string& group,
                                  std::vector<std::pair<std::string, std::string>>* attrs = nullptr,
                                  const std::vector<std::string>& attr_names = {}) {
  const hid_t f = h5::ok(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "cannot open " + path);
  const hid_t g = h5::ok(H5Gopen2(f, group.c_str(), H5P_DEFAULT), "no group " + group + " in " + path);
  Trajectory tr;
  const Eigen::MatrixXd t = h5::read_matrix(g, "t");
  tr.t.assign(t.data(), t.data() + t.size());
  tr.x = h5::read_matrix(g, "x"), tr.v = h5::read_matrix(g, "v"), tr.w = h5::read_matrix(g, "w");
  if (attrs)
    for (const auto& n : attr_names) attrs->emplace_back(n, h5::read_attr(g, n.c_str()));
  H5Gclose(g), H5Fclose(f);
  return tr;
}

}  // namespace dem::accuracy
