// dem_jacobian.cpp — DemSystem<D> Jacobian ∂f_mask/∂y (SPEC §11 IMEX): the local variables of a slot, their
// forward-mode AD through the one slot kernel, the CSC pattern per mask and rebuild, values and J·v.
#include <algorithm>
#include <cmath>

#include "dem_system.hpp"
#include "errors.hpp"
#include "fluid_drag.hpp"

#include <unsupported/Eigen/AutoDiff>  // after Eigen/Core (dem_system.hpp)

namespace dem {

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
void DemSystem<D>::slot_rates(std::size_t k, const models::ContactContext<D>& ctx, const double* y,
                              models::SlotRates<D, double>& out) const {
  eval_slot<double>(k, ctx, y, [](double&, int, Eigen::Index) {}, out);
}

template <int D>
int DemSystem<D>::slot_branch(Eigen::Index k, double t, const double* y) const {
  models::SlotRates<D, double> out;
  slot_rates(static_cast<std::size_t>(k), contact_context(t, kTermAll), y, out);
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
        const Vec fluid = flow_ ? Vec(flow_speed_ * flow_profile_(phi_[m]) * flow_dir_)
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
    return finite_entries(values, jc.pattern.nnz()) ? kRhsOk : kRhsFatal;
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
        const Vec fluid = flow_ ? Vec(flow_speed_ * flow_profile_(phi_[m]) * flow_dir_)
                                : Vec(Vec::Zero());
        jf += quadratic_drag_block<D>(drag_b2_[m], Vec(fluid - Eigen::Map<const Vec>(y + ov + D * m))) * dv;
      }
      jf *= inv_mass_[m];
      if (friction_) {
        Eigen::Map<Spin> jw(jv + ow + kS * m);
        if (drag_rotational_ && (mask & kTermDragRotational))  // E20b
          jw -= drag_b3_[m] * Eigen::Map<const Spin>(v + ow + kS * m);
        jw *= inv_inertia_[m];
      }
    }
    return finite_entries(jv, layout_.size()) ? kRhsOk : kRhsFatal;
  } catch (...) {
    return kRhsFatal;
  }
}

// Each models/dem_*.cpp instantiates the members it defines (the others are only declared there).
template class DemSystem<2>;
template class DemSystem<3>;

}  // namespace dem
