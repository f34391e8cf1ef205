// config.hpp — scene configuration: TOML text → validated SceneConfig.
//
// Every key has SPEC §1's default (see docs/config-keys.md). Unknown keys, wrong types and values out of
// range throw dem::ConfigError naming the key and the value, e.g.
//   config error: key 'contact.friction' = -1: must be >= 0
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "ode_system.hpp"
#include "params.hpp"

namespace dem {

/// Where the initial bed comes from.
struct BedSpec {
  std::string source = "lattice";  ///< "lattice" (SPEC P0) or the path of a state file to start from
  int n_grains = 800;              ///< N (even: half small, half large)
  std::uint64_t seed = 1;          ///< random species permutation (P0); identifies the bed
  double lattice_factor = 1.01;    ///< l_c = lattice_factor · σ_l
  int sites_x = 0;                 ///< lattice sites along x (and y in 3D); 0 = 200 (2D) or 13 (3D)
  /// [C, decided] initial velocity components uniform in [−s, s] (seeded), P0. A square lattice at rest
  /// only ever moves vertically, so s = 0 keeps perfect columns even under P1 vibration.
  double velocity_noise = 1e-3;
};

/// Time steppers (SPEC §11); config names in method_name().
enum class IntegratorMethod { Verlet, VerletContinuous, Erk, Imex, Dirk, Mri, Auto };
/// Linear solvers of the implicit stages: sparse direct (KLU) on the whole Newton matrix, KLU on its Schur
/// complement on (v | ω) (x and ζ eliminated), or matrix-free Krylov (SPGMR).
enum class LinearSolver { Klu, KluReduced, Spgmr, GmresReduced };
/// The ARKODE method a Verlet (or ERK) run hands over to once the bed has stopped colliding
/// (integrator.handover_method).
enum class HandoverMethod { None, Erk, Imex, Dirk };

/// Config names: "verlet", "verlet_continuous", "erk", "imex", "dirk", "mri", "auto" (resolved by
/// protocols::resolve_auto_method before a run; no integrator is made for it); "klu", "klu_reduced", "spgmr",
/// "gmres_reduced".
const char* method_name(IntegratorMethod method);
const char* linear_solver_name(LinearSolver solver);
/// The method of a config name; ConfigError naming key 'integrator.method' if there is none.
IntegratorMethod method_named(const std::string& name);
/// The linear solver of a config name; ConfigError naming key 'integrator.linear_solver' if there is none.
LinearSolver linear_solver_named(const std::string& name);
inline std::ostream& operator<<(std::ostream& os, IntegratorMethod m) { return os << method_name(m); }
inline std::ostream& operator<<(std::ostream& os, LinearSolver s) { return os << linear_solver_name(s); }
inline bool is_verlet(IntegratorMethod m) { return m == IntegratorMethod::Verlet || m == IntegratorMethod::VerletContinuous; }

/// Time integrator and its settings.
struct IntegratorSettings {
  IntegratorMethod method = IntegratorMethod::Verlet;
  double dt = 0.0;                 ///< fixed step; 0 = t_c,ss/50 (Verlet) [time]
  std::string table;               ///< ARKODE table name; empty = method default
  std::string table_key = "integrator.table";  ///< the key `table` came from, for messages (handover_table)
  double rtol = 1e-6;
  double atol_x = 1e-8;            ///< absolute tolerances per block [σ_s], [velocity], [1/time], [σ_s]
  double atol_v = 1e-10;
  double atol_w = 1e-10;
  double atol_xi = 1e-8;
  double h_init = 0.0;             ///< 0 = ARKODE's estimate
  double h_max = 0.0;              ///< 0 = no limit
  /// erk, mri's fast ERK: each step ≤ the table's real stability interval over the spectral radius of ∂f/∂y,
  /// estimated by power iteration (integrators/stability_bound.hpp)
  bool stability_bound = false;
  long max_steps = 100000000;      ///< per advance call
  bool fixed_step = false;         ///< ARKODE fixed-step mode with step dt
  bool root_events = false;        ///< locate contact onset/release (δ = 0) with root finding
  LinearSolver linear_solver = LinearSolver::KluReduced;
  long lsetup_frequency = 1;       ///< klu_reduced, gmres_reduced: ARKStepSetLSetupFrequency; > 1 with the restarted Newton test
  TermMask implicit_terms = kDefaultImplicitTerms;
  /// mri (MRIStep): the slow terms, integrated with the fixed outer step slow_step and the explicit MRI coupling
  /// slow_table (empty = ARKODE_MIS_KW3); every other term is fast, integrated by an adaptive explicit ARKStep with
  /// `table` (empty = ARKODE_BOGACKI_SHAMPINE_4_2_3), rtol/atol, h_init and h_max
  TermMask slow_terms = kDefaultSlowTerms;
  double slow_step = 2.0;          ///< [time] the fixed slow step H (mri)
  std::string slow_table;          ///< MRI coupling name (mri); empty = ARKODE_MIS_KW3
  bool post_step_truncation = false;  ///< ARKODE: apply E13a in the post-step hook (voids error control)
  /// [velocity] ARKODE, until the hand-over: hold grains that are quiet at this speed, and whose neighbours are,
  /// out of the state (ode_system.hpp set_freeze_speed, MODEL.md §11); 0 = off
  double freeze_speed = 0.0;
  /// Verlet → ARKODE or ERK → IMEX/DIRK hand-over: at the first check with |v|max < handover_speed (plate at
  /// rest), the run goes on with handover_method and the ARKODE settings above (None: the method to the end),
  /// with handover_table and handover_rtol in place of table and rtol where they are set
  HandoverMethod handover_method = HandoverMethod::None;
  double handover_speed = 1e-5;    ///< [velocity]
  double handover_hold = 0.0;      ///< [time] the speed test must hold at every check for this long (0: first check)
  std::string handover_table;      ///< the handed-over method's table; empty = table
  double handover_rtol = 0.0;      ///< the handed-over method's rtol; 0 = rtol
};

/// The settings the run continues with after the hand-over: these, with method = handover_method and the
/// hand-over's table and rtol where set.
IntegratorSettings handover_settings(const IntegratorSettings& s);

/// Neighbour list (cell list with a skin).
struct NeighborSettings {
  double skin = 0.3;               ///< slots cover pairs within cut-off + skin [σ_s]
  int rebuild_every = 0;           ///< 0 = when a displacement exceeds 0.4·skin (stages beyond skin/2 are refused); n > 0 = every n steps
};

/// Run control: horizon, stopping test S(tol) (§8.0), outputs.
struct RunSettings {
  double t_end = 1e6;              ///< time cap; P5–P7 run to T_d = 1e7
  bool stop_at_rest = true;        ///< end early once S(stop_tolerance) holds
  double stop_tolerance = 1e-10;
  double check_interval = 10.0;    ///< Δt_chk
  std::string output = "bed.h5";   ///< final state file
  double checkpoint_interval = 600.0;  ///< wall seconds between checkpoints (0 = never)
  double progress_interval = 10.0;     ///< wall seconds between progress lines on stderr
  double history_interval = 0.0;       ///< simulated time between rows of <output>.history.csv (0 = none)
  double snapshot_interval = 0.0;      ///< simulated time between states in <output>.snapshots.h5 (0 = none)
  double overlap_warn = 0.1;       ///< warn when the largest overlap exceeds this [σ_s] (SPEC §12.1)
  double overlap_limit = 0.5;      ///< rhs returns "recoverable" above this overlap [σ_s]
  double wall_limit = 0.0;         ///< wall seconds after which the run checkpoints and exits (status 3); 0 = none
};

/// The protocol phases of `demark phase` / `demark chain` (MODEL.md §8, P1–P10). Durations count from the
/// phase's start state, whatever its time; `demark run` ignores this table.
struct ProtocolSettings {
  double rest_cap = 1e7;           ///< cap of every wait for S(tol): P2, the rest after P6 [time]
  double flow_duration = 1e7;      ///< T_d of P5 and P6 [time]
  double window = 0.0;             ///< T_w of P7; 0 = 1e4 (2D), 5e4 (3D) [time]
  double creep_speed = 1e-6;       ///< outcome `creep`: at the cap, forces balanced and |v|, |ω| below this (§8.0)
  bool creep_passes = true;        ///< P5 counts `creep` as at rest (false: strictly S, the paper's test)
  double erosion_fraction = 0.1;   ///< f_p above which a flow run is `eroded` and stops (E33, T18)
  double theta_min = 0.1;          ///< P5 grid Θ_min, Θ_min + step, …, Θ_max
  double theta_max = 1.8;
  double theta_step = 0.1;
  double theta_refine = 0.02;      ///< P5 refinement step above the largest passing grid value
  bool theta_full_grid = true;     ///< P5 runs every grid value (to flag non-contiguous passing sets)
  double theta_c = 0.0;            ///< Θ_c for P6/P7/P8–P9; 0 = the one P5 recorded in the bed's history
  double theta_ratio = 0.8;        ///< Θ_p/Θ_c of P6, Θ/Θ_c of P7
  std::string reference;           ///< the control bed's file (P7 ⟨u_g⟩*, P9 ΔM_c, P10 Δ⟨φ⟩); "" = none
};

/// The integrator settings of a scene: those of IntegratorSettings with the method "auto" (auto_method.hpp).
inline IntegratorSettings scene_integrator_defaults() {
  IntegratorSettings s;
  s.method = IntegratorMethod::Auto;
  return s;
}

struct SceneConfig {
  PhysicsParams physics;
  BedSpec bed;
  IntegratorSettings integrator = scene_integrator_defaults();
  NeighborSettings neighbor;
  RunSettings run;
  ProtocolSettings protocol;
  std::string text;                ///< the TOML text it was parsed from (after overrides)
};

/// Parse and validate. `origin` names the source in messages (a file name or "<string>").
SceneConfig parse_config(const std::string& text, const std::string& origin = "<string>");
/// Read a file and parse it; FileError if it cannot be read.
SceneConfig load_config(const std::string& path);
/// Apply "key=value" overrides (dotted keys, TOML values) to TOML text, returning the new text.
/// `text_origin` names the text in a syntax error (the config file).
std::string apply_overrides(const std::string& text, const std::vector<std::string>& assignments,
                            const std::string& text_origin = "<string>");
/// The dotted key of a "key=value" assignment, trimmed ("" if there is no '=').
std::string override_key(const std::string& assignment);
/// Every config key ("table.key"), in schema order.
std::vector<std::string> config_keys();
/// Whether the TOML text sets the dotted key (e.g. "scene.dim") itself.
bool config_sets(const std::string& text, const std::string& dotted, const std::string& origin = "<string>");
/// The default scene of the README quick start, as TOML text: every key at its default, with its doc.
std::string default_config_text();
/// The key table of docs/config-keys.md (markdown), generated from the schema; `demark keys` prints it.
std::string config_keys_markdown();
/// Every key's value for the state file's /parameters group: numbers (floats and integers) ...
std::vector<std::pair<std::string, double>> config_numbers(const SceneConfig& config);
/// ... and every other key (bools, strings, choices, lists) as its TOML text.
std::vector<std::pair<std::string, std::string>> config_texts(const SceneConfig& config);

}  // namespace dem
