// arkode_tables.hpp — which ARKODE stepper, Butcher tables and MRI coupling an IntegratorSettings names (validated, with
// ConfigErrors naming the key), and loading a table so that SUNDIALS 6.4.1 treats it correctly.
#pragma once

#include <string>

#include "config.hpp"
#include "sundials_handles.hpp"

namespace dem::arkode {

enum class Method { kErk, kImex, kDirk, kMri };
enum class LinearSolverKind { kKlu, kKluReduced, kSpgmr, kGmresReduced };

/// Everything the settings decide before any SUNDIALS object exists.
struct MethodChoice {
  Method method = Method::kErk;
  LinearSolverKind linear_solver = LinearSolverKind::kKlu;
  std::string implicit_table;  ///< DIRK table name (imex, dirk)
  std::string explicit_table;  ///< ERK table name (erk, imex; mri: the fast stepper's)
  std::string slow_table;      ///< MRI coupling name (mri)
  int slow_order = 0;          ///< the coupling's order (mri)
  std::string label;           ///< RunStats::integrator
};

/// Validate the settings and name the tables (ConfigError naming the key on any problem).
MethodChoice choose_method(const IntegratorSettings& s);

/// A copy of the named ERK (erk = true) or DIRK table that ARKODE 6.4.1 will not mistake for FSAL.
sundials::ButcherTable load_table(const std::string& name, bool erk);

/// The named explicit MRI coupling (mri); ConfigError naming integrator.slow_table if it is not one.
sundials::MriCoupling load_coupling(const std::string& name);

}  // namespace dem::arkode
