// contact_store.hpp — contact history (ζ) keyed by global ids, so it survives rebuilds and reordering.
//
// A PairKey is canonical: for two grains first = min id, second = max id; for a grain and the plate
// first = grain id, second = kPlateId. ζ is stored once per key and is the elongation of `first`
// relative to `second` (SPEC E12 with i = first, j = second, r_ij from second to first). The grain
// `second` sees −ζ; that sign flip lives in one place, elongation_sign_seen_by().
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace dem {

constexpr std::int64_t kPlateId = -1;

struct PairKey {
  std::int64_t first = 0;
  std::int64_t second = 0;
  bool is_plate() const { return second == kPlateId; }
  friend bool operator<(const PairKey& a, const PairKey& b) {
    return a.first != b.first ? a.first < b.first : a.second < b.second;
  }
  friend bool operator==(const PairKey& a, const PairKey& b) { return a.first == b.first && a.second == b.second; }
  friend bool operator!=(const PairKey& a, const PairKey& b) { return !(a == b); }
};

/// Canonical key of the pair of grains with global ids a and b (a ≠ b).
inline PairKey make_grain_pair_key(std::int64_t a, std::int64_t b) { return a < b ? PairKey{a, b} : PairKey{b, a}; }
inline PairKey make_plate_key(std::int64_t grain) { return PairKey{grain, kPlateId}; }

/// +1 if grain `id` is key.first (ζ is its own elongation), −1 if it is key.second.
inline double elongation_sign_seen_by(const PairKey& key, std::int64_t id) { return id == key.first ? 1.0 : -1.0; }

/// Stored contact history: sorted keys and ζ (dim × M, column k belongs to keys[k]).
struct ContactHistory {
  std::vector<PairKey> keys;
  Eigen::MatrixXd xi;

  Eigen::Index size() const { return static_cast<Eigen::Index>(keys.size()); }
};

/// Merge-join (keys sorted): for every new key, the ζ stored under the same key in `old`, or 0 if it is new.
/// Keys of `old` absent from `new_keys` are dropped. Returns dim × new_keys.size().
Eigen::MatrixXd remap_history(const ContactHistory& old, const std::vector<PairKey>& new_keys, int dim);

}  // namespace dem
