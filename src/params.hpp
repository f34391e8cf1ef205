// params.hpp — physical parameters of a scene, in the units of SPEC §1 (σ_s = m_s = K = 1), with SPEC's
// defaults, and the derived pair constants (E3, E10, E27–E28).
//
// The structs only hold numbers; config.cpp fills and validates them (dem::ConfigError names the key).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

namespace dem {

enum class Restitution { Paper, Exact };        ///< E10 γ as printed (e ≈ 4.8e-5) or inverted exactly (e = e_n)
enum class RollingTerm { Weighted, Mean };      ///< E12 W_ij = (a_iω_i + a_jω_j)/σ_ij, or ½(ω_i + ω_j)
enum class CoulombForm { Discrete, Continuous };  ///< E13a (clip after a step) or E13b (sweeping process)
enum class RotationalDrag { Auto, On, Off };    ///< E20b: auto = on in 3D, off in 2D
/// The three contact forms SPEC and LAMMPS's gran/hooke/history differ in (MODEL.md §3a): dashpot c_ij ∝ √m_ij
/// (E10) or γ_n m_ij; Coulomb bound μKδ or μ|F_n|; lever arm a_i r/σ_ij or a_i (E12, E15).
enum class ContactConvention { Spec, Lammps };

/// Contact, gravity and grain parameters (SPEC §1, §3, §4).
struct ContactParams {
  double stiffness = 1.0;                 ///< K, normal spring [Kσ_s per σ_s]
  double tangential_stiffness = 1.0 / 3;  ///< K_t
  double restitution_coefficient = 0.05;  ///< e_n ∈ (0, 1]
  Restitution restitution = Restitution::Paper;
  double friction = 1.0;                  ///< μ ≥ 0 (grain–grain); 0 drops spins and ζ from the state
  double wall_friction = -1.0;            ///< μ_wall; < 0 means "same as μ" (E18)
  RollingTerm rolling_term = RollingTerm::Weighted;
  bool fixed_real_mass = false;           ///< fixed grains act with their true mass instead of ∞ (§4)
  ContactConvention convention = ContactConvention::Spec;

  double mu_wall() const { return wall_friction < 0 ? friction : wall_friction; }
  /// E10: γ_ij = −2 ln e_n/t_c,ij with t_c,ij = π√(m_ij/K) (times the `exact` factor of §7).
  double gamma(double reduced_mass) const {
    const double ln_e = std::log(restitution_coefficient);
    const double t_c = M_PI * std::sqrt(reduced_mass / stiffness);
    double gamma = -2.0 * ln_e / t_c;
    if (restitution == Restitution::Exact) gamma *= M_PI / std::sqrt(M_PI * M_PI + ln_e * ln_e);
    return gamma;
  }
  /// LAMMPS convention (MODEL.md §3a, (i)): one γ_n for every pair, E10's γ of the small–small pair
  /// (m_ij = m_s/2 = 0.5), so that s–s contacts have the same dashpot in both conventions.
  double gamma_n_lammps() const { return gamma(0.5); }
  /// The dashpot coefficient c of a pair with reduced mass m_ij: γ_ij m_ij (E10, c ∝ √m_ij) or, in the LAMMPS
  /// convention, γ_n m_ij.
  double dashpot(double reduced_mass) const {
    if (convention == ContactConvention::Lammps) return gamma_n_lammps() * reduced_mass;
    return gamma(reduced_mass) * reduced_mass;
  }
};

/// Fluid model (SPEC §5). With v_f0 = 0 the packing fraction φ_i is not needed; with ν = 0 there is no drag.
struct FluidParams {
  double viscosity = 0.1;        ///< ν
  double shields = 0.0;          ///< Θ; sets v_f0 through E28
  double flow_angle_deg = 0.0;   ///< α (2D: 0 or 180 only)
  double b = 9.0;                ///< exponent of f(φ) (E25, E26)
  double phi_m_2d = 0.5;
  double phi_t_3d = 0.38;
  double phi_m_3d = 0.5;
  bool clamp_3d = true;          ///< E26 clamp at 0 (C)
  RotationalDrag rotational_drag = RotationalDrag::Auto;  ///< E20b T_f = −B3 ω [C, decided]

  /// E20b applies in dimension dim (it also needs ν > 0 and spins in the state; see DemSystem)
  bool rotational_drag_on(int dim) const {
    return rotational_drag == RotationalDrag::On || (rotational_drag == RotationalDrag::Auto && dim == 3);
  }
};

/// The bottom plate (E17): z_b(t) = z0 sin(ω_b (t − t_s)) while vibrating (t_s ≤ t < vibration_end), else 0.
/// t_s = vibration_start is the time the vibration phase starts from, so that P1 is the same motion whatever
/// the time of the bed it is applied to.
struct PlateParams {
  bool vibrate = false;
  double amplitude = 1.0;        ///< z0
  double frequency = 1.0;        ///< ω_b
  double vibration_start = 0.0;  ///< t_s
  double vibration_end = 0.0;    ///< t_s + the first (2k+1)π/ω_b ≥ T_b (P1); 0 = derived from duration
  double duration = 1000.0;      ///< T_b

  bool active(double t) const { return vibrate && t >= vibration_start && t < vibration_end; }
  double height(double t) const {
    return active(t) ? amplitude * std::sin(frequency * (t - vibration_start)) : 0.0;
  }
  double velocity(double t) const {
    return active(t) ? amplitude * frequency * std::cos(frequency * (t - vibration_start)) : 0.0;
  }
  /// the largest height the plate reaches (for neighbour-list margins)
  double max_height() const { return vibrate ? amplitude : 0.0; }
  /// P1: the first t ≥ T_b with z_b = 0 and ż_b < 0, i.e. (2k+1)π/ω_b
  static double end_time(double duration, double frequency) {
    const double k = std::ceil((duration * frequency / M_PI - 1.0) / 2.0);
    return (2.0 * k + 1.0) * M_PI / frequency;
  }
};

/// SPEC §1: mass ∝ σ^d (disk area, sphere volume) with m_s = 1 at σ_s = 1.
inline double grain_mass(int dim, double sigma) { return dim == 2 ? sigma * sigma : sigma * sigma * sigma; }
/// SPEC §1 (T6): I = mσ²/8 (disk), mσ²/10 (sphere).
inline double grain_inertia(int dim, double mass, double sigma) { return mass * sigma * sigma / (dim == 2 ? 8.0 : 10.0); }

/// Grain species and gravity (SPEC §1).
struct GrainParams {
  double size_ratio = 0.0;       ///< σ_l/σ_s; 0 = dimension default (1.4 in 2D, 1.2 in 3D)
  double gravity = 1e-4;         ///< g'
  double ratio(int dim) const { return size_ratio > 0 ? size_ratio : (dim == 2 ? 1.4 : 1.2); }
};

/// The external force of P8 (E5) on one grain: F_ext(t) = F·min(1, (t − t_start)/T_r)·ê, 0 before t_start. Set by
/// the dislodging trial (src/protocols/dislodging_trial.hpp), not a config key. It is y-independent, so it rides
/// on the gravity term (kTermGravity): in every integrator's rhs, the IMEX explicit part, Verlet's force pass and
/// S(tol)'s |F| alike, with a zero Jacobian.
struct ExternalForce {
  std::int64_t grain_id = -1;         ///< global id of the (mobile) grain it acts on; < 0 = none
  double magnitude = 0.0;             ///< F [Kσ_s]
  double direction[3] = {1, 0, 0};    ///< ê in the model's components: (x, z) in 2D, (x, y, z) in 3D
  double start = 0.0;                 ///< t_start
  double ramp_time = 100.0;           ///< T_r (≤ 0: a step at t_start)

  bool active() const { return grain_id >= 0; }
  /// min(1, (t − t_start)/T_r), clamped at 0 before t_start
  double ramp(double t) const {
    if (t < start) return 0.0;
    return ramp_time > 0 ? std::min(1.0, (t - start) / ramp_time) : 1.0;
  }
};

/// Everything physical about a scene.
struct PhysicsParams {
  int dim = 2;
  GrainParams grains;
  ContactParams contact;
  FluidParams fluid;
  PlateParams plate;
  double box_length = 0.0;       ///< L_x (= L_y in 3D), periodic (E19)
  ExternalForce external_force;  ///< P8 only (E5); unset by default

  /// E1: ρ_g = m_s/(πσ_s²/4) in 2D, m_s/(πσ_s³/6) in 3D. E2: ρ_f = (2/3)ρ_g.
  double fluid_density() const { return (2.0 / 3.0) * (dim == 2 ? 4.0 / M_PI : 6.0 / M_PI); }
  /// E3: B1 = 3πρ_fνσ
  double drag_linear(double sigma) const { return 3.0 * M_PI * fluid_density() * fluid.viscosity * sigma; }
  /// E3: B2 = πρ_fσ²/20 in 3D, 0 in 2D
  double drag_quadratic(double sigma) const {
    return dim == 3 ? M_PI * fluid_density() * sigma * sigma / 20.0 * (fluid.viscosity > 0 ? 1.0 : 0.0) : 0.0;
  }
  /// E20b: B3 = B1 σ²/3, Stokes's rotational drag 8πρ_fν a³ on a sphere written through B1
  double drag_rotational(double sigma) const { return drag_linear(sigma) * sigma * sigma / 3.0; }
  /// E28: v_f0 from Θ, cancellation-free; uses the small grain (σ_s = m_s = 1).
  double flow_speed() const {
    const double c = 1.5 * fluid.shields * 1.0 * grains.gravity;
    const double b1 = drag_linear(1.0), b2 = drag_quadratic(1.0);
    if (c == 0.0) return 0.0;
    return 2.0 * c / (b1 + std::sqrt(b1 * b1 + 4.0 * b2 * c));
  }
};

}  // namespace dem
