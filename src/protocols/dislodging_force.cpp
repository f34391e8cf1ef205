// dislodging_force.cpp — E41–E43 (SPEC §9).
#include "dislodging_force.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "neighbor_list.hpp"

namespace dem::protocols {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Tolerance of the cone and sign tests, relative to unit vectors and to the weight: rounding of a few unit
/// vectors is ~1e-16, so 1e-12 only decides exact boundary cases (a contact exactly level with the centre,
/// a grain on the plate alone).
constexpr double kTol = 1e-12;

/// t ∈ cone{columns of n}. By Carathéodory's theorem for cones, t is then a non-negative combination of at most
/// D linearly independent columns, so every subset of 1..D columns is tried (a handful of contacts: ≤ C(12, 3)
/// small least-squares solves).
template <int D>
bool in_cone(const Eigen::Matrix<double, D, Eigen::Dynamic>& n, const Eigen::Matrix<double, D, 1>& t) {
  const Eigen::Index m = n.cols();
  auto try_subset = [&](const std::vector<Eigen::Index>& s) {
    Eigen::Matrix<double, D, Eigen::Dynamic> a(D, static_cast<Eigen::Index>(s.size()));
    for (std::size_t c = 0; c < s.size(); ++c) a.col(static_cast<Eigen::Index>(c)) = n.col(s[c]);
    const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, D, Eigen::Dynamic>> qr(a);
    if (qr.rank() < a.cols()) return false;  // a dependent subset: a smaller one covers it
    const Eigen::VectorXd coef = qr.solve(t);
    return (a * coef - t).norm() <= kTol && coef.minCoeff() >= -kTol;
  };
  for (Eigen::Index i = 0; i < m; ++i) {
    if (try_subset({i})) return true;
    for (Eigen::Index j = i + 1; j < m; ++j) {
      if (try_subset({i, j})) return true;
      if (D == 3)
        for (Eigen::Index k = j + 1; k < m; ++k)
          if (try_subset({i, j, k})) return true;
    }
  }
  return false;
}

}  // namespace

double analytic_dislodging_force_2d(const Eigen::Matrix2Xd& normals, double weight, int direction_sign) {
  if (direction_sign != 1 && direction_sign != -1)
    throw std::invalid_argument("analytic_dislodging_force_2d: direction_sign must be +1 or -1");
  const Eigen::Vector2d e(direction_sign, 0.0), z(0.0, 1.0);
  if (!in_cone<2>(normals, z)) return kNaN;  // not stable without friction at F = 0 (E43)
  if (in_cone<2>(normals, -e)) return kInf;  // jammed (E43); contains E41's downstream contact with n·ẑ ≤ 0
  // E41: with the LP bounded, its vertices with F > 0 are single contacts N_k n_k + F ê = weight·ẑ
  double tan_beta = 0.0;
  for (Eigen::Index k = 0; k < normals.cols(); ++k)
    if (normals(1, k) > 0) tan_beta = std::max(tan_beta, -normals.col(k).dot(e) / normals(1, k));
  return weight * tan_beta;
}

double pair_dislodging_force(const Eigen::Vector3d& n_j, const Eigen::Vector3d& n_k, const Eigen::Vector3d& e,
                             double weight) {
  const Eigen::Vector3d c = n_j.cross(n_k);
  const double den = e.dot(c);
  return den == 0.0 ? kNaN : weight * c.z() / den;  // E42a
}

bool pair_brackets(const Eigen::Vector3d& n_j, const Eigen::Vector3d& n_k, double xi_g) {
  // horizontal parts of r̂_ji = −n_j and r̂_ki = −n_k, and of ê
  const Eigen::Vector2d u = -n_j.head<2>(), w = -n_k.head<2>(), e(std::cos(xi_g), std::sin(xi_g));
  auto cross = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); };
  const double uw = cross(u, w);
  if (u.norm() <= kTol || w.norm() <= kTol || std::abs(uw) <= kTol * u.norm() * w.norm()) return false;
  // ê = s u + t w with s, t ≥ 0: s = cross(ê, w)/cross(u, w), t = cross(u, ê)/cross(u, w)
  return cross(e, w) / uw >= 0.0 && cross(u, e) / uw >= 0.0;
}

double analytic_dislodging_force_3d(const Eigen::Matrix3Xd& normals, double weight, double xi_g) {
  const Eigen::Vector3d e(std::cos(xi_g), std::sin(xi_g), 0.0), z = Eigen::Vector3d::UnitZ();
  if (!in_cone<3>(normals, z)) return kNaN;  // E43: not stable without friction at F = 0
  if (in_cone<3>(normals, -e)) return kInf;  // E43: jammed
  // E43: the LP is bounded and feasible (F = 0), so its optimum is a vertex. With F > 0 in the basis the other
  // two basic variables are N_j, N_k of a pair; Cramer's rule on [n_j n_k ê](N_j, N_k, F) = weight·ẑ gives
  // F = F_jk of E42a and the sign test that T10's bracketing expresses.
  double best = 0.0;
  const Eigen::Index m = normals.cols();
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Vector3d n_j = normals.col(j);
    for (Eigen::Index k = j + 1; k < m; ++k) {
      const Eigen::Vector3d n_k = normals.col(k);
      const double det = e.dot(n_j.cross(n_k));
      if (std::abs(det) <= kTol) continue;  // ê in the plane of n_j, n_k: no vertex with this basis
      const double f = pair_dislodging_force(n_j, n_k, e, weight);
      const double N_j = weight * z.dot(n_k.cross(e)) / det, N_k = weight * n_j.dot(z.cross(e)) / det;
      if (f > best && N_j >= -kTol * weight && N_k >= -kTol * weight) best = f;
    }
    // a basis of one contact and F exists only for a normal in the plane of ê and ẑ (the 2D case of E41); it
    // matters when every contact lies in that plane, since then no pair above is regular
    if (std::abs(n_j.dot(e.cross(z))) <= kTol && n_j.z() > 0) best = std::max(best, -weight * n_j.dot(e) / n_j.z());
  }
  return best;
}

Eigen::MatrixXd contact_normals(const Bed& bed, double box_length, Eigen::Index g) {
  if (g < 0 || g >= bed.n_grains()) throw std::out_of_range("contact_normals: no grain " + std::to_string(g));
  const int dim = bed.dim, up = dim - 1;
  std::vector<Eigen::VectorXd> n;
  for (Eigen::Index j = 0; j < bed.n_grains(); ++j) {
    if (j == g) continue;
    Eigen::VectorXd r = bed.x.col(g) - bed.x.col(j);  // towards g (§0)
    for (int a = 0; a < up; ++a) r[a] += minimum_image_shift(r[a], box_length);  // E19
    const double d = r.norm();
    if (d > 0 && bed.radius[g] + bed.radius[j] - d > 0) n.push_back(r / d);
  }
  if (bed.radius[g] - bed.x(up, g) > 0) n.push_back(Eigen::VectorXd::Unit(dim, up));  // the plate (E18), z_b = 0
  Eigen::MatrixXd out(dim, static_cast<Eigen::Index>(n.size()));
  for (std::size_t k = 0; k < n.size(); ++k) out.col(static_cast<Eigen::Index>(k)) = n[k];
  return out;
}

double analytic_dislodging_force(const Bed& bed, double box_length, double gravity, Eigen::Index g,
                                 double alpha_deg) {
  const Eigen::MatrixXd n = contact_normals(bed, box_length, g);
  const double weight = bed.mass[g] * gravity;
  if (bed.dim == 2) {
    if (alpha_deg != 0.0 && alpha_deg != 180.0)
      throw std::invalid_argument("analytic_dislodging_force: in 2D the flow angle must be 0 or 180 (E21)");
    return analytic_dislodging_force_2d(n, weight, alpha_deg == 0.0 ? 1 : -1);
  }
  return analytic_dislodging_force_3d(n, weight, alpha_deg * M_PI / 180.0);
}

}  // namespace dem::protocols
