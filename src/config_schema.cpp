// config_schema.cpp — the key table (see config_schema.hpp). A new key is one entry here plus its field
// in config.hpp / params.hpp and its use; parsing, default-config, the table of docs/config-keys.md and /parameters follow.
// Units are those of MODEL.md §1 (σ_s = m_s = K = 1); equation numbers are MODEL.md's (= SPEC's).
#include "config_schema.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <type_traits>

#include "errors.hpp"

namespace dem {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr Range kAny{};
constexpr Range kPositive{0, kInf, true, false};
constexpr Range kNonNegative{0, kInf, false, false};
constexpr Range kFraction{0, 1, true, true};
constexpr Range kAtLeastOne{1, kInf, false, false};
constexpr Range kIntSteps{1, 2147483647, false, false};  // ARKODE takes an int

/// the field a key sets, as an accessor that works on const and non-const configs
#define DEM_FIELD(path) [](auto& c) -> auto& { return c.path; }

template <typename Field>
using FieldType = std::remove_reference_t<decltype(std::declval<Field>()(std::declval<SceneConfig&>()))>;

/// a float, integer, bool or string key
template <typename Field>
ConfigKey key(const char* dotted, const char* unit, Range range, const char* note, const char* doc, Field field) {
  using T = FieldType<Field>;
  ConfigKey k{dotted, KeyKind::Float, unit, range, note, doc, {}, false, {}, {}};
  if constexpr (std::is_same_v<T, double>) {
    k.get = [field](const SceneConfig& c) { return KeyValue(field(c)); };
    k.set = [field](SceneConfig& c, const KeyValue& v) { field(c) = std::get<double>(v); };
  } else if constexpr (std::is_same_v<T, bool>) {
    k.kind = KeyKind::Bool;
    k.get = [field](const SceneConfig& c) { return KeyValue(field(c)); };
    k.set = [field](SceneConfig& c, const KeyValue& v) { field(c) = std::get<bool>(v); };
  } else if constexpr (std::is_integral_v<T>) {
    k.kind = KeyKind::Int;
    k.get = [field](const SceneConfig& c) { return KeyValue(static_cast<std::int64_t>(field(c))); };
    k.set = [field](SceneConfig& c, const KeyValue& v) {
      const std::int64_t i = std::get<std::int64_t>(v);
      if (i < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
          (i > 0 && static_cast<std::uint64_t>(i) > static_cast<std::uint64_t>(std::numeric_limits<T>::max())))
        throw std::invalid_argument("out of range for its integer type");
      field(c) = static_cast<T>(i);
    };
  } else {
    static_assert(std::is_same_v<T, std::string>, "key(): unsupported field type");
    k.kind = KeyKind::String;
    k.get = [field](const SceneConfig& c) { return KeyValue(field(c)); };
    k.set = [field](SceneConfig& c, const KeyValue& v) { field(c) = std::get<std::string>(v); };
  }
  return k;
}

/// k, refusing the empty string (a string key)
ConfigKey non_empty(ConfigKey k) {
  k.non_empty = true;
  return k;
}

/// a string key with a fixed set of names; `names[i]` is the enum value static_cast<E>(i)
template <typename Field>
ConfigKey choice(const char* dotted, const char* doc, std::vector<std::string> names, Field field) {
  using E = FieldType<Field>;
  static_assert(std::is_enum_v<E>, "choice(): the field must be an enum");
  ConfigKey k{dotted, KeyKind::Choice, "–", kAny, "", doc, names, false, {}, {}};
  k.get = [field, names](const SceneConfig& c) { return KeyValue(names.at(static_cast<std::size_t>(field(c)))); };
  k.set = [field, names](SceneConfig& c, const KeyValue& v) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == std::get<std::string>(v)) field(c) = static_cast<E>(i);
  };
  return k;
}

/// TermMask bits by config name (ode_system.hpp), in bit order
const std::vector<std::pair<std::string, Term>>& term_names() {
  static const std::vector<std::pair<std::string, Term>> names = {
      {"kinematics", kTermKinematics},       {"normal_spring", kTermNormalSpring},
      {"normal_dashpot", kTermNormalDashpot}, {"tangential", kTermTangential},
      {"gravity", kTermGravity},             {"drag_linear", kTermDragLinear},
      {"drag_quadratic", kTermDragQuadratic}, {"fluid_forcing", kTermFluidForcing},
      {"drag_rotational", kTermDragRotational}};
  return names;
}

/// a StringList key of distinct term names (ode_system.hpp) setting a TermMask
template <typename Field>
ConfigKey term_list_key(const char* dotted, const char* doc, Field field) {
  std::vector<std::string> names;
  for (const auto& [name, bit] : term_names()) names.push_back(name);
  ConfigKey k{dotted, KeyKind::StringList, "–", kAny, "", doc, names, false, {}, {}};
  k.get = [field](const SceneConfig& c) {
    std::vector<std::string> listed;
    for (const auto& [name, bit] : term_names())
      if (field(c) & bit) listed.push_back(name);
    return KeyValue(listed);
  };
  k.set = [field](SceneConfig& c, const KeyValue& v) {
    TermMask mask = 0;
    for (const std::string& name : std::get<std::vector<std::string>>(v)) {
      for (const auto& [known, bit] : term_names()) {
        if (name != known) continue;
        if (mask & bit) throw std::invalid_argument("term " + toml_quote(name) + " listed twice");
        mask |= bit;
      }
    }
    field(c) = mask;
  };
  return k;
}

std::vector<ConfigKey> make_schema() {
  return {
      // [scene]
      key("scene.dim", "–", Range{2, 3}, "", "dimension (2D uses the x–z plane)", DEM_FIELD(physics.dim)),
      key("scene.box_length", "σ_s", kNonNegative, "0 = derived, else > 2·(σ_l + `neighbor.skin`)",
          "periodic length L_x (= L_y in 3D) (E19); 0 = `sites_x`·l_c from the lattice (P0)",
          DEM_FIELD(physics.box_length)),
      // [bed] (P0)
      non_empty(key("bed.source", "–", kAny, "`\"lattice\"` or a path (non-empty)",
                    "initial bed: the P0 lattice or a state file; a state file also supplies `scene.dim`, "
                    "`grains.size_ratio` (and the box length) unless you set them",
                    DEM_FIELD(bed.source))),
      key("bed.n_grains", "–", kAtLeastOne, "even for `\"lattice\"`", "N, half small and half large",
          DEM_FIELD(bed.n_grains)),
      key("bed.seed", "–", kNonNegative, "", "seed of the random species permutation (P0); identifies the bed",
          DEM_FIELD(bed.seed)),
      key("bed.lattice_factor", "–", kAtLeastOne, "", "l_c = lattice_factor·σ_l (P0), ≥ 1 so that sites do not overlap",
          DEM_FIELD(bed.lattice_factor)),
      key("bed.sites_x", "–", kNonNegative, "", "lattice sites along x (and y in 3D); 0 = 200 (2D) or 13 (3D)",
          DEM_FIELD(bed.sites_x)),
      key("bed.velocity_noise", "velocity", kNonNegative, "",
          "[C, decided] initial velocity components uniform in [−s, s] (seeded, P0); 0 = at rest, which keeps "
          "perfect columns (see \"Model choices\")",
          DEM_FIELD(bed.velocity_noise)),
      // [grains] (MODEL §1)
      key("grains.size_ratio", "–", Range{1, kInf, false, false, true}, "", "σ_l/σ_s; 0 = 1.4 (2D) or 1.2 (3D)",
          DEM_FIELD(physics.grains.size_ratio)),
      key("grains.gravity", "σ_s/time²", kNonNegative, "", "g′; the weight is m_i g′ along −z",
          DEM_FIELD(physics.grains.gravity)),
      // [contact] (E8–E18)
      key("contact.stiffness", "K", kPositive, "", "K, normal spring (E8)", DEM_FIELD(physics.contact.stiffness)),
      key("contact.tangential_stiffness", "K", kPositive, "", "K_t, tangential spring (E11)",
          DEM_FIELD(physics.contact.tangential_stiffness)),
      key("contact.restitution_coefficient", "–", Range{0, 1, true, false}, "", "e_n, sets the dashpot γ (E10)",
          DEM_FIELD(physics.contact.restitution_coefficient)),
      choice("contact.restitution",
             "`paper`: γ as printed in E10 (effective e ≈ 5e-5); `exact`: inverted so that e = e_n (§7)",
             {"paper", "exact"}, DEM_FIELD(physics.contact.restitution)),
      key("contact.friction", "–", kNonNegative, "", "μ, grain–grain Coulomb coefficient (E11, E13)",
          DEM_FIELD(physics.contact.friction)),
      key("contact.wall_friction", "–", kAny, "", "μ_wall at the plate (E18); < 0 = same as `friction`",
          DEM_FIELD(physics.contact.wall_friction)),
      choice("contact.rolling_term", "E12 rotation term: `weighted` (a_iω_i + a_jω_j)/σ_ij or `mean` ½(ω_i + ω_j)",
             {"weighted", "mean"}, DEM_FIELD(physics.contact.rolling_term)),
      key("contact.fixed_real_mass", "–", kAny, "", "fixed grains act with their true mass instead of ∞ (§4)",
          DEM_FIELD(physics.contact.fixed_real_mass)),
      choice("contact.convention",
             "contact forms of SPEC (E10–E15) or of LAMMPS's `gran/hooke/history`: dashpot γ_n m_ij with γ_n = γ of "
             "the s–s pair, Coulomb bound μ|F_n| including the dashpot, lever arm a_i in the slip and torque "
             "(MODEL.md §3a); `rolling_term` is then unused",
             {"spec", "lammps"}, DEM_FIELD(physics.contact.convention)),
      // [fluid] (E20–E28)
      key("fluid.viscosity", "σ_s²/time", kNonNegative, "", "ν; linear drag B1 = 3πρ_fνσ (E3, E20); 0 = no drag",
          DEM_FIELD(physics.fluid.viscosity)),
      key("fluid.shields", "–", kNonNegative, "> 0 needs `viscosity` > 0",
          "Θ; sets the flow speed v_f0 through E28 (0 = fluid at rest)", DEM_FIELD(physics.fluid.shields)),
      key("fluid.flow_angle_deg", "degrees", kAny, "0 or 180 in 2D", "α, flow direction (E21)",
          DEM_FIELD(physics.fluid.flow_angle_deg)),
      key("fluid.b", "–", kPositive, "", "exponent b of f(φ) (E25, E26)", DEM_FIELD(physics.fluid.b)),
      key("fluid.phi_m_2d", "–", kFraction, "", "φ_m of f_2D (E25)", DEM_FIELD(physics.fluid.phi_m_2d)),
      key("fluid.phi_t_3d", "–", kFraction, "< `phi_m_3d`", "φ_t of f_3D (E26)", DEM_FIELD(physics.fluid.phi_t_3d)),
      key("fluid.phi_m_3d", "–", kFraction, "> `phi_t_3d`", "φ_m of f_3D (E26)", DEM_FIELD(physics.fluid.phi_m_3d)),
      key("fluid.clamp_3d", "–", kAny, "", "clamp f_3D at 0 (E26)", DEM_FIELD(physics.fluid.clamp_3d)),
      choice("fluid.rotational_drag",
             "[C, decided] E20b torque −B3ω, B3 = B1σ²/3: `auto` = on in 3D, off in 2D; `off` = the paper's "
             "literal model. Acts only with spins in the state and ν > 0",
             {"auto", "on", "off"}, DEM_FIELD(physics.fluid.rotational_drag)),
      // [plate] (E17, P1)
      key("plate.vibrate", "–", kAny, "", "vibrate the bottom plate, z_b = z0 sin(ω_b t) (E17, P1)",
          DEM_FIELD(physics.plate.vibrate)),
      key("plate.amplitude", "σ_s", kNonNegative, "", "z0 (E17)", DEM_FIELD(physics.plate.amplitude)),
      key("plate.frequency", "1/time", kPositive, "", "ω_b (E17)", DEM_FIELD(physics.plate.frequency)),
      key("plate.duration", "time", kNonNegative, "", "T_b (P1)", DEM_FIELD(physics.plate.duration)),
      key("plate.vibration_start", "time", kNonNegative, "",
          "t_s: the vibration is z0 sin(ω_b (t − t_s)) from t_s on (`demark phase vibrate` sets it to the bed's time)",
          DEM_FIELD(physics.plate.vibration_start)),
      key("plate.vibration_end", "time", kNonNegative, "",
          "when vibration stops; 0 with `vibrate` = t_s + the first (2k+1)π/ω_b ≥ T_b (P1: 319π for T_b = 1000, "
          "ω_b = 1)",
          DEM_FIELD(physics.plate.vibration_end)),
      // [integrator] (§11)
      choice("integrator.method",
             "time stepper (§11); `mri` = multirate MRIStep: `slow_terms` with the fixed step `slow_step`, the rest "
             "by an adaptive explicit inner stepper; `auto` = chosen by the scene (docs/integrators.md \"auto\")",
             {"verlet", "verlet_continuous", "erk", "imex", "dirk", "mri", "auto"},
             DEM_FIELD(integrator.method)),
      key("integrator.dt", "time", kNonNegative, "", "fixed step; 0 = t_c,ss/50 ≈ 0.044 (Verlet)",
          DEM_FIELD(integrator.dt)),
      key("integrator.table", "–", kAny, "",
          "ARKODE Butcher table name, or demark's `DEMARK_DAMPED_5_2_3` (docs/integrators.md) (`mri`: the fast stepper's ERK table); \"\" = the method's default",
          DEM_FIELD(integrator.table)),
      key("integrator.rtol", "–", kPositive, "", "ARKODE relative tolerance", DEM_FIELD(integrator.rtol)),
      key("integrator.atol_x", "σ_s", kPositive, "", "absolute tolerance of positions", DEM_FIELD(integrator.atol_x)),
      key("integrator.atol_v", "velocity", kPositive, "", "absolute tolerance of velocities",
          DEM_FIELD(integrator.atol_v)),
      key("integrator.atol_w", "1/time", kPositive, "", "absolute tolerance of spins", DEM_FIELD(integrator.atol_w)),
      key("integrator.atol_xi", "σ_s", kPositive, "", "absolute tolerance of tangential elongations ζ",
          DEM_FIELD(integrator.atol_xi)),
      key("integrator.h_init", "time", kNonNegative, "", "first ARKODE step; 0 = ARKODE's estimate",
          DEM_FIELD(integrator.h_init)),
      key("integrator.h_max", "time", kNonNegative, "", "largest ARKODE step; 0 = no limit",
          DEM_FIELD(integrator.h_max)),
      key("integrator.stability_bound", "–", kAny, "",
          "`erk` and `mri`'s fast steps: no step longer than the table's real stability interval over the spectral "
          "radius of ∂f/∂y, estimated by power iteration every 128 attempted steps "
          "(integrators/stability_bound.hpp): the steps on a stiff bed stop overshooting the dashpots' stability "
          "limit and failing the error test; `auto` sets it under flow in 3D",
          DEM_FIELD(integrator.stability_bound)),
      key("integrator.max_steps", "–", kAtLeastOne, "", "steps allowed per advance call",
          DEM_FIELD(integrator.max_steps)),
      key("integrator.fixed_step", "–", kAny, "", "ARKODE fixed-step mode with step `dt`",
          DEM_FIELD(integrator.fixed_step)),
      key("integrator.root_events", "–", kAny, "", "locate contact onset/release (δ = 0) by root finding",
          DEM_FIELD(integrator.root_events)),
      choice("integrator.linear_solver",
             "linear solver of implicit stages: sparse direct (KLU) on the whole state (`klu`), KLU on the Schur "
             "complement on the velocities and spins (`klu_reduced`: x and ζ eliminated exactly, contacts not in "
             "force dropped; integrators/reduced_klu.hpp), matrix-free Krylov (`spgmr`), or GMRES on the same "
             "Schur complement with an ILU(0) preconditioner (`gmres_reduced`: cost per iteration linear in N; "
             "integrators/schur_gmres.hpp)",
             {"klu", "klu_reduced", "spgmr", "gmres_reduced"}, DEM_FIELD(integrator.linear_solver)),
      key("integrator.lsetup_frequency", "steps", kIntSteps, "",
          "`klu_reduced` and `gmres_reduced`: steps between refreshes of the Newton matrix I − γJ (ARKStepSetLSetupFrequency); "
          "above 1 the Newton test restarts its convergence-rate estimate at every stage (arkode_linear_solver.cpp), "
          "which makes the reuse safe",
          DEM_FIELD(integrator.lsetup_frequency)),
      term_list_key("integrator.implicit_terms", "terms in the implicit part f_I of IMEX (§11); the rest are explicit",
                    DEM_FIELD(integrator.implicit_terms)),
      term_list_key("integrator.slow_terms",
                    "`mri`: terms in the slow part, evaluated once per slow stage (default: the two that need the "
                    "packing fractions φ_i, E22); the rest are fast, integrated by the inner explicit stepper",
                    DEM_FIELD(integrator.slow_terms)),
      key("integrator.slow_step", "time", kPositive, "",
          "`mri`: the fixed slow step H (MRIStep); the fast steps inside it are adaptive (`table`, `rtol`, `atol_*`, "
          "`h_max`)",
          DEM_FIELD(integrator.slow_step)),
      key("integrator.slow_table", "–", kAny, "",
          "`mri`: the explicit MRI coupling, `ARKODE_MIS_KW3` (order 3), `ARKODE_MRI_GARK_ERK33a` (3) or "
          "`ARKODE_MRI_GARK_ERK45a` (4); \"\" = `ARKODE_MIS_KW3`",
          DEM_FIELD(integrator.slow_table)),
      key("integrator.post_step_truncation", "–", kAny, "",
          "ARKODE: apply E13a after each step (voids error control; the default is E13b)",
          DEM_FIELD(integrator.post_step_truncation)),
      key("integrator.freeze_speed", "velocity", kNonNegative, "",
          "ARKODE methods, until the hand-over (which thaws every grain): grains with |v|, |F|/m·t_c, a|ω| and "
          "a|T|/I·t_c all below this speed, with two neighbour layers of such grains around them, are held in place "
          "out of the state until a grain near them moves faster, and in 2D grains without a neighbour fly in "
          "closed form (an integrator's approximation, MODEL.md §11); 0 = off; `auto` sets 5e-7 under flow, 1e-6 "
          "at rest in 2D, 0 at rest in 3D",
          DEM_FIELD(integrator.freeze_speed)),
      choice("integrator.handover_method",
             "hand a Verlet run over to this ARKODE method, or an ERK run to `imex` or `dirk` (with the "
             "integrator.* settings above, `handover_table` and `handover_rtol` where set) at the first check with "
             "|v|max < `handover_speed` and the plate at rest, i.e. once the bed has stopped colliding; `none` = "
             "the method to the end",
             {"none", "erk", "imex", "dirk"}, DEM_FIELD(integrator.handover_method)),
      key("integrator.handover_table", "–", kAny, "",
          "the handed-over method's table; \"\" = `integrator.table` (an ERK run that hands over to IMEX needs "
          "both)", DEM_FIELD(integrator.handover_table)),
      key("integrator.handover_rtol", "–", kNonNegative, "",
          "the handed-over method's relative tolerance; 0 = `integrator.rtol`", DEM_FIELD(integrator.handover_rtol)),
      key("integrator.handover_speed", "velocity", kPositive, "",
          "the hand-over threshold on the largest grain speed (falling grains move at ~1e-4, a creeping bed at "
          "1e-8–1e-6; a 3D bed that rearranges in bursts can dip below 1e-5 early, benchmarks/RESULTS.md \"Long settles\")",
          DEM_FIELD(integrator.handover_speed)),
      key("integrator.handover_hold", "time", kNonNegative, "",
          "hand over only once |v|max < `handover_speed` has held at every check for this long (0 = at the first "
          "such check); guards against a bed that dips below the threshold between bursts of rearrangement (3D)",
          DEM_FIELD(integrator.handover_hold)),
      // [neighbor]
      key("neighbor.skin", "σ_s", kPositive, "", "neighbour-list skin; slots cover pairs within cut-off + skin",
          DEM_FIELD(neighbor.skin)),
      key("neighbor.rebuild_every", "steps", kNonNegative, "",
          "0 = rebuild when a displacement exceeds 0.4·skin (a stage that moved more than skin/2 is refused); "
          "n > 0 = every n steps",
          DEM_FIELD(neighbor.rebuild_every)),
      // [run] (§8.0)
      key("run.t_end", "time", kPositive, "",
          "time cap; the run ends earlier at rest (the protocols P5–P7 run to T_d = 1e7)", DEM_FIELD(run.t_end)),
      key("run.stop_at_rest", "–", kAny, "", "end early once S(`stop_tolerance`) holds (§8.0)",
          DEM_FIELD(run.stop_at_rest)),
      key("run.stop_tolerance", "–", kPositive, "",
          "tol of S: |F|, |T|, |v|, |ω| < tol for every mobile grain (§8.0)",
          DEM_FIELD(run.stop_tolerance)),
      key("run.check_interval", "time", kPositive, "",
          "Δt_chk: S is tested at the end of the first accepted step at or after each t0 + kΔt_chk; a check "
          "never ends or shortens a step (§8.0)",
          DEM_FIELD(run.check_interval)),
      non_empty(key("run.output", "–", kAny, "writable, not the input", "final state file (HDF5)",
                    DEM_FIELD(run.output))),
      key("run.checkpoint_interval", "wall s", kNonNegative, "", "wall-clock seconds between checkpoints; 0 = never",
          DEM_FIELD(run.checkpoint_interval)),
      key("run.progress_interval", "wall s", kNonNegative, "", "wall-clock seconds between progress lines on stderr",
          DEM_FIELD(run.progress_interval)),
      key("run.history_interval", "time", kNonNegative, "",
          "simulated time between rows of `<output>.history.csv` (the rest report as a time series); 0 = none; "
          "appended on `--resume`",
          DEM_FIELD(run.history_interval)),
      key("run.snapshot_interval", "time", kNonNegative, "",
          "simulated time between states in `<output>.snapshots.h5` (x, v, ω, φ_i per grain, the surface flag), "
          "counted from the run's start, at the first check at or after each; 0 = none",
          DEM_FIELD(run.snapshot_interval)),
      key("run.overlap_warn", "σ_s", kPositive, "", "warn when the largest overlap exceeds this (§12.1)",
          DEM_FIELD(run.overlap_warn)),
      key("run.overlap_limit", "σ_s", kPositive, "",
          "above this overlap the rhs returns \"recoverable\" and the step is cut", DEM_FIELD(run.overlap_limit)),
      key("run.wall_limit", "wall s", kNonNegative, "",
          "after this many wall seconds the run writes a checkpoint and exits with status 3 (a batch job's time "
          "limit; continue with the same command); 0 = none",
          DEM_FIELD(run.wall_limit)),
      // [protocol] (§8: the phases of `demark phase` and `demark chain`; times count from the phase's start)
      key("protocol.rest_cap", "time", kPositive, "", "cap of every wait for S: P2 settle, the rest after P6",
          DEM_FIELD(protocol.rest_cap)),
      key("protocol.flow_duration", "time", kPositive, "", "T_d of P5 (each Θ) and P6 (an early exit at rest)",
          DEM_FIELD(protocol.flow_duration)),
      key("protocol.window", "time", kNonNegative, "", "T_w of P7 (E35); 0 = 1e4 (2D), 5e4 (3D)",
          DEM_FIELD(protocol.window)),
      key("protocol.creep_speed", "velocity", kPositive, "",
          "outcome `creep` (§8.0): the cap reached with |F|, |T| < tol and |v|, |ω| below this",
          DEM_FIELD(protocol.creep_speed)),
      key("protocol.creep_passes", "–", kAny, "", "P5 counts a Θ whose run ends in `creep` as passing (false: S only)",
          DEM_FIELD(protocol.creep_passes)),
      key("protocol.erosion_fraction", "–", kFraction, "",
          "a flow run is `eroded` (and stops) once f_p exceeds this (E33, T18)", DEM_FIELD(protocol.erosion_fraction)),
      key("protocol.theta_min", "–", kPositive, "", "P5 grid: Θ_min, Θ_min + step, …, Θ_max", DEM_FIELD(protocol.theta_min)),
      key("protocol.theta_max", "–", kPositive, "", "P5 grid: Θ_max", DEM_FIELD(protocol.theta_max)),
      key("protocol.theta_step", "–", kPositive, "", "P5 grid step", DEM_FIELD(protocol.theta_step)),
      key("protocol.theta_refine", "–", kNonNegative, "",
          "P5 refinement step above the largest passing grid value; 0 = none", DEM_FIELD(protocol.theta_refine)),
      key("protocol.theta_full_grid", "–", kAny, "",
          "P5 runs every grid value (flags non-contiguous passing sets); false = stop at the first failure",
          DEM_FIELD(protocol.theta_full_grid)),
      key("protocol.theta_c", "–", kNonNegative, "", "Θ_c for P6–P9; 0 = the value P5 recorded in the bed's history",
          DEM_FIELD(protocol.theta_c)),
      key("protocol.theta_ratio", "–", kPositive, "", "Θ_p/Θ_c of P6 (conditioning), Θ/Θ_c of P7 (flow response)",
          DEM_FIELD(protocol.theta_ratio)),
      key("protocol.reference", "–", kAny, "",
          "the control bed's state file, for ⟨u_g⟩* (P7), ΔM_c (P9) and Δ⟨φ⟩ (P10); \"\" = none",
          DEM_FIELD(protocol.reference)),
  };
}

#undef DEM_FIELD

std::string format_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  // an integer bound %g would round (2147483647 as 2.14748e+09) is written out
  if (std::strtod(buf, nullptr) != x && x == std::floor(x) && std::abs(x) < 1e15)
    std::snprintf(buf, sizeof buf, "%.0f", x);
  return buf;
}

}  // namespace

bool Range::contains(double v) const {
  if (zero_allowed && v == 0) return true;
  const bool above = lo_open ? v > lo : v >= lo;
  const bool below = hi_open ? v < hi : v <= hi;
  return above && below;
}

std::string Range::text(bool unicode) const {
  const std::string ge = unicode ? "≥ " : ">= ", le = unicode ? "≤ " : "<= ";
  const std::string zero = zero_allowed ? "0 or " : "";
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (has_lo && has_hi && !lo_open && !hi_open && hi - lo == 1 && lo == std::floor(lo))  // two integers
    return zero + format_number(lo) + " or " + format_number(hi);
  if (has_lo && has_hi)
    return zero + "in " + (lo_open ? "(" : "[") + format_number(lo) + ", " + format_number(hi) + (hi_open ? ")" : "]");
  if (has_lo) return zero + (lo_open ? "> " : ge) + format_number(lo);
  if (has_hi) return zero + (hi_open ? "< " : le) + format_number(hi);
  return "";
}

const std::vector<ConfigKey>& config_schema() {
  static const std::vector<ConfigKey> schema = make_schema();
  return schema;
}

const ConfigKey* find_config_key(const std::string& dotted) {
  for (const ConfigKey& k : config_schema())
    if (dotted == k.dotted) return &k;
  return nullptr;
}

std::string format_double(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  // fewest significant digits that round-trip
  char buf[64];
  int digits = 1;
  for (; digits < 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*e", digits - 1, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  std::snprintf(buf, sizeof buf, "%.*e", digits - 1, x);
  const int exponent = std::atoi(std::strchr(buf, 'e') + 1);
  // fixed notation for moderate magnitudes, scientific otherwise
  if (exponent >= -5 && exponent < 6) std::snprintf(buf, sizeof buf, "%.*f", std::max(0, digits - 1 - exponent), x);
  else std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  std::string s = buf;
  if (const std::size_t e = s.find('e'); e != std::string::npos) {  // "1e+06" -> "1e6", "2.5e-07" -> "2.5e-7"
    std::string mantissa = s.substr(0, e), exp = s.substr(e + 1);
    const bool negative = exp[0] == '-';
    exp.erase(0, exp.find_first_not_of("+-0"));
    s = mantissa + "e" + (negative ? "-" : "") + exp;
  }
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string toml_quote(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {  // TOML: control characters escaped
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string toml_text(const KeyValue& value) {
  struct Visitor {
    std::string operator()(double x) const { return format_double(x); }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(const std::string& s) const { return toml_quote(s); }
    std::string operator()(const std::vector<std::string>& list) const {
      std::string out = "[";
      for (std::size_t k = 0; k < list.size(); ++k) out += (k ? ", " : "") + toml_quote(list[k]);
      return out + "]";
    }
  };
  return std::visit(Visitor{}, value);
}

}  // namespace dem
