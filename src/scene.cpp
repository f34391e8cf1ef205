#include "scene.hpp"

#include <cmath>

#include "lattice.hpp"

namespace dem {

double resolve_box_length(const SceneConfig& config, const StateFileMeta* from_file) {
  if (config.physics.box_length > 0) return config.physics.box_length;
  if (from_file)
    for (const auto& [key, value] : from_file->parameters)
      if (key == "scene.box_length" && value > 0) return value;
  return lattice_box_length(config);
}

double default_time_step(const PhysicsParams& physics) {
  return M_PI * std::sqrt(0.5 / physics.contact.stiffness) / 50.0;
}

}  // namespace dem
