// serial_vector_ops_avx2.hpp — the AVX2 loops of N_VLinearCombination and N_VInv (serial_vector_ops_avx2.cpp);
// called by serial_vector_ops.cpp when the CPU has AVX2 (simd_width.hpp).
#pragma once

#include <cstddef>

namespace dem::sundials::avx2 {

/// how z's components start: c0·x0 (z is not a term), z (X[0] = z, c0 = 1), z·c0 (X[0] = z)
enum class LinCombStart { kC0X0, kZ, kZC0 };

/// z_j = start_j + Σ_{i ≥ 1} c_i x_i,j in that order, for j < n; no x_i with i ≥ 1 may be z
void linear_combination(int nvec, const double* c, const double* const* x, double* z, std::ptrdiff_t n,
                        LinCombStart start);

/// z_j = 1/x_j (z may be x)
void inv(const double* x, double* z, std::ptrdiff_t n);

}  // namespace dem::sundials::avx2
