// sweep.hpp — ensembles: a sweep file lists axes of config keys and one chain; every point of their Cartesian
// product is a job, a chain in its own directory, run as a separate `demark chain` process, several at a time.
//
// A sweep file is a scene config (the base of every job) plus
//   [sweep]
//   directory = "runs"            # the sweep's directory, relative to the sweep file's folder
//   processes = 2                 # optional: jobs at a time (default: the number of cores)
//   [sweep.axes]                  # each key a config key, each value the list of its values
//   bed.seed = [1, 2]
//   contact.friction = [0.3, 1.0]
//   [chain]                       # chain.hpp's [chain] without `directory`
//   input = "lattice"
//   [[chain.phase]] …
// The jobs run axis by axis in key order (the first key varies slowest). A job's directory is
// <directory>/<label>-<hash>: the label names its axis values, the hash is that of its chain file's text
// (<job>/chain.toml), so a job whose configuration did not change keeps its directory and its results. The
// sweep's directory holds manifest.csv (job, the axis values, directory, hash) and, once the jobs ran, the tables
// table.csv (one row per job: the measurements of the last /protocol record of every phase's output), wall.csv (its
// wall seconds), means.csv (the means and standard errors over the seeds, grouped by the other axes) and all three
// in tables.h5 (a group per table, a dataset per column).
#pragma once

#include <string>

namespace dem::protocols {

/// Run the jobs that are not done (`processes` at a time; 0 = the sweep file's or the number of cores), with
/// progress on stderr, then write the tables. Returns 0 if every job is done, 4 if a job failed, 128 + signal if
/// interrupted (the running jobs are stopped with SIGTERM and checkpoint).
int run_sweep(const std::string& path, int processes, bool quiet);

/// Print every job with its state (done, failed, running, started, pending) and directory. Returns 0.
int sweep_status(const std::string& path);

/// Write table.csv, wall.csv, means.csv and tables.h5 from the jobs' outputs (jobs not done get their state and no
/// measurements). Returns 0.
int aggregate_sweep(const std::string& path);

/// Write the job files and manifest, and a Snakemake workflow in `directory` (Snakefile) whose rules run each
/// job with `demark chain` and then the aggregation. Returns 0.
int write_snakemake(const std::string& path, const std::string& directory);

}  // namespace dem::protocols
