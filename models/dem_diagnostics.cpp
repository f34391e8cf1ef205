// dem_diagnostics.cpp — DemSystem<D> diagnostics: counts, energies, the rest report (why S(tol) fails) and the
// P4 probe (E32).
#include <algorithm>
#include <cmath>
#include <limits>

#include "dem_system.hpp"
#include "neighbor_list.hpp"  // minimum_image_shift (E19)

namespace dem {

template <int D>
BedDiagnostics DemSystem<D>::diagnostics(double t, const double* y, double rest_tolerance) {
  if (n_frozen_ > 0) {  // of the whole bed, every grain in the state
    const auto whole = thawed(t, y);
    return whole->diagnostics(t, whole->initial_state().data(), rest_tolerance);
  }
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
        slot_rates(static_cast<std::size_t>(s), ctx, y, out);
        d.max_slip_speed = std::max(d.max_slip_speed, out.zeta_rate.norm());
        if (k_t * z_t.norm() >= out.f_max * (1.0 - 1e-12)) ++d.n_at_cap;  // E11 cap (μKδ or μ|F_n|)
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

// Each models/dem_*.cpp instantiates the members it defines (the others are only declared there).
template class DemSystem<2>;
template class DemSystem<3>;

}  // namespace dem
