#include "dislodging_trial.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "dem_model.hpp"
#include "errors.hpp"
#include "integrator.hpp"
#include "neighbor_list.hpp"  // minimum_image_shift (E19)
#include "run_scene.hpp"      // end_of_startup
#include "scene.hpp"          // default_time_step

namespace dem::protocols {

namespace {

using Clock = std::chrono::steady_clock;

Eigen::Index index_of(const Bed& bed, std::int64_t grain_id) {
  for (Eigen::Index k = 0; k < bed.n_grains(); ++k)
    if (bed.grain_id[k] == grain_id) return k;
  throw std::invalid_argument(error_message("P8: no grain with id ", grain_id, " in the bed"));
}

}  // namespace

Bed make_trial_bed(const Bed& rest, std::int64_t grain_id, double reach, double box_length) {
  const Eigen::Index g = index_of(rest, grain_id);
  if (rest.fixed[g]) throw std::invalid_argument(error_message("P8: grain ", grain_id, " is fixed"));
  const int dim = rest.dim;
  // kept: g and every grain j with |x_j − x_g| < a_g + a_j + reach (minimum image along x, y, E19)
  std::vector<Eigen::Index> kept;
  for (Eigen::Index j = 0; j < rest.n_grains(); ++j) {
    if (j == g) {
      kept.push_back(j);
      continue;
    }
    Eigen::VectorXd d = rest.x.col(j) - rest.x.col(g);
    for (int c = 0; c + 1 < dim; ++c) d[c] += minimum_image_shift(d[c], box_length);
    if (d.norm() < rest.radius[g] + rest.radius[j] + reach) kept.push_back(j);
  }
  const Eigen::Index n = static_cast<Eigen::Index>(kept.size());
  Bed b;
  b.dim = dim;
  b.time = 0.0;  // the trial's clock: F_ext ramps from t = 0
  b.radius.resize(n), b.mass.resize(n), b.inertia.resize(n);
  b.x.resize(dim, n), b.v.resize(dim, n), b.w.resize(rest.spin_dim(), n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index j = kept[k];
    const bool mobile = j == g;
    b.grain_id.push_back(rest.grain_id[j]);
    b.species.push_back(rest.species[j]);
    b.fixed.push_back(mobile ? 0 : 1);  // §4: the neighbours act with infinite mass (P8 step 1)
    b.radius[k] = rest.radius[j], b.mass[k] = rest.mass[j], b.inertia[k] = rest.inertia[j];
    b.x.col(k) = rest.x.col(j);
    b.v.col(k) = mobile ? Eigen::VectorXd(rest.v.col(j)) : Eigen::VectorXd::Zero(dim);
    b.w.col(k) = mobile && rest.w.rows() == b.w.rows() && rest.w.cols() == rest.n_grains()
                     ? Eigen::VectorXd(rest.w.col(j))
                     : Eigen::VectorXd::Zero(b.w.rows());
  }
  // the ζ of g's contacts (grains and plate); every other contact is between held grains and exerts nothing on g
  std::vector<Eigen::Index> columns;
  for (Eigen::Index k = 0; k < rest.contacts.size(); ++k) {
    const PairKey& key = rest.contacts.keys[static_cast<std::size_t>(k)];
    if (key.first == grain_id || key.second == grain_id) {
      b.contacts.keys.push_back(key);
      columns.push_back(k);
    }
  }
  b.contacts.xi.resize(dim, static_cast<Eigen::Index>(columns.size()));
  for (std::size_t k = 0; k < columns.size(); ++k)
    b.contacts.xi.col(static_cast<Eigen::Index>(k)) = rest.contacts.xi.col(columns[k]);
  return b;
}

DislodgingTrial::DislodgingTrial(const PhysicsParams& physics, const Bed& rest, std::int64_t grain_id,
                                 double alpha_deg, const DislodgingSettings& settings)
    : physics_(physics), settings_(settings), grain_id_(grain_id) {
  // P8 step 1: fluid at rest that only damps (ν_trial, Θ = 0 so v_f0 = 0), gravity on, plate at rest, held
  // neighbours of infinite mass
  physics_.fluid.viscosity = settings.viscosity;
  physics_.fluid.shields = 0.0;
  physics_.plate.vibrate = false;
  physics_.contact.fixed_real_mass = false;
  physics_.external_force = ExternalForce{};
  sigma_l_ = physics.grains.ratio(physics.dim);  // σ_l in units of σ_s = 1
  // ê = r̂_f(α) (E21) in the model's components: (x, z) in 2D, (x, y, z) in 3D
  const double alpha = alpha_deg * M_PI / 180.0;
  if (physics.dim == 2) {
    if (std::abs(std::sin(alpha)) > 1e-12)
      throw std::invalid_argument(error_message("P8: in 2D the direction is 0 or 180 degrees, not ", alpha_deg));
    direction_[0] = std::cos(alpha) > 0 ? 1.0 : -1.0;
  } else {
    direction_[0] = std::cos(alpha), direction_[1] = std::sin(alpha);
  }
  // the reach: g may move σ_l before a trial is out, plus the neighbour skin as margin
  bed_ = make_trial_bed(rest, grain_id, sigma_l_ + settings.neighbor.skin, physics.box_length);
  weight_ = bed_.mass[index_of(bed_, grain_id)] * physics.grains.gravity;
}

PhysicsParams DislodgingTrial::physics(double force) const {
  PhysicsParams p = physics_;
  ExternalForce& e = p.external_force;
  e.grain_id = grain_id_;
  e.magnitude = force;
  for (int c = 0; c < 3; ++c) e.direction[c] = direction_[c];
  e.start = 0.0;
  e.ramp_time = settings_.ramp_time;
  return p;
}

TrialResult DislodgingTrial::run(double force, Bed* end_state) const {
  end_of_startup();  // a trial has no checkpoints: a SIGTERM from now on acts at once (run_scene.hpp)
  const Clock::time_point start = Clock::now();
  const PhysicsParams p = physics(force);
  ModelOptions options;
  options.skin = settings_.neighbor.skin;
  options.overlap_limit = settings_.overlap_limit;
  const std::unique_ptr<DemModel> model = DemModel::create(p, bed_, options);
  const std::vector<double> y0 = model->initial_state();
  IntegratorSettings s = settings_.integrator;
  // integrator.method = "auto": the trials keep Verlet, with which they were measured (one grain moves)
  if (s.method == IntegratorMethod::Auto) s = IntegratorSettings{}, s.dt = settings_.integrator.dt;
  if (!(s.dt > 0)) s.dt = default_time_step(p);
  const std::unique_ptr<Integrator> integrator = make_integrator(*model, s, settings_.neighbor, 0.0, y0);
  const int dim = p.dim;
  // g is the only mobile grain: its position is the whole x block
  const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(y0.data() + model->layout().x.offset, dim);
  const double t_max = settings_.max_time, dt_chk = settings_.check_interval;
  TrialResult r;
  long long checks_done = 0;
  while (true) {
    // a check never cuts a step (§8.0); only T_max does
    const double t_check = std::min(static_cast<double>(checks_done + 1) * dt_chk, t_max);
    integrator->advance_past(t_check, t_max);
    const double t = integrator->time();
    checks_done = static_cast<long long>(std::floor(t / dt_chk));
    const double* y = integrator->state().data();
    r.time = t;
    r.displacement = (Eigen::Map<const Eigen::VectorXd>(y + model->layout().x.offset, dim) - x0).norm();
    if (r.displacement >= sigma_l_) {
      r.outcome = TrialOutcome::Out;
      break;
    }
    if (t > settings_.ramp_time && model->at_rest(t, y, settings_.rest_tolerance)) {
      r.outcome = TrialOutcome::Held;
      break;
    }
    if (t >= t_max) {
      r.outcome = TrialOutcome::Held;
      r.creep = true;
      break;
    }
  }
  if (end_state) *end_state = model->bed_at(integrator->time(), integrator->state().data());
  r.steps = static_cast<long long>(integrator->stats().get("steps"));
  r.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

DislodgingResult dislodging_force(const PhysicsParams& physics, const Bed& rest, std::int64_t grain_id,
                                  double alpha_deg, double f0, const DislodgingSettings& settings) {
  const Clock::time_point start = Clock::now();
  const DislodgingTrial trial(physics, rest, grain_id, alpha_deg, settings);
  const double weight = trial.weight();
  DislodgingResult r;
  auto out = [&](double force) {
    const TrialResult t = trial.run(force);
    ++r.trials;
    r.steps += t.steps;
    r.creep = r.creep || t.creep;
    return t.outcome == TrialOutcome::Out;
  };
  auto finish = [&] {
    r.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return r;
  };
  // P8 step 2: bracket from 1.02 F⁰ (m g' where F⁰ is 0, ∞ or undefined), doubling while held
  double lo = 0.0, hi = settings.bracket_factor * (f0 > 0 && std::isfinite(f0) ? f0 : weight);
  while (true) {
    if (hi > settings.immovable_factor * weight) {
      r.immovable = true;
      r.force = std::numeric_limits<double>::infinity();
      r.lower = lo;
      return finish();
    }
    if (out(hi)) break;
    lo = hi;
    hi *= 2.0;
  }
  // step 3: bisect. A grain that is out at every force (not stable at F = 0: F⁰ undefined) never raises lo; stop
  // once hi is below the tolerance times its weight, with F_gc = hi (the bisection cannot tell it from 0)
  while (hi - lo > settings.bisection_tolerance * hi && hi > settings.bisection_tolerance * weight) {
    const double mid = 0.5 * (lo + hi);
    (out(mid) ? hi : lo) = mid;
  }
  r.force = hi;
  r.lower = lo;
  return finish();
}

}  // namespace dem::protocols
