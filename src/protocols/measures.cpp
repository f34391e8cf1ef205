// measures.cpp — E21, E22, P4/E32, E33–E40.
#include "measures.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "dem_model.hpp"
#include "fluid_drag.hpp"
#include "neighbor_list.hpp"

namespace dem::protocols {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The two beds of a before/after measure hold the same grains in the same order (checked on the listed ones).
void check_same_grains(const Bed& a, const Bed& b, const std::vector<Eigen::Index>& surface, const char* what) {
  if (a.dim != b.dim || a.n_grains() != b.n_grains())
    throw std::invalid_argument(std::string(what) + ": the two beds differ in dimension or grain count");
  for (Eigen::Index i : surface) {
    if (i < 0 || i >= a.n_grains()) throw std::out_of_range(std::string(what) + ": no grain " + std::to_string(i));
    if (a.grain_id[i] != b.grain_id[i])
      throw std::invalid_argument(std::string(what) + ": grain " + std::to_string(i) + " has different ids");
  }
}

void check_surface(const Bed& bed, const std::vector<Eigen::Index>& surface, const char* what) {
  for (Eigen::Index i : surface)
    if (i < 0 || i >= bed.n_grains()) throw std::out_of_range(std::string(what) + ": no grain " + std::to_string(i));
}

/// (1/N) Σ_surf value(i); NaN for an empty set.
template <class F>
double surface_mean(const std::vector<Eigen::Index>& surface, F value) {
  if (surface.empty()) return kNaN;
  double sum = 0.0;
  for (Eigen::Index i : surface) sum += value(i);
  return sum / static_cast<double>(surface.size());
}

}  // namespace

Eigen::VectorXd flow_direction(int dim, double alpha_deg) {
  if (dim == 2) {
    if (alpha_deg != 0.0 && alpha_deg != 180.0)
      throw std::invalid_argument("flow_direction: in 2D the flow angle must be 0 or 180 (E21)");
    return Eigen::Vector2d(alpha_deg == 0.0 ? 1.0 : -1.0, 0.0);
  }
  if (dim != 3) throw std::invalid_argument("flow_direction: dimension must be 2 or 3");
  const double a = alpha_deg * M_PI / 180.0;
  return Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
}

Eigen::VectorXd packing_fractions(const Bed& bed, const PhysicsParams& physics) {
  const int dim = bed.dim, horizontal = dim - 1;
  const double L = physics.box_length;
  if (physics.dim != dim) throw std::invalid_argument("packing_fractions: physics and bed differ in dimension");
  if (!(L > 0)) throw std::invalid_argument("packing_fractions: the box length must be positive");
  const Eigen::Index n = bed.n_grains();
  Eigen::VectorXd phi = Eigen::VectorXd::Zero(n);
  if (n == 0) return phi;
  const double a_l = 0.5 * physics.grains.ratio(dim);  // R_i = a_i + a_l (E22)
  const double a_max = bed.radius.maxCoeff();
  // Columns of a horizontal grid with side ≥ the largest reach R_i + a_j; the bed is shallow, so whole
  // columns are scanned. Fewer than three cells per side would visit a cell twice: then one cell holds all.
  const double reach = a_max + a_l + a_max;
  const auto per_side = static_cast<Eigen::Index>(std::floor(L / reach));
  const Eigen::Index nc = per_side >= 3 ? per_side : 1, span = nc >= 3 ? 1 : 0;
  const double width = L / static_cast<double>(nc);
  auto cell_coord = [&](Eigen::Index g, int a) {
    const double u = bed.x(a, g) - L * std::floor(bed.x(a, g) / L);  // into [0, L]
    return std::clamp<Eigen::Index>(static_cast<Eigen::Index>(u / width), 0, nc - 1);
  };
  const Eigen::Index n_cells = horizontal == 1 ? nc : nc * nc;
  std::vector<std::vector<Eigen::Index>> cells(static_cast<std::size_t>(n_cells));
  std::vector<Eigen::Index> cx(static_cast<std::size_t>(n)), cy(static_cast<std::size_t>(n), 0);
  for (Eigen::Index g = 0; g < n; ++g) {
    cx[g] = cell_coord(g, 0);
    if (horizontal == 2) cy[g] = cell_coord(g, 1);
    cells[static_cast<std::size_t>(cx[g] + nc * cy[g])].push_back(g);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double R = bed.radius[i] + a_l;
    double sum = 0.0;
    for (Eigen::Index oy = horizontal == 2 ? -span : 0; oy <= (horizontal == 2 ? span : 0); ++oy)
      for (Eigen::Index ox = -span; ox <= span; ++ox) {
        const Eigen::Index c = (cx[i] + ox + nc) % nc + nc * ((cy[i] + oy + nc) % nc);
        for (Eigen::Index j : cells[static_cast<std::size_t>(c)]) {
          double d2 = 0.0;
          for (int a = 0; a < dim; ++a) {
            double d = bed.x(a, i) - bed.x(a, j);
            if (a < horizontal) d += minimum_image_shift(d, L);  // E19
            d2 += d * d;
          }
          sum += models::test_region_overlap(dim, R, bed.radius[j], std::sqrt(d2));  // E23/E24, self at d = 0
        }
      }
    phi[i] = sum / models::test_region_size(dim, R);
  }
  return phi;
}

std::vector<Eigen::Index> surface_grains(const Bed& bed, double box_length) {
  if (!(box_length > 0)) throw std::invalid_argument("surface_grains: the box length must be positive");
  std::vector<Eigen::Index> surface;
  probe_bed_height(bed, box_length, &surface);  // P4: sorted, distinct, mobile maximisers
  return surface;
}

double displaced_fraction(const Bed& start, const Bed& end, const std::vector<Eigen::Index>& surface,
                          double distance) {
  check_same_grains(start, end, surface, "displaced_fraction");
  return surface_mean(surface, [&](Eigen::Index i) {
    return (end.x.col(i) - start.x.col(i)).norm() > distance ? 1.0 : 0.0;  // E33, unwrapped
  });
}

double surface_velocity(const Bed& bed, const std::vector<Eigen::Index>& surface, const Eigen::VectorXd& direction) {
  check_surface(bed, surface, "surface_velocity");
  return surface_mean(surface, [&](Eigen::Index i) { return bed.v.col(i).dot(direction); });  // E34
}

double mean_surface_velocity(const Bed& start, const Bed& end, const std::vector<Eigen::Index>& surface,
                             const Eigen::VectorXd& direction, double T_w) {
  check_same_grains(start, end, surface, "mean_surface_velocity");
  if (!(T_w > 0)) throw std::invalid_argument("mean_surface_velocity: T_w must be positive");
  return surface_mean(surface, [&](Eigen::Index i) { return (end.x.col(i) - start.x.col(i)).dot(direction); }) /
         T_w;  // E35
}

double entrained_fraction(const Bed& bed, const std::vector<Eigen::Index>& surface, const Eigen::VectorXd& direction,
                          double v_f0) {
  check_surface(bed, surface, "entrained_fraction");
  return surface_mean(surface, [&](Eigen::Index i) { return bed.v.col(i).dot(direction) > v_f0 ? 1.0 : 0.0; });  // E36
}

double surface_compaction(const Eigen::VectorXd& phi_after, const std::vector<Eigen::Index>& surface_after,
                          const Eigen::VectorXd& phi_control, const std::vector<Eigen::Index>& surface_control) {
  auto mean = [](const Eigen::VectorXd& phi, const std::vector<Eigen::Index>& s) {
    return surface_mean(s, [&](Eigen::Index i) {
      if (i < 0 || i >= phi.size()) throw std::out_of_range("surface_compaction: no grain " + std::to_string(i));
      return phi[i];
    });
  };
  return mean(phi_after, surface_after) - mean(phi_control, surface_control);  // E40
}

double grain_critical_shields(const PhysicsParams& physics, double sigma_i, double phi_i, double F_gc) {
  if (!(physics.fluid.viscosity > 0))
    throw std::invalid_argument("grain_critical_shields: E37 inverts the drag, which needs a viscosity > 0");
  if (std::isnan(F_gc)) return kNaN;
  const double f = models::FlowProfile(physics.dim, physics.fluid)(phi_i);
  // f ≤ 0 (f = 0 with the E26 clamp): no forward flow reaches the grain
  if (F_gc == std::numeric_limits<double>::infinity() || !(f > 0)) return std::numeric_limits<double>::infinity();
  const double b1 = physics.drag_linear(sigma_i), b2 = physics.drag_quadratic(sigma_i);
  // E37: u* solves B1 u + B2 u² = F_gc, written without cancellation (E28's form)
  const double u = physics.dim == 2 ? F_gc / b1 : 2.0 * F_gc / (b1 + std::sqrt(b1 * b1 + 4.0 * b2 * F_gc));
  const double v = u / f;
  const double m_s = grain_mass(physics.dim, 1.0);
  return (2.0 / 3.0) * (physics.drag_linear(1.0) * v + physics.drag_quadratic(1.0) * v * v) /
         (m_s * physics.grains.gravity);  // E27 at v_f0 = v*
}

double mobility(const std::vector<double>& theta_gc, double theta) {
  if (theta_gc.empty()) return kNaN;
  const auto mobile = std::count_if(theta_gc.begin(), theta_gc.end(), [&](double t) { return theta > t; });  // T13
  return static_cast<double>(mobile) / static_cast<double>(theta_gc.size());
}

CosineFit fit_mobility_cosine(const std::vector<double>& alpha_deg, const std::vector<double>& M) {
  if (alpha_deg.size() != M.size() || alpha_deg.size() < 2)
    throw std::invalid_argument("fit_mobility_cosine: needs as many M as angles, at least two");
  const double n = static_cast<double>(M.size());
  std::vector<double> c(M.size());
  double c_bar = 0.0, m_bar = 0.0;
  for (std::size_t k = 0; k < M.size(); ++k) {
    c[k] = std::cos(alpha_deg[k] * M_PI / 180.0);
    c_bar += c[k] / n, m_bar += M[k] / n;
  }
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t k = 0; k < M.size(); ++k) sxx += (c[k] - c_bar) * (c[k] - c_bar), sxy += (c[k] - c_bar) * (M[k] - m_bar);
  if (!(sxx > 1e-24)) throw std::invalid_argument("fit_mobility_cosine: the angles must have distinct cosines");
  CosineFit fit;
  fit.m_ac = -sxy / sxx;  // E39
  fit.m_dc = m_bar + fit.m_ac * c_bar;
  return fit;
}

}  // namespace dem::protocols
