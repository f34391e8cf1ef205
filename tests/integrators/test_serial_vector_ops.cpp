// test_serial_vector_ops.cpp — the compiled serial N_Vector operations (integrators/serial_vector_ops.cpp) give
// bitwise the results of SUNDIALS 6.4.1's own (libsundials_nvecserial), operation by operation: every special case
// of N_VLinearSum and N_VScale (their roundings differ: c(x + y) is not cx + cy), the aliasing cases of the fused
// operations (z = X_0, Y = Z, z = a later term), masks, NaN components in the max/min reductions, and lengths on
// either side of the blocks of N_VLinearCombination.
#define BOOST_TEST_MODULE test_serial_vector_ops
#include <boost/test/unit_test.hpp>

#include <sundials/sundials_context.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "serial_vector_ops.hpp"
#include "simd_width.hpp"

namespace {

const std::vector<sunindextype> kLengths = {1, 7, 512, 513, 1537};

/// Vectors in twins with equal values: `lib` keeps SUNDIALS' operations, `ours` has the compiled ones.
struct Twins {
  N_Vector lib, ours;
};

class Vectors {
 public:
  Vectors() { SUNContext_Create(nullptr, &ctx_); }
  ~Vectors() {
    for (const Twins& t : made_) N_VDestroy(t.lib), N_VDestroy(t.ours);
    SUNContext_Free(&ctx_);
  }
  Vectors(const Vectors&) = delete;
  Vectors& operator=(const Vectors&) = delete;

  /// Twins of length n, components of both signs over ten decades (so that different roundings show).
  Twins make(sunindextype n) {
    Twins t{N_VNew_Serial(n, ctx_), N_VNew_Serial(n, ctx_)};
    N_VEnableFusedOps_Serial(t.lib, SUNTRUE);
    N_VEnableFusedOps_Serial(t.ours, SUNTRUE);
    dem::sundials::use_compiled_serial_ops(t.ours);
    std::uniform_real_distribution<double> mantissa(-1.0, 1.0), decade(-5.0, 5.0);
    for (sunindextype i = 0; i < n; ++i)
      NV_Ith_S(t.lib, i) = NV_Ith_S(t.ours, i) = mantissa(rng_) * std::pow(10.0, decade(rng_));
    made_.push_back(t);
    return t;
  }
  /// Twins of length n with components 0 or 1 (a mask for the Mask operations).
  Twins mask(sunindextype n) {
    Twins t = make(n);
    for (sunindextype i = 0; i < n; ++i) NV_Ith_S(t.lib, i) = NV_Ith_S(t.ours, i) = (i % 3 == 0) ? 0.0 : 1.0;
    return t;
  }

 private:
  SUNContext ctx_ = nullptr;
  std::mt19937_64 rng_{12345};
  std::vector<Twins> made_;
};

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Both twins hold the same bits in every component.
void check_equal(const Twins& t, const std::string& what) {
  const sunindextype n = N_VGetLength(t.lib);
  sunindextype differ = 0;
  for (sunindextype i = 0; i < n; ++i) differ += !same_bits(NV_Ith_S(t.lib, i), NV_Ith_S(t.ours, i));
  BOOST_TEST(differ == 0, what << " (n = " << n << "): " << differ << " components differ");
}

void check_equal(double lib, double ours, const std::string& what) {
  BOOST_TEST(same_bits(lib, ours), what << ": " << lib << " vs " << ours);
}

}  // namespace

BOOST_AUTO_TEST_CASE(elementwise_operations_match_the_library_bitwise) {
  Vectors v;
  const double c = 0.3183098861837907, d = -2.718281828459045;
  // (a, b): every branch of N_VLinearSum, including the ones its comments say a caller should avoid
  const std::vector<std::pair<double, double>> coefficients = {{1, 1}, {1, -1}, {-1, 1}, {1, c}, {c, 1}, {-1, c},
                                                               {c, -1}, {c, c}, {c, -c}, {c, d}, {0, c}, {c, 0}};
  for (sunindextype n : kLengths) {
    for (const auto& [a, b] : coefficients) {
      for (int alias = 0; alias < 3; ++alias) {  // z separate, z = x, z = y
        Twins x = v.make(n), y = v.make(n), z = v.make(n);
        const Twins& out = alias == 0 ? z : alias == 1 ? x : y;
        N_VLinearSum(a, x.lib, b, y.lib, out.lib);
        N_VLinearSum(a, x.ours, b, y.ours, out.ours);
        check_equal(out, "LinearSum a = " + std::to_string(a) + ", b = " + std::to_string(b) + ", alias " +
                             std::to_string(alias));
      }
    }
    for (double s : {1.0, -1.0, c}) {
      for (bool in_place : {false, true}) {
        Twins x = v.make(n), z = v.make(n);
        const Twins& out = in_place ? x : z;
        N_VScale(s, x.lib, out.lib);
        N_VScale(s, x.ours, out.ours);
        check_equal(out, "Scale " + std::to_string(s) + (in_place ? " in place" : ""));
      }
    }
    Twins x = v.make(n), y = v.make(n), z = v.make(n);
    N_VProd(x.lib, y.lib, z.lib), N_VProd(x.ours, y.ours, z.ours), check_equal(z, "Prod");
    N_VDiv(x.lib, y.lib, z.lib), N_VDiv(x.ours, y.ours, z.ours), check_equal(z, "Div");
    N_VAbs(x.lib, z.lib), N_VAbs(x.ours, z.ours), check_equal(z, "Abs");
    for (const int width : {8, 0}) {  // (in AVX2 lanes if the CPU has them, and the scalar loop; also in place)
      dem::set_max_simd_width(width);
      N_VInv(x.lib, z.lib), N_VInv(x.ours, z.ours), check_equal(z, "Inv, width " + std::to_string(width));
      Twins w = v.make(n);
      N_VInv(w.lib, w.lib), N_VInv(w.ours, w.ours), check_equal(w, "Inv in place, width " + std::to_string(width));
      dem::set_max_simd_width(8);
    }
    N_VAddConst(x.lib, d, z.lib), N_VAddConst(x.ours, d, z.ours), check_equal(z, "AddConst");
    N_VCompare(0.5, x.lib, z.lib), N_VCompare(0.5, x.ours, z.ours), check_equal(z, "Compare");
    N_VConst(c, z.lib), N_VConst(c, z.ours), check_equal(z, "Const");
  }
}

BOOST_AUTO_TEST_CASE(reductions_match_the_library_bitwise) {
  Vectors v;
  for (sunindextype n : kLengths) {
    Twins x = v.make(n), w = v.make(n), id = v.mask(n);
    check_equal(N_VDotProd(x.lib, w.lib), N_VDotProd(x.ours, w.ours), "DotProd");
    check_equal(N_VWrmsNorm(x.lib, w.lib), N_VWrmsNorm(x.ours, w.ours), "WrmsNorm");
    check_equal(N_VWSqrSumLocal(x.lib, w.lib), N_VWSqrSumLocal(x.ours, w.ours), "WSqrSumLocal");
    check_equal(N_VWrmsNormMask(x.lib, w.lib, id.lib), N_VWrmsNormMask(x.ours, w.ours, id.ours), "WrmsNormMask");
    check_equal(N_VMaxNorm(x.lib), N_VMaxNorm(x.ours), "MaxNorm");
    check_equal(N_VMin(x.lib), N_VMin(x.ours), "Min");
    // a NaN component: the library's comparisons skip it (except as the first component of Min)
    NV_Ith_S(x.lib, n / 2) = NV_Ith_S(x.ours, n / 2) = std::numeric_limits<double>::quiet_NaN();
    check_equal(N_VMaxNorm(x.lib), N_VMaxNorm(x.ours), "MaxNorm with a NaN");
    check_equal(N_VMin(x.lib), N_VMin(x.ours), "Min with a NaN");
    check_equal(N_VWrmsNorm(x.lib, w.lib), N_VWrmsNorm(x.ours, w.ours), "WrmsNorm with a NaN");
  }
  // the library's sum runs in index order: a different order would round differently on these values
  Twins x = v.make(1537), w = v.make(1537);
  double reversed = 0.0;
  for (sunindextype i = 1536; i >= 0; --i) reversed += NV_Ith_S(x.lib, i) * NV_Ith_S(w.lib, i);
  BOOST_TEST(!same_bits(reversed, N_VDotProd(x.lib, w.lib)), "the test values do not expose the summation order");
}

BOOST_AUTO_TEST_CASE(fused_operations_match_the_library_bitwise) {
  Vectors v;
  const std::vector<double> c = {1.0, -0.75, 0.3183098861837907, 1.0, -1.0, 2.5e-3, 7.0, -0.125};
  for (sunindextype n : kLengths) {
    // z = Σ c_i X_i with z separate, z = X_0 (c_0 = 1 and c_0 ≠ 1) and z = a later term; in AVX2 lanes (up to 16
    // terms, if the CPU has AVX2) and in the blocked loop (width 0, or more terms)
    for (const int width : {8, 0})
      for (int nvec = 1; nvec <= 17; ++nvec)
        for (int alias = 0; alias < 4; ++alias) {
          if (alias == 3 && nvec < 2) continue;
          std::vector<Twins> X;
          for (int i = 0; i < nvec; ++i) X.push_back(v.make(n));
          Twins z = alias == 0 ? v.make(n) : alias == 3 ? X[nvec - 1] : X[0];
          std::vector<double> coef;
          for (int i = 0; i < nvec; ++i) coef.push_back(c[i % c.size()] * (1.0 + i / 8));
          if (alias == 2) coef[0] = -0.5;
          std::vector<N_Vector> lib, ours;
          for (const Twins& t : X) lib.push_back(t.lib), ours.push_back(t.ours);
          N_VLinearCombination(nvec, coef.data(), lib.data(), z.lib);
          dem::set_max_simd_width(width);
          N_VLinearCombination(nvec, coef.data(), ours.data(), z.ours);
          dem::set_max_simd_width(8);
          check_equal(z, "LinearCombination nvec = " + std::to_string(nvec) + ", alias " + std::to_string(alias) +
                             ", width " + std::to_string(width));
        }
    for (int nvec = 1; nvec <= 8; ++nvec) {
      // Z_i = a_i x + Y_i, separate Z and in place (Y = Z)
      for (bool in_place : {false, true}) {
        Twins x = v.make(n);
        std::vector<Twins> Y, Z;
        for (int i = 0; i < nvec; ++i) Y.push_back(v.make(n)), Z.push_back(in_place ? Y.back() : v.make(n));
        std::vector<N_Vector> ylib, yours, zlib, zours;
        for (int i = 0; i < nvec; ++i)
          ylib.push_back(Y[i].lib), yours.push_back(Y[i].ours), zlib.push_back(Z[i].lib), zours.push_back(Z[i].ours);
        std::vector<double> a(c.begin(), c.begin() + nvec);
        N_VScaleAddMulti(nvec, a.data(), x.lib, ylib.data(), in_place ? ylib.data() : zlib.data());
        N_VScaleAddMulti(nvec, a.data(), x.ours, yours.data(), in_place ? yours.data() : zours.data());
        for (int i = 0; i < nvec; ++i)
          check_equal(Z[i], "ScaleAddMulti nvec = " + std::to_string(nvec) + (in_place ? " in place" : ""));
      }
    }
    // x·Y_i for more sums than one pass takes (groups of 8)
    for (int nvec : {1, 2, 8, 9, 21}) {
      Twins x = v.make(n);
      std::vector<N_Vector> lib, ours;
      for (int i = 0; i < nvec; ++i) {
        Twins y = v.make(n);
        lib.push_back(y.lib), ours.push_back(y.ours);
      }
      std::vector<double> dl(nvec), dour(nvec);
      N_VDotProdMulti(nvec, x.lib, lib.data(), dl.data());
      N_VDotProdMulti(nvec, x.ours, ours.data(), dour.data());
      for (int i = 0; i < nvec; ++i) check_equal(dl[i], dour[i], "DotProdMulti nvec = " + std::to_string(nvec));
    }
  }
}

BOOST_AUTO_TEST_CASE(clones_inherit_the_compiled_operations_and_disabled_fused_ones_stay_off) {
  SUNContext ctx = nullptr;
  SUNContext_Create(nullptr, &ctx);
  N_Vector plain = N_VNew_Serial(10, ctx);  // fused operations off (the library's default)
  dem::sundials::use_compiled_serial_ops(plain);
  BOOST_TEST(plain->ops->nvlinearcombination == nullptr);
  N_Vector fused = N_VNew_Serial(10, ctx);
  N_VEnableFusedOps_Serial(fused, SUNTRUE);
  dem::sundials::use_compiled_serial_ops(fused);
  N_Vector clone = N_VClone(fused);
  BOOST_TEST(clone->ops->nvwrmsnorm == fused->ops->nvwrmsnorm);
  BOOST_TEST(clone->ops->nvlinearcombination == fused->ops->nvlinearcombination);
  BOOST_TEST(fused->ops->nvwrmsnorm != &N_VWrmsNorm_Serial);
  for (N_Vector x : {plain, fused, clone}) N_VDestroy(x);
  SUNContext_Free(&ctx);
}
