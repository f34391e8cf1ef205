// sparse_matrix_ops.hpp — compiled replacements for the operations ARKODE applies to the sparse Newton matrix.
//
// Why: Debian 12's libsundials_sunmatrixsparse (6.4.1) is built without optimisation, like its vectors
// (serial_vector_ops.hpp). ARKODE zeroes the matrix before every Jacobian, keeps a copy of J (SUNMatCopy) and
// forms I − γJ in place (SUNMatScaleAddI) at every Newton matrix: on the 2D creep tail (IMEX, klu_reduced) these
// three were 11.6% of the run (perf), one pass each over the full-state pattern.
//
// use_compiled_sparse_ops(A) points A's zero, copy, scaleaddi and clone operations at functions of this file. They
// perform the library's operations in its order, so every result is bitwise the library's
// (tests/integrators/test_sparse_matrix_ops.cpp); the cases that reallocate (a copy into a matrix with less
// storage, I − γJ without a stored diagonal) call the library's functions. The clone (ARKODE's saved J) gets the
// same operations.
#pragma once

#include <sunmatrix/sunmatrix_sparse.h>

namespace dem::sundials {

/// Point A's zero / copy / scaleaddi / clone operations at the compiled replacements (A must be a SUNSparseMatrix).
void use_compiled_sparse_ops(SUNMatrix A);

}  // namespace dem::sundials
