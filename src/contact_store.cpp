#include "contact_store.hpp"

#include <algorithm>
#include <cassert>

namespace dem {

Eigen::MatrixXd remap_history(const ContactHistory& old, const std::vector<PairKey>& new_keys, int dim) {
  assert(std::is_sorted(old.keys.begin(), old.keys.end()));
  assert(std::is_sorted(new_keys.begin(), new_keys.end()));
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(dim, static_cast<Eigen::Index>(new_keys.size()));
  std::size_t i = 0;
  for (std::size_t k = 0; k < new_keys.size(); ++k) {
    while (i < old.keys.size() && old.keys[i] < new_keys[k]) ++i;  // dropped keys
    if (i < old.keys.size() && old.keys[i] == new_keys[k] && old.xi.rows() == dim)
      xi.col(static_cast<Eigen::Index>(k)) = old.xi.col(static_cast<Eigen::Index>(i));
  }
  return xi;
}

}  // namespace dem
