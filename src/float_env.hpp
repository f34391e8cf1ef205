// float_env.hpp — the floating-point environment of the demark programs.
#pragma once

#if defined(__SSE2__)
#include <pmmintrin.h>
#include <xmmintrin.h>
#endif

namespace dem {

/// Flush subnormal results to zero and read subnormal inputs as zero (x86 MXCSR FTZ and DAZ), for the calling
/// thread. Why: a grain flying free in the fluid has its horizontal velocity and spin decay exponentially under
/// drag (E20, E20b) into the subnormal range (< 2.2e-308) within ~900 time units, and every operation on a
/// subnormal costs ~100 cycles: settling a vibrated 2D bed ran 7.4× slower (10.6 s vs 1.4 s for 2000 time
/// units). Values below 2.2e-308 carry no physics here. Called at the start of the programs (demark,
/// bench_verlet); the library and its tests keep the IEEE default. A no-op where SSE2 is not available.
inline void flush_subnormals_to_zero() {
#if defined(__SSE2__)
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
#endif
}

}  // namespace dem
