// saved_bed.hpp — a benchmark's input: a saved bed and the scene of its /config, with `--set` overrides applied
// and the box length resolved as demark does (shared by the benchmark tools that load one bed).
#pragma once

#include <string>
#include <vector>

#include "config.hpp"
#include "scene.hpp"
#include "state_file.hpp"

namespace dem::benchmarks {

struct SavedBed {
  Bed bed;
  SceneConfig config;
  StateFileMeta meta;  ///< the file's own metadata (its /config unchanged)
};

/// The bed of the state file at `path` and its /config with `overrides` ("key=value") applied.
inline SavedBed read_saved_bed(const std::string& path, const std::vector<std::string>& overrides = {}) {
  SavedBed saved;
  saved.bed = read_state_file(path, &saved.meta);
  saved.config =
      parse_config(apply_overrides(saved.meta.config_text, overrides, path + ":/config"), path + ":/config");
  saved.config.physics.box_length = resolve_box_length(saved.config, &saved.meta);
  return saved;
}

}  // namespace dem::benchmarks
