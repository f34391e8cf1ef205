#include "neighbor_list.hpp"

#include <algorithm>
#include <cmath>

namespace dem {

namespace {

std::int64_t wrap(std::int64_t c, std::int64_t n) { return ((c % n) + n) % n; }

}  // namespace

// A cell list without hashing. The periodic dims have n_c cells each; the vertical dim is unbounded, so its
// occupied cell rows are numbered in order (rank) and a row's neighbour rows are the ranks ±1 if they are the rows
// ±1. A cell is a number, key = (rank·n_y + c_y)·n_x + c_x (2D: rank·n_x + c_x); the grains are sorted by (key,
// index), each occupied cell a range of that order, found through a table of all keys (when it is not much
// larger than N, the usual case) or by binary search. Each occupied cell's neighbour cells are found once. The
// pairs come out in the order of the plain cell-list loop (every i ascending; its neighbour cells in offset
// order, deduplicated; the grains of a cell ascending): the packing-fraction pairs, which the model sums in this
// order, do not depend on how cells are stored.
std::vector<NeighborPair> find_neighbor_pairs(const NeighborQuery& q, const Eigen::MatrixXd& x,
                                              const Eigen::VectorXd& radius, const std::vector<std::uint8_t>& fixed) {
  const int d = q.dim;
  const int up = d - 1;  // the vertical dim; the ones before it are periodic
  const Eigen::Index n = radius.size();
  std::vector<NeighborPair> pairs;
  if (n == 0) return pairs;
  const double a_max = radius.maxCoeff();
  const double reach = 2.0 * a_max + q.extra + q.skin;  // largest pair distance kept
  // periodic dims: n_c ≥ 1 cells of width ≥ reach (at most 2^16, so that keys fit int64)
  std::int64_t n_cells[2] = {1, 1};
  double width[3] = {reach, reach, reach};
  for (int k = 0; k < up; ++k) {
    const double fit = std::floor(q.box_length / reach);
    n_cells[k] = fit >= 65536.0 ? 65536 : std::max<std::int64_t>(1, static_cast<std::int64_t>(fit));
    width[k] = q.box_length / static_cast<double>(n_cells[k]);
  }
  // cell coordinates (periodic ones folded into [0, n_c)); a cell index must fit int64 with room for the ±1
  // offsets: huge and non-finite coordinates are clamped (NaN to 0) instead of cast, which is undefined
  // behaviour; such states are refused elsewhere (finiteness invariant, state-file validation)
  std::vector<std::int64_t> cell(static_cast<std::size_t>(d * n));
  std::vector<double> folded(static_cast<std::size_t>(d * n)), fold_error(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    fold_error[i] = 1e-15 * (x.col(i).head(d).cwiseAbs().maxCoeff() + q.box_length);  // a few ulps of |x|, L
    for (int k = 0; k < d; ++k) {
      double c = x(k, i);
      if (k < up) c -= q.box_length * std::floor(c / q.box_length);  // fold into [0, L)
      folded[d * i + k] = c;
      double ck = std::floor(c / width[k]);
      constexpr double kMaxCell = 4503599627370496.0;  // 2^52
      ck = std::isnan(ck) ? 0.0 : std::clamp(ck, -kMaxCell, kMaxCell);
      cell[d * i + k] = k < up ? wrap(static_cast<std::int64_t>(ck), n_cells[k]) : static_cast<std::int64_t>(ck);
    }
  }
  // the occupied rows of the vertical dim, in order; a grain's key
  std::vector<std::int64_t> rows(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) rows[i] = cell[d * i + up];
  std::sort(rows.begin(), rows.end());
  rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
  const auto n_rows = static_cast<std::int64_t>(rows.size());
  auto key_of = [&](std::int64_t rank, const std::int64_t* c) {
    return d == 3 ? (rank * n_cells[1] + c[1]) * n_cells[0] + c[0] : rank * n_cells[0] + c[0];
  };
  std::vector<std::int64_t> rank(static_cast<std::size_t>(n));
  std::vector<std::pair<std::int64_t, std::int32_t>> sorted(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    rank[i] = std::lower_bound(rows.begin(), rows.end(), cell[d * i + up]) - rows.begin();
    sorted[i] = {key_of(rank[i], &cell[d * i]), static_cast<std::int32_t>(i)};
  }
  std::sort(sorted.begin(), sorted.end());
  // occupied cells: key, range [cell_start[c], cell_start[c + 1]) of `sorted`; grain i is in cell_of_grain[i]
  std::vector<std::int64_t> cell_key;
  std::vector<std::int32_t> cell_start, cell_of_grain(static_cast<std::size_t>(n));
  for (Eigen::Index s = 0; s < n; ++s) {
    if (cell_key.empty() || sorted[s].first != cell_key.back()) {
      cell_key.push_back(sorted[s].first);
      cell_start.push_back(static_cast<std::int32_t>(s));
    }
    cell_of_grain[sorted[s].second] = static_cast<std::int32_t>(cell_key.size() - 1);
  }
  cell_start.push_back(static_cast<std::int32_t>(n));
  const std::int64_t n_keys = n_rows * n_cells[0] * (d == 3 ? n_cells[1] : 1);
  std::vector<std::int32_t> table;  // key → occupied cell or −1, when affordable
  if (n_keys <= 4 * static_cast<std::int64_t>(n) + 4096) {
    table.assign(static_cast<std::size_t>(n_keys), -1);
    for (std::size_t c = 0; c < cell_key.size(); ++c) table[cell_key[c]] = static_cast<std::int32_t>(c);
  }
  auto find_cell = [&](std::int64_t key) -> std::int32_t {
    if (!table.empty()) return table[key];
    const auto it = std::lower_bound(cell_key.begin(), cell_key.end(), key);
    return it != cell_key.end() && *it == key ? static_cast<std::int32_t>(it - cell_key.begin()) : -1;
  };
  // per occupied cell its occupied neighbour cells (3^d offsets, each cell once when a periodic dim has fewer
  // than 3 cells), in offset order, from the coordinates of its first grain; cell c's list is
  // around[around_start[c], around_start[c + 1])
  std::vector<std::int32_t> around, around_start;
  const int r1 = d == 3 ? 1 : 0;
  for (std::size_t cell_index = 0; cell_index < cell_key.size(); ++cell_index) {
    around_start.push_back(static_cast<std::int32_t>(around.size()));
    const std::int32_t i = sorted[cell_start[cell_index]].second;
    std::int64_t seen[27];
    int n_seen = 0;
    for (int o0 = -1; o0 <= 1; ++o0)
      for (int o1 = -1; o1 <= 1; ++o1)
        for (int o2 = -r1; o2 <= r1; ++o2) {
          const int off[3] = {o0, o1, o2};
          std::int64_t c[3];
          for (int k = 0; k < up; ++k) {  // (c ± 1 back into [0, n_c) without a division)
            c[k] = cell[d * i + k] + off[k];
            c[k] = c[k] < 0 ? c[k] + n_cells[k] : c[k] >= n_cells[k] ? c[k] - n_cells[k] : c[k];
          }
          const std::int64_t r = rank[i] + off[up];  // the neighbour row, if it is occupied and adjacent
          if (r < 0 || r >= n_rows || rows[r] != cell[d * i + up] + off[up]) continue;
          const std::int64_t key = key_of(r, c);
          if (std::find(seen, seen + n_seen, key) != seen + n_seen) continue;
          seen[n_seen++] = key;
          const std::int32_t found = find_cell(key);
          if (found >= 0) around.push_back(found);
        }
  }
  around_start.push_back(static_cast<std::int32_t>(around.size()));
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::int32_t ci = cell_of_grain[i];
    for (std::int32_t a = around_start[ci]; a < around_start[ci + 1]; ++a) {
      const std::int32_t c = around[a];
      for (std::int32_t s = cell_start[c]; s < cell_start[c + 1]; ++s) {
        const std::int32_t j = sorted[s].second;
        if (j <= i || (fixed[i] && fixed[j])) continue;
        const double cut = radius[i] + radius[j] + q.extra + q.skin;
        // a cheap test first, on the folded coordinates (no division, no rounding call): it only rejects pairs
        // beyond the cut-off by more than the folding's error, so the pairs kept are those of the exact test
        double r2_folded = 0.0;
        for (int k = 0; k < d; ++k) {
          double dk = folded[d * i + k] - folded[d * j + k];
          if (k < up) dk = dk > 0.5 * q.box_length ? dk - q.box_length : dk < -0.5 * q.box_length ? dk + q.box_length : dk;
          r2_folded += dk * dk;
        }
        const double margin = cut + 4.0 * (fold_error[i] + fold_error[j]) + 1e-12 * cut;
        if (r2_folded > margin * margin) continue;
        Eigen::Vector3d shift = Eigen::Vector3d::Zero();
        double r2 = 0.0;
        for (int k = 0; k < d; ++k) {
          double dk = x(k, i) - x(k, j);
          if (k < up) {
            shift[k] = minimum_image_shift(dk, q.box_length);
            dk += shift[k];
          }
          r2 += dk * dk;
        }
        if (r2 < cut * cut) pairs.push_back({static_cast<std::int32_t>(i), j, shift});
      }
    }
  }
  return pairs;
}

}  // namespace dem
