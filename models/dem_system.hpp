// dem_system.hpp — DemSystem<D>: the DEM right-hand side (E4–E26) for D = 2 (x–z plane) or 3.
//
// State (state_layout.hpp): x, v (D per mobile grain), ω (s per mobile grain) and ζ (D per slot); the last
// two only when some friction coefficient is > 0. Slots are the neighbour pairs within a_i + a_j + skin
// (grain–grain, grain–fixed grain) and the grains within skin of the plate's highest position; their order
// is the sorted PairKey order, so ζ follows global ids, not array positions (contact_store.hpp).
//
// Model choices written down here (see README "Model choices"):
//  - a slot whose pair is not in contact (δ ≤ 0) has dζ/dt = 0 and applies no force; its ζ is zeroed at the
//    next rebuild (ARKODE) or at once (Verlet, E14). Under E13b |ζ| ≤ 3μδ → 0 at separation, so what is
//    left there is of the size of the integration error.
//  - a slot whose μ is 0 has no tangential force and dζ/dt = 0.
//  - φ_i (E22) is evaluated in every rhs call, only when the fluid moves (v_f0 ≠ 0); at rest f(φ) is unused.
//  - an overlap above overlap_limit or a stage displacement above skin/2 returns "recoverable" (+1).
#pragma once

#include <vector>

#include "contact_laws.hpp"
#include "dem_model.hpp"
#include "dim.hpp"

namespace dem {

template <int D>
class DemSystem final : public DemModel {
 public:
  using Vec = typename Dim<D>::Vec;
  using Spin = typename Dim<D>::Spin;
  static constexpr int kS = Dim<D>::kSpin;
  static constexpr int kUp = Dim<D>::kUp;

  DemSystem(const PhysicsParams& physics, const Bed& bed, const ModelOptions& options);

  // OdeSystem
  Eigen::Index size() const override { return layout_.size(); }
  const StateLayout& layout() const override { return layout_; }
  std::uint64_t topology_version() const override { return topology_version_; }
  int rhs_terms(double t, const double* y, double* ydot, TermMask mask) override;
  RebuildResult rebuild(double t, std::vector<double>& y, bool force) override;
  int verlet_history_and_rhs(double t, double dt, double* y, double* ydot, bool discrete_coulomb) override;
  std::string describe_component(Eigen::Index k) const override;

  // DemModel
  std::vector<double> initial_state() const override { return initial_state_; }
  Bed bed_at(double t, const double* y) const override;
  bool at_rest(double t, const double* y, double tol) override;
  BedDiagnostics diagnostics(double t, const double* y) override;
  Eigen::Index active_contacts(double t, const double* y) const override;
  const PhysicsParams& physics() const override { return physics_; }

  /// Overlap δ of slot k at (t, y) (> 0 in contact). Used by tests and root finding.
  double slot_overlap(Eigen::Index k, double t, const double* y) const;
  const std::vector<PairKey>& slot_keys() const { return slot_keys_; }

 private:
  /// One neighbour pair with everything that is constant between rebuilds.
  struct Slot {
    std::int32_t i = -1, j = -1;    ///< state indices of first / second grain (−1: fixed grain or plate)
    std::int32_t gi = -1, gj = -1;  ///< bed indices (gj = −1 for the plate)
    Vec shift = Vec::Zero();        ///< periodic image shift: r_ij = x_i − x_j + shift
    double a_i = 0, a_j = 0;        ///< radii (a_j unused for the plate)
    double sigma = 0;               ///< σ_ij = a_i + a_j (sum of radii)
    double dashpot = 0;             ///< c = γ m_ij (E10; m_ij → m_mobile against fixed grains and the plate)
    double mu = 0;                  ///< μ or μ_wall
    bool plate = false;
  };
  /// A pair for the packing fraction (E22): both directions contribute.
  struct PhiPair {
    std::int32_t i = -1, j = -1, gi = -1, gj = -1;
    Vec shift = Vec::Zero();
  };

  template <bool kVerlet>
  int contact_pass(double t, const double* y, double* ydot, TermMask mask, double dt, bool discrete, double* xi,
                   bool check_overlap);
  void motion_extremes(double t, const double* y, BedDiagnostics& d);
  void body_forces(double t, const double* y, double* ydot, TermMask mask);
  void compute_packing_fractions(const double* y);
  void build_slots(const Eigen::MatrixXd& x_all);
  Eigen::MatrixXd all_positions(const double* y) const;
  Vec position(std::int32_t state_index, std::int32_t grain, const double* y) const {
    return state_index >= 0 ? Vec(Eigen::Map<const Vec>(y + layout_.x.offset + D * state_index)) : fixed_x_.col(grain);
  }

  // inputs: constant for the model's lifetime
  PhysicsParams physics_;
  ModelOptions options_;
  Bed bed_;                                   ///< static grain data (ids, radii, masses, fixed flags) and fixed x
  Eigen::Matrix<double, D, Eigen::Dynamic> fixed_x_;   ///< positions of all grains at construction (fixed ones used)
  std::vector<std::int32_t> state_index_;     ///< grain → mobile index, −1 if fixed (n_grains)
  std::vector<std::int32_t> mobile_grain_;    ///< mobile index → grain (n_mobile)
  Eigen::VectorXd mass_, inv_mass_, inv_inertia_, drag_b1_, drag_b2_, test_radius_;  ///< per mobile grain
  bool friction_ = false;                     ///< ω and ζ are in the state
  bool drag_ = false;                         ///< ν > 0
  bool flow_ = false;                         ///< v_f0 ≠ 0: φ_i and f(φ) needed
  double flow_speed_ = 0.0;                   ///< v_f0 (E28)
  Vec flow_dir_ = Vec::Zero();                ///< r̂_f (E21)
  double a_large_ = 0.0;
  models::TangentialCundallStrack<D> grain_law_, plate_law_;

  // per rebuild
  StateLayout layout_;
  std::uint64_t topology_version_ = 0;
  std::vector<Slot> slots_;
  std::vector<PairKey> slot_keys_;
  std::vector<PhiPair> phi_pairs_;
  Eigen::Matrix<double, D, Eigen::Dynamic> x_at_build_;  ///< mobile positions at the last build (skin test)
  std::vector<double> initial_state_;

  // per rhs scratch
  std::vector<double> phi_;                   ///< φ_i per mobile grain
  std::vector<double> scratch_;               ///< ydot for at_rest()/diagnostics
};

}  // namespace dem
