// dim.hpp — the vector and spin types of 2D and 3D.
//
// 2D works in the x–z plane (MODEL.md §0): a vector has components (x, z) and a spin is the scalar ω_y; 3D uses
// (x, y, z) and 3-vector spins. Gravity and the plate normal are along the last component. The cross products
// (2D: the 3D product with the missing components set to zero) are in models/contact_kernel.hpp, templated on
// the scalar type.
#pragma once

#include <Eigen/Core>

namespace dem {

template <int D>
struct Dim;

template <>
struct Dim<2> {
  static constexpr int kSpin = 1;   ///< components of a spin (ω_y)
  static constexpr int kUp = 1;     ///< index of the vertical (z) component
  using Vec = Eigen::Matrix<double, 2, 1>;
  using Spin = Eigen::Matrix<double, 1, 1>;
};

template <>
struct Dim<3> {
  static constexpr int kSpin = 3;
  static constexpr int kUp = 2;
  using Vec = Eigen::Matrix<double, 3, 1>;
  using Spin = Eigen::Matrix<double, 3, 1>;
};

}  // namespace dem
