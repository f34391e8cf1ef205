#include "neighbor_list.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace dem {

namespace {

struct CellKey {
  std::int64_t c[3];
  bool operator==(const CellKey& o) const { return c[0] == o.c[0] && c[1] == o.c[1] && c[2] == o.c[2]; }
};
struct CellHash {
  std::size_t operator()(const CellKey& k) const {
    std::uint64_t h = static_cast<std::uint64_t>(k.c[0]) * 0x9E3779B97F4A7C15ull;
    h ^= static_cast<std::uint64_t>(k.c[1]) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= static_cast<std::uint64_t>(k.c[2]) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};

std::int64_t wrap(std::int64_t c, std::int64_t n) { return ((c % n) + n) % n; }

}  // namespace

std::vector<NeighborPair> find_neighbor_pairs(const NeighborQuery& q, const Eigen::MatrixXd& x,
                                              const Eigen::VectorXd& radius, const std::vector<std::uint8_t>& fixed) {
  const int d = q.dim;
  const Eigen::Index n = radius.size();
  std::vector<NeighborPair> pairs;
  if (n == 0) return pairs;
  const double a_max = radius.maxCoeff();
  const double reach = 2.0 * a_max + q.extra + q.skin;  // largest pair distance kept
  const int n_periodic = d - 1;
  // cells: periodic dims split L into n_c ≥ 1 cells of width ≥ reach; the vertical dim is unbounded
  std::int64_t n_cells[3] = {1, 1, 1};
  double width[3] = {reach, reach, reach};
  for (int k = 0; k < n_periodic; ++k) {
    n_cells[k] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::floor(q.box_length / reach)));
    width[k] = q.box_length / static_cast<double>(n_cells[k]);
  }
  auto cell_of = [&](Eigen::Index i) {
    CellKey key{{0, 0, 0}};
    for (int k = 0; k < d; ++k) {
      double c = x(k, i);
      if (k < n_periodic) c -= q.box_length * std::floor(c / q.box_length);  // fold into [0, L)
      // a cell index must fit int64 with room for the ±1 offsets below: clamp huge and non-finite
      // coordinates (NaN to 0) instead of casting them, which is undefined behaviour; such states are
      // refused elsewhere (finiteness invariant, state-file validation), this only keeps the cast defined
      double cell = std::floor(c / width[k]);
      constexpr double kMaxCell = 4503599627370496.0;  // 2^52
      cell = std::isnan(cell) ? 0.0 : std::clamp(cell, -kMaxCell, kMaxCell);
      std::int64_t ck = static_cast<std::int64_t>(cell);
      if (k < n_periodic) ck = wrap(ck, n_cells[k]);
      key.c[k] = ck;
    }
    return key;
  };
  std::unordered_map<CellKey, std::vector<std::int32_t>, CellHash> cells;
  std::vector<CellKey> cell_index(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    cell_index[i] = cell_of(i);
    cells[cell_index[i]].push_back(static_cast<std::int32_t>(i));
  }
  // neighbour cell offsets (3^(d) of them), deduplicated when a periodic dim has fewer than 3 cells
  std::vector<CellKey> around;
  for (Eigen::Index i = 0; i < n; ++i) {
    around.clear();
    const CellKey& ci = cell_index[i];
    const int r1 = d == 3 ? 1 : 0;
    for (int o0 = -1; o0 <= 1; ++o0)
      for (int o1 = -1; o1 <= 1; ++o1)
        for (int o2 = -r1; o2 <= r1; ++o2) {
          const int off[3] = {o0, o1, o2};
          CellKey c = ci;
          for (int k = 0; k < d; ++k) {
            c.c[k] += off[k];
            if (k < n_periodic) c.c[k] = wrap(c.c[k], n_cells[k]);
          }
          if (std::find(around.begin(), around.end(), c) == around.end()) around.push_back(c);
        }
    for (const CellKey& c : around) {
      auto it = cells.find(c);
      if (it == cells.end()) continue;
      for (std::int32_t j : it->second) {
        if (j <= i || (fixed[i] && fixed[j])) continue;
        Eigen::Vector3d shift = Eigen::Vector3d::Zero();
        double r2 = 0.0;
        for (int k = 0; k < d; ++k) {
          double dk = x(k, i) - x(k, j);
          if (k < n_periodic) {
            shift[k] = minimum_image_shift(dk, q.box_length);
            dk += shift[k];
          }
          r2 += dk * dk;
        }
        const double cut = radius[i] + radius[j] + q.extra + q.skin;
        if (r2 < cut * cut) pairs.push_back({static_cast<std::int32_t>(i), j, shift});
      }
    }
  }
  return pairs;
}

}  // namespace dem
