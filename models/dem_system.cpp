// dem_system.cpp — implementation of DemSystem<D> (see dem_system.hpp for the model choices).
#include "dem_system.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "errors.hpp"
#include "fluid_drag.hpp"
#include "neighbor_list.hpp"

#include <unsupported/Eigen/AutoDiff>

namespace dem {

template <int D>
DemSystem<D>::DemSystem(const PhysicsParams& physics, const Bed& bed, const ModelOptions& options)
    : physics_(physics), options_(options), bed_(bed) {
  if (bed.dim != D) throw ConfigError(error_message("bed has dim ", bed.dim, ", model expects ", D));
  if (!(physics.box_length > 0))
    throw ConfigError(error_message("key 'scene.box_length' = ", physics.box_length, ": must be > 0"));
  const Eigen::Index n = bed.n_grains();
  fixed_x_ = bed.x;
  state_index_.assign(static_cast<std::size_t>(n), -1);
  for (Eigen::Index g = 0; g < n; ++g)
    if (!bed.fixed[g]) {
      state_index_[g] = static_cast<std::int32_t>(mobile_grain_.size());
      mobile_grain_.push_back(static_cast<std::int32_t>(g));
    }
  const Eigen::Index nm = static_cast<Eigen::Index>(mobile_grain_.size());
  const ContactParams& c = physics.contact;
  friction_ = c.friction > 0 || c.mu_wall() > 0;
  drag_ = physics.fluid.viscosity > 0;
  drag_rotational_ = friction_ && drag_ && physics.fluid.rotational_drag_on(D);
  flow_speed_ = drag_ ? physics.flow_speed() : 0.0;
  flow_ = flow_speed_ != 0.0;
  const double alpha = physics.fluid.flow_angle_deg * M_PI / 180.0;
  flow_dir_ = Vec::Zero();
  flow_dir_[0] = std::cos(alpha);
  if (D == 3) flow_dir_[1] = std::sin(alpha);
  a_large_ = 0.5 * physics.grains.ratio(D);
  grain_law_ = {c.tangential_stiffness, c.stiffness, c.friction};
  plate_law_ = {c.tangential_stiffness, c.stiffness, c.mu_wall()};

  mass_.resize(nm), inv_mass_.resize(nm), inv_inertia_.resize(nm), drag_b1_.resize(nm), drag_b2_.resize(nm);
  drag_b3_.resize(nm);
  test_radius_.resize(nm);
  for (Eigen::Index k = 0; k < nm; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    mass_[k] = bed.mass[g];
    inv_mass_[k] = 1.0 / bed.mass[g];
    inv_inertia_[k] = 1.0 / bed.inertia[g];
    drag_b1_[k] = physics.drag_linear(2.0 * bed.radius[g]);
    drag_b2_[k] = physics.drag_quadratic(2.0 * bed.radius[g]);
    drag_b3_[k] = physics.drag_rotational(2.0 * bed.radius[g]);
    test_radius_[k] = bed.radius[g] + a_large_;  // R_i = (σ_i + σ_l)/2 (E22)
  }
  phi_.assign(static_cast<std::size_t>(nm), 0.0);

  build_slots(bed.x);
  const Eigen::MatrixXd xi = remap_history(bed.contacts, slot_keys_, D);
  initial_state_.assign(static_cast<std::size_t>(layout_.size()), 0.0);
  double* y = initial_state_.data();
  for (Eigen::Index k = 0; k < nm; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    for (int a = 0; a < D; ++a) {
      y[layout_.x.offset + D * k + a] = bed.x(a, g);
      y[layout_.v.offset + D * k + a] = bed.v(a, g);
    }
    if (friction_)
      for (int a = 0; a < kS; ++a) y[layout_.w.offset + kS * k + a] = bed.w.rows() == kS ? bed.w(a, g) : 0.0;
  }
  if (friction_)
    for (Eigen::Index s = 0; s < layout_.n_slots; ++s)
      for (int a = 0; a < D; ++a) y[layout_.xi.offset + D * s + a] = xi(a, s);
}

template <int D>
Eigen::MatrixXd DemSystem<D>::all_positions(const double* y) const {
  Eigen::MatrixXd x = fixed_x_;
  for (std::size_t k = 0; k < mobile_grain_.size(); ++k)
    for (int a = 0; a < D; ++a) x(a, mobile_grain_[k]) = y[layout_.x.offset + D * k + a];
  return x;
}

template <int D>
void DemSystem<D>::build_slots(const Eigen::MatrixXd& x_all) {
  const ContactParams& c = physics_.contact;
  NeighborQuery q;
  q.dim = D;
  q.box_length = physics_.box_length;
  q.skin = options_.skin;
  q.extra = flow_ ? a_large_ : 0.0;  // the φ test region reaches a_i + a_l + a_j (E22)
  const std::vector<NeighborPair> pairs = find_neighbor_pairs(q, x_all, bed_.radius, bed_.fixed);

  auto reduced_mass = [&](Eigen::Index gi, Eigen::Index gj) {
    if (bed_.fixed[gi] && !c.fixed_real_mass) return bed_.mass[gj];
    if (bed_.fixed[gj] && !c.fixed_real_mass) return bed_.mass[gi];
    return bed_.mass[gi] * bed_.mass[gj] / (bed_.mass[gi] + bed_.mass[gj]);
  };
  slots_.clear();
  phi_pairs_.clear();
  for (const NeighborPair& p : pairs) {
    Eigen::Index gi = p.i, gj = p.j;
    Vec shift = p.shift.template head<D>();
    if (flow_) phi_pairs_.push_back({state_index_[gi], state_index_[gj], p.i, p.j, shift});
    const double sigma = bed_.radius[gi] + bed_.radius[gj];
    if ((x_all.col(gi) - x_all.col(gj) + shift).norm() >= sigma + options_.skin) continue;
    if (bed_.grain_id[gi] > bed_.grain_id[gj]) {  // first = the lower global id (contact_store.hpp)
      std::swap(gi, gj);
      shift = -shift;
    }
    Slot s;
    s.i = state_index_[gi], s.j = state_index_[gj];
    s.gi = static_cast<std::int32_t>(gi), s.gj = static_cast<std::int32_t>(gj);
    s.shift = shift;
    s.a_i = bed_.radius[gi], s.a_j = bed_.radius[gj], s.sigma = sigma;
    s.dashpot = c.dashpot(reduced_mass(gi, gj));
    s.mu = c.friction;
    slots_.push_back(s);
  }
  // plate slots: mobile grains within the skin of the plate's highest position
  const double reach = physics_.plate.max_height() + options_.skin;
  for (std::size_t k = 0; k < mobile_grain_.size(); ++k) {
    const Eigen::Index g = mobile_grain_[k];
    if (x_all(kUp, g) - bed_.radius[g] >= reach) continue;
    Slot s;
    s.i = static_cast<std::int32_t>(k), s.gi = static_cast<std::int32_t>(g);
    s.a_i = bed_.radius[g];
    s.sigma = s.a_i;
    s.dashpot = c.dashpot(bed_.mass[g]);
    s.mu = c.mu_wall();
    s.plate = true;
    slots_.push_back(s);
  }
  auto key_of = [&](const Slot& s) {
    return s.plate ? make_plate_key(bed_.grain_id[s.gi]) : make_grain_pair_key(bed_.grain_id[s.gi], bed_.grain_id[s.gj]);
  };
  std::sort(slots_.begin(), slots_.end(), [&](const Slot& a, const Slot& b) { return key_of(a) < key_of(b); });
  slot_keys_.resize(slots_.size());
  for (std::size_t k = 0; k < slots_.size(); ++k) slot_keys_[k] = key_of(slots_[k]);

  layout_ = StateLayout::make(D, static_cast<Eigen::Index>(mobile_grain_.size()),
                              static_cast<Eigen::Index>(slots_.size()), friction_);
  x_at_build_.resize(D, static_cast<Eigen::Index>(mobile_grain_.size()));
  for (std::size_t k = 0; k < mobile_grain_.size(); ++k) x_at_build_.col(k) = x_all.col(mobile_grain_[k]);
  ++topology_version_;
}

template <int D>
RebuildResult DemSystem<D>::rebuild(double t, std::vector<double>& y, bool force) {
  RebuildResult result;
  result.old_size = layout_.size();
  result.new_size = layout_.size();
  const double* yx = y.data() + layout_.x.offset;
  double max_d2 = 0.0;
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k)
    max_d2 = std::max(max_d2, (Eigen::Map<const Vec>(yx + D * k) - x_at_build_.col(k)).squaredNorm());
  const double trigger = kRebuildFraction * options_.skin;  // < skin/2, the stage limit (ode_system.hpp)
  if (!force && max_d2 <= trigger * trigger) return result;

  // keep ζ of the pairs in contact; separated pairs restart from 0 (E14)
  ContactHistory old;
  if (friction_) {
    old.xi.resize(D, layout_.n_slots);
    Eigen::Index m = 0;
    for (Eigen::Index s = 0; s < layout_.n_slots; ++s) {
      if (slot_overlap(s, t, y.data()) <= 0.0) continue;
      old.keys.push_back(slot_keys_[s]);
      for (int a = 0; a < D; ++a) old.xi(a, m) = y[layout_.xi.offset + D * s + a];
      ++m;
    }
    old.xi.conservativeResize(D, m);
  }
  build_slots(all_positions(y.data()));
  y.resize(static_cast<std::size_t>(layout_.size()));  // x, v, w blocks keep their place
  if (friction_) {
    const Eigen::MatrixXd xi = remap_history(old, slot_keys_, D);
    for (Eigen::Index s = 0; s < layout_.n_slots; ++s)
      for (int a = 0; a < D; ++a) y[layout_.xi.offset + D * s + a] = xi(a, s);
  }
  result.rebuilt = true;
  result.new_size = layout_.size();
  return result;
}

template <int D>
bool DemSystem<D>::delete_separated_history(double t, double* y) {
  if (!friction_) return false;
  bool changed = false;
  for (Eigen::Index s = 0; s < layout_.n_slots; ++s) {
    Eigen::Map<Vec> zeta(y + layout_.xi.offset + D * s);
    if (zeta.isZero(0.0) || slot_overlap(s, t, y) > 0.0) continue;
    zeta.setZero();
    changed = true;
  }
  return changed;
}

template <int D>
double DemSystem<D>::slot_overlap(Eigen::Index k, double t, const double* y) const {
  const Slot& s = slots_[k];
  const Vec xi = position(s.i, s.gi, y);
  if (s.plate) return s.a_i - (xi[kUp] - physics_.plate.height(t));
  return s.sigma - (xi - position(s.j, s.gj, y) + s.shift).norm();
}

template <int D>
models::ContactContext<D> DemSystem<D>::contact_context(double t, TermMask mask) const {
  models::ContactContext<D> c;
  c.k_n = physics_.contact.stiffness;
  c.z_b = physics_.plate.height(t), c.vz_b = physics_.plate.velocity(t);
  c.weighted = physics_.contact.rolling_term == RollingTerm::Weighted;
  c.spring = mask & kTermNormalSpring, c.dashpot = mask & kTermNormalDashpot;
  c.tangential = friction_ && (mask & kTermTangential);
  c.grain_law = &grain_law_, c.plate_law = &plate_law_;
  return c;
}

// The contact loop: forces and torques are accumulated into the v and w blocks of ydot (scaled by 1/m, 1/I
// in body_forces). kVerlet = true is SPEC §11 steps 3–4: ζ ← ζ + dt·u, projected, truncated (E13a) or not,
// then the force uses the new ζ; the updated ζ is written to xi (the xi block of y).
template <int D>
template <bool kVerlet>
int DemSystem<D>::contact_pass(double t, const double* y, double* ydot, TermMask mask, double dt, bool discrete,
                               double* xi_out, bool check_overlap) {
  const models::ContactContext<D> ctx = contact_context(t, mask);
  const double overlap_limit = options_.overlap_limit;
  const Eigen::Index ov = layout_.v.offset, ow = layout_.w.offset, oxi = layout_.xi.offset;

  auto vel = [&](std::int32_t i) { return i >= 0 ? Vec(Eigen::Map<const Vec>(y + ov + D * i)) : Vec(Vec::Zero()); };
  auto spin = [&](std::int32_t i) {
    return (friction_ && i >= 0) ? Spin(Eigen::Map<const Spin>(y + ow + kS * i)) : Spin(Spin::Zero());
  };

  models::SlotGeometry<D, double> geo;
  models::SlotRates<D, double> out;
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    const Slot& s = slots_[k];
    const Vec x_i = position(s.i, s.gi, y);
    models::slot_geometry<D, double>(s, ctx, x_i, s.plate ? x_i : position(s.j, s.gj, y), geo);
    if (!geo.contact) {  // not in contact: no force, dζ/dt = 0; Verlet deletes the contact (E14)
      if (kVerlet && friction_) Eigen::Map<Vec>(xi_out + D * k).setZero();
      continue;
    }
    if (check_overlap && geo.delta_value > overlap_limit) return kRhsRecoverable;
    Vec zeta = ctx.tangential ? Vec(Eigen::Map<const Vec>(y + oxi + D * k)) : Vec(Vec::Zero());
    models::slot_forces<D, double, kVerlet>(s, ctx, geo, vel(s.i), vel(s.j), spin(s.i), spin(s.j), zeta, out, dt,
                                            discrete);
    if (ctx.tangential && s.mu > 0.0) {
      if (kVerlet) Eigen::Map<Vec>(xi_out + D * k) = zeta;
      else Eigen::Map<Vec>(ydot + oxi + D * k) = out.zeta_rate;
    }
    if (s.i >= 0) {
      Eigen::Map<Vec>(ydot + ov + D * s.i) += out.force;
      if (friction_) Eigen::Map<Spin>(ydot + ow + kS * s.i) += out.torque_i;
    }
    if (s.j >= 0) {
      Eigen::Map<Vec>(ydot + ov + D * s.j) -= out.force;
      if (friction_) Eigen::Map<Spin>(ydot + ow + kS * s.j) += out.torque_j;
    }
  }
  return kRhsOk;
}

template <int D>
void DemSystem<D>::compute_packing_fractions(const double* y) {
  // E22: self term (d = 0) plus the part of every neighbour inside the test region of radius R_i
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    const double a = bed_.radius[mobile_grain_[k]];
    phi_[k] = models::test_region_overlap(D, test_radius_[k], a, 0.0);
  }
  for (const PhiPair& p : phi_pairs_) {
    const double d = (position(p.i, p.gi, y) - position(p.j, p.gj, y) + p.shift).norm();
    if (p.i >= 0) phi_[p.i] += models::test_region_overlap(D, test_radius_[p.i], bed_.radius[p.gj], d);
    if (p.j >= 0) phi_[p.j] += models::test_region_overlap(D, test_radius_[p.j], bed_.radius[p.gi], d);
  }
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) phi_[k] /= models::test_region_size(D, test_radius_[k]);
}

// Per-grain terms and the conversion of forces and torques to accelerations (E4–E6, E20, gravity).
template <int D>
void DemSystem<D>::body_forces(double /*t*/, const double* y, double* ydot, TermMask mask) {
  const Eigen::Index nm = layout_.n_mobile;
  const Eigen::Index ox = layout_.x.offset, ov = layout_.v.offset, ow = layout_.w.offset;
  if (mask & kTermKinematics) std::copy(y + ov, y + ov + D * nm, ydot + ox);  // E4
  const bool gravity = mask & kTermGravity;
  const bool linear = drag_ && (mask & kTermDragLinear);
  const bool forcing = flow_ && (mask & kTermFluidForcing);
  const bool quadratic = drag_ && physics_.dim == 3 && (mask & kTermDragQuadratic);
  const bool rotational = drag_rotational_ && (mask & kTermDragRotational);
  if (flow_ && (forcing || quadratic)) compute_packing_fractions(y);
  const double g = physics_.grains.gravity;
  for (Eigen::Index k = 0; k < nm; ++k) {
    Eigen::Map<Vec> f(ydot + ov + D * k);
    const Eigen::Map<const Vec> v(y + ov + D * k);
    if (gravity) f[kUp] -= mass_[k] * g;
    // E20: F_f = B1 w + B2|w|w with w = v_f0 f(φ) r̂_f − v, split into −B1 v, B1 v_f0 f r̂_f and B2|w|w
    if (drag_) {
      const Vec fluid = flow_ ? Vec(flow_speed_ * models::flow_profile(D, physics_.fluid, phi_[k]) * flow_dir_)
                              : Vec(Vec::Zero());
      if (linear) f -= drag_b1_[k] * v;
      if (forcing) f += drag_b1_[k] * fluid;
      if (quadratic) {
        const Vec w = fluid - v;
        f += drag_b2_[k] * w.norm() * w;
      }
    }
    f *= inv_mass_[k];
    if (friction_) {
      Eigen::Map<Spin> torque(ydot + ow + kS * k);
      if (rotational) torque -= drag_b3_[k] * Eigen::Map<const Spin>(y + ow + kS * k);  // E20b
      torque *= inv_inertia_[k];
    }
  }
}

template <int D>
int DemSystem<D>::rhs_terms(double t, const double* y, double* ydot, TermMask mask) {
  std::fill(ydot, ydot + layout_.size(), 0.0);
  if (stage_status(y) != kRhsOk) return kRhsRecoverable;
  const int status = contact_pass<false>(t, y, ydot, mask, 0.0, false, nullptr, true);
  if (status != kRhsOk) return status;
  body_forces(t, y, ydot, mask);
  double sum = 0.0;
  for (Eigen::Index k = layout_.v.offset; k < layout_.xi.end(); ++k) sum += ydot[k];
  return std::isfinite(sum) ? kRhsOk : kRhsFatal;
}

// a stage state that moved beyond skin/2 could miss pairs: ask the integrator for a shorter step
template <int D>
int DemSystem<D>::stage_status(const double* y) const {
  const double half_skin2 = 0.25 * options_.skin * options_.skin;
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k)
    if ((Eigen::Map<const Vec>(y + layout_.x.offset + D * k) - x_at_build_.col(k)).squaredNorm() > half_skin2)
      return kRhsRecoverable;
  return kRhsOk;
}

template <int D>
int DemSystem<D>::root_functions(double t, const double* y, double* g) {
  for (std::size_t k = 0; k < slots_.size(); ++k) g[k] = slot_overlap(static_cast<Eigen::Index>(k), t, y);
  return kRhsOk;
}

// ---- Jacobian -------------------------------------------------------------------------------------------

template <int D>
Eigen::Index DemSystem<D>::local_variable(const Slot& s, std::size_t k, int c) const {
  const bool second = (c >= kLocX + D && c < kLocV) || (c >= kLocV + D && c < kLocW) || (c >= kLocW + kS && c < kLocXi);
  const std::int32_t m = second ? (s.plate ? -1 : s.j) : s.i;
  if (c >= kLocXi) return friction_ ? layout_.xi.offset + D * static_cast<Eigen::Index>(k) + (c - kLocXi) : -1;
  if (m < 0) return -1;
  if (c < kLocV) return layout_.x.offset + D * m + (c - kLocX) % D;
  if (c < kLocW) return layout_.v.offset + D * m + (c - kLocV) % D;
  return friction_ ? layout_.w.offset + kS * m + (c - kLocW) % kS : -1;
}

template <int D>
Eigen::Index DemSystem<D>::local_row(const Slot& s, std::size_t k, int r) const {
  if (r >= kRowXi) return friction_ ? layout_.xi.offset + D * static_cast<Eigen::Index>(k) + (r - kRowXi) : -1;
  const bool second = r < kRowW ? r >= kRowV + D : r >= kRowW + kS;
  const std::int32_t m = second ? (s.plate ? -1 : s.j) : s.i;
  if (m < 0) return -1;
  if (r < kRowW) return layout_.v.offset + D * m + (r - kRowV) % D;
  return friction_ ? layout_.w.offset + kS * m + (r - kRowW) % kS : -1;
}

template <int D>
double DemSystem<D>::local_row_scale(const Slot& s, int r) const {
  if (r >= kRowXi) return 1.0;
  const bool second = r < kRowW ? r >= kRowV + D : r >= kRowW + kS;
  const std::int32_t m = second ? (s.plate ? -1 : s.j) : s.i;
  if (m < 0) return 0.0;  // no such row
  if (r < kRowW) return second ? -inv_mass_[m] : inv_mass_[m];
  return inv_inertia_[m];
}

template <int D>
template <class T, class Seed>
void DemSystem<D>::eval_slot(std::size_t k, const models::ContactContext<D>& ctx, const double* y, Seed seed,
                             models::SlotRates<D, T>& out) const {
  const Slot& s = slots_[k];
  Eigen::Matrix<T, kNLocal, 1> q;
  for (int c = 0; c < kNLocal; ++c) {
    const Eigen::Index g = local_variable(s, k, c);
    double value = 0.0;  // v, ω of fixed grains and the plate; ω, ζ without friction
    if (g >= 0) value = y[g];
    else if (c < kLocX + D) value = fixed_x_(c - kLocX, s.gi);  // fixed first grain
    else if (c < kLocV && !s.plate) value = fixed_x_(c - kLocX - D, s.gj);
    q[c] = T(value);
    seed(q[c], c, g);
  }
  using VecT = models::VecOf<D, T>;
  using SpinT = models::SpinOf<D, T>;
  const VecT x_i = q.template segment<D>(kLocX), x_j = q.template segment<D>(kLocX + D);
  const VecT v_i = q.template segment<D>(kLocV), v_j = q.template segment<D>(kLocV + D);
  const SpinT w_i = q.template segment<kS>(kLocW), w_j = q.template segment<kS>(kLocW + kS);
  VecT zeta = q.template segment<D>(kLocXi);
  models::slot_kernel<D, T, false>(s, ctx, x_i, x_j, v_i, v_j, w_i, w_j, zeta, out);
}

template <int D>
int DemSystem<D>::slot_branch(Eigen::Index k, double t, const double* y) const {
  models::SlotRates<D, double> out;
  eval_slot<double>(static_cast<std::size_t>(k), contact_context(t, kTermAll), y, [](double&, int, Eigen::Index) {},
                    out);
  if (!out.contact) return -1;
  return (out.slip ? 1 : 0) | (out.swept ? 2 : 0);
}

template <int D>
void DemSystem<D>::check_jacobian_mask(TermMask mask) const {
  if (flow_ && (mask & kTermFluidForcing))
    throw std::logic_error(
        "DemSystem: the fluid forcing term (kTermFluidForcing) has no Jacobian (it depends on x through the "
        "packing fraction phi_i); keep it in the explicit part");
}

template <int D>
const typename DemSystem<D>::JacobianCache& DemSystem<D>::jacobian_cache(TermMask mask) {
  for (const auto& c : jacobian_caches_)
    if (c->mask == mask && c->version == topology_version_) return *c;
  check_jacobian_mask(mask);
  // drop caches of an older topology
  jacobian_caches_.erase(std::remove_if(jacobian_caches_.begin(), jacobian_caches_.end(),
                                        [&](const auto& c) { return c->version != topology_version_; }),
                         jacobian_caches_.end());
  jacobian_caches_.push_back(std::make_unique<JacobianCache>());
  JacobianCache& jc = *jacobian_caches_.back();
  jc.mask = mask;
  jc.version = topology_version_;
  const Eigen::Index n = layout_.size(), nm = layout_.n_mobile;
  const Eigen::Index ox = layout_.x.offset, ov = layout_.v.offset;
  const bool quadratic = drag_ && D == 3 && (mask & kTermDragQuadratic);
  jc.contacts = (mask & (kTermNormalSpring | kTermNormalDashpot)) || (friction_ && (mask & kTermTangential));

  // (column, row) entries
  std::vector<std::pair<std::int64_t, std::int64_t>> e;
  e.reserve(static_cast<std::size_t>(n) * 2 + (jc.contacts ? slots_.size() * kNRows * kNLocal : 0));
  for (Eigen::Index k = 0; k < n; ++k) e.emplace_back(k, k);
  if (mask & kTermKinematics)
    for (Eigen::Index k = 0; k < D * nm; ++k) e.emplace_back(ov + k, ox + k);
  if (quadratic)
    for (Eigen::Index m = 0; m < nm; ++m)
      for (int a = 0; a < D; ++a)
        for (int b = 0; b < D; ++b) e.emplace_back(ov + D * m + b, ov + D * m + a);
  // every (row, column) a slot couples, with its index into slot_nz: (k·kNRows + r)·kNLocal + c
  auto for_each_slot_entry = [&](auto&& f) {
    for (std::size_t k = 0; k < slots_.size(); ++k)
      for (int c = 0; c < kNLocal; ++c) {
        const Eigen::Index col = local_variable(slots_[k], k, c);
        if (col < 0) continue;
        for (int r = 0; r < kNRows; ++r) {
          const Eigen::Index row = local_row(slots_[k], k, r);
          if (row < 0) continue;
          f(row, col, (k * kNRows + static_cast<std::size_t>(r)) * kNLocal + static_cast<std::size_t>(c));
        }
      }
  };
  if (jc.contacts)
    for_each_slot_entry([&](Eigen::Index row, Eigen::Index col, std::size_t) { e.emplace_back(col, row); });
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  CscPattern& p = jc.pattern;
  p.n = n;
  p.col_ptr.assign(static_cast<std::size_t>(n) + 1, 0);
  p.row_idx.resize(e.size());
  for (std::size_t q = 0; q < e.size(); ++q) {
    ++p.col_ptr[static_cast<std::size_t>(e[q].first) + 1];
    p.row_idx[q] = e[q].second;
  }
  for (Eigen::Index k = 0; k < n; ++k) p.col_ptr[k + 1] += p.col_ptr[k];
  auto nz = [&](Eigen::Index row, Eigen::Index col) -> std::int64_t {
    const auto first = p.row_idx.begin() + p.col_ptr[col], last = p.row_idx.begin() + p.col_ptr[col + 1];
    const auto it = std::lower_bound(first, last, static_cast<std::int64_t>(row));
    return (it != last && *it == row) ? static_cast<std::int64_t>(it - p.row_idx.begin()) : -1;
  };

  // maps
  if (mask & kTermKinematics) {
    jc.kin_nz.resize(static_cast<std::size_t>(D * nm));
    for (Eigen::Index k = 0; k < D * nm; ++k) jc.kin_nz[k] = nz(ox + k, ov + k);
  }
  jc.vblock_nz.assign(static_cast<std::size_t>(D * D * nm), -1);
  for (Eigen::Index m = 0; m < nm; ++m)
    for (int b = 0; b < D; ++b)
      for (int a = 0; a < D; ++a)
        jc.vblock_nz[D * D * m + D * b + a] = nz(ov + D * m + a, ov + D * m + b);
  if (friction_) {
    jc.wdiag_nz.resize(static_cast<std::size_t>(kS * nm));
    for (Eigen::Index k = 0; k < kS * nm; ++k) jc.wdiag_nz[k] = nz(layout_.w.offset + k, layout_.w.offset + k);
  }
  if (jc.contacts) {
    jc.slot_nz.assign(slots_.size() * kNRows * kNLocal, -1);
    for_each_slot_entry([&](Eigen::Index row, Eigen::Index col, std::size_t q) { jc.slot_nz[q] = nz(row, col); });
  }
  return jc;
}

template <int D>
const CscPattern& DemSystem<D>::jacobian_pattern(TermMask mask) {
  return jacobian_cache(mask).pattern;
}

// quadratic drag (E20): ∂(B2|w|w)/∂v = −B2(|w| I + w wᵀ/|w|), w = v_f0 f(φ) r̂_f − v (φ held fixed)
template <int D>
static Eigen::Matrix<double, D, D> quadratic_drag_block(double b2, const Eigen::Matrix<double, D, 1>& w) {
  const double wn = w.norm();
  if (wn == 0.0) return Eigen::Matrix<double, D, D>::Zero();
  return -b2 * (wn * Eigen::Matrix<double, D, D>::Identity() + w * w.transpose() / wn);
}

template <int D>
int DemSystem<D>::jacobian_values(double t, const double* y, TermMask mask, double* values) {
  try {
    const JacobianCache& jc = jacobian_cache(mask);
    std::fill(values, values + jc.pattern.nnz(), 0.0);
    if (stage_status(y) != kRhsOk) return kRhsRecoverable;
    const Eigen::Index nm = layout_.n_mobile, ov = layout_.v.offset;
    if (mask & kTermKinematics)
      for (std::size_t k = 0; k < jc.kin_nz.size(); ++k) values[jc.kin_nz[k]] += 1.0;  // E4
    const bool linear = drag_ && (mask & kTermDragLinear);
    const bool quadratic = drag_ && D == 3 && (mask & kTermDragQuadratic);
    if (quadratic && flow_) compute_packing_fractions(y);
    for (Eigen::Index m = 0; m < nm; ++m) {
      Eigen::Matrix<double, D, D> b = Eigen::Matrix<double, D, D>::Zero();
      if (linear) b.diagonal().setConstant(-drag_b1_[m]);
      if (quadratic) {
        const Vec fluid = flow_ ? Vec(flow_speed_ * models::flow_profile(D, physics_.fluid, phi_[m]) * flow_dir_)
                                : Vec(Vec::Zero());
        b += quadratic_drag_block<D>(drag_b2_[m], Vec(fluid - Eigen::Map<const Vec>(y + ov + D * m)));
      }
      b *= inv_mass_[m];
      for (int bb = 0; bb < D; ++bb)
        for (int a = 0; a < D; ++a) {
          const std::int64_t q = jc.vblock_nz[D * D * m + D * bb + a];
          if (b(a, bb) != 0.0 && q >= 0) values[q] += b(a, bb);
        }
      if (drag_rotational_ && (mask & kTermDragRotational))  // E20b: ∂(−B3 ω/I)/∂ω
        for (int a = 0; a < kS; ++a) values[jc.wdiag_nz[kS * m + a]] -= drag_b3_[m] * inv_inertia_[m];
    }
    if (jc.contacts) {
      using Ad = Eigen::AutoDiffScalar<Eigen::Matrix<double, kNLocal, 1>>;
      const models::ContactContext<D> ctx = contact_context(t, mask);
      models::SlotRates<D, Ad> out;
      auto seed = [](Ad& q, int c, Eigen::Index g) {
        q.derivatives().setZero();
        if (g >= 0) q.derivatives()[c] = 1.0;
      };
      for (std::size_t k = 0; k < slots_.size(); ++k) {
        eval_slot<Ad>(k, ctx, y, seed, out);
        if (!out.contact) continue;
        if (out.delta > options_.overlap_limit) return kRhsRecoverable;
        const Slot& s = slots_[k];
        const bool tangential = ctx.tangential && s.mu > 0.0;
        const std::int64_t* map = jc.slot_nz.data() + k * kNRows * kNLocal;
        auto put = [&](int r, const Ad& f) {
          const double scale = local_row_scale(s, r);
          for (int c = 0; c < kNLocal; ++c) {
            const std::int64_t q = map[r * kNLocal + c];
            if (q >= 0) values[q] += scale * f.derivatives()[c];
          }
        };
        for (int a = 0; a < D; ++a) {
          put(kRowV + a, out.force[a]);
          put(kRowV + D + a, out.force[a]);
          if (tangential) put(kRowXi + a, out.zeta_rate[a]);
        }
        if (tangential)
          for (int a = 0; a < kS; ++a) {
            put(kRowW + a, out.torque_i[a]);
            put(kRowW + kS + a, out.torque_j[a]);
          }
      }
    }
    double sum = 0.0;
    for (Eigen::Index q = 0; q < jc.pattern.nnz(); ++q) sum += values[q];
    return std::isfinite(sum) ? kRhsOk : kRhsFatal;
  } catch (...) {
    return kRhsFatal;
  }
}

template <int D>
int DemSystem<D>::jacobian_times(double t, const double* y, const double* v, TermMask mask, double* jv) {
  try {
    check_jacobian_mask(mask);
    std::fill(jv, jv + layout_.size(), 0.0);
    if (stage_status(y) != kRhsOk) return kRhsRecoverable;
    const Eigen::Index nm = layout_.n_mobile, ox = layout_.x.offset, ov = layout_.v.offset, ow = layout_.w.offset;
    if (mask & kTermKinematics) std::copy(v + ov, v + ov + D * nm, jv + ox);  // E4
    const bool contacts = (mask & (kTermNormalSpring | kTermNormalDashpot)) || (friction_ && (mask & kTermTangential));
    if (contacts) {
      // one AD direction: the derivative of the slot's rates along v
      using Ad = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;
      const models::ContactContext<D> ctx = contact_context(t, mask);
      models::SlotRates<D, Ad> out;
      auto seed = [v](Ad& q, int, Eigen::Index g) { q.derivatives()[0] = g >= 0 ? v[g] : 0.0; };
      for (std::size_t k = 0; k < slots_.size(); ++k) {
        eval_slot<Ad>(k, ctx, y, seed, out);
        if (!out.contact) continue;
        if (out.delta > options_.overlap_limit) return kRhsRecoverable;
        const Slot& s = slots_[k];
        const bool tangential = ctx.tangential && s.mu > 0.0;
        for (int a = 0; a < D; ++a) {
          if (s.i >= 0) jv[ov + D * s.i + a] += out.force[a].derivatives()[0];
          if (s.j >= 0) jv[ov + D * s.j + a] -= out.force[a].derivatives()[0];
          if (tangential) jv[layout_.xi.offset + D * static_cast<Eigen::Index>(k) + a] = out.zeta_rate[a].derivatives()[0];
        }
        if (tangential)
          for (int a = 0; a < kS; ++a) {
            if (s.i >= 0) jv[ow + kS * s.i + a] += out.torque_i[a].derivatives()[0];
            if (s.j >= 0) jv[ow + kS * s.j + a] += out.torque_j[a].derivatives()[0];
          }
      }
    }
    // per grain: 1/m, 1/I scaling of the contact part, then the drag
    const bool linear = drag_ && (mask & kTermDragLinear);
    const bool quadratic = drag_ && D == 3 && (mask & kTermDragQuadratic);
    if (quadratic && flow_) compute_packing_fractions(y);
    for (Eigen::Index m = 0; m < nm; ++m) {
      Eigen::Map<Vec> jf(jv + ov + D * m);
      const Eigen::Map<const Vec> dv(v + ov + D * m);
      if (linear) jf -= drag_b1_[m] * dv;
      if (quadratic) {
        const Vec fluid = flow_ ? Vec(flow_speed_ * models::flow_profile(D, physics_.fluid, phi_[m]) * flow_dir_)
                                : Vec(Vec::Zero());
        jf += quadratic_drag_block<D>(drag_b2_[m], Vec(fluid - Eigen::Map<const Vec>(y + ov + D * m))) * dv;
      }
      jf *= inv_mass_[m];
      if (friction_) {
        Eigen::Map<Spin> jw(jv + ow + kS * m);
        if (drag_rotational_ && (mask & kTermDragRotational)) jw -= drag_b3_[m] * Eigen::Map<const Spin>(v + ow + kS * m);
        jw *= inv_inertia_[m];
      }
    }
    double sum = 0.0;
    for (Eigen::Index k = 0; k < layout_.size(); ++k) sum += jv[k];
    return std::isfinite(sum) ? kRhsOk : kRhsFatal;
  } catch (...) {
    return kRhsFatal;
  }
}

template <int D>
int DemSystem<D>::advance_history_and_forces(double t, double dt, double* y, double* ydot, bool discrete) {
  // Verlet reads only the v and w blocks of ydot (the kicks): skip zeroing and filling the others
  std::fill(ydot + layout_.v.offset, ydot + layout_.w.end(), 0.0);
  const TermMask mask = kTermAll & ~kTermKinematics;
  const int status = contact_pass<true>(t, y, ydot, mask, dt, discrete, y + layout_.xi.offset, false);
  if (status != kRhsOk) return status;
  body_forces(t, y, ydot, mask);
  return kRhsOk;
}

template <int D>
std::string DemSystem<D>::describe_component(Eigen::Index k) const {
  std::ostringstream os;
  auto grain = [&](Eigen::Index m) { os << "grain id " << bed_.grain_id[mobile_grain_[m]]; };
  if (k < layout_.v.offset) grain(k / D), os << " x[" << k % D << "]";
  else if (k < layout_.w.offset) grain((k - layout_.v.offset) / D), os << " v[" << (k - layout_.v.offset) % D << "]";
  else if (k < layout_.xi.offset) grain((k - layout_.w.offset) / kS), os << " w[" << (k - layout_.w.offset) % kS << "]";
  else {
    const PairKey& key = slot_keys_[(k - layout_.xi.offset) / D];
    os << "contact (" << key.first << ", " << (key.is_plate() ? std::string("plate") : std::to_string(key.second))
       << ") xi[" << (k - layout_.xi.offset) % D << "]";
  }
  return os.str();
}

template <int D>
Bed DemSystem<D>::bed_at(double t, const double* y) const {
  Bed bed = bed_;
  bed.time = t;
  bed.x = fixed_x_;
  bed.v.setZero(D, bed_.n_grains());
  bed.w.setZero(kS, bed_.n_grains());
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    for (int a = 0; a < D; ++a) {
      bed.x(a, g) = y[layout_.x.offset + D * k + a];
      bed.v(a, g) = y[layout_.v.offset + D * k + a];
    }
    if (friction_)
      for (int a = 0; a < kS; ++a) bed.w(a, g) = y[layout_.w.offset + kS * k + a];
  }
  // every slot with a nonzero ζ, so that a model rebuilt from this bed reproduces y exactly
  bed.contacts.keys.clear();
  bed.contacts.xi.resize(D, layout_.n_slots);
  Eigen::Index m = 0;
  for (Eigen::Index s = 0; s < layout_.n_slots && friction_; ++s) {
    const Eigen::Map<const Vec> z(y + layout_.xi.offset + D * s);
    if (z.isZero(0.0)) continue;
    bed.contacts.keys.push_back(slot_keys_[s]);
    bed.contacts.xi.col(m++) = z;
  }
  bed.contacts.xi.conservativeResize(D, m);
  return bed;
}

template <int D>
bool DemSystem<D>::at_rest(double t, const double* y, double tol) {
  BedDiagnostics d;
  motion_extremes(t, y, d);
  return d.max_force < tol && d.max_torque < tol && d.max_speed < tol && d.max_spin < tol;
}

// largest |F|, |T|, |v|, |ω| and the kinetic energy, from a fresh rhs evaluation (SPEC §8.0, §11)
template <int D>
void DemSystem<D>::motion_extremes(double t, const double* y, BedDiagnostics& d) {
  scratch_.assign(static_cast<std::size_t>(layout_.size()), 0.0);
  contact_pass<false>(t, y, scratch_.data(), kTermAll, 0.0, false, nullptr, false);
  body_forces(t, y, scratch_.data(), kTermAll);
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    const Eigen::Map<const Vec> v(y + layout_.v.offset + D * k), a(scratch_.data() + layout_.v.offset + D * k);
    d.kinetic_energy += 0.5 * mass_[k] * v.squaredNorm();
    d.max_speed = std::max(d.max_speed, v.norm());
    d.max_force = std::max(d.max_force, mass_[k] * a.norm());
    if (friction_) {
      const Eigen::Map<const Spin> w(y + layout_.w.offset + kS * k), al(scratch_.data() + layout_.w.offset + kS * k);
      d.kinetic_energy += 0.5 / inv_inertia_[k] * w.squaredNorm();
      d.max_spin = std::max(d.max_spin, w.norm());
      d.max_torque = std::max(d.max_torque, al.norm() / inv_inertia_[k]);
    }
  }
}

template <int D>
Eigen::Index DemSystem<D>::active_contacts(double t, const double* y) const {
  Eigen::Index n = 0;
  for (Eigen::Index s = 0; s < layout_.n_slots; ++s) n += slot_overlap(s, t, y) > 0.0 ? 1 : 0;
  return n;
}

template <int D>
BedDiagnostics DemSystem<D>::diagnostics(double t, const double* y, double rest_tolerance) {
  BedDiagnostics d;
  d.n_grains = bed_.n_grains();
  d.n_mobile = layout_.n_mobile;
  d.n_fixed = d.n_grains - d.n_mobile;
  d.n_slots = layout_.n_slots;
  motion_extremes(t, y, d);  // leaves ydot in scratch_

  // the grains farthest from S(tol): the largest of |F|/tol, |T|/tol, |v|/tol, |ω|/tol per grain
  std::vector<BedDiagnostics::Blocker> worst;
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    BedDiagnostics::Blocker b{bed_.grain_id[mobile_grain_[k]], "", 0.0};
    auto consider = [&](const char* what, double value) {
      if (value >= rest_tolerance && value > b.value) b.quantity = what, b.value = value;
    };
    consider("|v|", Eigen::Map<const Vec>(y + layout_.v.offset + D * k).norm());
    consider("|F|", mass_[k] * Eigen::Map<const Vec>(scratch_.data() + layout_.v.offset + D * k).norm());
    if (friction_) {
      consider("|w|", Eigen::Map<const Spin>(y + layout_.w.offset + kS * k).norm());
      consider("|T|", Eigen::Map<const Spin>(scratch_.data() + layout_.w.offset + kS * k).norm() / inv_inertia_[k]);
    }
    if (b.value > 0.0) worst.push_back(b);
  }
  const std::size_t n_worst = std::min<std::size_t>(5, worst.size());
  std::partial_sort(worst.begin(), worst.begin() + static_cast<std::ptrdiff_t>(n_worst), worst.end(),
                    [](const auto& a, const auto& b) { return a.value > b.value; });
  d.blockers.assign(worst.begin(), worst.begin() + static_cast<std::ptrdiff_t>(n_worst));

  const double k_n = physics_.contact.stiffness, k_t = physics_.contact.tangential_stiffness;
  models::ContactContext<D> ctx = contact_context(t, kTermAll);
  ctx.sweep = false;  // zeta_rate is then the raw slip u of E12
  std::vector<int> n_contacts_of(static_cast<std::size_t>(layout_.n_mobile), 0);
  std::vector<Vec> normal_of(static_cast<std::size_t>(layout_.n_mobile), Vec::Zero());
  models::SlotGeometry<D, double> g;
  models::SlotRates<D, double> out;
  for (Eigen::Index s = 0; s < layout_.n_slots; ++s) {
    const Slot& sl = slots_[s];
    const Vec x_i = position(sl.i, sl.gi, y);
    models::slot_geometry<D, double>(sl, ctx, x_i, sl.plate ? x_i : position(sl.j, sl.gj, y), g);
    if (!g.contact) continue;
    (sl.plate ? d.n_plate_contacts : d.n_contacts) += 1;
    d.max_overlap = std::max(d.max_overlap, g.delta_value);
    d.elastic_energy += 0.5 * k_n * g.delta_value * g.delta_value;
    for (const std::int32_t m : {sl.i, sl.j})  // j = −1 for the plate and fixed grains
      if (m >= 0) ++n_contacts_of[m], normal_of[m] = g.n;
    if (friction_) {
      const Eigen::Map<const Vec> z(y + layout_.xi.offset + D * s);
      const Vec z_t = z - z.dot(g.n) * g.n;
      d.elastic_energy += 0.5 * k_t * z_t.squaredNorm();
      if (sl.mu > 0.0) {
        eval_slot<double>(static_cast<std::size_t>(s), ctx, y, [](double&, int, Eigen::Index) {}, out);
        d.max_slip_speed = std::max(d.max_slip_speed, out.zeta_rate.norm());
        if (k_t * z_t.norm() >= sl.mu * k_n * g.delta_value * (1.0 - 1e-12)) ++d.n_at_cap;  // E11 cap
      }
    }
  }
  if constexpr (D == 3)  // in 2D ω is normal to the plane, so ω·n = 0 for every contact
    if (friction_)
      for (Eigen::Index k = 0; k < layout_.n_mobile; ++k)
        if (n_contacts_of[k] == 1 &&
            std::abs(Eigen::Map<const Spin>(y + layout_.w.offset + kS * k).dot(normal_of[k])) >= rest_tolerance)
          ++d.n_single_contact_spinners;
  const Bed bed = bed_at(t, y);
  d.bed_height = probe_bed_height(bed, physics_.box_length);
  double grains = 0.0;
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g)
    grains += D == 2 ? M_PI * bed.radius[g] * bed.radius[g] : 4.0 / 3.0 * M_PI * std::pow(bed.radius[g], 3);
  const double base = D == 2 ? physics_.box_length : physics_.box_length * physics_.box_length;
  d.packing_fraction = d.bed_height > 0 ? grains / (base * d.bed_height) : 0.0;
  return d;
}

double probe_bed_height(const Bed& bed, double box_length, std::vector<Eigen::Index>* surface, double probe_radius) {
  const int dim = bed.dim, up = dim - 1;
  const Eigen::Index n_b = std::max<Eigen::Index>(1, std::llround(box_length / probe_radius));
  const double width = box_length / static_cast<double>(n_b);
  const Eigen::Index n_bins = dim == 2 ? n_b : n_b * n_b;
  double sum = 0.0;
  std::vector<Eigen::Index> hit;
  for (Eigen::Index b = 0; b < n_bins; ++b) {
    const double p[2] = {(static_cast<double>(b % n_b) + 0.5) * width, (static_cast<double>(b / n_b) + 0.5) * width};
    double z_hit = -std::numeric_limits<double>::infinity();
    Eigen::Index best = -1;
    for (Eigen::Index j = 0; j < bed.n_grains(); ++j) {
      double d2 = 0.0;
      for (int a = 0; a < dim - 1; ++a) {
        double d = p[a] - bed.x(a, j);
        d += minimum_image_shift(d, box_length);
        d2 += d * d;
      }
      const double reach = bed.radius[j] + probe_radius;
      if (d2 >= reach * reach) continue;
      const double z = bed.x(up, j) + std::sqrt(reach * reach - d2);  // E32
      if (z > z_hit) z_hit = z, best = j;
    }
    if (best < 0) continue;
    sum += z_hit - probe_radius;
    if (surface && !bed.fixed[best]) hit.push_back(best);
  }
  if (surface) {
    std::sort(hit.begin(), hit.end());
    hit.erase(std::unique(hit.begin(), hit.end()), hit.end());
    *surface = hit;
  }
  return sum / static_cast<double>(n_bins);
}

std::unique_ptr<DemModel> DemModel::create(const PhysicsParams& physics, const Bed& bed, const ModelOptions& options) {
  if (physics.dim == 2) return std::make_unique<DemSystem<2>>(physics, bed, options);
  if (physics.dim == 3) return std::make_unique<DemSystem<3>>(physics, bed, options);
  throw ConfigError(error_message("key 'scene.dim' = ", physics.dim, ": must be 2 or 3"));
}

template class DemSystem<2>;
template class DemSystem<3>;

}  // namespace dem
