// measures.hpp — the measurements the paper's workflow makes on bed states (SPEC §5, §8 P4–P10): the flow
// direction, local packing fractions, the surface set, the flow response (f_p, u_g, ⟨u_g⟩, f_e), the grain
// critical Shields number, the mobility and its cosine fit, and the surface compaction.
//
// Pure functions of beds and numbers. Surface sets are indices into the bed's grain arrays; the beds compared
// by one measure must hold the same grains in the same order (positions unwrapped, as state files keep them).
// A mean over an empty surface set is NaN.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "bed.hpp"
#include "params.hpp"

namespace dem::protocols {

/// E21: r̂_f(α) = (cos α, sin α, 0) in 3D; +x̂ (α = 0) or −x̂ (α = 180) in 2D, any other 2D angle throws
/// std::invalid_argument.
Eigen::VectorXd flow_direction(int dim, double alpha_deg);

/// E22: φ_i of every grain (mobile and fixed), with the test radius R_i = (σ_i + σ_l)/2, σ_l from
/// physics.grains, every grain counted through E23/E24 (i itself and fixed grains included) at its
/// minimum-image distance (E19, box physics.box_length). Neighbours are found in columns of a horizontal cell
/// grid (cell side ≥ the largest reach R + a), so N = 10⁴ costs O(N); boxes narrower than three cells fall back
/// to all pairs.
Eigen::VectorXd packing_fractions(const Bed& bed, const PhysicsParams& physics);

/// P4 (E32): the surface set, i.e. the sorted indices of the distinct mobile grains that a probe of radius 0.25
/// touches first in some bin (periodic horizontal distances; fixed grains can be hit but are not listed).
std::vector<Eigen::Index> surface_grains(const Bed& bed, double box_length);

/// E33: f_p, the fraction of the surface grains whose unwrapped displacement |X_i(end) − X_i(start)| exceeds
/// `distance` (σ_l in P5).
double displaced_fraction(const Bed& start, const Bed& end, const std::vector<Eigen::Index>& surface,
                          double distance);

/// E34: u_g = (1/N_surf) Σ_surf v_i·r̂_f (signed).
double surface_velocity(const Bed& bed, const std::vector<Eigen::Index>& surface, const Eigen::VectorXd& direction);

/// E35: ⟨u_g⟩ = Σ_surf (X_i(T_w) − X_i(0))·r̂_f/(N_surf T_w), the exact time average of E34 over [0, T_w]
/// from unwrapped positions (start at t = 0, end at t = T_w).
double mean_surface_velocity(const Bed& start, const Bed& end, const std::vector<Eigen::Index>& surface,
                             const Eigen::VectorXd& direction, double T_w);

/// E36: f_e, the fraction of the surface grains with v_i·r̂_f > v_f0.
double entrained_fraction(const Bed& bed, const std::vector<Eigen::Index>& surface, const Eigen::VectorXd& direction,
                          double v_f0);

/// E40: Δ⟨φ⟩ = ⟨φ_i⟩ over surface_after of phi_after − ⟨φ_i⟩ over surface_control of phi_control (each state
/// with its own surface set); positive = the surface compacted.
double surface_compaction(const Eigen::VectorXd& phi_after, const std::vector<Eigen::Index>& surface_after,
                          const Eigen::VectorXd& phi_control, const std::vector<Eigen::Index>& surface_control);

/// E37: Θ_gc of a grain of diameter sigma_i with packing fraction phi_i and dislodging force F_gc: the fluid
/// speed u* whose drag on the resting grain is F_gc (u* = F_gc/B1_i in 2D, the root of B1_i u + B2_i u² = F_gc
/// in 3D), v* = u*/f(φ_i), Θ_gc = (2/3)(B1_s v* + B2_s v*²)/(m_s g'). +∞ if f(φ_i) = 0 or F_gc = ∞; needs ν > 0.
double grain_critical_shields(const PhysicsParams& physics, double sigma_i, double phi_i, double F_gc);

/// E38: M(Θ) = #{i : Θ > Θ_gc,i}/N (strict, T13); a NaN Θ_gc never counts as mobile.
double mobility(const std::vector<double>& theta_gc, double theta);

/// E39: least-squares fit M(α) = −M_ac cos α + M_dc; M_ac is the amplitude (T12).
struct CosineFit {
  double m_ac = 0.0;
  double m_dc = 0.0;
};
/// E39: the fit of M_k at the angles alpha_deg (at least two distinct cosines, else std::invalid_argument).
CosineFit fit_mobility_cosine(const std::vector<double>& alpha_deg, const std::vector<double>& M);

}  // namespace dem::protocols
