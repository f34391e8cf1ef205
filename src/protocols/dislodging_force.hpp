// dislodging_force.hpp — the analytical minimum dislodging force F⁰ of a surface grain (SPEC §9, E41–E43):
// no friction, every neighbour (and the plate) held fixed, a horizontal push F ê against the weight m_i g' ẑ.
//
// F⁰ = sup{F ≥ 0 : ∃ N_k ≥ 0 with Σ_k N_k n_k = m_i g' ẑ − F ê} (E43), where n_k is the unit normal of contact k
// pointing from the contact towards grain i. The value is +∞ when −ê ∈ cone{n_k} (the neighbours jam the
// grain) and NaN when ẑ ∉ cone{n_k} (the grain is not stable without friction at F = 0).
#pragma once

#include <Eigen/Core>

#include "bed.hpp"

namespace dem::protocols {

/// E41 (2D, vectors (x, z)): F⁰ for the push ê = direction_sign·x̂ (direction_sign = ±1) on a grain of the given
/// weight m_i g' with contact normals n_k (columns). F⁰ = weight·max(0, max over n_k·ẑ > 0 of tan β_k),
/// tan β_k = −(n_k·ê)/(n_k·ẑ); +∞ if −ê ∈ cone{n_k}, which contains E41's "downstream contact at or above the
/// centre" and also a downstream contact below the centre combined with an upstream one above it; NaN if
/// ẑ ∉ cone{n_k}.
double analytic_dislodging_force_2d(const Eigen::Matrix2Xd& normals, double weight, int direction_sign);

/// E42a: the pair threshold F_jk = weight·[ẑ·(n_j × n_k)]/[ê·(n_j × n_k)] (3D); NaN if ê·(n_j × n_k) = 0.
/// Symmetric in j and k.
double pair_dislodging_force(const Eigen::Vector3d& n_j, const Eigen::Vector3d& n_k, const Eigen::Vector3d& e,
                             double weight);

/// T10: the azimuths of r̂_ji = −n_j and r̂_ki = −n_k bracket ξ_g within a wedge < 180° (the horizontal part of
/// ê lies in the cone of the horizontal parts of −n_j and −n_k). False if either normal is vertical or the
/// two horizontal parts are parallel.
bool pair_brackets(const Eigen::Vector3d& n_j, const Eigen::Vector3d& n_k, double xi_g);

/// E43 (3D): F⁰ for the push ê = (cos ξ_g, sin ξ_g, 0) [ξ_g in radians] with contact normals n_k (columns; the
/// plate is the normal ẑ). The optimum of the linear program is at a vertex: the largest F_jk (E42a) over the
/// pairs whose 3×3 balance N_j n_j + N_k n_k + F ê = weight·ẑ has N_j, N_k, F ≥ 0 (the bracketing pairs of T10
/// with F_jk ≥ 0), or 0; a contact in the plane of ê and ẑ alone contributes its 2D value weight·tan β_k.
/// +∞ if −ê ∈ cone{n_k}; NaN if ẑ ∉ cone{n_k} (no contact, a single oblique contact, …).
double analytic_dislodging_force_3d(const Eigen::Matrix3Xd& normals, double weight, double xi_g);

/// The unit normals (dim × n_contacts) of grain g's contacts in the bed: n = r̂_gj for every other grain j,
/// mobile or fixed, with δ_gj = a_g + a_j − |r_gj| > 0 (minimum image along x, and y in 3D, E19), then ẑ for the
/// plate at z = 0 if δ_gw = a_g − z_g > 0.
Eigen::MatrixXd contact_normals(const Bed& bed, double box_length, Eigen::Index g);

/// F⁰ of grain g of a bed at rest for the flow direction α (E21; 2D: α = 0 or 180, otherwise
/// std::invalid_argument): E41 or E43 with the normals of contact_normals and the weight m_g g'.
double analytic_dislodging_force(const Bed& bed, double box_length, double gravity, Eigen::Index g,
                                 double alpha_deg);

}  // namespace dem::protocols
