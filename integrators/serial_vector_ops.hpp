// serial_vector_ops.hpp — compiled replacements for the hot operations of SUNDIALS' serial N_Vector.
//
// Why: Debian 12's libsundials_nvecserial (6.4.1) is built without optimisation (-O0: every loop keeps its
// accumulator and index on the stack). Measured on a 6,872-component state (2D N = 800 bed): N_VWrmsNorm takes
// 6.5 ns per component and a 5-term N_VLinearCombination 6.0 ns, against 0.54 ns for the same weighted-square
// loop compiled here; in an adaptive ERK settle those two operations were 70% of the run time (perf).
//
// use_compiled_serial_ops(v) points v's operation table at functions of this file, which perform exactly the
// operations of SUNDIALS 6.4.1's nvector_serial.c on every component, in the same order (the same special cases
// of N_VLinearSum and N_VScale, reductions summed in index order, no fused multiply-add), so every result is
// bitwise the one the library gives — only faster (tests/integrators/test_serial_vector_ops.cpp checks each
// operation against the library's, bitwise). N_VLinearCombination makes one pass over memory (in AVX2 lanes
// when the CPU has them, serial_vector_ops_avx2.cpp; else in blocks) instead of one per term; N_VDotProdMulti
// one pass over x for all its sums. Clones (ARKODE's internal vectors, SPGMR's Krylov basis) copy the table, so
// setting it on the vector handed to ARKODE covers them all. Operations not listed in the .cpp keep the library's
// functions; cases whose single-pass form could read a component after writing it (z aliasing a later term) call
// the library's function too.
#pragma once

#include <nvector/nvector_serial.h>

namespace dem::sundials {

/// Point the hot operations of the serial vector v at the compiled replacements (v's clones inherit them).
void use_compiled_serial_ops(N_Vector v);

}  // namespace dem::sundials
