// sparse_matrix_ops.cpp — SUNDIALS 6.4.1's SUNMatZero_Sparse, SUNMatCopy_Sparse and SUNMatScaleAddI_Sparse (its
// case of a stored diagonal), compiled here (see the header for why).
#include "sparse_matrix_ops.hpp"

#include <algorithm>

namespace dem::sundials {
namespace {

using Index = sunindextype;
using Real = realtype;

int zero(SUNMatrix A) {
  std::fill_n(SM_DATA_S(A), SM_NNZ_S(A), 0.0);
  std::fill_n(SM_INDEXVALS_S(A), SM_NNZ_S(A), Index(0));
  std::fill_n(SM_INDEXPTRS_S(A), SM_NP_S(A) + 1, Index(0));
  return SUNMAT_SUCCESS;
}

// B = A: the library zeroes all of B's storage, then copies A's entries and pointers; the same result with each
// entry written once (A's nz entries, zeros in the rest of B's storage)
int copy(SUNMatrix A, SUNMatrix B) {
  const Index nz = SM_INDEXPTRS_S(A)[SM_NP_S(A)];
  if (SUNMatGetID(B) != SUNMATRIX_SPARSE || SM_ROWS_S(A) != SM_ROWS_S(B) || SM_COLUMNS_S(A) != SM_COLUMNS_S(B) ||
      SM_SPARSETYPE_S(A) != SM_SPARSETYPE_S(B) || SM_NNZ_S(B) < nz)
    return SUNMatCopy_Sparse(A, B);  // an incompatible B (its error) or one to reallocate
  const Index spare = SM_NNZ_S(B) - nz;
  std::fill_n(std::copy_n(SM_DATA_S(A), nz, SM_DATA_S(B)), spare, 0.0);
  std::fill_n(std::copy_n(SM_INDEXVALS_S(A), nz, SM_INDEXVALS_S(B)), spare, Index(0));
  std::copy_n(SM_INDEXPTRS_S(A), SM_NP_S(A), SM_INDEXPTRS_S(B));  // (same shape: B's pointers all rewritten)
  SM_INDEXPTRS_S(B)[SM_NP_S(A)] = nz;
  return SUNMAT_SUCCESS;
}

// A = I + cA where every diagonal entry is stored (the library's case 1: its loop over the first min(M, N)
// columns, 1 + c·a on the diagonal, c·a elsewhere); otherwise the library inserts the diagonal
int scale_add_identity(Real c, SUNMatrix A) {
  const bool csc = SM_SPARSETYPE_S(A) == CSC_MAT;
  const Index inner = csc ? SM_ROWS_S(A) : SM_COLUMNS_S(A), outer = csc ? SM_COLUMNS_S(A) : SM_ROWS_S(A);
  const Index *p = SM_INDEXPTRS_S(A), *idx = SM_INDEXVALS_S(A);
  Real* a = SM_DATA_S(A);
  if (!p || !idx || !a) return SUNMatScaleAddI_Sparse(c, A);
  const Index n = std::min(inner, outer);
  for (Index j = 0; j < n; ++j)
    if (std::find(idx + p[j], idx + p[j + 1], j) == idx + p[j + 1]) return SUNMatScaleAddI_Sparse(c, A);
  for (Index j = 0; j < n; ++j)
    for (Index k = p[j]; k < p[j + 1]; ++k) a[k] = idx[k] == j ? 1.0 + c * a[k] : c * a[k];
  return SUNMAT_SUCCESS;
}

SUNMatrix clone(SUNMatrix A) {
  SUNMatrix B = SUNMatClone_Sparse(A);
  if (B) use_compiled_sparse_ops(B);
  return B;
}

}  // namespace

void use_compiled_sparse_ops(SUNMatrix A) {
  A->ops->zero = zero;
  A->ops->copy = copy;
  A->ops->scaleaddi = scale_add_identity;
  A->ops->clone = clone;
}

}  // namespace dem::sundials
