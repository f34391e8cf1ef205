// dem_model.hpp — the DEM model of SPEC §0–§5 as an OdeSystem, dimension-independent face.
//
// DemModel::create() builds DemSystem<2> or DemSystem<3> (dem_system.hpp) from a Bed. The model owns the
// neighbour list, the slot order of the ζ block and the static grain data; the integrator owns y and time.
#pragma once

#include <memory>
#include <vector>

#include "bed.hpp"
#include "config.hpp"
#include "ode_system.hpp"
#include "params.hpp"

namespace dem {

struct ModelOptions {
  double skin = 0.3;           ///< neighbour-list skin [σ_s]
  double overlap_limit = 0.5;  ///< rhs returns "recoverable" above this overlap [σ_s]
};

/// Summary of a state for `demark inspect` and run logs.
struct BedDiagnostics {
  Eigen::Index n_grains = 0, n_mobile = 0, n_fixed = 0;
  Eigen::Index n_slots = 0;           ///< neighbour-pair slots (cut-off + skin)
  Eigen::Index n_contacts = 0;        ///< grain–grain pairs with δ > 0 (mobile–mobile and mobile–fixed)
  Eigen::Index n_plate_contacts = 0;  ///< grains touching the plate
  double kinetic_energy = 0.0;        ///< Σ ½mv² + ½Iω²
  double elastic_energy = 0.0;        ///< Σ ½Kδ² + ½K_t|ζ_t|² over active contacts
  double max_overlap = 0.0;           ///< largest δ (grain–grain or plate)
  double bed_height = 0.0;            ///< H: mean probe height minus the probe radius (P4, E32)
  double packing_fraction = 0.0;      ///< grain area (volume) / (L·H) (2D) or (L²·H) (3D)
  double max_force = 0.0, max_torque = 0.0, max_speed = 0.0, max_spin = 0.0;  ///< for S(tol) (§8.0)
  // why a bed is not at rest (SPEC §5 "Coulomb creep", E20b)
  Eigen::Index n_at_cap = 0;          ///< contacts with K_t|ζ_t| ≥ F_max(1 − 1e-12), F_max = μKδ (μ|F_n| with
                                      ///< contact.convention = "lammps"): sliding or about to (E11, E13)
  double max_slip_speed = 0.0;        ///< largest |u| of E12 before the E13b sweep: tangential contact-point speed
  Eigen::Index n_single_contact_spinners = 0;  ///< grains with one contact and |ω·n| ≥ tol (3D; nothing damps it
                                               ///< without E20b)
  /// The mobile grains farthest from S(tol), worst first: id, the quantity (|F|, |T|, |v|, |ω|) and its value.
  struct Blocker {
    std::int64_t grain_id = -1;
    const char* quantity = "";
    double value = 0.0;
  };
  std::vector<Blocker> blockers;      ///< at most 5, only grains that fail S(tol)
};

class DemModel : public OdeSystem {
 public:
  /// y at the bed the model was built from (x, v, ω of mobile grains; ζ remapped onto the slots).
  virtual std::vector<double> initial_state() const = 0;
  /// The full bed (mobile and fixed grains, contact history) at (t, y).
  virtual Bed bed_at(double t, const double* y) const = 0;
  /// SPEC §8.0 S(tol): |F_i|, |T_i|, |v_i|, |ω_i| < tol for every mobile grain (fresh rhs evaluation).
  virtual bool at_rest(double t, const double* y, double tol) = 0;
  /// Counts, energies, extremes and what keeps S(rest_tolerance) from holding (a fresh rhs evaluation).
  virtual BedDiagnostics diagnostics(double t, const double* y, double rest_tolerance) = 0;
  /// Number of contacts (grain–grain and plate) with δ > 0.
  virtual Eigen::Index active_contacts(double t, const double* y) const = 0;
  /// The largest |v| of the non-basal grains at (t, y): those in y and those in free flight out of it (frozen
  /// grains have v = 0; integrator.freeze_speed). No rhs evaluation.
  virtual double max_grain_speed(double t, const double* y) const = 0;
  virtual const PhysicsParams& physics() const = 0;

  static std::unique_ptr<DemModel> create(const PhysicsParams& physics, const Bed& bed, const ModelOptions& options);
};

/// The model of a scene (shared by the CLI, the benchmarks and the tests): its physics with the neighbour skin
/// and the overlap limit of its config. config.physics.box_length must be resolved (scene.hpp).
std::unique_ptr<DemModel> make_model(const SceneConfig& config, const Bed& bed);

/// P4 (E32): probe heights z_hit over n_b (2D) or n_b² (3D) bins, with probe radius r_p = 0.25; returns the
/// bed height H = mean(z_hit) − r_p and fills the distinct mobile maximisers (surface grains) if requested.
double probe_bed_height(const Bed& bed, double box_length, std::vector<Eigen::Index>* surface = nullptr,
                        double probe_radius = 0.25);

}  // namespace dem
