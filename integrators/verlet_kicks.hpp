// verlet_kicks.hpp — velocity_verlet.cpp's loops over the state in AVX2 lanes (4 components at a time), run when
// simd_width() ≥ 4 (verlet_kicks_avx2.cpp): per component the same operations, and the same partial sums of the
// finiteness test (lane l is s[k mod 4], the tail goes to s[0]), so the same numbers bit for bit.
#pragma once

#include <cstddef>

namespace dem::verlet_avx2 {

/// y += c a, then a = 0 (n components)
void kick_clear(double* y, double* a, double c, std::ptrdiff_t n);
/// v += c a, a = 0, then x += h v; s[k mod 4] += the new x (tail: s[0]): kick_clear and the drift in one pass
void kick_clear_drift(double* x, double* v, double* a, double c, double h, std::ptrdiff_t n, double* s);
/// v += c a; s[k mod 4] += a + the new v (tail: s[0])
void kick(double* v, const double* a, double c, std::ptrdiff_t n, double* s);

}  // namespace dem::verlet_avx2
