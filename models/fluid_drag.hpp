// fluid_drag.hpp — the coarse-grained fluid of SPEC §5: local packing fraction (E22–E24), the flow profile
// f(φ) (E25–E26) and the drag law (E20).
#pragma once

#include <algorithm>
#include <cmath>

#include "params.hpp"

namespace dem::models {

/// E23: area of the intersection of a circle of radius R and a disk of radius r at centre distance d.
inline double circle_intersection_area(double R, double r, double d) {
  if (d >= R + r) return 0.0;
  if (d <= std::abs(R - r)) return M_PI * std::min(R, r) * std::min(R, r);
  const double c1 = std::clamp((d * d + r * r - R * R) / (2.0 * d * r), -1.0, 1.0);
  const double c2 = std::clamp((d * d + R * R - r * r) / (2.0 * d * R), -1.0, 1.0);
  const double k = (-d + r + R) * (d + r - R) * (d - r + R) * (d + r + R);
  return r * r * std::acos(c1) + R * R * std::acos(c2) - 0.5 * std::sqrt(std::max(0.0, k));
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
