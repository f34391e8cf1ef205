// run_scene.hpp — one integration of a scene: build the bed, integrate with progress, S(tol) checks,
// checkpoints and atomic output; on failure save the last good state next to the output. `demark run` is this
// driver alone; every phase of the workflow (phases.hpp) runs its integration through it, with hooks.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "bed.hpp"
#include "config.hpp"
#include "dem_model.hpp"
#include "scene.hpp"
#include "state_file.hpp"

namespace dem {

/// Exit statuses of a run (and of `demark`): README "Exit statuses".
enum ExitStatus : int {
  kExitDone = 0,         ///< finished (whatever the outcome)
  kExitBadInput = 1,     ///< config, file or output problem: nothing computed or nothing overwritten
  kExitFailed = 2,       ///< integration failure: the last good state is in <output>.failed.h5
  kExitWallLimit = 3,    ///< run.wall_limit reached: checkpoint written, continue with the same command
  // 128 + signal (130 SIGINT, 143 SIGTERM): checkpoint written, continue with the same command
};

/// How a run ended (MODEL.md §8.0): `rest` (S(tol) held), `creep` (the cap reached with every mobile grain's
/// |F|, |T| < tol and |v|, |ω| < creep_speed), `capped` (anything else at the cap), `done` (a run that does not
/// wait for rest reached its end), or an outcome a stop hook returned (e.g. `eroded`).
struct RunResult {
  int status = kExitDone;
  std::string outcome;
  double t_start = 0.0, t_end = 0.0;  ///< the phase's start (the first run's, across resumes) and end
  double wall_s = 0.0;                ///< wall seconds of the phase, summed over resumes
  RunStats stats;
  BedDiagnostics diagnostics;         ///< of the final state
  Bed bed;                            ///< the final state (also in the output file)
};

struct RunOptions {
  std::string resume;   ///< state file to continue from (a checkpoint or a previous output); empty = start fresh
  bool quiet = false;   ///< no progress lines
  bool summary = true;  ///< print the summary on stdout at the end
  // --- used by the phases (phases.hpp); `demark run` leaves them empty
  std::string phase = "run";            ///< the phase's name in progress lines and in its /protocol record
  ProtocolRecord record;                ///< the phase's own fields, appended to its /protocol record
  /// the history before this phase; unset = the input bed's own /protocol (or, resumed, the checkpoint's)
  const std::vector<ProtocolRecord>* history = nullptr;
  double creep_speed = 0.0;             ///< > 0: a run that reaches t_end is classified `creep` or `capped`
  /// at every check with the bed at t: a non-empty outcome ends the run there (the final state is saved)
  std::function<std::string(double t, const Bed& bed)> stop_when;
  /// at every check (after stop_when): e.g. a time series of the bed
  std::function<void(double t, const Bed& bed)> on_check;
  RunResult* result = nullptr;          ///< filled at the end (also when the status is not kExitDone)
};

/// SIGTERM and SIGINT from now until the first run_scene begins are kept for its first check (main calls this
/// first, so that a signal in the first milliseconds is not lost); unblocks them if the parent had blocked them.
/// During a run_scene they stop it at its next check; outside runs they act at once, as by default.
void install_stop_handlers();
/// The end of start-up for a command that may not run (inspect, a phase without integration): a signal kept
/// since install_stop_handlers() now acts as by default.
void end_of_startup();

/// Exit status (ExitStatus, or 128 + signal); throws ConfigError / FileError on bad input.
int run_scene(SceneConfig config, const RunOptions& options);

/// The lines of a summary (run, inspect) that say whether S(tol) holds and, if not, why (§8.0).
std::string format_rest_report(const BedDiagnostics& d, double tol);
/// The state file's /parameters: every config key at the value the run used (size ratio and wall friction
/// resolved; numbers as doubles, the rest as TOML text) and derived.flow_speed (E28).
void record_parameters(const SceneConfig& config, StateFileMeta* meta);
/// A number as a /protocol field: the shortest text that reads back as the same double ("inf", "nan" included).
std::string record_number(double x);

}  // namespace dem
