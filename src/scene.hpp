// scene.hpp — values of a scene that its config leaves to be derived (SPEC §1, §11, P0).
#pragma once

#include "config.hpp"
#include "state_file.hpp"

namespace dem {

/// The box length: configured, or the one stored with a bed read from a file, or from the lattice (P0).
double resolve_box_length(const SceneConfig& config, const StateFileMeta* from_file);
/// Fixed step for Verlet when integrator.dt = 0: t_c,ss/50 = π√(m_ss/K)/50 with m_ss = 1/2 (SPEC §11).
double default_time_step(const PhysicsParams& physics);

}  // namespace dem
