// preflight.hpp — checks made before a run computes anything, so that no computation is lost to
// an unwritable output, a horizon that cannot be reached or a machine too small, and no input is replaced.
// Each check throws ConfigError (naming the key) or FileError (naming the file) with a one-line message.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "bed.hpp"
#include "config.hpp"
#include "state_file.hpp"

namespace dem {

/// A path for a message: long ones are cut (a 1 MB name must not give 1 MB of stderr).
std::string shown_path(const std::string& path);

/// A rough upper estimate of the memory a run of n grains needs, against the machine's physical memory and the
/// process's address-space limit (ulimit -v, less what the process already uses).
/// `what` names where n comes from ("key 'bed.n_grains' = 1000000000", "state file 'x.h5'").
void check_memory(std::int64_t n_grains, const std::string& what);

/// The P0 lattice of the config can be built and run: memory for bed.n_grains, and a box the grains fill —
/// at most 10 sites per grain in a layer (or the default width), since the bed-height probe and the box scale
/// with the width: bed.sites_x = 1e9 would run for minutes on an empty box.
void check_lattice(const SceneConfig& config);

/// This process's claim on an output: an exclusive flock on <output>.lock, which holds the pid. Released (and the
/// lock file removed) when the last handle goes; a process killed with SIGKILL leaves the file but not the flock,
/// so the next run takes it over. One process may claim an output more than once (a phase and its run_scene).
class OutputLock;
using OutputClaim = std::shared_ptr<OutputLock>;

/// run.output can be written: its directory exists or can be created, the name is not a directory, and a
/// probe file created next to it can be removed again. Neither the output nor its failure file may be one of
/// `inputs` (same file by inode, or the same canonical path). No other process may be writing it: the claim
/// returned is held while the output, its checkpoints and CSVs are written (ConfigError naming run.output and
/// the other run's pid otherwise), so a job launched twice refuses at the start instead of damaging both.
[[nodiscard]] OutputClaim check_output_path(const std::string& output, const std::vector<std::string>& inputs);

/// The device of run.output has room for the files a run writes: `copies` state files of about `file_bytes`
/// each (the output's .tmp, and the checkpoints, two of them kept, one more being written), with a margin for
/// the bed's contacts growing. A run that would only find out at its end (or at its first checkpoint, hours in)
/// is refused now, naming run.output.
void check_free_space(const std::string& output, std::size_t file_bytes, int copies);

/// Derived and explicit scales: the periodic box holds the minimum image, the time step and the check
/// interval advance t at the run's time scale (t + h > t with a wide margin), t_end lies ahead of the bed.
/// `box_from` names where box_length came from; dt_derived says integrator.dt was 0 (t_c/50).
void check_run_scales(const SceneConfig& config, double t0, const std::string& box_from, bool dt_derived,
                      const std::string& bed_origin);

/// The previous checkpoint kept next to `checkpoint` (<output>.checkpoint.prev.h5 for <output>.checkpoint.h5).
std::string previous_checkpoint(const std::string& checkpoint);

/// Read the state to resume from. If it is a checkpoint that is missing, truncated or corrupt and the
/// previous checkpoint exists, warn on stderr (unless !warn) and read that one; `used` is the file actually read.
Bed read_resume_state(const std::string& path, StateFileMeta* meta, std::string* used, bool warn = true);

/// A text file (the CSVs) written with every write checked: a full disk is a FileError naming the file ("no
/// space left on the device") at the row that did not fit, never a file that silently stops. Each row goes to
/// the file at once (a killed run keeps every row it reported), and a row that does not fit whole is cut off
/// again, so the file ends with its last whole row and a resumed run can append to it.
class CheckedFile {
 public:
  CheckedFile(const std::string& path, bool append);  ///< FileError if it cannot be opened
  ~CheckedFile();
  CheckedFile(const CheckedFile&) = delete;
  CheckedFile& operator=(const CheckedFile&) = delete;
  void print(const char* format, ...) __attribute__((format(printf, 2, 3)));
  void close();  ///< checked; the destructor closes unchecked

 private:
  [[noreturn]] void fail(int err);
  std::string path_;
  int fd_ = -1;
  long long size_ = 0;  ///< bytes of whole rows in the file
};

/// Remove <path>.tmp leftovers of writes killed midway (regular files only).
void remove_stale_tmp(const std::vector<std::string>& paths);

}  // namespace dem
