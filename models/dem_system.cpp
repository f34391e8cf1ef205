// dem_system.cpp — DemSystem<D>: construction, the slot table and its rebuild, E14 deletion, the bed at (t, y) and
// the factory. The rhs is in dem_rhs.cpp, the Jacobian in dem_jacobian.cpp, diagnostics in dem_diagnostics.cpp.
#include "dem_system.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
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
  held_.assign(bed.fixed.begin(), bed.fixed.end());
  frozen_.assign(static_cast<std::size_t>(n), 0);
  flying_.assign(static_cast<std::size_t>(n), 0);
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
  double lightest = std::numeric_limits<double>::infinity();
  for (Eigen::Index g = 0; g < n; ++g) lightest = std::min(lightest, bed.mass[g]);
  collision_time_ = M_PI * std::sqrt(0.5 * lightest / c.stiffness);  // t_c,ij = π√(m_ij/K) (E10), m_ij = m/2

  if (physics.external_force.active()) {  // P8 (E5): one mobile grain, named by its global id
    const ExternalForce& e = physics.external_force;
    for (Eigen::Index g = 0; g < n; ++g)
      if (bed.grain_id[g] == e.grain_id && !bed.fixed[g]) external_grain_ = static_cast<std::int32_t>(g);
    if (external_grain_ < 0)
      throw ConfigError(error_message("external force on grain id ", e.grain_id, ": no mobile grain has that id"));
    for (int a = 0; a < D; ++a) external_force_[a] = e.magnitude * e.direction[a];
  }
  flow_profile_ = models::FlowProfile(D, physics.fluid);
  index_mobile_grains();

  build_slots(bed.x);
  initial_state_ = state_of(bed, bed.contacts);
}

template <int D>
std::vector<double> DemSystem<D>::state_of(const Bed& bed, const ContactHistory& history) const {
  std::vector<double> state(static_cast<std::size_t>(layout_.size()), 0.0);
  double* y = state.data();
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    for (int a = 0; a < D; ++a) {
      y[layout_.x.offset + D * k + a] = bed.x(a, g);
      y[layout_.v.offset + D * k + a] = bed.v(a, g);
    }
    if (friction_)
      for (int a = 0; a < kS; ++a) y[layout_.w.offset + kS * k + a] = bed.w.rows() == kS ? bed.w(a, g) : 0.0;
  }
  if (friction_) {
    const Eigen::MatrixXd xi = remap_history(history, slot_keys_, D);
    for (Eigen::Index s = 0; s < layout_.n_slots; ++s)
      for (int a = 0; a < D; ++a) y[layout_.xi.offset + D * s + a] = xi(a, s);
  }
  return state;
}

template <int D>
void DemSystem<D>::index_mobile_grains() {
  const Eigen::Index n = bed_.n_grains();
  state_index_.assign(static_cast<std::size_t>(n), -1);
  mobile_grain_.clear();
  for (Eigen::Index g = 0; g < n; ++g)
    if (!held_[g]) {
      state_index_[g] = static_cast<std::int32_t>(mobile_grain_.size());
      mobile_grain_.push_back(static_cast<std::int32_t>(g));
    }
  const Eigen::Index nm = static_cast<Eigen::Index>(mobile_grain_.size());
  external_index_ = external_grain_ >= 0 ? state_index_[external_grain_] : -1;
  mass_.resize(nm), inv_mass_.resize(nm), inv_inertia_.resize(nm), drag_b1_.resize(nm), drag_b2_.resize(nm);
  drag_b3_.resize(nm);
  test_radius_.resize(nm);
  for (Eigen::Index k = 0; k < nm; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    mass_[k] = bed_.mass[g];
    inv_mass_[k] = 1.0 / bed_.mass[g];
    inv_inertia_[k] = 1.0 / bed_.inertia[g];
    drag_b1_[k] = physics_.drag_linear(2.0 * bed_.radius[g]);
    drag_b2_[k] = physics_.drag_quadratic(2.0 * bed_.radius[g]);
    drag_b3_[k] = physics_.drag_rotational(2.0 * bed_.radius[g]);
    test_radius_[k] = bed_.radius[g] + a_large_;  // R_i = (σ_i + σ_l)/2 (E22)
  }
  phi_.assign(static_cast<std::size_t>(nm), 0.0);
  phi_self_.resize(static_cast<std::size_t>(nm));
  for (Eigen::Index k = 0; k < nm; ++k)
    phi_self_[k] = models::test_region_overlap(D, test_radius_[k], bed_.radius[mobile_grain_[k]], 0.0);
  // the rows of the lane kernels (phi_simd.hpp, contact_simd.hpp): 0..n_mobile−1 the mobile grains, then the
  // held ones at their fixed x with v = ω = 0
  row_.assign(state_index_.begin(), state_index_.end());
  row_x_.assign(static_cast<std::size_t>(D * n), 0.0);
  row_v_.assign(static_cast<std::size_t>(D * n), 0.0);
  row_w_.assign(friction_ ? static_cast<std::size_t>(kS * n) : 0, 0.0);
  Eigen::Index n_held = 0;
  for (Eigen::Index g = 0; g < n; ++g)
    if (row_[g] < 0) {
      row_[g] = static_cast<std::int32_t>(nm + n_held);
      for (int c = 0; c < D; ++c) row_x_[D * (nm + n_held) + c] = fixed_x_(c, g);
      ++n_held;
    }
}

template <int D>
Eigen::MatrixXd DemSystem<D>::all_positions(const double* y) const {
  Eigen::MatrixXd x = fixed_x_;
  for (std::size_t k = 0; k < mobile_grain_.size(); ++k)
    for (int a = 0; a < D; ++a) x(a, mobile_grain_[k]) = y[layout_.x.offset + D * k + a];
  return x;
}

template <int D>
std::vector<NeighborPair> DemSystem<D>::neighbor_pairs(const Eigen::MatrixXd& x_all,
                                                       const std::vector<std::uint8_t>& held) const {
  NeighborQuery q;
  q.dim = D;
  q.box_length = physics_.box_length;
  q.skin = options_.skin;
  q.extra = flow_ ? a_large_ : 0.0;  // the φ test region reaches a_i + a_l + a_j (E22)
  std::vector<NeighborPair> pairs = find_neighbor_pairs(q, x_all, bed_.radius, held);
  // E22 sums each grain's φ terms in table order: in the cell list's order, a grain's neighbours come by cell,
  // which depends on where the cells were when the list was built, so φ — and the fluid forcing of a flow run —
  // would depend on the rebuild times by roundoff (seen: 1e-19 in v after 4000 time units, and a resumed run, which
  // builds its list afresh, was no longer bitwise). In grain order the sums do not depend on when the list was built.
  std::sort(pairs.begin(), pairs.end(), [](const NeighborPair& a, const NeighborPair& b) {
    return std::minmax(a.i, a.j) < std::minmax(b.i, b.j);
  });
  return pairs;
}

template <int D>
void DemSystem<D>::build_slots(const Eigen::MatrixXd& x_all) {
  search_valid_ = false;  // (x_at_build_ is now x_all's: the kept search no longer matches it)
  ++n_searches_;
  build_slots(x_all, neighbor_pairs(x_all, held_));
}

template <int D>
void DemSystem<D>::build_slots(const Eigen::MatrixXd& x_all, const std::vector<NeighborPair>& pairs) {
  const ContactParams& c = physics_.contact;
  auto reduced_mass = [&](Eigen::Index gi, Eigen::Index gj) {
    if (bed_.fixed[gi] && !c.fixed_real_mass) return bed_.mass[gj];
    if (bed_.fixed[gj] && !c.fixed_real_mass) return bed_.mass[gi];
    return bed_.mass[gi] * bed_.mass[gj] / (bed_.mass[gi] + bed_.mass[gj]);
  };
  slots_.clear();
  phi_table_.clear();
  for (const NeighborPair& p : pairs) {
    Eigen::Index gi = p.i, gj = p.j;
    if (held_[gi] && held_[gj]) continue;  // (pairs found for a smaller held set: rebuild())
    Vec shift = p.shift.template head<D>();
    if (flow_) {  // every pair within a_i + a_j + a_l + skin is a φ pair (E22); R = a + a_l
      const double ai = bed_.radius[gi], aj = bed_.radius[gj];
      phi_table_.add(row_[gi], row_[gj], shift.data(), ai + a_large_, aj, aj + a_large_, ai);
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
  pair_table_.n_mobile = static_cast<std::int32_t>(mobile_grain_.size());
  other_slots_.clear();
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    const Slot& s = slots_[k];
    const auto index = static_cast<std::int32_t>(k);
    if (s.plate) {
      pair_table_.others.push_back(index);
      other_slots_.push_back(s);
      continue;
    }
    pair_table_.add(index, row_[s.gi], row_[s.gj], s.shift.data(), s.sigma2, s.sigma, s.a_i, s.a_j, s.arm_i,
                    s.arm_j, s.dashpot);
    pair_table_.held = pair_table_.held || s.i < 0 || s.j < 0;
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

namespace {
/// The union of two contact histories with disjoint keys, each sorted by key: a merge.
ContactHistory merged(const ContactHistory& a, const ContactHistory& b, int dim) {
  if (b.size() == 0) return a;
  if (a.size() == 0) return b;
  ContactHistory m;
  m.keys.reserve(static_cast<std::size_t>(a.size() + b.size()));
  m.xi.resize(dim, a.size() + b.size());
  Eigen::Index i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    const bool from_a = j >= b.size() || (i < a.size() && a.keys[i] < b.keys[j]);
    const ContactHistory& h = from_a ? a : b;
    Eigen::Index& k = from_a ? i : j;
    m.xi.col(m.size()) = h.xi.col(k);
    m.keys.push_back(h.keys[k++]);
  }
  return m;
}
}  // namespace

// Freezing (integrator.freeze_speed = v_q > 0; MODEL.md §11), at rebuilds only, so y is fixed between them:
//  - classification, at the first rebuild after set_freeze_speed() and then every kClassifyEvery collision times
//    t_c (doubling up to 32× while a classification changes ≤ 1% of the grains): with every grain back in the
//    state, a grain is quiet if |v|, |F|/m·t_c, a|ω| and a|T|/I·t_c are all ≤ v_q (it cannot reach v_q within a
//    collision time); quiet grains with no grain that is not quiet within kBufferLayers neighbour layers
//    (neighbours: within the skin) are frozen: held at their positions with v = ω = 0, like basal grains (with
//    their true masses in E10); the ζ of two frozen (or frozen and basal, or frozen and plate) grains in contact
//    is kept aside (parked_);
//  - thawing, at every rebuild: a frozen grain within the skin of a grain faster than v_q (|v| or a|ω|) goes back
//    into the state; and a rebuild is due after any accepted step at which a grain next to a frozen one is
//    faster than v_q (boundary_woke()), so a disturbance reaches the frozen grains one step late at most;
//  - with v_q = 0 (the hand-over, or a checkpoint's bed) every grain is thawed at the next rebuild.
// What it costs: a frozen grain's own residual motion (≤ v_q) and the forces that change on it while its
// neighbours move slower than v_q; as v_q → 0 nothing is frozen. It is the integrator's error, charted against
// v_q in benchmarks/RESULTS.md ("Freezing quiet grains").
// Free flight (with freezing, where the drag is linear and the fluid at rest: 2D): a grain with no slot at all (no
// grain within a_i + a_j + skin, beyond the plate's reach) leaves the state too and moves by the exact solution
// (flight_state()); it comes back at the first rebuild that finds a neighbour. Rebuilds are due once a flying
// grain may have moved 0.4·skin, and stages beyond skin/2 are refused, as for the grains in the state. This is
// no approximation: only rounding differs.
// The neighbour search: rebuilds for freezing (classifications and thaws, most of them) keep the last search's pairs
// while no grain has moved kSearchReuse·0.4·skin since it, and build the slots from the search's positions, so that
// x_at_build_, hence the skin tests of rebuild() and stage_status(), measure from the search, as a Verlet list does.
// The settle after P1 rebuilt ~3e4 times for freezing and 179 times for displacement.
constexpr double kClassifyEvery = 20.0;  // [t_c]
// Grains within this many neighbour layers of a grain that is not quiet stay in the state: with one layer the settle
// after P1 woke frozen grains ~4e4 times (a rebuild each); two cost 52 s against 62 s, three and four the same.
constexpr int kBufferLayers = 2;
// (half the rebuild distance: a flying grain then has at least the other half left before its next rebuild)
constexpr double kSearchReuse = 0.5;

template <int D>
double DemSystem<D>::max_displacement2(const double* y) const {
  const double* const x = y + layout_.x.offset;
  if (simd_width() >= 4)  // (body_simd.hpp: the same maximum)
    return models::simd::max_displacement2_avx2<D>(x, x_at_build_.data(), layout_.n_mobile);
  double max_d2 = 0.0;
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k)
    max_d2 = std::max(max_d2, (Eigen::Map<const Vec>(x + D * k) - x_at_build_.col(k)).squaredNorm());
  return max_d2;
}

template <int D>
RebuildResult DemSystem<D>::rebuild(double t, std::vector<double>& y, bool force) {
  RebuildResult result;
  result.old_size = layout_.size();
  result.new_size = layout_.size();
  const double max_d2 = max_displacement2(y.data());
  const double trigger = kRebuildFraction * options_.skin;  // < skin/2, the stage limit (ode_system.hpp)
  const bool freezing = freeze_speed_ > 0 && !physics_.plate.active(t);
  const bool classify = freezing && (force || t >= next_classification_);
  const bool thaw_all = !freezing && n_frozen_ > 0;
  if (!force && max_d2 <= trigger * trigger && !classify && !thaw_all && t < flight_rebuild_at_ &&
      !(n_frozen_ > 0 && boundary_woke(y.data())))
    return result;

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
  if (!freezing && n_frozen_ == 0) {  // the mobile grains stay: x, v, w blocks keep their place
    build_slots(all_positions(y.data()));
    y.resize(static_cast<std::size_t>(layout_.size()));
    if (friction_) {
      const Eigen::MatrixXd xi = remap_history(old, slot_keys_, D);
      for (Eigen::Index s = 0; s < layout_.n_slots; ++s)
        for (int a = 0; a < D; ++a) y[layout_.xi.offset + D * s + a] = xi(a, s);
    }
    result.rebuilt = true;
    result.new_size = layout_.size();
    return result;
  }

  // freezing: the mobile set may change, so y is made afresh from the whole bed (flying grains at t)
  Bed now = bed_at(t, y.data());
  flight_rebuild_at_ = flight_refuse_after_ = std::numeric_limits<double>::infinity();
  now.contacts = merged(old, parked_, D);
  fixed_x_ = now.x;
  const Eigen::Index n = bed_.n_grains();
  std::vector<std::uint8_t> frozen(static_cast<std::size_t>(n), 0);
  // one neighbour search: the pairs of every grain but the basal ones, or the last one's (see "The neighbour
  // search" above); each build below takes its subset
  double moved2 = 0.0;  // the largest squared displacement since the search
  if (search_valid_)
    for (Eigen::Index g = 0; g < n; ++g) moved2 = std::max(moved2, (now.x.col(g) - x_search_.col(g)).squaredNorm());
  if (!search_valid_ || moved2 > kSearchReuse * kSearchReuse * trigger * trigger) {
    search_pairs_ = neighbor_pairs(now.x, bed_.fixed);
    ++n_searches_;
    x_search_ = now.x;
    search_valid_ = true;
    moved2 = 0.0;
  }
  if (classify) {
    frozen = quiet_grains(t, now, now.contacts);
    // back off while classifications change little (≤ 1% of the grains), from every kClassifyEvery t_c up to 32×
    Eigen::Index changed = 0;
    for (Eigen::Index g = 0; g < n; ++g) changed += frozen[g] != frozen_[g] ? 1 : 0;
    classify_every_ = 100 * changed <= n ? std::min(2.0 * classify_every_, 32.0 * kClassifyEvery) : kClassifyEvery;
    next_classification_ = t + classify_every_ * collision_time_;
  } else if (freezing) {
    frozen = frozen_;
  }
  auto moving = [&](Eigen::Index g) { return faster_than_freeze(g, now.v.col(g), now.w.col(g)); };
  for (;;) {  // build; thaw the frozen grains within the skin of a moving grain; again until none
    for (Eigen::Index g = 0; g < n; ++g) held_[g] = bed_.fixed[g] || frozen[g];
    index_mobile_grains();
    build_slots(x_search_, search_pairs_);
    bool thawed = false;
    for (const Slot& sl : slots_) {
      if (sl.plate) continue;
      if (frozen[sl.gi] && sl.j >= 0 && moving(sl.gj)) frozen[sl.gi] = 0, thawed = true;
      if (frozen[sl.gj] && sl.i >= 0 && moving(sl.gi)) frozen[sl.gj] = 0, thawed = true;
    }
    if (!thawed) break;
  }
  frozen_ = frozen;
  // free flight: the mobile grains without a slot (at least one grain stays in the state)
  flying_.assign(static_cast<std::size_t>(n), 0);
  if (free_flight_ && freezing) {
    std::vector<std::uint8_t> has_slot(static_cast<std::size_t>(n), 0);
    for (const Slot& sl : slots_) has_slot[sl.gi] = 1, has_slot[sl.plate ? sl.gi : sl.gj] = 1;
    Eigen::Index n_flying = 0;
    for (const std::int32_t g : mobile_grain_)
      if (!has_slot[g] && g != external_grain_) flying_[g] = 1, ++n_flying;
    if (n_flying == layout_.n_mobile && n_flying > 0) flying_[mobile_grain_[0]] = 0, --n_flying;
    if (n_flying > 0) {
      for (Eigen::Index g = 0; g < n; ++g) held_[g] = held_[g] || flying_[g];
      index_mobile_grains();
      build_slots(x_search_, search_pairs_);
      flight_x0_ = now.x, flight_v0_ = now.v, flight_w0_ = now.w;
      flight_t0_ = t;
      // |x(s) − x0| ≤ (|v_T| + |v0 − v_T|)·s (flight_state()): the first time a flying grain may be 0.4·skin away
      // from the search's position (it is up to √moved2 away now)
      double fastest = 0.0;
      for (Eigen::Index g = 0; g < n; ++g)
        if (flying_[g]) {
          const Vec v_terminal = terminal_velocity(g);
          fastest = std::max(fastest, std::abs(v_terminal[kUp]) + (flight_v0_.col(g) - v_terminal).norm());
        }
      if (fastest > 0) {
        flight_rebuild_at_ = t + (trigger - std::sqrt(moved2)) / fastest;
        flight_refuse_after_ = t + (0.5 * options_.skin - std::sqrt(moved2)) / fastest;
      }
    }
  }
  n_frozen_ = 0;
  for (Eigen::Index g = 0; g < n; ++g) n_frozen_ += (frozen_[g] || flying_[g]) ? 1 : 0;
  y = state_of(now, now.contacts);
  // what no slot holds: the touching pairs of two held grains
  parked_ = ContactHistory();
  parked_.xi.resize(D, now.contacts.size());
  for (Eigen::Index k = 0, s = 0; k < now.contacts.size(); ++k) {
    while (s < layout_.n_slots && slot_keys_[s] < now.contacts.keys[k]) ++s;
    if (s < layout_.n_slots && slot_keys_[s] == now.contacts.keys[k]) continue;
    parked_.xi.col(parked_.size()) = now.contacts.xi.col(k);
    parked_.keys.push_back(now.contacts.keys[k]);
  }
  parked_.xi.conservativeResize(D, parked_.size());
  boundary_.clear();
  for (const Slot& sl : slots_)
    if (!sl.plate && (sl.i < 0) != (sl.j < 0) && frozen_[sl.i < 0 ? sl.gi : sl.gj])
      boundary_.push_back(sl.i < 0 ? sl.j : sl.i);
  std::sort(boundary_.begin(), boundary_.end());
  boundary_.erase(std::unique(boundary_.begin(), boundary_.end()), boundary_.end());
  result.rebuilt = true;
  result.new_size = layout_.size();
  return result;
}

template <int D>
double DemSystem<D>::drag_time(Eigen::Index g) const {
  return bed_.mass[g] / physics_.drag_linear(2.0 * bed_.radius[g]);  // τ = m/B1 (E3, E20)
}

template <int D>
typename DemSystem<D>::Vec DemSystem<D>::terminal_velocity(Eigen::Index g) const {
  Vec v = Vec::Zero();
  v[kUp] = -physics_.grains.gravity * drag_time(g);  // v_T = −g′τ ẑ: gravity balanced by the linear drag
  return v;
}

template <int D>
double DemSystem<D>::max_grain_speed(double t, const double* y) const {
  double max2 = 0.0;
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k)
    max2 = std::max(max2, Eigen::Map<const Vec>(y + layout_.v.offset + D * k).squaredNorm());
  if (n_frozen_ > 0)
    for (Eigen::Index g = 0; g < bed_.n_grains(); ++g)
      if (flying_[g]) {
        Vec x, v;
        Spin w;
        flight_state(g, t, x, v, w);
        max2 = std::max(max2, v.squaredNorm());
      }
  return std::sqrt(max2);
}

template <int D>
void DemSystem<D>::flight_state(Eigen::Index g, double t, Vec& x, Vec& v, Spin& w) const {
  // m dv/dt = −B1 v − m g' ẑ: v = v_T + (v0 − v_T) e^{−s/τ}, x = x0 + v_T s + (v0 − v_T) τ (1 − e^{−s/τ}), τ = m/B1;
  // I dω/dt = −B3 ω (E20b, when on): ω = ω0 e^{−s/τ_r}, τ_r = I/B3
  const double s = t - flight_t0_, tau = drag_time(g);
  const Vec v_terminal = terminal_velocity(g);
  const Vec dv = flight_v0_.col(g) - v_terminal;
  v = v_terminal + dv * std::exp(-s / tau);
  x = flight_x0_.col(g) + v_terminal * s - dv * (tau * std::expm1(-s / tau));
  w = flight_w0_.col(g);
  if (drag_rotational_) w *= std::exp(-s * physics_.drag_rotational(2.0 * bed_.radius[g]) / bed_.inertia[g]);
}

template <int D>
std::vector<std::uint8_t> DemSystem<D>::quiet_grains(double t, const Bed& now, const ContactHistory& history) {
  const Eigen::Index n = bed_.n_grains();
  std::vector<std::uint8_t> frozen(static_cast<std::size_t>(n), 0);
  held_.assign(bed_.fixed.begin(), bed_.fixed.end());  // every grain but the basal ones in the state
  index_mobile_grains();
  build_slots(x_search_, search_pairs_);
  const std::vector<double> y = state_of(now, history);
  std::vector<double> ydot(y.size(), 0.0);
  if (rhs_terms(t, y.data(), ydot.data(), kTermAll) != kRhsOk) return frozen;
  const double vq = freeze_speed_, aq = freeze_speed_ / collision_time_;
  std::vector<std::uint8_t> near_motion(static_cast<std::size_t>(n), 0);
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    bool quiet = Eigen::Map<const Vec>(y.data() + layout_.v.offset + D * k).norm() <= vq &&
                 Eigen::Map<const Vec>(ydot.data() + layout_.v.offset + D * k).norm() <= aq;
    if (friction_)
      quiet = quiet && bed_.radius[g] * Eigen::Map<const Spin>(y.data() + layout_.w.offset + kS * k).norm() <= vq &&
              bed_.radius[g] * Eigen::Map<const Spin>(ydot.data() + layout_.w.offset + kS * k).norm() <= aq;
    if (!quiet) near_motion[g] = 1;
  }
  for (int layer = 0; layer < kBufferLayers; ++layer) {  // not frozen: the neighbours of moving grains, and theirs
    const std::vector<std::uint8_t> moving = near_motion;
    for (const Slot& sl : slots_)
      if (!sl.plate && sl.j >= 0) {
        if (moving[sl.gi]) near_motion[sl.gj] = 1;
        if (moving[sl.gj]) near_motion[sl.gi] = 1;
      }
  }
  Eigen::Index n_frozen = 0;
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) {
    const Eigen::Index g = mobile_grain_[k];
    frozen[g] = !near_motion[g] && g != external_grain_;
    n_frozen += frozen[g];
  }
  if (n_frozen == layout_.n_mobile && n_frozen > 0) frozen[mobile_grain_[0]] = 0;  // y is never empty
  return frozen;
}

template <int D>
bool DemSystem<D>::boundary_woke(const double* y) const {
  for (const std::int32_t k : boundary_) {
    const Spin w = friction_ ? Spin(Eigen::Map<const Spin>(y + layout_.w.offset + kS * k)) : Spin::Zero();
    if (faster_than_freeze(mobile_grain_[k], Eigen::Map<const Vec>(y + layout_.v.offset + D * k), w)) return true;
  }
  return false;
}

template <int D>
bool DemSystem<D>::faster_than_freeze(Eigen::Index g, const Vec& v, const Spin& w) const {
  return v.norm() > freeze_speed_ || (friction_ && bed_.radius[g] * w.norm() > freeze_speed_);
}

template <int D>
bool DemSystem<D>::set_freeze_speed(double speed) {
  if (!(speed >= 0)) throw ConfigError(error_message("key 'integrator.freeze_speed' = ", speed, ": must be >= 0"));
  const bool changed = speed != freeze_speed_;
  freeze_speed_ = speed;
  free_flight_ = speed > 0 && drag_ && !flow_ && D == 2;  // (3D has the quadratic drag: no closed form)
  next_classification_ = -std::numeric_limits<double>::infinity();
  classify_every_ = kClassifyEvery;
  return (speed > 0 && changed) || (speed == 0 && n_frozen_ > 0);
}

template <int D>
std::unique_ptr<DemSystem<D>> DemSystem<D>::thawed(double t, const double* y) const {
  return std::make_unique<DemSystem<D>>(physics_, bed_at(t, y), options_);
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
  if (n_frozen_ > 0)
    for (Eigen::Index g = 0; g < bed_.n_grains(); ++g)
      if (flying_[g]) {
        Vec x, v;
        Spin w;
        flight_state(g, t, x, v, w);
        bed.x.col(g) = x, bed.v.col(g) = v;
        if (friction_) bed.w.col(g) = w;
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
  if (parked_.size() > 0) bed.contacts = merged(bed.contacts, parked_, D);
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
