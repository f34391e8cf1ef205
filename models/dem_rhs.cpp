// dem_rhs.cpp — DemSystem<D> right-hand side (E4–E26): the contact pass over the slots (contact_kernel.hpp),
// the per-grain body forces (gravity, drag E20, rotational drag E20b), the stage guard, the root functions, the
// fused Verlet history update (SecondOrderSystem) and the fresh force pass of the stopping test S(tol) (§8.0).
#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "body_simd.hpp"
#include "contact_simd.hpp"
#include "dem_system.hpp"
#include "fluid_drag.hpp"
#include "simd_width.hpp"

namespace dem {

namespace {
#define DEM_BODY_INLINE inline
#include "body_terms.inc"
#undef DEM_BODY_INLINE
}  // namespace

template <int D>
models::ContactContext<D> DemSystem<D>::contact_context(double t, TermMask mask) const {
  models::ContactContext<D> c;
  c.k_n = physics_.contact.stiffness;
  c.z_b = physics_.plate.height(t), c.v_b[kUp] = physics_.plate.velocity(t);
  c.weighted = physics_.contact.rolling_term == RollingTerm::Weighted;
  c.lammps = physics_.contact.convention == ContactConvention::Lammps;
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
  // the convention, and whether the model is the usual one (every contact term on, W weighted, E13a in the
  // Verlet update; always so in the Verlet pass with friction and the default options), are compile-time
  // constants of the loop, so that no variant pays for another's branches
  const bool usual = ctx.spring && ctx.dashpot && ctx.tangential && ctx.sweep && ctx.weighted && (!kVerlet || discrete);
  if constexpr (kVerlet) {
    // the usual Verlet pass: the grain–grain slots in SIMD lanes (contact_simd.hpp: the same numbers), after the
    // plate's in the scalar code; the scalar loop below if the CPU has no AVX2
    if (usual && simd_width() > 0) {
      if (ctx.lammps) contact_loop<true, 1, true, true>(ctx, y, ydot, dt, discrete, xi_out, false);
      else contact_loop<true, 0, true, true>(ctx, y, ydot, dt, discrete, xi_out, false);
      models::simd::PairArgs<D> a = pair_args(ctx, y, ydot);
      a.zeta = xi_out, a.dt = dt;
      if (ctx.lammps) models::simd::verlet_pairs<D, 1>(a);
      else models::simd::verlet_pairs<D, 0>(a);
      return kRhsOk;  // (the Verlet pass does not check overlaps)
    }
  } else {
    // the continuous rhs with every contact term, E13b and W weighted, SPEC forms, and the tangential term on
    // exactly when the state has spins (ERK, and the implicit part of the default IMEX split): the grain–grain
    // slots in SIMD lanes as well (contact_simd.hpp: the same numbers), after the plate's
    const bool lanes = ctx.spring && ctx.dashpot && ctx.sweep && ctx.weighted && !ctx.lammps &&
                       ctx.tangential == friction_ && simd_width() > 0;
    if (lanes) {
      const int status =
          ctx.tangential ? contact_loop<false, 0, true, true>(ctx, y, ydot, 0.0, false, nullptr, check_overlap)
                         : contact_loop<false, 0, false, true>(ctx, y, ydot, 0.0, false, nullptr, check_overlap);
      if (status != kRhsOk) return status;
      models::simd::PairArgs<D> a = pair_args(ctx, y, ydot);
      a.zeta_in = y + layout_.xi.offset, a.zeta_rate = ydot + layout_.xi.offset;
      a.mu_kn = grain_law_.mu * grain_law_.k_n;
      a.overlap_limit = check_overlap ? options_.overlap_limit : std::numeric_limits<double>::infinity();
      a.spins = friction_;
      return models::simd::rate_pairs<D>(a) ? kRhsOk : kRhsRecoverable;
    }
  }
  if (ctx.lammps)
    return usual ? contact_loop<kVerlet, 1, true>(ctx, y, ydot, dt, discrete, xi_out, check_overlap)
                 : contact_loop<kVerlet, 1, false>(ctx, y, ydot, dt, discrete, xi_out, check_overlap);
  return usual ? contact_loop<kVerlet, 0, true>(ctx, y, ydot, dt, discrete, xi_out, check_overlap)
               : contact_loop<kVerlet, 0, false>(ctx, y, ydot, dt, discrete, xi_out, check_overlap);
}

// what both vector kernels read: the pair table, the state blocks (by row, with the held grains', if a pair has
// one), the ydot blocks, the grain law, their scratch, and the other slots' results (after contact_loop<…,
// kOthers> has filled them)
template <int D>
models::simd::PairArgs<D> DemSystem<D>::pair_args(const models::ContactContext<D>& ctx, const double* y,
                                                 double* ydot) {
  models::simd::PairArgs<D> a;
  a.table = &pair_table_;
  a.x = y + layout_.x.offset, a.v = y + layout_.v.offset, a.w = y + layout_.w.offset;
  if (pair_table_.held) {  // the held grains' rows follow the mobile ones (row_x_, …): the mobile rows copied
    std::copy(a.x, a.x + layout_.x.size, row_x_.begin()), a.x = row_x_.data();
    std::copy(a.v, a.v + layout_.v.size, row_v_.begin()), a.v = row_v_.data();
    if (friction_) std::copy(a.w, a.w + layout_.w.size, row_w_.begin()), a.w = row_w_.data();
  }
  a.f = ydot + layout_.v.offset, a.t = ydot + layout_.w.offset;
  a.k_n = ctx.k_n;
  a.k_t = grain_law_.k_t, a.mu = grain_law_.mu, a.cap_slope = grain_law_.cap_slope();
  a.scratch = pair_scratch_.data();
  a.touching = &touching_pairs_;
  a.others = other_results_.data(), a.n_others = other_results_.size();
  return a;
}

template <int D>
template <bool kVerlet, int kConvention, bool kUsual, bool kOthers>
DEM_FLATTEN int DemSystem<D>::contact_loop(const models::ContactContext<D>& context, const double* y, double* ydot,
                                           double dt, bool discrete, double* xi_out, bool check_overlap) {
  // Everything the loop reads from *this is copied to locals first: the stores through ydot would otherwise make
  // the compiler reload the slot vector's bounds, the layout offsets and the flags for every slot.
  // (the context and the laws too: a double stored through ydot may alias any double the loop reads by reference)
  const models::TangentialCundallStrack<D> grain_law = *context.grain_law, plate_law = *context.plate_law;
  models::ContactContext<D> ctx = context;
  ctx.grain_law = &grain_law, ctx.plate_law = &plate_law;
  const double overlap_limit = options_.overlap_limit;
  const bool friction = kUsual || friction_;  // (the tangential term needs ω and ζ in the state)
  const double* const xs = y + layout_.x.offset;
  const double* const vs = y + layout_.v.offset;
  const double* const ws = y + layout_.w.offset;
  const double* const zs = y + layout_.xi.offset;
  double* const fs = ydot + layout_.v.offset;
  double* const ts = ydot + layout_.w.offset;
  double* const zdot = ydot + layout_.xi.offset;
  const double* const fixed_x = fixed_x_.data();
  const Slot* const slots = slots_.data();
  const std::size_t n_slots = slots_.size();

  // state of a grain that is mobile (index i) or not (fixed: bed index g; the plate: no j)
  auto pos = [&](bool mobile, Eigen::Index i, Eigen::Index g) {
    return mobile ? Vec(Eigen::Map<const Vec>(xs + D * i)) : Vec(Eigen::Map<const Vec>(fixed_x + D * g));
  };
  auto vel = [&](bool mobile, Eigen::Index i) {
    return mobile ? Vec(Eigen::Map<const Vec>(vs + D * i)) : Vec(Vec::Zero());
  };
  auto spin = [&](bool mobile, Eigen::Index i) {
    return (friction && mobile) ? Spin(Eigen::Map<const Spin>(ws + kS * i)) : Spin(Spin::Zero());
  };

  // One slot; false if the overlap is above the limit. Its kind is fixed at compile time (kPair: two mobile
  // grains, kPlate: a mobile i and the plate, kFixed: a fixed grain among i, j), so that the common path carries
  // none of the other kinds' branches. Slots stay in their order, and so do the sums into every grain.
  enum : int { kPair, kPlate, kFixed };
  // kDefer: the forces and torques go to other_results_ (added by the vector kernel at their place), not to ydot
  auto slot = [&](auto kind_tag, std::size_t k, const Slot& s, auto defer_tag) {
    constexpr int kKind = decltype(kind_tag)::value;
    constexpr bool kDefer = decltype(defer_tag)::value;
    constexpr bool plate = kKind == kPlate;
    const bool mobile_i = kKind != kFixed || s.i >= 0, mobile_j = kKind == kPair || (kKind == kFixed && s.j >= 0);
    // the indices widened once: offsets in 64 bits fold into the addressing, and stay in registers across the stores
    const Eigen::Index i = s.i, j = s.j;
    models::SlotGeometry<D, double> geo;
    const Vec x_i = pos(mobile_i, i, s.gi);
    models::slot_geometry<D, double, plate>(s, ctx, x_i, plate ? x_i : pos(mobile_j, j, s.gj), geo);
    if (!geo.contact) {  // not in contact: no force, dζ/dt = 0; Verlet deletes the contact (E14)
      if (kVerlet && friction) Eigen::Map<Vec>(xi_out + D * k).setZero();
      return true;
    }
    if (check_overlap && geo.delta_value > overlap_limit) return false;
    Vec zeta = kUsual || ctx.tangential ? Vec(Eigen::Map<const Vec>(zs + D * k)) : Vec(Vec::Zero());
    models::SlotRates<D, double> out;
    models::slot_forces<D, double, kVerlet, kConvention, plate, kUsual>(
        s, ctx, geo, vel(mobile_i, i), vel(mobile_j, j), spin(mobile_i, i), spin(mobile_j, j), zeta, out, dt,
        discrete);
    if ((kUsual || ctx.tangential) && s.mu > 0.0) {
      if (kVerlet) Eigen::Map<Vec>(xi_out + D * k) = zeta;
      else Eigen::Map<Vec>(zdot + D * k) = out.zeta_rate;
    }
    if constexpr (kDefer) {
      static_assert(kKind == kPlate, "only the plate's slots are deferred to the vector kernel");
      models::simd::OtherSlotResult<D>& o = other_results_.emplace_back();
      o.slot = static_cast<std::int32_t>(k), o.i = s.i;
      Eigen::Map<Vec>(o.f) = out.force;
      Eigen::Map<Spin>(o.t_i) = out.torque_i;
      return true;
    }
    if (mobile_i) {
      Eigen::Map<Vec>(fs + D * i) += out.force;
      if (friction) Eigen::Map<Spin>(ts + kS * i) += out.torque_i;
    }
    if (mobile_j) {
      Eigen::Map<Vec>(fs + D * j) -= out.force;
      if (friction) Eigen::Map<Spin>(ts + kS * j) += out.torque_j;
    }
    return true;
  };
  if constexpr (kOthers) {
    // the vector kernel's other slots (the plate's), their results kept for it (contact_simd.hpp)
    other_results_.clear();
    const std::int32_t* const others = pair_table_.others.data();
    for (std::size_t q = 0; q < other_slots_.size(); ++q)
      if (!slot(std::integral_constant<int, kPlate>(), others[q], other_slots_[q], std::true_type()))
        return kRhsRecoverable;
    return kRhsOk;
  }
  for (std::size_t k = 0; k < n_slots; ++k) {
    const Slot& s = slots[k];
    const std::false_type now;
    const bool ok = s.plate                   ? slot(std::integral_constant<int, kPlate>(), k, s, now)
                    : (s.i >= 0 && s.j >= 0) ? slot(std::integral_constant<int, kPair>(), k, s, now)
                                             : slot(std::integral_constant<int, kFixed>(), k, s, now);
    if (!ok) return kRhsRecoverable;
  }
  return kRhsOk;
}

template <int D>
void DemSystem<D>::compute_packing_fractions(const double* y) {
  // E22: self term (d = 0, phi_self_) plus the part of every neighbour inside the test region of radius R_i, the
  // pairs' terms added in pair order (the table's rows: a mobile grain's is its state index, a fixed one's ≥ n_mobile)
  packing_fraction_terms(y);
  std::copy(phi_self_.begin(), phi_self_.end(), phi_.begin());
  const std::int32_t *const row_i = phi_table_.i.data(), *const row_j = phi_table_.j.data();
  const double *const term_i = phi_term_[0].data(), *const term_j = phi_term_[1].data();
  const std::int32_t nm = static_cast<std::int32_t>(layout_.n_mobile);
  double* const phi = phi_.data();
  for (std::size_t k = 0; k < phi_table_.size(); ++k) {
    if (row_i[k] < nm) phi[row_i[k]] += term_i[k];
    if (row_j[k] < nm) phi[row_j[k]] += term_j[k];
  }
  for (Eigen::Index k = 0; k < layout_.n_mobile; ++k) phi_[k] /= models::test_region_size(D, test_radius_[k]);
}

// each φ pair's two terms, E23/E24: in SIMD lanes (phi_simd.hpp: the same numbers), or here
template <int D>
void DemSystem<D>::packing_fraction_terms(const double* y) {
  std::copy(y + layout_.x.offset, y + layout_.x.end(), row_x_.begin());  // the mobile rows; the held ones stay
  const models::simd::PhiTable<D>& tb = phi_table_;
  if (simd_width() > 0 && tb.size() > 0) {
    models::simd::PhiArgs<D> a;
    a.table = &tb, a.x = row_x_.data(), a.term[0] = phi_term_[0].data(), a.term[1] = phi_term_[1].data();
    models::simd::phi_terms(a);
    return;
  }
  for (std::size_t k = 0; k < tb.size(); ++k) {
    Vec shift;
    for (int c = 0; c < D; ++c) shift[c] = tb.shift[c][k];
    const double d = (Eigen::Map<const Vec>(row_x_.data() + D * tb.i[k]) -
                      Eigen::Map<const Vec>(row_x_.data() + D * tb.j[k]) + shift).norm();
    phi_term_[0][k] = models::test_region_overlap(D, tb.big[0][k], tb.small[0][k], d);
    // a mirror pair (equal radii, so equal R) has the same number on both sides: one evaluation
    phi_term_[1][k] = tb.mirror[k] ? phi_term_[0][k] : models::test_region_overlap(D, tb.big[1][k], tb.small[1][k], d);
  }
}

// Per-grain terms and the conversion of forces and torques to accelerations (E4–E6, E20, gravity).
template <int D>
void DemSystem<D>::body_forces(double t, const double* y, double* ydot, TermMask mask) {
  const Eigen::Index nm = layout_.n_mobile;
  const Eigen::Index ox = layout_.x.offset, ov = layout_.v.offset, ow = layout_.w.offset;
  if (mask & kTermKinematics) std::copy(y + ov, y + ov + D * nm, ydot + ox);  // E4
  const bool gravity = mask & kTermGravity;
  // P8's external force (E5), with gravity's term bit (y-independent): added to the contact force before the
  // per-grain pass, so that whichever path runs (scalar or SIMD lanes) divides it by m with the rest
  if (external_index_ >= 0 && gravity) {
    const double ramp = physics_.external_force.ramp(t);
    for (int a = 0; a < D; ++a) ydot[ov + D * external_index_ + a] += ramp * external_force_[a];
  }
  const bool linear = drag_ && (mask & kTermDragLinear);
  const bool forcing = flow_ && (mask & kTermFluidForcing);
  const bool quadratic = drag_ && physics_.dim == 3 && (mask & kTermDragQuadratic);
  const bool rotational = drag_rotational_ && (mask & kTermDragRotational);
  const bool moving_fluid = flow_ && (forcing || quadratic);  // v_f needed, hence φ (E22)
  if (moving_fluid) compute_packing_fractions(y);
  const double g = physics_.grains.gravity;
  // (the per-grain arrays as local pointers: a store through f could otherwise alias the members)
  double* const f = ydot + ov;
  const double* const v = y + ov;
  const double *const mass = mass_.data(), *const b1 = drag_b1_.data(), *const b2 = drag_b2_.data(),
                      *const inv_mass = inv_mass_.data();
  // E20: F_f = B1 w + B2|w|w with w = v_f − v, split into −B1 v, B1 v_f and B2|w|w; v_f = v_f0 f(φ) r̂_f under flow,
  // 0 in fluid at rest (w = −v exactly). The flags are bool or std::bool_constant: the usual case (fluid at rest,
  // gravity and drag on; the quadratic drag is 3D only) has no branches in the loop.
  auto grains = [&](Eigen::Index k0, auto with_gravity, auto with_linear, auto with_quadratic, auto with_moving_fluid) {
    for (Eigen::Index k = k0; k < nm; ++k) {
      double fluid[D];  // v_f, set and read only with a moving fluid
      if (with_moving_fluid) {
        const Vec v_f = flow_speed_ * flow_profile_(phi_[k]) * flow_dir_;
        for (int a = 0; a < D; ++a) fluid[a] = v_f[a];
      }
      translational_terms<D, double>(f + D * k, v + D * k, mass[k], b1[k], b2[k], inv_mass[k], g, fluid, forcing,
                                     with_gravity, with_linear, with_quadratic, with_moving_fluid,
                                     [](double a) { return std::sqrt(a); });
    }
  };
  double* const torque = friction_ ? ydot + ow : nullptr;
  const double* const w = y + ow;
  const double *const b3 = drag_b3_.data(), *const inv_inertia = inv_inertia_.data();
  const std::true_type on;
  // the usual cases: a fluid at rest with drag, or no fluid (ν = 0, e.g. the LAMMPS side by side): gravity alone
  const bool at_rest = gravity && linear && quadratic == (D == 3) && !moving_fluid;
  const bool no_fluid = gravity && !drag_;
  Eigen::Index k0 = 0;  // grains done in SIMD lanes (body_simd.hpp: the usual cases, the same terms)
  if ((at_rest || no_fluid) && simd_width() >= 4) {
    models::simd::BodyArgs<D> a;
    a.n = nm, a.f = f, a.v = v, a.mass = mass, a.b1 = b1, a.b2 = b2, a.inv_mass = inv_mass, a.g = g;
    a.drag = at_rest;
    a.torque = torque, a.w = w, a.b3 = b3, a.inv_inertia = inv_inertia, a.rotational = rotational;
    k0 = models::simd::body_forces_avx2<D>(a);
  }
  const std::false_type off;
  if (at_rest) {
    grains(k0, on, on, std::bool_constant<D == 3>(), off);
  } else if (no_fluid) {  // (no branches in the loop)
    grains(k0, on, off, off, off);
  } else {
    grains(0, gravity, linear, quadratic, moving_fluid);
  }
  if (torque) {
    auto spins = [&](auto with_rotational) {
      for (Eigen::Index k = k0; k < nm; ++k)
        for (int a = 0; a < kS; ++a)
          torque[kS * k + a] = spin_terms(torque[kS * k + a], w[kS * k + a], b3[k], inv_inertia[k], with_rotational);
    };
    if (rotational) spins(std::true_type());
    else spins(std::false_type());
  }
}

template <int D>
int DemSystem<D>::rhs_terms(double t, const double* y, double* ydot, TermMask mask) {
  std::fill(ydot, ydot + layout_.size(), 0.0);
  if (stage_status(y) != kRhsOk || t > flight_refuse_after_) return kRhsRecoverable;
  const int status = contact_pass<false>(t, y, ydot, mask, 0.0, false, nullptr, true);
  if (status != kRhsOk) return status;
  body_forces(t, y, ydot, mask);
  const Eigen::Index v0 = layout_.v.offset;
  return finite_entries(ydot + v0, layout_.xi.end() - v0) ? kRhsOk : kRhsFatal;
}

// a stage state that moved beyond skin/2 could miss pairs: ask the integrator for a shorter step (so could a
// stage at which a flying grain is beyond skin/2: rhs_terms() refuses t > flight_refuse_after_)
template <int D>
int DemSystem<D>::stage_status(const double* y) const {
  const double half_skin2 = 0.25 * options_.skin * options_.skin;
  return max_displacement2(y) > half_skin2 ? kRhsRecoverable : kRhsOk;
}

template <int D>
int DemSystem<D>::root_functions(double t, const double* y, double* g) {
  for (std::size_t k = 0; k < slots_.size(); ++k) g[k] = slot_overlap(static_cast<Eigen::Index>(k), t, y);
  return kRhsOk;
}

// ---- Jacobian -------------------------------------------------------------------------------------------

template <int D>
int DemSystem<D>::advance_history_and_forces(double t, double dt, double* y, double* ydot, bool discrete) {
  // Verlet reads only the v and w blocks of ydot (the kicks), and passes them zeroed (ode_system.hpp)
  const TermMask mask = kTermAll & ~kTermKinematics;
  const int status = contact_pass<true>(t, y, ydot, mask, dt, discrete, y + layout_.xi.offset, false);
  if (status != kRhsOk) return status;
  body_forces(t, y, ydot, mask);
  return kRhsOk;
}

template <int D>
bool DemSystem<D>::at_rest(double t, const double* y, double tol) {
  if (n_frozen_ > 0) return false;  // frozen or flying grains are not tested: such a bed is not judged (MODEL.md §11)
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
  if (n_frozen_ > 0) {
    const auto whole = thawed(t, y);
    return whole->active_contacts(t, whole->initial_state().data());
  }
  Eigen::Index n = 0;
  for (Eigen::Index s = 0; s < layout_.n_slots; ++s) n += slot_overlap(s, t, y) > 0.0 ? 1 : 0;
  return n;
}

// Each models/dem_*.cpp instantiates the members it defines (the others are only declared there).
template class DemSystem<2>;
template class DemSystem<3>;

}  // namespace dem
