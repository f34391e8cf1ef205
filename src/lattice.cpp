#include "lattice.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

#include "errors.hpp"

namespace dem {

namespace {
// uniform integer in [0, n) without modulo bias
std::uint64_t uniform_below(std::mt19937_64& rng, std::uint64_t n) {
  const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % n;
  std::uint64_t r;
  do r = rng(); while (r >= limit);
  return r % n;
}
}  // namespace

void seeded_shuffle(std::vector<std::int64_t>& items, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (std::size_t k = items.size(); k > 1; --k) std::swap(items[k - 1], items[uniform_below(rng, k)]);
}

int lattice_sites_x(const SceneConfig& config) {
  if (config.bed.sites_x > 0) return config.bed.sites_x;
  return config.physics.dim == 2 ? 200 : 13;
}

double lattice_box_length(const SceneConfig& config) {
  const double sigma_l = config.physics.grains.ratio(config.physics.dim);
  return lattice_sites_x(config) * config.bed.lattice_factor * sigma_l;
}

Bed make_lattice_bed(const SceneConfig& config) {
  const int dim = config.physics.dim;
  const int n = config.bed.n_grains;
  if (n % 2 != 0)
    throw ConfigError(error_message("key 'bed.n_grains' = ", n, ": must be even (half small, half large)"));
  const double sigma_l = config.physics.grains.ratio(dim);
  const double l_c = config.bed.lattice_factor * sigma_l;
  const int nx = lattice_sites_x(config);
  const std::int64_t per_layer = dim == 2 ? nx : static_cast<std::int64_t>(nx) * nx;

  // site indices: full layers in order, the last partial layer (3D) drawn at random
  std::vector<std::int64_t> sites(static_cast<std::size_t>(n));
  std::iota(sites.begin(), sites.end(), 0);
  const std::int64_t full = (n / per_layer) * per_layer;
  if (dim == 3 && full < n) {
    std::vector<std::int64_t> layer(static_cast<std::size_t>(per_layer));
    std::iota(layer.begin(), layer.end(), full);
    seeded_shuffle(layer, config.bed.seed ^ 0x5eedULL);
    std::sort(layer.begin(), layer.begin() + (n - full));
    std::copy(layer.begin(), layer.begin() + (n - full), sites.begin() + full);
  }
  // species: N/2 small, N/2 large, permuted
  std::vector<std::int64_t> species(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) species[k] = k < n / 2 ? 0 : 1;
  seeded_shuffle(species, config.bed.seed);

  Bed bed;
  bed.dim = dim;
  bed.time = 0.0;
  bed.grain_id.resize(n);
  bed.species.resize(n);
  bed.fixed.assign(n, 0);
  bed.radius.resize(n);
  bed.mass.resize(n);
  bed.inertia.resize(n);
  bed.x = Eigen::MatrixXd::Zero(dim, n);
  bed.v = Eigen::MatrixXd::Zero(dim, n);
  bed.w = Eigen::MatrixXd::Zero(dim == 2 ? 1 : 3, n);
  bed.contacts.xi = Eigen::MatrixXd::Zero(dim, 0);
  for (int k = 0; k < n; ++k) {
    const double sigma = species[k] == 0 ? 1.0 : sigma_l;
    const double m = grain_mass(dim, sigma);
    bed.grain_id[k] = k;
    bed.species[k] = static_cast<std::int32_t>(species[k]);
    bed.radius[k] = 0.5 * sigma;
    bed.mass[k] = m;
    bed.inertia[k] = grain_inertia(dim, m, sigma);
    const std::int64_t s = sites[k];
    const std::int64_t layer = s / per_layer, in_layer = s % per_layer;
    if (dim == 2) {
      bed.x(0, k) = (in_layer + 0.5) * l_c;
      bed.x(1, k) = (layer + 0.5) * l_c;
    } else {
      bed.x(0, k) = (in_layer % nx + 0.5) * l_c;
      bed.x(1, k) = (in_layer / nx + 0.5) * l_c;
      bed.x(2, k) = (layer + 0.5) * l_c;
    }
  }
  if (config.bed.velocity_noise > 0) {
    std::mt19937_64 rng(config.bed.seed ^ 0x7e10c17eULL);
    const double s = config.bed.velocity_noise, scale = 2.0 * s / 18446744073709551616.0;  // 2s / 2^64
    for (int k = 0; k < n; ++k)
      for (int a = 0; a < dim; ++a) bed.v(a, k) = static_cast<double>(rng()) * scale - s;
  }
  return bed;
}

}  // namespace dem
