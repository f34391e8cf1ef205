// dim.hpp — the one place where 2D and 3D differ in vector algebra.
//
// 2D works in the x–z plane (SPEC §0): a vector has components (x, z), a spin is the scalar ω_y, and every
// cross product is the 3D product with the missing components set to zero:
//   ω ŷ × (r_x, r_z) = ω (r_z, −r_x)        (spin × vector → vector)
//   (a × b)_y = a_z b_x − a_x b_z             (vector × vector → spin)
// 3D uses (x, y, z) and ordinary cross products. Gravity and the plate normal are along the last component.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dem {

using Index = Eigen::Index;

template <int D>
struct Dim;

template <>
struct Dim<2> {
  static constexpr int kDim = 2;    ///< components of a position or velocity
  static constexpr int kSpin = 1;   ///< components of a spin (ω_y)
  static constexpr int kUp = 1;     ///< index of the vertical (z) component
  using Vec = Eigen::Matrix<double, 2, 1>;
  using Spin = Eigen::Matrix<double, 1, 1>;
  /// ω ŷ × r
  static Vec cross(const Spin& w, const Vec& r) { return Vec(w[0] * r[1], -w[0] * r[0]); }
  /// (a × b)·ŷ
  static Spin cross(const Vec& a, const Vec& b) { return Spin(a[1] * b[0] - a[0] * b[1]); }
};

template <>
struct Dim<3> {
  static constexpr int kDim = 3;
  static constexpr int kSpin = 3;
  static constexpr int kUp = 2;
  using Vec = Eigen::Matrix<double, 3, 1>;
  using Spin = Eigen::Matrix<double, 3, 1>;
  static Vec cross(const Vec& a, const Vec& b) { return a.cross(b); }
};

}  // namespace dem
