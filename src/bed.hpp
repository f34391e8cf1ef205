// bed.hpp — a granular bed as stored and exchanged: every grain (mobile and fixed), its contact history,
// the time. This is what state files hold (state_file.hpp) and what a model is built from.
//
// Units of SPEC §1. Positions are unwrapped (x is not folded into the periodic box).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "contact_store.hpp"

namespace dem {

enum class Species : std::int32_t { Small = 0, Large = 1 };

struct Bed {
  int dim = 2;
  double time = 0.0;
  std::vector<std::int64_t> grain_id;   ///< global id (n_grains); unique, not necessarily 0..N−1 in order
  std::vector<std::int32_t> species;    ///< Species (n_grains)
  std::vector<std::uint8_t> fixed;      ///< 1 = basal grain, not in the ODE state (n_grains)
  Eigen::VectorXd radius;               ///< a_i = σ_i/2 (n_grains) [σ_s]
  Eigen::VectorXd mass;                 ///< m_i (n_grains) [m_s]
  Eigen::VectorXd inertia;              ///< I_i (n_grains) [m_s σ_s²]
  Eigen::MatrixXd x;                    ///< position (dim × n_grains) [σ_s], unwrapped
  Eigen::MatrixXd v;                    ///< velocity (dim × n_grains)
  Eigen::MatrixXd w;                    ///< spin (spin_dim × n_grains); zero for frictionless scenes
  ContactHistory contacts;              ///< ζ per pair key (dim × n_contacts)
  /// P4's surface set: 1 = surface grain (n_grains), or empty when the surface has not been identified
  std::vector<std::uint8_t> surface;

  Eigen::Index n_grains() const { return radius.size(); }
  int spin_dim() const { return dim == 2 ? 1 : 3; }
  Eigen::Index n_mobile() const {
    Eigen::Index n = 0;
    for (auto f : fixed) n += f ? 0 : 1;
    return n;
  }
};

/// The same grains stored in another order: grain k of the result is grain order[k] of b, every per-grain property
/// (its id too) travelling with it. The contacts, keyed by id, are unchanged.
inline Bed grains_in_order(const Bed& b, const std::vector<Eigen::Index>& order) {
  Bed p = b;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const Eigen::Index src = order[k], dst = static_cast<Eigen::Index>(k);
    p.grain_id[k] = b.grain_id[src];
    p.species[k] = b.species[src];
    p.fixed[k] = b.fixed[src];
    if (!b.surface.empty()) p.surface[k] = b.surface[src];
    p.radius[dst] = b.radius[src];
    p.mass[dst] = b.mass[src];
    p.inertia[dst] = b.inertia[src];
    p.x.col(dst) = b.x.col(src);
    p.v.col(dst) = b.v.col(src);
    p.w.col(dst) = b.w.col(src);
  }
  return p;
}

}  // namespace dem
