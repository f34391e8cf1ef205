// arkode_tables.cpp — the ERK, DIRK and ARK tables and the explicit MRI couplings of SUNDIALS 6.4.1 by name, the
// method a configuration names, and one SUNDIALS 6.4.1 problem worked around here:
//   a. FSAL misdetection. At the end of a step ERKStep/ARKStep reuse the last stage's RHS as f(y_{n+1})
//      whenever the last node c_s == 1 (within 1e-10), without checking that the last stage equals the
//      solution (A[s−1][·] == b). For tables with c_s = 1 that are not FSAL (HEUN_EULER, SAYFY_ABURUB,
//      VERNER_8_5_6, FEHLBERG_13_7_8 and every ARK*_ERK table, hence every imex pair; the DIRK tables are
//      all stiffly accurate, so dirk is not affected) the next step then starts from the wrong
//      derivative: VERNER_8_5_6 shows order ≈ 3.3 instead of 6 in fixed-step mode. The adapter
//      loads such tables itself, moves c_s to 1 − kFsalShift (stage time off by 1e-9·h, far below any
//      tolerance), and passes them with ERKStepSetTable/ARKStepSetTables, which makes ARKODE re-evaluate
//      f(y_{n+1}) (one more RHS call per step, as the method requires). Upstream: llnl/sundials issue
//      #311, "Incorrect stage value for ERKs with c_s=1 but not FSAL", fixed after 6.4.1 (PR #324).
#include "arkode_tables.hpp"

#include <arkode/arkode_butcher_dirk.h>
#include <arkode/arkode_butcher_erk.h>
#include <arkode/arkode_mristep.h>

#include <algorithm>
#include <cmath>
#include <iterator>

#include "errors.hpp"

namespace dem::arkode {
namespace {

namespace sun = dem::sundials;

// ---- table names (SUNDIALS 6.4.1 arkode_butcher_erk.h / arkode_butcher_dirk.h, and demark's own) ----

/// demark's own ERK table for beds (docs/integrators.md "An ERK table for beds"). A bed's Jacobian has its largest
/// eigenvalues on the negative real axis (the overdamped modes of the E9 dashpots: to −6.0 in the 2D benchmark
/// bed, −6.8 in the 3D one) and a near-imaginary branch (the undamped tangential springs: to ±2.2i in 2D), and an
/// explicit step on a bed is held by that spectrum, not by accuracy (benchmarks/erk_stability.py). The table is
/// classical RK4 with its fourth stage moved to Y4 = y + h(13/25 k2 + 12/25 k3): every order-4 condition holds but
/// b·A²c = 1/50 (not 1/24), which is the z⁴ coefficient of the stability polynomial R(z). That stretches R's
/// interval on the negative real axis from RK4's 2.79 to 5.42 (BOGACKI_SHAMPINE: 2.51, for three evaluations) and
/// leaves 2.13 on the imaginary axis (RK4 2.83, BOGACKI_SHAMPINE 1.73); for a z⁴ coefficient below ≈ 1/54.2 the
/// real interval breaks in two. A fifth stage at y_{n+1} makes it FSAL (four evaluations per step). The
/// second-order embedding b̂ = (1/6, 5/12, 1/4, 1/6, 0) misses one order-3 condition, b̂·Ac = 1/6 − 1/48
/// (BOGACKI_SHAMPINE's embedding misses it by as much), so on y' = λy its error estimate is (hλ)³/48 exactly:
/// it grows steadily along the real axis, through the end of the interval. The embedding
/// (1/4, 1/4, 1/4, 1/6, 1/12), with BOGACKI_SHAMPINE's two defects, took 10–19% more fast evaluations on the 3D
/// bed under flow.
constexpr const char* kDampedErkTable = "DEMARK_DAMPED_5_2_3";

constexpr const char* kErkTables[] = {
    "ARKODE_HEUN_EULER_2_1_2",     "ARKODE_BOGACKI_SHAMPINE_4_2_3", "ARKODE_ARK324L2SA_ERK_4_2_3",
    "ARKODE_ZONNEVELD_5_3_4",      "ARKODE_ARK436L2SA_ERK_6_3_4",   "ARKODE_SAYFY_ABURUB_6_3_4",
    "ARKODE_CASH_KARP_6_4_5",      "ARKODE_FEHLBERG_6_4_5",         "ARKODE_DORMAND_PRINCE_7_4_5",
    "ARKODE_ARK548L2SA_ERK_8_4_5", "ARKODE_VERNER_8_5_6",           "ARKODE_FEHLBERG_13_7_8",
    "ARKODE_KNOTH_WOLKE_3_3",      "ARKODE_ARK437L2SA_ERK_7_3_4",   "ARKODE_ARK548L2SAb_ERK_8_4_5",
    kDampedErkTable};

constexpr const char* kDirkTables[] = {
    "ARKODE_SDIRK_2_1_2",          "ARKODE_BILLINGTON_3_3_2",       "ARKODE_TRBDF2_3_3_2",
    "ARKODE_KVAERNO_4_2_3",        "ARKODE_ARK324L2SA_DIRK_4_2_3",  "ARKODE_CASH_5_2_4",
    "ARKODE_CASH_5_3_4",           "ARKODE_SDIRK_5_3_4",            "ARKODE_KVAERNO_5_3_4",
    "ARKODE_ARK436L2SA_DIRK_6_3_4", "ARKODE_KVAERNO_7_4_5",         "ARKODE_ARK548L2SA_DIRK_8_4_5",
    "ARKODE_ARK437L2SA_DIRK_7_3_4", "ARKODE_ARK548L2SAb_DIRK_8_4_5", "ARKODE_ESDIRK324L2SA_4_2_3",
    "ARKODE_ESDIRK325L2SA_5_2_3",  "ARKODE_ESDIRK32I5L2SA_5_2_3",   "ARKODE_ESDIRK436L2SA_6_3_4",
    "ARKODE_ESDIRK43I6L2SA_6_3_4", "ARKODE_QESDIRK436L2SA_6_3_4",   "ARKODE_ESDIRK437L2SA_7_3_4",
    "ARKODE_ESDIRK547L2SA_7_4_5",  "ARKODE_ESDIRK547L2SA2_7_4_5"};

struct ArkPair {
  const char* base;
  const char* dirk;
  const char* erk;
};
constexpr ArkPair kArkPairs[] = {
    {"ARK324L2SA", "ARKODE_ARK324L2SA_DIRK_4_2_3", "ARKODE_ARK324L2SA_ERK_4_2_3"},
    {"ARK436L2SA", "ARKODE_ARK436L2SA_DIRK_6_3_4", "ARKODE_ARK436L2SA_ERK_6_3_4"},
    {"ARK437L2SA", "ARKODE_ARK437L2SA_DIRK_7_3_4", "ARKODE_ARK437L2SA_ERK_7_3_4"},
    {"ARK548L2SA", "ARKODE_ARK548L2SA_DIRK_8_4_5", "ARKODE_ARK548L2SA_ERK_8_4_5"},
    {"ARK548L2SAb", "ARKODE_ARK548L2SAb_DIRK_8_4_5", "ARKODE_ARK548L2SAb_ERK_8_4_5"},
};

// ---- MRI couplings (SUNDIALS 6.4.1 arkode_mristep.h): the explicit ones, with their order. The implicit and
// IMEX couplings need an implicit slow part (MRIStepCreate's fsi), which the adapter does not give MRIStep.

struct MriCouplingName {
  const char* name;
  int order;
};
constexpr MriCouplingName kMriCouplings[] = {
    {"ARKODE_MIS_KW3", 3}, {"ARKODE_MRI_GARK_ERK33a", 3}, {"ARKODE_MRI_GARK_ERK45a", 4}};
constexpr const char* kImplicitMriCouplings[] = {
    "ARKODE_MRI_GARK_IRK21a", "ARKODE_MRI_GARK_ESDIRK34a", "ARKODE_MRI_GARK_ESDIRK46a",
    "ARKODE_IMEX_MRI_GARK3a", "ARKODE_IMEX_MRI_GARK3b",    "ARKODE_IMEX_MRI_GARK4"};

constexpr const char* kDefaultErkTable = "ARKODE_DORMAND_PRINCE_7_4_5";
/// mri: MRIStep's own default explicit coupling of order 3 (MRISTEP_DEFAULT_EXPL_3), and a cheap third-order fast
/// stepper whose adaptive steps follow the contacts
constexpr const char* kDefaultMriCoupling = "ARKODE_MIS_KW3";
constexpr const char* kDefaultFastTable = "ARKODE_BOGACKI_SHAMPINE_4_2_3";
constexpr const char* kDefaultArkPair = "ARK436L2SA";
constexpr const char* kDefaultDirkTable = "ARKODE_ARK436L2SA_DIRK_6_3_4";

/// Shift of a non-FSAL table's last node c_s = 1 (workaround a in the file header).
constexpr double kFsalShift = 1e-9;

template <std::size_t N>
bool in_list(const std::string& name, const char* const (&list)[N]) {
  return std::find_if(std::begin(list), std::end(list), [&](const char* s) { return name == s; }) !=
         std::end(list);
}

template <std::size_t N>
std::string join(const char* const (&list)[N]) {
  std::string s;
  for (const char* n : list) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}

const ArkPair* find_ark_pair(const std::string& table) {
  std::string base = table.rfind("ARKODE_", 0) == 0 ? table.substr(7) : table;
  for (const ArkPair& p : kArkPairs)
    if (base == p.base) return &p;
  return nullptr;
}

std::string ark_pair_names() {
  std::string s;
  for (const ArkPair& p : kArkPairs) s += (s.empty() ? "" : ", ") + std::string(p.base);
  return s;
}

ConfigError table_error(const std::string& table, const std::string& why,
                        const std::string& key = "integrator.table") {
  return ConfigError(error_message("key '", key, "' = \"", table, "\": ", why));
}

/// Throw unless the named table has an embedding (needed for adaptive steps); `why` ends the message.
void require_embedding(ARKodeButcherTable table, const std::string& name, const std::string& key,
                       const std::string& why = "so it needs integrator.fixed_step = true") {
  sun::ButcherTable owner(table);
  if (!owner) throw table_error(name, "SUNDIALS cannot load this table", key);
  if (owner.get()->d == nullptr) throw table_error(name, "the table has no embedded method, " + why, key);
}

const MriCouplingName* find_coupling(const std::string& name) {
  for (const MriCouplingName& m : kMriCouplings)
    if (name == m.name) return &m;
  return nullptr;
}

std::string coupling_names() {
  std::string s;
  for (const MriCouplingName& m : kMriCouplings) s += (s.empty() ? "" : ", ") + std::string(m.name);
  return s;
}

/// The explicit coupling of that name; ConfigError naming integrator.slow_table otherwise.
const MriCouplingName& require_coupling(const std::string& name) {
  if (const MriCouplingName* m = find_coupling(name)) return *m;
  const std::string why = in_list(name, kImplicitMriCouplings)
                              ? "an implicit or IMEX coupling; the slow part of integrator.method = \"mri\" is explicit"
                              : "unknown MRI coupling";
  throw table_error(name, why + " (known: " + coupling_names() + ")", "integrator.slow_table");
}

}  // namespace

sun::MriCoupling load_coupling(const std::string& name) {
  require_coupling(name);
  sun::MriCoupling c(MRIStepCoupling_LoadTableByName(name.c_str()));
  if (!c) throw table_error(name, "SUNDIALS cannot load this coupling", "integrator.slow_table");
  if (c.get()->G != nullptr)
    throw table_error(name, "not an explicit coupling", "integrator.slow_table");
  return c;
}

namespace {

/// An ERK table by name: SUNDIALS's, or demark's own (kDampedErkTable).
ARKodeButcherTable load_erk_table(const std::string& name) {
  if (name != kDampedErkTable) return ARKodeButcherTable_LoadERKByName(name.c_str());
  realtype c[5] = {0.0, 0.5, 0.5, 1.0, 1.0};
  realtype A[25] = {0.0,       0.0,       0.0,       0.0,       0.0,  //
                    0.5,       0.0,       0.0,       0.0,       0.0,  //
                    0.0,       0.5,       0.0,       0.0,       0.0,  //
                    0.0,       13.0 / 25, 12.0 / 25, 0.0,       0.0,  //
                    1.0 / 6,   1.0 / 3,   1.0 / 3,   1.0 / 6,   0.0};
  realtype b[5] = {1.0 / 6, 1.0 / 3, 1.0 / 3, 1.0 / 6, 0.0};
  realtype d[5] = {1.0 / 6, 5.0 / 12, 0.25, 1.0 / 6, 0.0};
  return ARKodeButcherTable_Create(5, 3, 2, c, A, b, d);
}

}  // namespace

sun::ButcherTable load_table(const std::string& name, bool erk) {
  sun::ButcherTable b(erk ? load_erk_table(name) : ARKodeButcherTable_LoadDIRKByName(name.c_str()));
  if (!b) throw table_error(name, "SUNDIALS cannot load this table");
  ARKodeButcherTable t = b.get();
  const int last = t->stages - 1;
  if (last < 0 || std::fabs(t->c[last] - 1.0) > 1e-10) return b;
  bool fsal = true;
  for (int j = 0; j < t->stages; ++j) fsal = fsal && std::fabs(t->A[last][j] - t->b[j]) <= 1e-14;
  if (!fsal) t->c[last] = 1.0 - kFsalShift;
  return b;
}

MethodChoice choose_method(const IntegratorSettings& s) {
  MethodChoice c;
  const std::string& t = s.table;
  if (s.method == IntegratorMethod::Erk) {
    c.method = Method::kErk;
    c.explicit_table = t.empty() ? kDefaultErkTable : t;
    if (!in_list(c.explicit_table, kErkTables))
      throw table_error(t, "unknown ERK table for integrator.method = \"erk\" (known: " + join(kErkTables) + ")",
                        s.table_key);
    if (!s.fixed_step)
      require_embedding(load_erk_table(c.explicit_table), c.explicit_table, s.table_key);
    c.label = "erk:" + c.explicit_table;
  } else if (s.method == IntegratorMethod::Imex) {
    c.method = Method::kImex;
    const ArkPair* p = find_ark_pair(t.empty() ? kDefaultArkPair : t);
    if (p == nullptr)
      throw table_error(t, "unknown ARK pair for integrator.method = \"imex\" (known: " + ark_pair_names() + ")",
                        s.table_key);
    c.implicit_table = p->dirk;
    c.explicit_table = p->erk;
    c.label = std::string("imex:") + p->base;
  } else if (s.method == IntegratorMethod::Dirk) {
    c.method = Method::kDirk;
    if (t.empty()) {
      c.implicit_table = kDefaultDirkTable;
    } else if (const ArkPair* p = find_ark_pair(t)) {
      c.implicit_table = p->dirk;
    } else if (in_list(t, kDirkTables)) {
      c.implicit_table = t;
    } else {
      throw table_error(t, "unknown DIRK table for integrator.method = \"dirk\" (known: " + join(kDirkTables) +
                               "; or an ARK pair: " + ark_pair_names() + ")", s.table_key);
    }
    if (!s.fixed_step)
      require_embedding(ARKodeButcherTable_LoadDIRKByName(c.implicit_table.c_str()), c.implicit_table, s.table_key);
    c.label = "dirk:" + c.implicit_table;
  } else if (s.method == IntegratorMethod::Mri) {
    c.method = Method::kMri;
    // checked first: they name the key to change, and fixed_step would otherwise be blamed on integrator.dt
    if (s.fixed_step)
      throw ConfigError("key 'integrator.fixed_step' = true: not supported with integrator.method = \"mri\" (the "
                        "slow step is always fixed, integrator.slow_step; the fast steps are adaptive)");
    if (s.root_events)
      throw ConfigError("key 'integrator.root_events' = true: not supported with integrator.method = \"mri\" "
                        "(MRIStep cannot re-integrate a slow step to a contact event)");
    if (!(s.slow_step > 0.0))
      throw ConfigError(error_message("key 'integrator.slow_step' = ", s.slow_step,
                                      ": must be > 0 with integrator.method = \"mri\""));
    if ((s.slow_terms & kTermAll) == 0)
      throw ConfigError("key 'integrator.slow_terms': empty slow part for integrator.method = \"mri\" (with "
                        "nothing slow, use \"erk\")");
    if ((s.slow_terms & kTermAll) == kTermAll)
      throw ConfigError("key 'integrator.slow_terms': every term is slow, the fast part of integrator.method = "
                        "\"mri\" is empty (use \"erk\")");
    c.explicit_table = t.empty() ? kDefaultFastTable : t;
    if (!in_list(c.explicit_table, kErkTables))
      throw table_error(t, "unknown ERK table for the fast stepper of integrator.method = \"mri\" (known: " +
                               join(kErkTables) + ")", s.table_key);
    require_embedding(load_erk_table(c.explicit_table), c.explicit_table, s.table_key,
                      "and the fast steps of integrator.method = \"mri\" are adaptive");
    c.slow_table = s.slow_table.empty() ? kDefaultMriCoupling : s.slow_table;
    c.slow_order = require_coupling(c.slow_table).order;
    c.label = "mri:" + c.slow_table + "/fast:" + c.explicit_table;
  } else {
    throw ConfigError(error_message("key 'integrator.method' = \"", method_name(s.method), "\": not an ARKODE method"));
  }
  if (c.method == Method::kImex || c.method == Method::kDirk) {
    switch (s.linear_solver) {
      case LinearSolver::Klu: c.linear_solver = LinearSolverKind::kKlu; break;
      case LinearSolver::KluReduced: c.linear_solver = LinearSolverKind::kKluReduced; break;
      case LinearSolver::Spgmr: c.linear_solver = LinearSolverKind::kSpgmr; break;
      case LinearSolver::GmresReduced: c.linear_solver = LinearSolverKind::kGmresReduced; break;
    }
    c.label += std::string("/") + linear_solver_name(s.linear_solver);
  }
  if (s.fixed_step && !(s.dt > 0.0))
    throw ConfigError(error_message("key 'integrator.dt' = ", s.dt, ": must be > 0 with integrator.fixed_step"));
  if (!(s.rtol > 0.0)) throw ConfigError(error_message("key 'integrator.rtol' = ", s.rtol, ": must be > 0"));
  if (s.post_step_truncation)
    throw ConfigError("key 'integrator.post_step_truncation' = true: not supported by the ARKODE adapter "
                      "(the model has no post-step E13a hook; E13b is part of the RHS)");
  if (s.method == IntegratorMethod::Imex && (s.implicit_terms & kTermAll) == 0)
    throw ConfigError("key 'integrator.implicit_terms': empty implicit part for integrator.method = \"imex\"");
  return c;
}

}  // namespace dem::arkode
