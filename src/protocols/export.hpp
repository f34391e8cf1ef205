// export.hpp — a state file for the viewers: extended XYZ (OVITO, ASE) and legacy VTK (ParaView), one point per
// grain with its id, species (0 small, 1 large), position, radius, fixed flag, velocity, spin, surface flag
// (P4's stored set, else the probe) and local packing fraction φ (E22, measures.hpp packing_fractions).
//
// Vectors have three components: a 2D bed (x, z) is written in the x–y plane, as (x, z, 0), its velocity
// likewise and its spin ω as (0, 0, ω). Numbers are written with 17 significant digits (they read back exactly).
#pragma once

#include <string>

namespace dem::protocols {

/// Write `state` as extended XYZ to `xyz` and legacy VTK (ASCII, unstructured grid of vertices) to `vtk`; an
/// empty name means the state's name with .xyz / .vtk. Returns 0; throws FileError if a file cannot be read or
/// written.
int export_state(const std::string& state, std::string xyz, std::string vtk);

}  // namespace dem::protocols
