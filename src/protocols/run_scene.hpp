// run_scene.hpp — the `demark run` driver: build the bed, integrate with progress, S(tol) checks,
// checkpoints and atomic output; on failure save the last good state next to the output.
#pragma once

#include <string>

#include "bed.hpp"
#include "config.hpp"
#include "dem_model.hpp"
#include "scene.hpp"
#include "state_file.hpp"

namespace dem {

struct RunOptions {
  std::string resume;   ///< state file to continue from (a checkpoint or a previous output); empty = start fresh
  bool quiet = false;   ///< no progress lines
};

/// Exit status: 0 done (at rest or t_end reached), 2 integration failure (state saved), throws on bad input.
int run_scene(SceneConfig config, const RunOptions& options);

/// The lines of a summary (run, inspect) that say whether S(tol) holds and, if not, why (§8.0).
std::string format_rest_report(const BedDiagnostics& d, double tol);
/// The state file's /parameters: every config key at the value the run used (size ratio and wall friction
/// resolved; numbers as doubles, the rest as TOML text) and derived.flow_speed (E28).
void record_parameters(const SceneConfig& config, StateFileMeta* meta);

}  // namespace dem
