// dem_system.cpp — DemSystem<D>: construction, the slot table and its rebuild, E14 deletion, the bed at (t, y) and
// the factory. The rhs is in dem_rhs.cpp, the Jacobian in dem_jacobian.cpp, diagnostics in dem_diagnostics.cpp.
#include "dem_system.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "body_simd.hpp"
#include "contact_simd.hpp"
#include "errors.hpp"
#include "neighbor_list.hpp"
#include "simd_width.hpp"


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

  if (physics.external_force.active()) {  // P8 (E5): one mobile grain, named by its global id
    const ExternalForce& e = physics.external_force;
    for (Eigen::Index g = 0; g < n; ++g)
      if (bed.grain_id[g] == e.grain_id) external_index_ = state_index_[g];
    if (external_index_ < 0)
      throw ConfigError(error_message("external force on grain id ", e.grain_id, ": no mobile grain has that id"));
    for (int a = 0; a < D; ++a) external_force_[a] = e.magnitude * e.direction[a];
  }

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
  phi_self_.resize(static_cast<std::size_t>(nm));
  for (Eigen::Index k = 0; k < nm; ++k)
    phi_self_[k] = models::test_region_overlap(D, test_radius_[k], bed.radius[mobile_grain_[k]], 0.0);
  flow_profile_ = models::FlowProfile(D, physics.fluid);
  if (flow_) {  // the φ pairs' positions (phi_simd.hpp): rows 0..n_mobile−1 the mobile grains, then the fixed ones
    phi_row_.assign(state_index_.begin(), state_index_.end());
    phi_x_.assign(static_cast<std::size_t>(D * n), 0.0);
    Eigen::Index n_fixed = 0;
    for (Eigen::Index g = 0; g < n; ++g)
      if (phi_row_[g] < 0) {
        phi_row_[g] = static_cast<std::int32_t>(nm + n_fixed);
        for (int c = 0; c < D; ++c) phi_x_[D * (nm + n_fixed) + c] = fixed_x_(c, g);
        ++n_fixed;
      }
  }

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
  std::vector<NeighborPair> pairs = find_neighbor_pairs(q, x_all, bed_.radius, bed_.fixed);
  // E22 sums each grain's φ terms in table order: in the cell list's order, a grain's neighbours come by cell,
  // which depends on where the cells were when the list was built, so φ — and the fluid forcing of a flow run —
  // would depend on the rebuild times by roundoff (seen: 1e-19 in v after 4000 time units, and a resumed run, which
  // builds its list afresh, was no longer bitwise). In grain order the sums do not depend on when the list was built.
  std::sort(pairs.begin(), pairs.end(), [](const NeighborPair& a, const NeighborPair& b) {
    return std::minmax(a.i, a.j) < std::minmax(b.i, b.j);
  });

  auto reduced_mass = [&](Eigen::Index gi, Eigen::Index gj) {
    if (bed_.fixed[gi] && !c.fixed_real_mass) return bed_.mass[gj];
    if (bed_.fixed[gj] && !c.fixed_real_mass) return bed_.mass[gi];
    return bed_.mass[gi] * bed_.mass[gj] / (bed_.mass[gi] + bed_.mass[gj]);
  };
  slots_.clear();
  phi_table_.clear();
  for (const NeighborPair& p : pairs) {
    Eigen::Index gi = p.i, gj = p.j;
    Vec shift = p.shift.template head<D>();
    if (flow_) {  // every pair within a_i + a_j + a_l + skin is a φ pair (E22); R = a + a_l
      const double ai = bed_.radius[gi], aj = bed_.radius[gj];
      phi_table_.add(phi_row_[gi], phi_row_[gj], shift.data(), ai + a_large_, aj, aj + a_large_, ai);
    }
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
    s.sigma2 = sigma * sigma;
    s.arm_i = s.a_i / sigma, s.arm_j = s.a_j / sigma;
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
    s.sigma2 = s.a_i * s.a_i;
    s.dashpot = c.dashpot(bed_.mass[g]);
    s.mu = c.mu_wall();
    s.plate = true;
    slots_.push_back(s);
  }
  auto key_of = [&](const Slot& s) {
    return s.plate ? make_plate_key(bed_.grain_id[s.gi]) : make_grain_pair_key(bed_.grain_id[s.gi], bed_.grain_id[s.gj]);
  };
  // sorted by key (keys are unique): the keys computed once, an index sorted, the slots permuted
  std::vector<std::pair<PairKey, std::int32_t>> by_key(slots_.size());
  for (std::size_t k = 0; k < slots_.size(); ++k) by_key[k] = {key_of(slots_[k]), static_cast<std::int32_t>(k)};
  std::sort(by_key.begin(), by_key.end());
  std::vector<Slot> sorted(slots_.size());
  slot_keys_.resize(slots_.size());
  for (std::size_t k = 0; k < slots_.size(); ++k) sorted[k] = slots_[by_key[k].second], slot_keys_[k] = by_key[k].first;
  slots_.swap(sorted);
  pair_table_.clear();
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    const Slot& s = slots_[k];
    const auto index = static_cast<std::int32_t>(k);
    if (!s.plate && s.i >= 0 && s.j >= 0)
      pair_table_.add(index, s.i, s.j, s.shift.data(), s.sigma2, s.sigma, s.a_i, s.a_j, s.arm_i, s.arm_j, s.dashpot);
    else pair_table_.others.push_back(index);
  }
  pair_table_.pad();
  if (flow_) {
    phi_table_.pad();
    for (auto& t : phi_term_) t.assign(phi_table_.size() + models::simd::PhiTable<D>::kPad, 0.0);
  }
  pair_scratch_.assign(2 * (pair_table_.size() + models::simd::PairTable<D>::kPad), 0);
  touching_pairs_.reset(pair_table_.size() + models::simd::PairTable<D>::kPad);
  other_results_.reserve(pair_table_.others.size());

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
  if (simd_width() >= 4)  // (body_simd.hpp: the same maximum)
    max_d2 = models::simd::max_displacement2_avx2<D>(yx, x_at_build_.data(), layout_.n_mobile);
  else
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

std::unique_ptr<DemModel> DemModel::create(const PhysicsParams& physics, const Bed& bed, const ModelOptions& options) {
  if (physics.dim == 2) return std::make_unique<DemSystem<2>>(physics, bed, options);
  if (physics.dim == 3) return std::make_unique<DemSystem<3>>(physics, bed, options);
  throw ConfigError(error_message("key 'scene.dim' = ", physics.dim, ": must be 2 or 3"));
}

// Each models/dem_*.cpp instantiates the members it defines (the others are only declared there).
std::unique_ptr<DemModel> make_model(const SceneConfig& config, const Bed& bed) {
  ModelOptions options;
  options.skin = config.neighbor.skin;
  options.overlap_limit = config.run.overlap_limit;
  return DemModel::create(config.physics, bed, options);
}

template class DemSystem<2>;
template class DemSystem<3>;

}  // namespace dem
