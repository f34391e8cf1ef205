// serial_vector_ops.cpp — the serial N_Vector operations of SUNDIALS 6.4.1's nvector_serial.c, compiled here (see
// the header for why). Each function performs the library's operations per component in the library's order.
#include "serial_vector_ops.hpp"

#include "serial_vector_ops_avx2.hpp"
#include "simd_width.hpp"

#include <sundials/sundials_math.h>

#include <algorithm>
#include <cmath>

namespace dem::sundials {
namespace {

using Real = realtype;
using Index = sunindextype;

Index length(N_Vector v) { return NV_LENGTH_S(v); }
Real* data(N_Vector v) { return NV_DATA_S(v); }

// ---- elementwise operations: z may be x or y (each component is read before it is written)

void linear_sum(Real a, N_Vector x, Real b, N_Vector y, N_Vector z) {
  const Index n = length(x);
  const Real *xd = data(x), *yd = data(y);
  Real* zd = data(z);
  // the library's special cases, in its order (their roundings differ: c(x + y) is not cx + cy)
  const auto axpy = [n](Real c, const Real* src, Real* dst) {  // dst += c·src
    if (c == 1.0) for (Index i = 0; i < n; ++i) dst[i] += src[i];
    else if (c == -1.0) for (Index i = 0; i < n; ++i) dst[i] -= src[i];
    else for (Index i = 0; i < n; ++i) dst[i] += c * src[i];
  };
  if (b == 1.0 && z == y) return axpy(a, xd, zd);
  if (a == 1.0 && z == x) return axpy(b, yd, zd);
  if (a == 1.0 && b == 1.0) {
    for (Index i = 0; i < n; ++i) zd[i] = xd[i] + yd[i];
  } else if ((a == 1.0 && b == -1.0) || (a == -1.0 && b == 1.0)) {
    const bool minus_y = a == 1.0;
    const Real *p = minus_y ? xd : yd, *q = minus_y ? yd : xd;
    for (Index i = 0; i < n; ++i) zd[i] = p[i] - q[i];
  } else if (a == 1.0 || b == 1.0) {  // z = c·v1 + v2
    const bool first = a == 1.0;
    const Real c = first ? b : a;
    const Real *v1 = first ? yd : xd, *v2 = first ? xd : yd;
    for (Index i = 0; i < n; ++i) zd[i] = (c * v1[i]) + v2[i];
  } else if (a == -1.0 || b == -1.0) {  // z = c·v1 − v2
    const bool first = a == -1.0;
    const Real c = first ? b : a;
    const Real *v1 = first ? yd : xd, *v2 = first ? xd : yd;
    for (Index i = 0; i < n; ++i) zd[i] = (c * v1[i]) - v2[i];
  } else if (a == b) {
    for (Index i = 0; i < n; ++i) zd[i] = a * (xd[i] + yd[i]);
  } else if (a == -b) {
    for (Index i = 0; i < n; ++i) zd[i] = a * (xd[i] - yd[i]);
  } else {
    for (Index i = 0; i < n; ++i) zd[i] = (a * xd[i]) + (b * yd[i]);
  }
}

void fill(Real c, N_Vector z) { std::fill_n(data(z), length(z), c); }

// z_i = op(x_i) and z_i = op(x_i, y_i), the loop of each of the library's one-line operations
template <class Op>
void map(N_Vector x, N_Vector z, Op op) {
  const Index n = length(x);
  const Real* xd = data(x);
  Real* zd = data(z);
  for (Index i = 0; i < n; ++i) zd[i] = op(xd[i]);
}
template <class Op>
void map(N_Vector x, N_Vector y, N_Vector z, Op op) {
  const Index n = length(x);
  const Real *xd = data(x), *yd = data(y);
  Real* zd = data(z);
  for (Index i = 0; i < n; ++i) zd[i] = op(xd[i], yd[i]);
}

void prod(N_Vector x, N_Vector y, N_Vector z) { map(x, y, z, [](Real a, Real b) { return a * b; }); }
void div(N_Vector x, N_Vector y, N_Vector z) { map(x, y, z, [](Real a, Real b) { return a / b; }); }
void abs(N_Vector x, N_Vector z) { map(x, z, [](Real a) { return std::fabs(a); }); }
void inv(N_Vector x, N_Vector z) {
  if (simd_width() >= 4) return avx2::inv(data(x), data(z), length(x));  // (a division rounds alike in lanes)
  map(x, z, [](Real a) { return 1.0 / a; });
}
void add_const(N_Vector x, Real b, N_Vector z) { map(x, z, [b](Real a) { return a + b; }); }
void compare(Real c, N_Vector x, N_Vector z) { map(x, z, [c](Real a) { return std::fabs(a) >= c ? 1.0 : 0.0; }); }

void scale(Real c, N_Vector x, N_Vector z) {
  const Index n = length(x);
  const Real* xd = data(x);
  Real* zd = data(z);
  if (z == x) for (Index i = 0; i < n; ++i) zd[i] *= c;
  else if (c == 1.0) std::copy_n(xd, n, zd);
  else if (c == -1.0) for (Index i = 0; i < n; ++i) zd[i] = -xd[i];
  else for (Index i = 0; i < n; ++i) zd[i] = c * xd[i];
}

// ---- reductions: one accumulator, summed in index order as the library does (the same roundings)

Real dot(N_Vector x, N_Vector y) {
  const Index n = length(x);
  const Real *xd = data(x), *yd = data(y);
  Real sum = 0.0;
  for (Index i = 0; i < n; ++i) sum += xd[i] * yd[i];
  return sum;
}

Real weighted_square_sum(N_Vector x, N_Vector w) {
  const Index n = length(x);
  const Real *xd = data(x), *wd = data(w);
  Real sum = 0.0;
  for (Index i = 0; i < n; ++i) {
    const Real p = xd[i] * wd[i];
    sum += p * p;
  }
  return sum;
}

Real wrms_norm(N_Vector x, N_Vector w) { return SUNRsqrt(weighted_square_sum(x, w) / length(x)); }

Real weighted_square_sum_mask(N_Vector x, N_Vector w, N_Vector id) {
  const Index n = length(x);
  const Real *xd = data(x), *wd = data(w), *idd = data(id);
  Real sum = 0.0;
  for (Index i = 0; i < n; ++i) {
    if (idd[i] > 0.0) {
      const Real p = xd[i] * wd[i];
      sum += p * p;
    }
  }
  return sum;
}

Real wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id) {
  return SUNRsqrt(weighted_square_sum_mask(x, w, id) / length(x));
}

Real max_norm(N_Vector x) {
  const Index n = length(x);
  const Real* xd = data(x);
  Real m = 0.0;
  for (Index i = 0; i < n; ++i) {
    const Real a = std::fabs(xd[i]);
    m = a > m ? a : m;  // NaN components are skipped, as in the library
  }
  return m;
}

Real min_value(N_Vector x) {
  const Index n = length(x);
  const Real* xd = data(x);
  Real m = xd[0];
  for (Index i = 1; i < n; ++i) m = xd[i] < m ? xd[i] : m;
  return m;
}

// ---- fused operations

// z = Σ c_i X_i, one pass over memory in blocks of kBlock components; per component the library's order: the
// first term (or z·c_0, or z itself when X_0 = z and c_0 = 1), then += c_i·X_i for i = 1, 2, …
constexpr Index kBlock = 512;
constexpr int kLanesMaxTerms = 16;  // (ERK and ARK tables combine at most ~14 vectors; more: the blocked loop)

int linear_combination(int nvec, Real* c, N_Vector* X, N_Vector z) {
  if (nvec < 1) return -1;
  if (nvec == 1) return scale(c[0], X[0], z), 0;
  if (nvec == 2) return linear_sum(c[0], X[0], c[1], X[1], z), 0;
  Real* zd = data(z);
  for (int i = 1; i < nvec; ++i)  // a later term that is z itself is read after z changes in the library
    if (data(X[i]) == zd) return N_VLinearCombination_Serial(nvec, c, X, z);
  const Index n = length(z);
  const Real* x0 = data(X[0]);
  const bool keep_z = X[0] == z && c[0] == 1.0;
  if (simd_width() >= 4 && nvec <= kLanesMaxTerms) {  // the same loop in AVX2 lanes, one pass
    const Real* xs[kLanesMaxTerms];
    for (int i = 0; i < nvec; ++i) xs[i] = data(X[i]);
    using avx2::LinCombStart;
    avx2::linear_combination(nvec, c, xs, zd, n,
                             keep_z ? LinCombStart::kZ : X[0] == z ? LinCombStart::kZC0 : LinCombStart::kC0X0);
    return 0;
  }
  Real acc[kBlock];
  for (Index start = 0; start < n; start += kBlock) {
    const Index m = std::min(kBlock, n - start);
    if (keep_z) for (Index j = 0; j < m; ++j) acc[j] = zd[start + j];
    else if (X[0] == z) for (Index j = 0; j < m; ++j) acc[j] = zd[start + j] * c[0];
    else for (Index j = 0; j < m; ++j) acc[j] = c[0] * x0[start + j];
    for (int i = 1; i < nvec; ++i) {
      const Real ci = c[i];
      const Real* xi = data(X[i]) + start;
      for (Index j = 0; j < m; ++j) acc[j] += ci * xi[j];
    }
    std::copy_n(acc, m, zd + start);
  }
  return 0;
}

// the library's loops (a pass per vector, in its order, so aliasing behaves as there), compiled
int scale_add_multi(int nvec, Real* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
  if (nvec < 1) return -1;
  if (nvec == 1) return linear_sum(a[0], x, 1.0, Y[0], Z[0]), 0;
  const Index n = length(x);
  const Real* xd = data(x);
  for (int i = 0; i < nvec; ++i) {
    const Real ai = a[i];
    if (Y == Z) {
      Real* yd = data(Y[i]);
      for (Index j = 0; j < n; ++j) yd[j] += ai * xd[j];
    } else {
      const Real* yd = data(Y[i]);
      Real* zd = data(Z[i]);
      for (Index j = 0; j < n; ++j) zd[j] = ai * xd[j] + yd[j];
    }
  }
  return 0;
}

// dotprods[i] = x·Y_i: one pass over x for up to kGroup sums at a time; each sum in index order (the library's
// roundings)
int dot_prod_multi(int nvec, N_Vector x, N_Vector* Y, Real* dotprods) {
  constexpr int kGroup = 8;
  if (nvec < 1) return -1;
  const Index n = length(x);
  const Real* xd = data(x);
  for (int first = 0; first < nvec; first += kGroup) {
    const int k = std::min(kGroup, nvec - first);
    const Real* yd[kGroup];
    Real sum[kGroup];
    for (int i = 0; i < k; ++i) yd[i] = data(Y[first + i]), sum[i] = 0.0;
    for (Index j = 0; j < n; ++j) {
      const Real xj = xd[j];
      for (int i = 0; i < k; ++i) sum[i] += xj * yd[i][j];
    }
    std::copy_n(sum, k, dotprods + first);
  }
  return 0;
}

}  // namespace

void use_compiled_serial_ops(N_Vector v) {
  N_Vector_Ops ops = v->ops;
  ops->nvlinearsum = linear_sum;
  ops->nvconst = fill;
  ops->nvprod = prod;
  ops->nvdiv = div;
  ops->nvscale = scale;
  ops->nvabs = abs;
  ops->nvinv = inv;
  ops->nvaddconst = add_const;
  ops->nvcompare = compare;
  ops->nvdotprod = dot;
  ops->nvdotprodlocal = dot;
  ops->nvmaxnorm = max_norm;
  ops->nvmaxnormlocal = max_norm;
  ops->nvmin = min_value;
  ops->nvminlocal = min_value;
  ops->nvwrmsnorm = wrms_norm;
  ops->nvwsqrsumlocal = weighted_square_sum;
  ops->nvwrmsnormmask = wrms_norm_mask;
  ops->nvwsqrsummasklocal = weighted_square_sum_mask;
  // the fused operations only where they are enabled (N_VEnableFusedOps_Serial): a NULL entry stays NULL
  if (ops->nvlinearcombination) ops->nvlinearcombination = linear_combination;
  if (ops->nvscaleaddmulti) ops->nvscaleaddmulti = scale_add_multi;
  if (ops->nvdotprodmulti) ops->nvdotprodmulti = dot_prod_multi;
  if (ops->nvdotprodmultilocal) ops->nvdotprodmultilocal = dot_prod_multi;
}

}  // namespace dem::sundials
