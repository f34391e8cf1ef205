// snapshot_file.hpp — a run's states at simulated-time intervals (run.snapshot_interval): one HDF5 file per run,
// <output>.snapshots.h5, that grows by one group per snapshot, for time series (P7's u_g(t)) and charts.
//
// Layout:
//   /                  attrs: format = "demark-snapshots", format_version = 1, dim, n_grains
//   /grains/id, species, fixed, radius   (N), /grains/surface (N, if the bed has a surface set, P4)
//   /snapshots/000000, 000001, …         attr t; datasets x, v (N × dim, unwrapped), w (N × spin_dim), phi (N, E22)
// Each snapshot is written by opening the file, adding its group, flushing and closing it, so a run killed
// between snapshots leaves a readable file; one killed during a write leaves a file that the resumed run sets
// aside as <path>.damaged (with a warning) before starting a new one.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "bed.hpp"

namespace dem {

class SnapshotFile {
 public:
  /// A new file for this bed at `path` (replacing one left by an earlier run), or, when resuming
  /// (`resume_time` finite), the existing one without the snapshots later than resume_time.
  SnapshotFile(std::string path, const Bed& bed, double resume_time);
  /// Add the state `bed` (at bed.time) with its packing fractions φ_i (one per grain).
  void append(const Bed& bed, const Eigen::VectorXd& phi);
  std::size_t size() const { return count_; }

 private:
  void create(const Bed& bed);
  std::string path_;
  std::size_t count_ = 0;
};

/// What a snapshot file holds, for tests and tools.
struct SnapshotSeries {
  std::vector<std::int64_t> grain_id;
  std::vector<double> time;
  std::vector<Eigen::MatrixXd> x, v;   ///< dim × N per snapshot
  std::vector<Eigen::VectorXd> phi;
};
SnapshotSeries read_snapshots(const std::string& path);

}  // namespace dem
