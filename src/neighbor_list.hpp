// neighbor_list.hpp — cell list with a skin, unbounded in z, periodic in x (2D) or x and y (3D) (E19).
//
// Pairs are found within a per-pair cut-off plus the skin, in no particular order (the model sorts its slots by
// PairKey), each with the periodic image shift s such that r_ij = x_i − x_j + s is the minimum image. The shift
// stays valid until the next rebuild: the model rebuilds once a grain moved more than 0.4·skin and refuses stage
// states beyond skin/2.
// Cells are keyed by (c_x, c_y, c_z) with c_z unbounded (only occupied cells are stored), so grains thrown high
// by the plate cost nothing.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "contact_store.hpp"

namespace dem {

/// A pair found by the neighbour search. i, j are indices into the input arrays.
struct NeighborPair {
  std::int32_t i = 0;
  std::int32_t j = 0;
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();  ///< add to x_i − x_j (first dim components used)
};

struct NeighborQuery {
  int dim = 2;
  double box_length = 0.0;   ///< L (periodic in the first dim−1 components)
  double skin = 0.3;
  /// Extra reach beyond a_i + a_j: pairs are kept if |r_ij| < a_i + a_j + extra + skin.
  /// extra = 0 for contacts; extra = a_l for the packing-fraction pairs (R_i = a_i + a_l, E22).
  double extra = 0.0;
};

/// All pairs (i < j in input order, at least one of them mobile) within reach. x is dim × n (unwrapped).
std::vector<NeighborPair> find_neighbor_pairs(const NeighborQuery& q, const Eigen::MatrixXd& x,
                                              const Eigen::VectorXd& radius, const std::vector<std::uint8_t>& fixed);

/// Minimum-image shift of a displacement d (one periodic component): −L·round(d/L).
inline double minimum_image_shift(double d, double box_length) { return -box_length * std::nearbyint(d / box_length); }

}  // namespace dem
