// state_file.hpp — HDF5 state files: a Bed plus everything needed to know how it was made.
//
// Layout (documented in docs/state-files.md):
//   /                      attrs: format="demark-state", format_version=2, code_version, dim, time,
//                                 plate_height, plate_velocity
//   /config                string dataset: the scene TOML text (after CLI overrides)
//   /parameters            group; every config key at the value used: numbers as double attributes, bools,
//                          strings and lists as their TOML text (string attributes); derived.flow_speed
//   /grains/id             int64 (N)        /grains/species  int32 (N)   /grains/fixed uint8 (N)
//   /grains/radius, mass, inertia  double (N)
//   /grains/x, v           double (N × dim) unwrapped positions, velocities
//   /grains/w              double (N × spin_dim)
//   /contacts/first, second  int64 (M)      /contacts/xi double (M × dim)
//   /integrator            attrs: name, and every setting as a string attribute
//   /integrator/stats      one double attribute per counter, in RunStats order (attribute "order" lists them)
//   /integrator/resume     optional (checkpoints): named doubles (attribute "order") and /integrator/resume/data
//   /grains/surface        uint8 (N), optional: P4's surface set (1 = surface grain)
//   /protocol/000, 001, …  optional: one group per phase the bed went through, oldest first; string attributes
//                          (phase, outcome, t_start, t_end, wall_s, integrator, the phase's measurements…), in the
//                          order of the group's "order" attribute
// Writes are atomic: the file is written as <path>.tmp and renamed over <path>. Datasets carry Fletcher32
// checksums (format 2; format 1 files are still read); values are validated on write and read.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "bed.hpp"
#include "run_stats.hpp"

namespace dem {

/// One phase of the bed's history (/protocol): named fields in order, values as text.
using ProtocolRecord = std::vector<std::pair<std::string, std::string>>;
/// The value of a field of a record, or "" if it has none.
inline std::string record_field(const ProtocolRecord& record, const std::string& name) {
  for (const auto& [k, v] : record)
    if (k == name) return v;
  return {};
}

/// What an integrator carries from one step to the next beyond y, so that a resumed run continues bit for bit
/// (Verlet: the accelerations of the last step and its time grid; ARKODE: the next step size), and the run
/// loop's own state between checks. Written by checkpoints only, to /integrator/resume.
struct ResumeState {
  std::vector<std::pair<std::string, double>> numbers;  ///< named scalars, in order
  std::vector<double> data;                             ///< one array (Verlet: the v and w blocks of ydot)
  bool empty() const { return numbers.empty() && data.empty(); }
  /// the number called `name`, or `fallback`
  double number(const std::string& name, double fallback) const {
    for (const auto& [k, v] : numbers)
      if (k == name) return v;
    return fallback;
  }
};

struct StateFileMeta {
  std::string code_version;
  std::string config_text;
  double plate_height = 0.0;
  double plate_velocity = 0.0;
  std::vector<std::pair<std::string, double>> parameters;          ///< numeric parameters (config keys, derived.*)
  std::vector<std::pair<std::string, std::string>> parameter_texts;  ///< the other keys, as TOML text
  std::vector<std::pair<std::string, std::string>> integrator_settings;
  RunStats stats;
  std::vector<ProtocolRecord> protocol;  ///< how the bed was made, oldest phase first
  ResumeState resume;                    ///< optional (checkpoints): /integrator/resume
};

/// Write atomically (tmp file + rename). Throws FileError naming the path on any HDF5 failure or a full
/// device ("no space left on the device"); the previous file at `path`, if any, is then left untouched.
/// The file is built in memory and written with checked system calls: HDF5 itself never meets a failing
/// disk (a failed flush inside HDF5 left a file open that crashed its exit handler).
void write_state_file(const std::string& path, const Bed& bed, const StateFileMeta& meta);

/// The size in bytes of the file write_state_file would write (for the free-space check before a run).
std::size_t state_file_bytes(const Bed& bed, const StateFileMeta& meta);

/// Read back bit for bit. Throws FileError naming the path if it is missing, not HDF5, or not a valid
/// demark state (missing dataset, wrong shape, inconsistent sizes).
Bed read_state_file(const std::string& path, StateFileMeta* meta = nullptr);

}  // namespace dem
