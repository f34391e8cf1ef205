// reorder_bed.cpp — the same bed with its grains stored in another order, for the cost of grain order in the
// Verlet pass (benchmarks/grain_order.sh). The state and its physics are unchanged: grain k of the output is
// grain order[k] of the input (dem::grains_in_order), with id k (the stored contacts renumbered with it, ζ flipped
// where the pair's canonical order swaps).
//
//   reorder_bed IN.h5 OUT.h5 ORDER
// ORDER: `morton` (the Z-order curve of cells of side σ_s: x, y, z bits interleaved) or `shuffle` (a random
// permutation, std::mt19937_64 seed 1: a bed whose order a gas phase has scrambled).
#include <algorithm>
#include <cstdio>
#include <map>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include "bed.hpp"
#include "contact_store.hpp"
#include "state_file.hpp"

namespace {
/// the low 21 bits of v spread to every third bit (3D Morton), or the low 32 to every second (2D)
std::uint64_t spread3(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}
std::uint64_t spread2(std::uint64_t v) {
  v &= 0xffffffff;
  v = (v | v << 16) & 0x0000ffff0000ffffULL;
  v = (v | v << 8) & 0x00ff00ff00ff00ffULL;
  v = (v | v << 4) & 0x0f0f0f0f0f0f0f0fULL;
  v = (v | v << 2) & 0x3333333333333333ULL;
  v = (v | v << 1) & 0x5555555555555555ULL;
  return v;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: reorder_bed IN.h5 OUT.h5 morton|shuffle\n");
    return 1;
  }
  try {
    const std::string how = argv[3];
    if (how != "morton" && how != "shuffle")
      throw std::invalid_argument("ORDER must be morton or shuffle, not '" + how + "'");
    dem::StateFileMeta meta;
    const dem::Bed bed = dem::read_state_file(argv[1], &meta);
    const Eigen::Index n = bed.n_grains();
    std::vector<Eigen::Index> order(n);
    std::iota(order.begin(), order.end(), 0);
    if (how == "shuffle") {
      std::mt19937_64 rng(1);
      std::shuffle(order.begin(), order.end(), rng);
    } else {
      const Eigen::VectorXd lo = bed.x.rowwise().minCoeff();
      std::vector<std::uint64_t> code(n, 0);
      for (Eigen::Index g = 0; g < n; ++g)
        for (int a = 0; a < bed.dim; ++a) {
          const auto cell = static_cast<std::uint64_t>(bed.x(a, g) - lo[a]);  // cells of side σ_s = 1
          code[g] |= (bed.dim == 3 ? spread3(cell) : spread2(cell)) << a;
        }
      std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return code[a] < code[b]; });
    }
    dem::Bed t = dem::grains_in_order(bed, order);
    // ids renumbered to the new order, so that the model's slots (sorted by id) follow it too
    std::map<std::int64_t, std::int64_t> new_id;
    for (Eigen::Index k = 0; k < n; ++k) new_id[t.grain_id[k]] = k, t.grain_id[k] = k;
    std::vector<std::pair<dem::PairKey, Eigen::VectorXd>> hist;
    for (Eigen::Index q = 0; q < bed.contacts.size(); ++q) {
      const dem::PairKey key = bed.contacts.keys[q];
      const Eigen::VectorXd xi = bed.contacts.xi.col(q);
      if (key.is_plate()) {
        hist.push_back({dem::make_plate_key(new_id.at(key.first)), xi});
        continue;
      }
      const std::int64_t first = new_id.at(key.first);
      const dem::PairKey nk = dem::make_grain_pair_key(first, new_id.at(key.second));
      // ζ is the elongation of key.first relative to key.second: flip it if the canonical order swapped
      hist.push_back({nk, nk.first == first ? xi : Eigen::VectorXd(-xi)});
    }
    std::sort(hist.begin(), hist.end(), [](const auto& u, const auto& w) { return u.first < w.first; });
    t.contacts.keys.clear();
    t.contacts.xi.resize(bed.dim, static_cast<Eigen::Index>(hist.size()));
    for (std::size_t q = 0; q < hist.size(); ++q) {
      t.contacts.keys.push_back(hist[q].first);
      t.contacts.xi.col(static_cast<Eigen::Index>(q)) = hist[q].second;
    }
    dem::write_state_file(argv[2], t, meta);
    std::printf("%s: %lld grains in %s order\n", argv[2], static_cast<long long>(n), how.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reorder_bed: %s\n", e.what());
    return 1;
  }
  return 0;
}
