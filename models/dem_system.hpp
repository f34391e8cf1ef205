// dem_system.hpp — DemSystem<D>: the DEM right-hand side (E4–E26) for D = 2 (x–z plane) or 3.
//
// State (state_layout.hpp): x, v (D per mobile grain), ω (s per mobile grain) and ζ (D per slot); the last
// two only when some friction coefficient is > 0. Slots are the neighbour pairs within a_i + a_j + skin
// (grain–grain, grain–fixed grain) and the grains within skin of the plate's highest position; their order
// is the sorted PairKey order, so ζ follows global ids, not array positions (contact_store.hpp).
//
// Model choices written down here (see docs/model-choices.md):
//  - a slot whose pair is not in contact (δ ≤ 0) has dζ/dt = 0 and applies no force inside a step; its ζ
//    is deleted (E14) at the end of the step in which the pair separated: by the Verlet update itself, and
//    for ARKODE by delete_separated_history() followed by an integrator reset. So the trajectory does not
//    depend on when rebuilds happen. (Under E13b |ζ| ≤ 3μδ → 0 at separation, so what is deleted is of the
//    size of the integration error.)
//  - a slot whose μ is 0 has no tangential force and dζ/dt = 0.
//  - φ_i (E22) is evaluated in every rhs call, only when the fluid moves (v_f0 ≠ 0); at rest f(φ) is unused.
//  - an overlap above overlap_limit or a stage displacement above skin/2 returns "recoverable" (+1).
//
//  - freezing (integrator.freeze_speed > 0, an integrator's approximation, not a model change; MODEL.md §11):
//    grains that are quiet and whose neighbours within the skin are quiet are held where they are, out of y,
//    like basal grains but with their true masses in E10; frozen–frozen pairs keep their ζ aside (parked_). See
//    rebuild() in dem_system.cpp for the rules.
//  - the rotational drag T_f = −B3 ω (E20b) acts only when the state has spins and ν > 0 (term
//    kTermDragRotational, implicit by default with the linear drag).
//
// Jacobian (SPEC §11 IMEX): J = ∂f_mask/∂y in CSC. The pattern is built once per mask and rebuild: for every
// slot, rows (v, ω of its mobile grains, ζ_slot) × columns (x, v, ω of its mobile grains, ζ_slot), whether the
// pair is in contact or not (entries of separated pairs hold 0), plus (x_k, v_k) for the kinematics, the v
// blocks of the drag and the whole diagonal (which holds the rotational drag −B3/I). Values of a slot are the forward-mode AD derivative
// (Eigen::AutoDiffScalar, one direction per local variable) of the same slot_kernel() the rhs runs, so J is the
// exact derivative of the branch (contact, stick/slip, E13b sweep) the rhs takes at y. jacobian_times() runs the
// kernel with one AD direction (v) per slot, so it equals J·v up to rounding.
#pragma once

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "contact_kernel.hpp"
#include "contact_simd.hpp"
#include "dem_model.hpp"
#include "dim.hpp"
#include "fluid_drag.hpp"
#include "neighbor_list.hpp"
#include "phi_simd.hpp"

namespace dem {

/// Whether a[0..n) are all finite (and their sum does not overflow): the test of every evaluation's output. Four
/// partial sums (k mod 4): one running sum is a chain of dependent additions, one add latency per entry (it was
/// 14% of an ERK run); the sums feed only this test.
inline bool finite_entries(const double* a, Eigen::Index n) {
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  Eigen::Index k = 0;
  for (; k + 4 <= n; k += 4) s0 += a[k], s1 += a[k + 1], s2 += a[k + 2], s3 += a[k + 3];
  for (; k < n; ++k) s0 += a[k];
  return std::isfinite((s0 + s1) + (s2 + s3));
}

template <int D>
class DemSystem final : public DemModel, public SecondOrderSystem {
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
  bool set_freeze_speed(double speed) override;
  Eigen::Index n_frozen() const override { return n_frozen_; }
  bool delete_separated_history(double t, double* y) override;
  static constexpr double kRebuildFraction = 0.4;  ///< rebuild above 0.4·skin (rhs refuses stages above skin/2)
  std::string describe_component(Eigen::Index k) const override;

  // Jacobian ∂f_mask/∂y (see "Jacobian" above). Supported terms: kinematics, normal spring and dashpot,
  // tangential, gravity (zero), linear drag, quadratic drag (exact while the fluid is at rest; under flow the
  // dependence of w_i on x through φ_i is ignored). Fluid forcing under flow (which depends on y only through
  // φ_i(x)) is not supported: jacobian_pattern() throws std::logic_error.
  const CscPattern& jacobian_pattern(TermMask mask) override;
  int jacobian_values(double t, const double* y, TermMask mask, double* values) override;
  int jacobian_times(double t, const double* y, const double* v, TermMask mask, double* jv) override;
  int n_root_functions() const override { return static_cast<int>(slots_.size()); }
  int root_functions(double t, const double* y, double* g) override;

  // SecondOrderSystem (the Verlet history update, fused with the force pass)
  int advance_history_and_forces(double t, double dt, double* y, double* ydot, bool discrete) override;

  // DemModel
  std::vector<double> initial_state() const override { return initial_state_; }
  Bed bed_at(double t, const double* y) const override;
  bool at_rest(double t, const double* y, double tol) override;
  BedDiagnostics diagnostics(double t, const double* y, double rest_tolerance) override;
  Eigen::Index active_contacts(double t, const double* y) const override;
  double max_grain_speed(double t, const double* y) const override;
  const PhysicsParams& physics() const override { return physics_; }

  /// Overlap δ of slot k at (t, y) (> 0 in contact). Used by tests and root finding.
  double slot_overlap(Eigen::Index k, double t, const double* y) const;
  const std::vector<PairKey>& slot_keys() const { return slot_keys_; }
  /// Mobile index → grain (array index of the bed), for tests.
  const std::vector<std::int32_t>& mobile_grains() const { return mobile_grain_; }
  /// Neighbour searches so far (a build without one reuses the last: rebuild(), "The neighbour search"), for tests.
  std::uint64_t neighbor_searches() const { return n_searches_; }
  /// Branch of slot k at (t, y) for tests: −1 not in contact, else bit 0 = E11 slip branch, bit 1 = E13b sweep
  /// active (tangential term on).
  int slot_branch(Eigen::Index k, double t, const double* y) const;

 private:
  /// One neighbour pair with everything that is constant between rebuilds (contact_kernel.hpp).
  using Slot = models::ContactSlot<D>;
  /// A pair for the packing fraction (E22): both directions contribute.
  /// Local variables of a slot: x_i, x_j, v_i, v_j, ω_i, ω_j, ζ (offsets below); local rows: v_i, v_j, ω_i,
  /// ω_j, ζ. A local variable that is not in the state (fixed grain, plate, frictionless) is a constant.
  static constexpr int kLocX = 0, kLocV = 2 * D, kLocW = 4 * D, kLocXi = 4 * D + 2 * kS, kNLocal = 5 * D + 2 * kS;
  static constexpr int kRowV = 0, kRowW = 2 * D, kRowXi = 2 * D + 2 * kS, kNRows = 3 * D + 2 * kS;
  /// Jacobian pattern of one mask with the map (slot, local row, local variable) → nz index.
  struct JacobianCache {
    TermMask mask = 0;
    std::uint64_t version = 0;
    CscPattern pattern;
    bool contacts = false;                 ///< some contact term in the mask
    std::vector<std::int64_t> slot_nz;     ///< n_slots × kNRows × kNLocal, −1 where row or variable is absent
    std::vector<std::int64_t> kin_nz;      ///< per x component: nz of (x_k, v_k)
    std::vector<std::int64_t> vblock_nz;   ///< per mobile grain D × D (column-major): nz of (v_k, v_k) entries
    std::vector<std::int64_t> wdiag_nz;    ///< per ω component: nz of (ω_k, ω_k) (rotational drag, E20b)
  };

  Eigen::Index local_variable(const Slot& s, std::size_t k, int c) const;  ///< state index or −1
  Eigen::Index local_row(const Slot& s, std::size_t k, int r) const;       ///< state index or −1
  double local_row_scale(const Slot& s, int r) const;                      ///< 1/m, −1/m, 1/I or 1
  models::ContactContext<D> contact_context(double t, TermMask mask) const;
  /// slot_kernel() at slot k with local variables of scalar type T; seed(q, c, index) sets the derivative.
  template <class T, class Seed>
  void eval_slot(std::size_t k, const models::ContactContext<D>& ctx, const double* y, Seed seed,
                 models::SlotRates<D, T>& out) const;
  /// The rates of slot k at (t, y) in double: eval_slot() without derivatives (slot_branch, diagnostics).
  void slot_rates(std::size_t k, const models::ContactContext<D>& ctx, const double* y,
                  models::SlotRates<D, double>& out) const;
  const JacobianCache& jacobian_cache(TermMask mask);
  void check_jacobian_mask(TermMask mask) const;
  int stage_status(const double* y) const;  ///< +1 if a grain moved beyond skin/2 since the build

  template <bool kVerlet>
  int contact_pass(double t, const double* y, double* ydot, TermMask mask, double dt, bool discrete, double* xi,
                   bool check_overlap);
  /// contact_pass() with contact.convention fixed (0 spec, 1 lammps) and, if kUsual, the usual model (dem_rhs.cpp);
  /// kOthers: only the slots that are not in the vector kernel's table (the plate's), into other_results_
  template <bool kVerlet, int kConvention, bool kUsual, bool kOthers = false>
  int contact_loop(const models::ContactContext<D>& ctx, const double* y, double* ydot, double dt, bool discrete,
                   double* xi, bool check_overlap);
  models::simd::PairArgs<D> pair_args(const models::ContactContext<D>& ctx, const double* y, double* ydot);
  void motion_extremes(double t, const double* y, BedDiagnostics& d);
  void body_forces(double t, const double* y, double* ydot, TermMask mask);
  void compute_packing_fractions(const double* y);
  void packing_fraction_terms(const double* y);
  void build_slots(const Eigen::MatrixXd& x_all);
  /// The slots from the neighbour pairs of a held set that is this one's or smaller (pairs of two held grains are
  /// skipped).
  void build_slots(const Eigen::MatrixXd& x_all, const std::vector<NeighborPair>& pairs);
  /// The neighbour pairs (cut-off + skin, and + a_l for φ under flow) but those of two held grains, in grain order.
  std::vector<NeighborPair> neighbor_pairs(const Eigen::MatrixXd& x_all, const std::vector<std::uint8_t>& held) const;
  /// state_index_, mobile_grain_ and the per-mobile arrays from held_
  void index_mobile_grains();
  /// y for the current mobile grains and slots from a bed's x, v, ω and a contact history (0 for other slots).
  std::vector<double> state_of(const Bed& bed, const ContactHistory& history) const;
  /// The grains to freeze at (t, y) (rebuild(), "Freezing"): the whole bed's rhs, with every grain in the state
  /// (the slots from the kept search: search_pairs_ at x_search_).
  std::vector<std::uint8_t> quiet_grains(double t, const Bed& now, const ContactHistory& history);
  /// The largest squared displacement of a mobile grain at y since the last build (the skin tests).
  double max_displacement2(const double* y) const;
  /// A grain next to a frozen one moves faster than freeze_speed_.
  bool boundary_woke(const double* y) const;
  /// |v| > freeze_speed_ or a|ω| > freeze_speed_: what thaws a frozen neighbour (rebuild(), "Freezing").
  bool faster_than_freeze(Eigen::Index g, const Vec& v, const Spin& w) const;
  /// τ = m/B1 of grain g and its terminal velocity v_T = −g′τ ẑ in fluid at rest (free flight).
  double drag_time(Eigen::Index g) const;
  Vec terminal_velocity(Eigen::Index g) const;
  /// Grain g in free flight at t: the exact solution of E4, E20 (linear), gravity and E20b without contacts.
  void flight_state(Eigen::Index g, double t, Vec& x, Vec& v, Spin& w) const;
  /// The same bed with every frozen grain back in the state (diagnostics of a bed with frozen grains).
  std::unique_ptr<DemSystem<D>> thawed(double t, const double* y) const;
  Eigen::MatrixXd all_positions(const double* y) const;
  Vec position(std::int32_t state_index, std::int32_t grain, const double* y) const {
    return state_index >= 0 ? Vec(Eigen::Map<const Vec>(y + layout_.x.offset + D * state_index)) : fixed_x_.col(grain);
  }

  // inputs: constant for the model's lifetime
  PhysicsParams physics_;
  ModelOptions options_;
  Bed bed_;                                   ///< static grain data (ids, radii, masses, fixed flags) and fixed x
  Eigen::Matrix<double, D, Eigen::Dynamic> fixed_x_;   ///< positions of the held grains (basal or frozen)
  std::vector<std::uint8_t> held_;            ///< grain not in the state: basal (bed_.fixed) or frozen (n_grains)
  std::vector<std::int32_t> state_index_;     ///< grain → mobile index, −1 if held (n_grains)
  std::vector<std::int32_t> mobile_grain_;    ///< mobile index → grain (n_mobile)
  Eigen::VectorXd mass_, inv_mass_, inv_inertia_, drag_b1_, drag_b2_, drag_b3_, test_radius_;  ///< per mobile grain
  std::vector<double> phi_self_;              ///< E22's self term of each mobile grain (d = 0), constant
  bool friction_ = false;                     ///< ω and ζ are in the state
  bool drag_ = false;                         ///< ν > 0
  bool drag_rotational_ = false;              ///< E20b: spins in the state, ν > 0 and fluid.rotational_drag on
  bool flow_ = false;                         ///< v_f0 ≠ 0: φ_i and f(φ) needed
  double flow_speed_ = 0.0;                   ///< v_f0 (E28)
  Vec flow_dir_ = Vec::Zero();                ///< r̂_f (E21)
  models::FlowProfile flow_profile_;          ///< f(φ) (E25, E26)
  double a_large_ = 0.0;
  std::int32_t external_grain_ = -1;          ///< P8's pushed grain (E5), −1 if none; never frozen
  std::int32_t external_index_ = -1;          ///< its mobile index
  Vec external_force_ = Vec::Zero();          ///< its F·ê (times the ramp at t)
  models::TangentialCundallStrack<D> grain_law_, plate_law_;

  // per rebuild
  StateLayout layout_;
  std::uint64_t topology_version_ = 0;
  std::vector<Slot> slots_;
  std::vector<PairKey> slot_keys_;
  models::simd::PhiTable<D> phi_table_;       ///< the φ pairs (E22; phi_simd.hpp), rebuilt with the slots
  /// grain → its row in the lane kernels' copies of the state (phi_simd.hpp, contact_simd.hpp): a mobile grain's
  /// is its state index, the held grains' rows follow
  std::vector<std::int32_t> row_;
  std::vector<double> row_x_, row_v_, row_w_;  ///< x, v and ω by row: the mobile rows copied from y by a pass,
                                               ///< the held ones' fixed x and v = ω = 0 (index_mobile_grains())
  std::vector<double> phi_term_[2];           ///< each φ pair's two terms
  models::simd::PairTable<D> pair_table_;      ///< the grain–grain slots for the vector kernel (rows of row_)
  /// slots_[pair_table_.others[q]], contiguous: on a large bed the scattered reads of them from slots_ missed
  /// the caches (RESULTS.md "Verlet cost against N")
  std::vector<Slot> other_slots_;
  Eigen::Matrix<double, D, Eigen::Dynamic> x_at_build_;  ///< mobile positions at the last build (skin test)
  std::vector<double> initial_state_;

  // freezing (integrator.freeze_speed; rebuild())
  double freeze_speed_ = 0.0;                 ///< v_q; 0 = off
  double collision_time_ = 0.0;               ///< t_c of the lightest pair, the time scale of the force test
  double next_classification_ = 0.0;          ///< time of the next full classification
  double classify_every_ = 20.0;              ///< [t_c] its interval (rebuild(): kClassifyEvery, backed off)
  Eigen::Index n_frozen_ = 0;                 ///< grains out of the state other than basal ones: frozen or flying
  std::vector<std::uint8_t> frozen_;          ///< per grain: frozen (held at rest)
  // free flight (rebuild(), "Free flight"): grains without any slot, advanced in closed form from (t0, x0, v0, ω0)
  bool free_flight_ = false;                  ///< allowed: freezing on, linear drag only (2D), fluid at rest
  std::vector<std::uint8_t> flying_;          ///< per grain
  Eigen::Matrix<double, D, Eigen::Dynamic> flight_x0_, flight_v0_;
  Eigen::Matrix<double, kS, Eigen::Dynamic> flight_w0_;
  double flight_t0_ = 0.0;                    ///< the time of the last rebuild, from which every flight is written
  double flight_rebuild_at_ = std::numeric_limits<double>::infinity();    ///< a flying grain may be 0.4·skin away
  double flight_refuse_after_ = std::numeric_limits<double>::infinity();  ///< … skin/2: stages later are refused
  ContactHistory parked_;                     ///< ζ of the touching pairs of two held grains (one frozen)
  // the last neighbour search of a rebuild with freezing, kept for the next ones (rebuild(), "The neighbour search")
  std::vector<NeighborPair> search_pairs_;
  Eigen::MatrixXd x_search_;                  ///< every grain's position at that search
  bool search_valid_ = false;                 ///< the last build was from it
  std::uint64_t n_searches_ = 0;
  std::vector<std::int32_t> boundary_;        ///< mobile indices with a slot to a frozen grain

  // per rhs scratch
  std::vector<double> phi_;                   ///< φ_i per mobile grain
  std::vector<double> scratch_;               ///< ydot for at_rest()/diagnostics
  std::vector<std::int32_t> pair_scratch_;    ///< the vector kernel's lists (contact_simd.hpp)
  models::simd::TouchingPairs<D> touching_pairs_;  ///< its in-contact pairs' table data, contiguous
  std::vector<models::simd::OtherSlotResult<D>> other_results_;  ///< its other slots' results
  /// One per mask asked for, dropped when topology_version_ changes. Held by pointer so that a pattern reference
  /// handed out stays valid until the next rebuild, whatever other masks are asked for meanwhile.
  std::vector<std::unique_ptr<JacobianCache>> jacobian_caches_;
};

}  // namespace dem
