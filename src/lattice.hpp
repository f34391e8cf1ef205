// lattice.hpp — SPEC P0: the initial square (cubic) lattice of a bed, with a seeded species permutation.
//
// 2D: sites ((k_x + ½)l_c, (k_z + ½)l_c), filled row by row, sites_x per row (default 200).
// 3D: sites ((k_x + ½)l_c, (k_y + ½)l_c, (k_z + ½)l_c), filled layer by layer (sites_x², default 13²); the
//     last, partial layer uses sites drawn at random. l_c = lattice_factor·σ_l, L = sites_x·l_c.
// Exactly N/2 small and N/2 large grains are assigned by a random permutation (the seed identifies the bed).
// Ids are 0..N−1 in site order; ω = 0 and v = 0 unless bed.velocity_noise > 0; no contacts (l_c/2 > a_l).
#pragma once

#include "bed.hpp"
#include "config.hpp"

namespace dem {

/// Lattice sites along x (and y): the configured value or the SPEC default (200 in 2D, 13 in 3D).
int lattice_sites_x(const SceneConfig& config);
/// L = sites_x · lattice_factor · σ_l.
double lattice_box_length(const SceneConfig& config);
/// The P0 bed. Masses and inertias follow SPEC §1 (m ∝ σ^d, I = mσ²/8 or mσ²/10).
Bed make_lattice_bed(const SceneConfig& config);

/// Portable Fisher–Yates on mt19937_64 (std::shuffle differs between standard libraries).
void seeded_shuffle(std::vector<std::int64_t>& items, std::uint64_t seed);

}  // namespace dem
