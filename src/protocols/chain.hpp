// chain.hpp — a whole workflow from one config file: the phases it lists, each reading an earlier phase's
// output, run in order into one directory and resumed where they stopped (finished phases are skipped, the
// phase that was interrupted resumes from its checkpoint).
//
// A chain file is a scene config (every table of `demark default-config`, the base of every phase) plus
//   [chain]
//   directory = "runs/bed"        # the outputs: <directory>/<NN>_<name>.h5
//   input = "lattice"             # the first phase's input: "lattice" (P0) or a state file
//   [[chain.phase]]
//   kind = "vibrate"              # phases.hpp
//   name = "vibrate"              # optional (default: kind); unique
//   input = "surface"             # optional: the name of an earlier phase (default: the previous one)
//   reference = "flow_control"    # optional: an earlier phase whose output is protocol.reference
//   set = ["fluid.flow_angle_deg = 180"]   # optional: this phase's --set
#pragma once

#include <string>
#include <vector>

namespace dem::protocols {

/// Run the chain in `path`; `overrides` (--set) apply to every phase after its own. Returns the exit status
/// of the first phase that did not finish, or 0.
int run_chain(const std::string& path, const std::vector<std::string>& overrides, bool quiet);

/// One phase of a chain file: its name, kind and output (the path the chain writes, <directory>/<NN>_<name>.h5).
struct ChainOutput {
  std::string name, kind, output;
};
/// The phases of the chain file in `path`, in order, after the same checks as run_chain (nothing runs).
std::vector<ChainOutput> chain_outputs(const std::string& path);

/// P0–P4 into `directory`: vibrate, settle, fix-base, surface from the P0 lattice of the config (or the default
/// scene), resumed like a chain. The control bed is <directory>/04_surface.h5.
int make_control_bed(const std::string& directory, const std::string& config_text, const std::string& origin,
                     const std::vector<std::string>& overrides, bool quiet);

}  // namespace dem::protocols
