// stability_bound.cpp — the spectral step bound of integrator.stability_bound (stability_bound.hpp).
#include "stability_bound.hpp"

#include <nvector/nvector_serial.h>

#include <algorithm>
#include <cmath>

namespace dem::arkode {

namespace {

/// R(z) = 1 + z bᵀK with K = 1 + z A K (A strictly lower triangular: K by forward substitution).
double stability_function(ARKodeButcherTable t, double z) {
  std::vector<double> k(static_cast<std::size_t>(t->stages), 1.0);
  double r = 1.0;
  for (int i = 0; i < t->stages; ++i) {
    for (int j = 0; j < i; ++j) k[i] += z * t->A[i][j] * k[j];
    r += z * t->b[i] * k[i];
  }
  return r;
}

double norm2(const std::vector<double>& v) {
  double s = 0.0;
  for (double e : v) s += e * e;
  return std::sqrt(s);
}

}  // namespace

double real_stability_interval(ARKodeButcherTable table) {
  // scan s = 0, ds, 2ds, … for the first |R(−s)| > 1, then bisect to it (|R| ≤ 1 on [0, β] for every table here;
  // a table whose interval breaks in two reports the first piece)
  constexpr double ds = 1e-3, s_max = 1e3;
  auto unstable = [&](double s) { return std::fabs(stability_function(table, -s)) > 1.0 + 1e-12; };
  double lo = 0.0;
  while (lo < s_max && !unstable(lo + ds)) lo += ds;
  double hi = lo + ds;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (unstable(mid) ? hi : lo) = mid;
  }
  return lo;
}

SpectralStepBound::SpectralStepBound(OdeSystem& system, TermMask mask, double interval)
    : system_(system), mask_(mask), interval_(interval) {}

int SpectralStepBound::estimate(double t, const double* y, Eigen::Index n) {
  const auto size = static_cast<std::size_t>(n);
  // J of kSpectralTerms maps the x and v blocks into themselves and ignores the rest, so the iterate lives there: a
  // rebuild that changes only the slots (the xi block) keeps it; one that changes the mobile grains (freezing)
  // restarts it, and until it has had kColdIterations products the last trusted ρ stands as a floor (a few grains
  // frozen or thawed barely move ρ, and 30 products at every such rebuild cost more than the bound saves)
  const auto grains = static_cast<std::size_t>(system_.layout().w.offset);
  int iterations = kWarmIterations;
  if (grains != grain_extent_ || x_.size() < grains || !(norm2(x_) > 0.0)) {
    // a fixed start with every component (a state-independent start keeps runs reproducible)
    x_.assign(size, 0.0);
    for (std::size_t k = 0; k < size; ++k) x_[k] = 1.0 + 0.5 * std::sin(1.0 + static_cast<double>(k));
    floor_ = std::max(floor_, rho_);  // (0 before the first estimate, negative if untrusted: no floor)
    fresh_products_ = 0;
    if (floor_ <= 0.0) iterations = kColdIterations;
    grain_extent_ = grains;
  } else if (x_.size() != size) {  // the slots changed: keep the x and v blocks
    x_.resize(grains);
    x_.resize(size, 0.0);
  }
  jx_.resize(size);
  // x ← Jx/‖Jx‖; after the loop x_ = J x̂ and jx_ = x̂, the last normalised iterate
  for (int it = 0; it < iterations; ++it) {
    const double nx = norm2(x_);
    if (!(nx > 0.0)) break;  // (J nilpotent on it, e.g. grains in free flight without linear drag: no bound)
    for (double& e : x_) e /= nx;
    const int status = system_.jacobian_times(t, y, x_.data(), mask_, jx_.data());
    ++products_, ++fresh_products_;
    if (status != 0) {
      rho_ = -1.0, h_stab_ = 0.0;
      x_.clear();  // (a refused stage: start afresh next time)
      return status;
    }
    x_.swap(jx_);
  }
  const double rho = norm2(x_);
  double rayleigh = 0.0;  // x̂ᵀJx̂
  for (std::size_t k = 0; k < size; ++k) rayleigh += jx_[k] * x_[k];
  // trusted only on a negative real eigenvalue (see the header)
  const bool real_negative = rho > 0.0 && rayleigh < -0.95 * rho;
  rho_ = real_negative ? rho : -rho;
  if (fresh_products_ >= kColdIterations) floor_ = 0.0;
  const double rho_used = std::max(real_negative ? rho : 0.0, floor_);
  h_stab_ = rho_used > 0.0 ? interval_ / rho_used : 0.0;
  return 0;
}

int SpectralStepBound::stability_fn(N_Vector y, realtype t, realtype* h_stab, void* data) {
  auto* self = static_cast<SpectralStepBound*>(data);
  const Eigen::Index n = N_VGetLength_Serial(y);
  if (self->calls_ % kRefreshCalls == 0 || static_cast<Eigen::Index>(self->x_.size()) != n) {
    try {
      self->estimate(t, N_VGetArrayPointer(y), n);
    } catch (...) {
      self->h_stab_ = 0.0, self->x_.clear();  // (no bound: ARKODE's error test alone, as without the setting)
    }
  }
  ++self->calls_;
  *h_stab = self->h_stab_;
  return 0;
}

}  // namespace dem::arkode
