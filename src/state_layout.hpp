// state_layout.hpp — named blocks of the ODE state vector y (SPEC §2).
//
//   y = [ x (d·N_m) | v (d·N_m) | w (s·N_m) | xi (d·M) ]
// N_m mobile grains (fixed grains are not in the state), s = 1 (2D, ω_y) or 3 (3D), M neighbour-pair slots.
// Frictionless scenes (μ = 0 everywhere) have no w and no xi block (sizes 0).
// Kinematic blocks (x, xi) have rates (v, u); dynamic blocks (v, w) have rates (F/m, T/I).
#pragma once

#include <Eigen/Core>

namespace dem {

struct Block {
  Eigen::Index offset = 0;
  Eigen::Index size = 0;
  Eigen::Index end() const { return offset + size; }
};

struct StateLayout {
  int dim = 2;         ///< d
  int spin_dim = 1;    ///< s
  Eigen::Index n_mobile = 0;
  Eigen::Index n_slots = 0;   ///< M; xi.size = d·M when friction is on, else 0
  Block x, v, w, xi;

  Eigen::Index size() const { return xi.end(); }
  bool has_spin() const { return w.size > 0; }

  static StateLayout make(int dim, Eigen::Index n_mobile, Eigen::Index n_slots, bool friction) {
    StateLayout l;
    l.dim = dim;
    l.spin_dim = dim == 2 ? 1 : 3;
    l.n_mobile = n_mobile;
    l.n_slots = n_slots;
    l.x = {0, dim * n_mobile};
    l.v = {l.x.end(), dim * n_mobile};
    l.w = {l.v.end(), friction ? l.spin_dim * n_mobile : 0};
    l.xi = {l.w.end(), friction ? dim * n_slots : 0};
    return l;
  }
};

}  // namespace dem
