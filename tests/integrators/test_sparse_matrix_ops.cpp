// test_sparse_matrix_ops.cpp — the compiled sparse-matrix operations (integrators/sparse_matrix_ops.cpp) give
// bitwise the library's results: zero, copy (into equal and larger storage; into smaller storage the library's
// reallocation), I + cA with a stored diagonal and, without one, the library's insertion; clones keep the
// operations.
#define BOOST_TEST_MODULE test_sparse_matrix_ops
#include <boost/test/unit_test.hpp>

#include <sundials/sundials_context.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "sparse_matrix_ops.hpp"

namespace {

/// Twin CSC matrices with equal contents: `lib` keeps SUNDIALS' operations, `ours` has the compiled ones.
struct Twins {
  SUNMatrix lib, ours;
};

class Matrices {
 public:
  Matrices() { SUNContext_Create(nullptr, &ctx_); }
  ~Matrices() {
    for (SUNMatrix m : made_) SUNMatDestroy(m);
    SUNContext_Free(&ctx_);
  }
  Matrices(const Matrices&) = delete;
  Matrices& operator=(const Matrices&) = delete;

  /// Random n × n pattern (each entry stored with probability 0.2), the diagonal stored unless `no_diagonal_at`
  /// names a column, values over ten decades; storage for `spare` more entries than the pattern holds, filled
  /// with leftovers.
  Twins make(sunindextype n, sunindextype spare, sunindextype no_diagonal_at = -1) {
    std::vector<sunindextype> ptr{0}, row;
    std::vector<double> val;
    std::uniform_real_distribution<double> u(0.0, 1.0), mantissa(-1.0, 1.0), decade(-5.0, 5.0);
    for (sunindextype j = 0; j < n; ++j) {
      for (sunindextype i = 0; i < n; ++i) {
        const bool diagonal = i == j && j != no_diagonal_at;
        if (diagonal || (i != j && u(rng_) < 0.2))
          row.push_back(i), val.push_back(mantissa(rng_) * std::pow(10.0, decade(rng_)));
      }
      ptr.push_back(static_cast<sunindextype>(row.size()));
    }
    Twins t{nullptr, nullptr};
    for (SUNMatrix* slot : {&t.lib, &t.ours}) {
      const auto stored = static_cast<sunindextype>(row.size());
      SUNMatrix a = *slot = SUNSparseMatrix(n, n, stored + spare, CSC_MAT, ctx_);
      std::copy(ptr.begin(), ptr.end(), SM_INDEXPTRS_S(a));
      std::copy(row.begin(), row.end(), SM_INDEXVALS_S(a));
      std::copy(val.begin(), val.end(), SM_DATA_S(a));
      std::fill_n(SM_DATA_S(a) + stored, spare, 9.0);  // spare storage holds leftovers (a copy zeroes them)
      std::fill_n(SM_INDEXVALS_S(a) + stored, spare, n - 1);
      made_.push_back(a);
    }
    dem::sundials::use_compiled_sparse_ops(t.ours);
    return t;
  }

 private:
  SUNContext ctx_ = nullptr;
  std::mt19937_64 rng_{2024};
  std::vector<SUNMatrix> made_;
};

/// The same storage size, pointers, indices and value bits in every stored slot.
void check_equal(const Twins& t, const std::string& what) {
  BOOST_TEST_REQUIRE(SM_NNZ_S(t.lib) == SM_NNZ_S(t.ours), what);
  const sunindextype np = SM_NP_S(t.lib), nnz = SM_NNZ_S(t.lib);
  BOOST_TEST(std::memcmp(SM_INDEXPTRS_S(t.lib), SM_INDEXPTRS_S(t.ours), (np + 1) * sizeof(sunindextype)) == 0, what);
  BOOST_TEST(std::memcmp(SM_INDEXVALS_S(t.lib), SM_INDEXVALS_S(t.ours), nnz * sizeof(sunindextype)) == 0, what);
  BOOST_TEST(std::memcmp(SM_DATA_S(t.lib), SM_DATA_S(t.ours), nnz * sizeof(double)) == 0, what);
}

}  // namespace

BOOST_AUTO_TEST_CASE(zero_copy_and_scale_add_identity_match_the_library_bitwise) {
  Matrices m;
  for (sunindextype n : {1, 5, 40, 301}) {
    const std::string size = " (n = " + std::to_string(n) + ")";
    Twins a = m.make(n, 0);
    SUNMatScaleAddI(-0.37, a.lib), SUNMatScaleAddI(-0.37, a.ours), check_equal(a, "ScaleAddI" + size);
    SUNMatScaleAddI(12.5, a.lib), SUNMatScaleAddI(12.5, a.ours), check_equal(a, "ScaleAddI again" + size);
    // into storage of the same size, a larger one (its tail zeroed) and a smaller one (the library reallocates)
    for (sunindextype spare : {0, 7}) {
      Twins b = m.make(n, spare);
      SUNMatCopy(a.lib, b.lib), SUNMatCopy(a.ours, b.ours);
      check_equal(b, "Copy, spare " + std::to_string(spare) + size);
    }
    Twins dense = m.make(n, 3 * n * n);  // more entries than a: copying dense's pattern into a reallocates a
    SUNMatCopy(dense.lib, a.lib), SUNMatCopy(dense.ours, a.ours), check_equal(a, "Copy into less storage" + size);
    SUNMatZero(a.lib), SUNMatZero(a.ours), check_equal(a, "Zero" + size);
    // a column without its diagonal entry: the library inserts it (with and without spare storage)
    for (sunindextype spare : {0, 2}) {
      Twins c = m.make(n, spare, n / 2);
      SUNMatScaleAddI(-3.0, c.lib), SUNMatScaleAddI(-3.0, c.ours);
      check_equal(c, "ScaleAddI inserting the diagonal" + size);
    }
  }
}

BOOST_AUTO_TEST_CASE(clones_keep_the_compiled_operations) {
  Matrices m;
  Twins a = m.make(10, 0);
  SUNMatrix b = SUNMatClone(a.ours);
  BOOST_TEST(b->ops->copy == a.ours->ops->copy);
  BOOST_TEST(b->ops->scaleaddi == a.ours->ops->scaleaddi);
  BOOST_TEST(a.ours->ops->scaleaddi != a.lib->ops->scaleaddi);
  SUNMatDestroy(b);
}
