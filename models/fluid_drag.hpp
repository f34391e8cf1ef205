// fluid_drag.hpp — the coarse-grained fluid of SPEC §5: local packing fraction (E22–E24), the flow profile
// f(φ) (E25–E26) and the drag law (E20).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "params.hpp"

namespace dem::models {

/// acos(x) for x in [−1, 1] (a NaN stays NaN), by fdlibm's e_acos.c (Sun, 1993: the same rational approximation
/// of asin on z = x² or (1 ∓ x)/2 and the same three branches; its error bound is below 1 ulp, and measured
/// against glibc over 2·10⁶ points of [−1, 1] the two differ by at most 1 ulp, tests/models/test_packing_fraction).
/// Written out here, rather than libm's acos, so that E23's SIMD lanes (phi_simd_kernel.inc) perform the same
/// operations, branch by branch, for the same numbers: libm's acos was 35–40 % of an evaluation under flow.
/// fdlibm's shortcut for |x| < 2⁻⁵⁷ is left out (the general branch is as accurate there).
inline double acos_fdlibm(double x) {
  constexpr double pi = 3.14159265358979311600e+00, pio2_hi = 1.57079632679489655800e+00,
                   pio2_lo = 6.12323399573676603587e-17;
  // asin(√z)/√z − 1 ≈ z·P(z)/Q(z) on [0, 1/4]
  auto ratio = [](double z) {
    const double p = z * (1.66666666666666657415e-01 +
                          z * (-3.25565818622400915405e-01 +
                               z * (2.01212532134862925881e-01 +
                                    z * (-4.00555345006794114027e-02 +
                                         z * (7.91534994289814532176e-04 + z * 3.47933107596021167570e-05)))));
    const double q = 1.0 + z * (-2.40339491173441421878e+00 +
                                z * (2.02094576023350569471e+00 +
                                     z * (-6.88283971605453293030e-01 + z * 7.70381505559019352791e-02)));
    return p / q;
  };
  if (x >= 1.0) return 0.0;
  if (x < 0.5 && x > -0.5) return pio2_hi - (x - (pio2_lo - x * ratio(x * x)));
  if (x < 0.0) {  // acos(x) = π − 2 asin(√((1 + x)/2))
    const double z = (1.0 + x) * 0.5, s = std::sqrt(z);
    return pi - 2.0 * (s + (ratio(z) * s - pio2_lo));
  }
  // acos(x) = 2 asin(√((1 − x)/2)), √ split into df (its high 32 bits) and the correction c
  const double z = (1.0 - x) * 0.5, s = std::sqrt(z);
  std::uint64_t bits;
  std::memcpy(&bits, &s, sizeof bits);
  bits &= 0xffffffff00000000ull;
  double df;
  std::memcpy(&df, &bits, sizeof df);
  const double c = (z - df * df) / (s + df);
  return 2.0 * (df + (ratio(z) * s + c));
}

/// E23: area of the intersection of a circle of radius R and a disk of radius r at centre distance d.
inline double circle_intersection_area(double R, double r, double d) {
  if (d >= R + r) return 0.0;
  if (d <= std::abs(R - r)) return M_PI * std::min(R, r) * std::min(R, r);
  const double c1 = std::clamp((d * d + r * r - R * R) / (2.0 * d * r), -1.0, 1.0);
  const double c2 = std::clamp((d * d + R * R - r * r) / (2.0 * d * R), -1.0, 1.0);
  const double k = (-d + r + R) * (d + r - R) * (d - r + R) * (d + r + R);
  return r * r * acos_fdlibm(c1) + R * R * acos_fdlibm(c2) - 0.5 * std::sqrt(std::max(0.0, k));
}

/// E24: volume of the intersection of spheres of radii R and r at centre distance d.
inline double sphere_intersection_volume(double R, double r, double d) {
  if (d >= R + r) return 0.0;
  if (d <= std::abs(R - r)) return 4.0 / 3.0 * M_PI * std::pow(std::min(R, r), 3);
  const double s = R + r - d;
  return M_PI * s * s * (d * d + 2.0 * d * r - 3.0 * r * r + 2.0 * d * R + 6.0 * r * R - 3.0 * R * R) / (12.0 * d);
}

/// E22 numerator term: the part of grain j (radius r, distance d) inside the test region of radius R.
inline double test_region_overlap(int dim, double R, double r, double d) {
  return dim == 2 ? circle_intersection_area(R, r, d) : sphere_intersection_volume(R, r, d);
}
/// E22 denominator: πR² or (4/3)πR³.
inline double test_region_size(int dim, double R) { return dim == 2 ? M_PI * R * R : 4.0 / 3.0 * M_PI * R * R * R; }

/// E25 (2D) and E26 (3D, clamped at 0 unless clamp_3d = false), with E26's two φ-independent exponentials
/// evaluated once (the same calls on the same arguments: the same values as evaluating them per grain).
class FlowProfile {
 public:
  FlowProfile() = default;
  FlowProfile(int dim, const FluidParams& p)
      : dim_(dim), b_(p.b), phi_m_2d_(p.phi_m_2d), clamp_3d_(p.clamp_3d), e_m_(std::exp(-p.b * p.phi_m_3d)),
        e_t_(std::exp(-p.b * p.phi_t_3d)) {}
  double operator()(double phi) const {
    if (dim_ == 2) return std::exp(-b_ * (phi - phi_m_2d_));
    const double f = (std::exp(-b_ * phi) - e_m_) / (e_t_ - e_m_);
    return clamp_3d_ ? std::max(0.0, f) : f;
  }

 private:
  int dim_ = 2;
  double b_ = 0.0, phi_m_2d_ = 0.0;
  bool clamp_3d_ = true;
  double e_m_ = 0.0, e_t_ = 0.0;  ///< e^(−bφ_m), e^(−bφ_t) (E26)
};
inline double flow_profile(int dim, const FluidParams& p, double phi) { return FlowProfile(dim, p)(phi); }

}  // namespace dem::models
