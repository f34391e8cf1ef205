// simd_width.hpp — which SIMD lanes the hot loops use (models/contact_simd.hpp, models/body_simd.hpp, the Verlet
// integrator's kicks), chosen at run time by what the CPU supports; without AVX2 every loop is the scalar one.
// The lanes give the scalar loops' numbers bit for bit, so the choice changes only the speed.
#pragma once

namespace dem {

/// 0 none (the scalar loops), 4 AVX2, 8 AVX-512 (what the CPU supports, unless limited).
int simd_width();
/// Limit the lanes (tests and benchmarks): 0 = scalar loops only, 4 = at most AVX2, 8 = any (default).
void set_max_simd_width(int width);

}  // namespace dem
