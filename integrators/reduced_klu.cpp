// reduced_klu.cpp — the Schur-complement KLU solve of reduced_klu.hpp (eliminate x, then ζ; factor S on v | w).
#include "reduced_klu.hpp"

#include <klu.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "errors.hpp"

namespace dem::arkode {

namespace {
klu_l_common* common(void* p) { return static_cast<klu_l_common*>(p); }
klu_l_symbolic* symbolic(void* p) { return static_cast<klu_l_symbolic*>(p); }
klu_l_numeric* numeric(void* p) { return static_cast<klu_l_numeric*>(p); }

// in-place inverse of a d × d row-major matrix (d ≤ 3) by Gauss–Jordan with partial pivoting; false if singular
bool invert_small(double* a, int d) {
  double inv[9] = {}, m[9];
  std::copy(a, a + d * d, m);
  for (int i = 0; i < d; ++i) inv[i * d + i] = 1.0;
  for (int c = 0; c < d; ++c) {
    int p = c;
    for (int r = c + 1; r < d; ++r)
      if (std::fabs(m[r * d + c]) > std::fabs(m[p * d + c])) p = r;
    if (!(std::fabs(m[p * d + c]) > 0.0) || !std::isfinite(m[p * d + c])) return false;
    if (p != c)
      for (int k = 0; k < d; ++k) {
        std::swap(m[p * d + k], m[c * d + k]);
        std::swap(inv[p * d + k], inv[c * d + k]);
      }
    const double s = 1.0 / m[c * d + c];
    for (int k = 0; k < d; ++k) {
      m[c * d + k] *= s;
      inv[c * d + k] *= s;
    }
    for (int r = 0; r < d; ++r)
      if (r != c && m[r * d + c] != 0.0) {
        const double f = m[r * d + c];
        for (int k = 0; k < d; ++k) {
          m[r * d + k] -= f * m[c * d + k];
          inv[r * d + k] -= f * inv[c * d + k];
        }
      }
  }
  std::copy(inv, inv + d * d, a);
  return true;
}

// position of key in a small list, appended if absent
std::size_t slot_index(std::vector<std::int64_t>& keys, std::int64_t key) {
  for (std::size_t q = 0; q < keys.size(); ++q)
    if (keys[q] == key) return q;
  keys.push_back(key);
  return keys.size() - 1;
}
}  // namespace

ReducedKlu::ReducedKlu(const StateLayout& layout, int ordering, SolveS how, SUNContext ctx)
    : l_(layout), ordering_(ordering), how_(how) {
  if (l_.x.size != l_.v.size)
    throw IntegrationError("ReducedKlu: the x and v blocks differ in size");
  n_ = l_.size();
  red_.assign(static_cast<std::size_t>(n_), -1);
  for (std::int64_t i = l_.v.offset; i < l_.w.end(); ++i) red_[static_cast<std::size_t>(i)] = nk_++;
  xa_.resize(static_cast<std::size_t>(l_.x.size));
  xc_.resize(static_cast<std::size_t>(l_.x.size));
  slots_.resize(static_cast<std::size_t>(l_.xi.size / std::max(1, l_.dim)));
  for (std::size_t k = 0; k < slots_.size(); ++k) slots_[k].first = l_.xi.offset + l_.dim * static_cast<std::int64_t>(k);
  if (how_ == SolveS::kGmres) gmres_ = std::make_unique<SchurGmres>(nk_, ctx);
  auto* c = new klu_l_common;
  klu_l_defaults(c);
  c->ordering = ordering_;
  common_ = c;
}

ReducedKlu::~ReducedKlu() {
  if (numeric_) {
    auto* p = numeric(numeric_);
    klu_l_free_numeric(&p, common(common_));
  }
  if (symbolic_) {
    auto* p = symbolic(symbolic_);
    klu_l_free_symbolic(&p, common(common_));
  }
  delete common(common_);
}

int ReducedKlu::setup(const std::int64_t* cp, const std::int64_t* ri, const double* av) {
  ++stats_.setups;
  const int d = l_.dim;
  const std::int64_t ox = l_.x.offset, ov = l_.v.offset, nx = l_.x.size;
  auto is_x = [&](std::int64_t i) { return i >= ox && i < ox + nx; };
  auto is_xi = [&](std::int64_t i) { return i >= l_.xi.offset; };
  auto bad = [&](std::int64_t row, std::int64_t col, const char* why) {
    message_ = error_message("ReducedKlu: entry (", row, ", ", col, ") of I - gamma J ", why);
    return -1;
  };
  // x rows: a_e = A(x_e, x_e), c_e = A(x_e, v_e); x columns kept for the fold and the solve
  std::fill(xa_.begin(), xa_.end(), 0.0);
  std::fill(xc_.begin(), xc_.end(), 0.0);
  xcol_ptr_.assign(static_cast<std::size_t>(nx) + 1, 0);
  xcol_row_.clear();
  xcol_val_.clear();
  for (std::int64_t e = 0; e < nx; ++e) {
    for (std::int64_t q = cp[ox + e]; q < cp[ox + e + 1]; ++q) {
      const std::int64_t r = ri[q];
      if (r == ox + e) xa_[e] = av[q];
      else if (is_x(r)) return bad(r, ox + e, "couples two positions (J_xx must be 0, E4)");
      else if (av[q] != 0.0) {
        xcol_row_.push_back(r);
        xcol_val_.push_back(av[q]);
      }
    }
    xcol_ptr_[e + 1] = static_cast<std::int64_t>(xcol_row_.size());
    if (!(xa_[e] != 0.0)) {
      message_ = "ReducedKlu: zero pivot in an x row";
      return 1;
    }
  }
  for (SlotBlock& s : slots_) {
    std::fill(s.binv, s.binv + 9, 0.0);
    s.g_rows.clear();
    s.g_cols.clear();
    s.c.clear();
    s.r.clear();
  }
  trip_col_.clear();
  trip_row_.clear();
  trip_val_.clear();
  auto add = [&](std::int64_t row, std::int64_t col, double v) {
    trip_row_.push_back(row);
    trip_col_.push_back(col);
    trip_val_.push_back(v);
  };
  auto add_r = [&](std::int64_t row, std::int64_t gcol, double v) {  // S1(ξ row, kept col) into R
    SlotBlock& s = slots_[static_cast<std::size_t>(slot_of(row, l_))];
    const std::size_t q = slot_index(s.g_cols, gcol);
    if (s.r.size() < static_cast<std::size_t>(d) * s.g_cols.size()) s.r.resize(static_cast<std::size_t>(d) * s.g_cols.size(), 0.0);
    s.r[q * d + static_cast<std::size_t>(row - s.first)] += v;
  };
  // pass 1: the x elimination folded into the v columns; kept entries → triplets, ξ rows → R, ξ columns → B, C
  for (std::int64_t j = 0; j < n_; ++j) {
    if (is_x(j)) continue;
    if (!is_xi(j)) {
      const std::int64_t gj = red_[static_cast<std::size_t>(j)];
      for (std::int64_t q = cp[j]; q < cp[j + 1]; ++q) {
        const std::int64_t r = ri[q];
        if (is_x(r)) {
          if (j < ov || j >= ov + nx || r != ox + (j - ov)) return bad(r, j, "couples x to anything but its v");
          xc_[r - ox] = av[q];
        } else if (is_xi(r)) {
          if (av[q] != 0.0) add_r(r, gj, av[q]);
        } else if (av[q] != 0.0 || r == j) {
          add(red_[static_cast<std::size_t>(r)], gj, av[q]);
        }
      }
      if (j >= ov && j < ov + nx) {  // S1(:, v_e) = A(:, v_e) − A(:, x_e) c_e / a_e
        const std::int64_t e = j - ov;
        const double f = -xc_[e] / xa_[e];
        if (f != 0.0)
          for (std::int64_t q = xcol_ptr_[e]; q < xcol_ptr_[e + 1]; ++q) {
            const std::int64_t r = xcol_row_[q];
            if (is_xi(r)) add_r(r, gj, f * xcol_val_[q]);
            else add(red_[static_cast<std::size_t>(r)], gj, f * xcol_val_[q]);
          }
      }
    } else {
      SlotBlock& s = slots_[static_cast<std::size_t>(slot_of(j, l_))];
      const int cj = static_cast<int>(j - s.first);
      for (std::int64_t q = cp[j]; q < cp[j + 1]; ++q) {
        const std::int64_t r = ri[q];
        if (is_x(r)) return bad(r, j, "couples x to a history component");
        if (is_xi(r)) {
          if (r < s.first || r >= s.first + d) return bad(r, j, "couples the histories of two slots");
          s.binv[(r - s.first) * d + cj] += av[q];
        } else if (av[q] != 0.0) {
          const std::size_t p = slot_index(s.g_rows, red_[static_cast<std::size_t>(r)]);
          if (s.c.size() < static_cast<std::size_t>(d) * s.g_rows.size()) s.c.resize(static_cast<std::size_t>(d) * s.g_rows.size(), 0.0);
          s.c[p * d + static_cast<std::size_t>(cj)] += av[q];
        }
      }
    }
  }
  // pass 2: per slot, B⁻¹ and S −= C B⁻¹ R
  for (SlotBlock& s : slots_) {
    if (!invert_small(s.binv, d)) {
      message_ = "ReducedKlu: singular history block";
      return 1;
    }
    if (s.g_rows.empty() || s.g_cols.empty()) continue;
    s.c.resize(static_cast<std::size_t>(d) * s.g_rows.size(), 0.0);
    s.r.resize(static_cast<std::size_t>(d) * s.g_cols.size(), 0.0);
    for (std::size_t p = 0; p < s.g_rows.size(); ++p) {
      double m[3] = {0, 0, 0};  // row p of C B⁻¹
      for (int a = 0; a < d; ++a)
        for (int b = 0; b < d; ++b) m[a] += s.c[p * d + b] * s.binv[b * d + a];
      for (std::size_t q = 0; q < s.g_cols.size(); ++q) {
        double v = 0.0;
        for (int a = 0; a < d; ++a) v += m[a] * s.r[q * d + a];
        if (v != 0.0) add(s.g_rows[p], s.g_cols[q], -v);
      }
    }
  }
  // triplets → CSC: bucket by column, sort rows, sum duplicates, keep nonzeros and the diagonal
  const std::size_t nt = trip_val_.size();
  std::vector<std::int64_t> count(static_cast<std::size_t>(nk_) + 1, 0), order(nt);
  for (std::size_t t = 0; t < nt; ++t) ++count[static_cast<std::size_t>(trip_col_[t]) + 1];
  for (std::int64_t c = 0; c < nk_; ++c) count[c + 1] += count[c];
  {
    std::vector<std::int64_t> next(count.begin(), count.end() - 1);
    for (std::size_t t = 0; t < nt; ++t) order[static_cast<std::size_t>(next[trip_col_[t]]++)] = static_cast<std::int64_t>(t);
  }
  s_ptr_.assign(static_cast<std::size_t>(nk_) + 1, 0);
  s_idx_.clear();
  s_val_.clear();
  for (std::int64_t c = 0; c < nk_; ++c) {
    auto b = order.begin() + count[c], e = order.begin() + count[c + 1];
    std::sort(b, e, [&](std::int64_t u, std::int64_t w) { return trip_row_[u] < trip_row_[w]; });
    for (auto it = b; it != e;) {
      const std::int64_t r = trip_row_[*it];
      double v = 0.0;
      for (; it != e && trip_row_[*it] == r; ++it) v += trip_val_[*it];
      if (v != 0.0 || r == c) {
        s_idx_.push_back(r);
        s_val_.push_back(v);
      }
    }
    s_ptr_[c + 1] = static_cast<std::int64_t>(s_idx_.size());
  }
  stats_.n_reduced = nk_;
  stats_.nnz_reduced = static_cast<long>(s_idx_.size());
  stats_.nnz_analysed = static_cast<long>(p_idx_.size());
  if (gmres_) {
    const int status = gmres_->setup(s_ptr_, s_idx_, s_val_);
    stats_.ilu_nnz = gmres_->nnz();
    if (status != 0) message_ = "ReducedKlu: zero pivot in the ILU(0) of S";
    return status;
  }
  return factor();
}

int ReducedKlu::factor() {
  if (nk_ == 0) return 0;
  klu_l_common* c = common(common_);
  // S's pattern changes whenever a stage opens or closes a contact or crosses the E13b cap (exact zeros are
  // dropped). The analysed pattern P is the union of the patterns seen since the last analysis: while S's
  // pattern is a subset of P, S is scattered into P (explicit zeros elsewhere) and refactorised.
  bool same = symbolic_ && numeric_;
  if (same) {
    p_val_.assign(p_idx_.size(), 0.0);
    for (std::int64_t col = 0; col < nk_ && same; ++col) {
      std::int64_t q = p_ptr_[col];
      for (std::int64_t t = s_ptr_[col]; t < s_ptr_[col + 1]; ++t) {
        while (q < p_ptr_[col + 1] && p_idx_[q] < s_idx_[t]) ++q;
        if (q == p_ptr_[col + 1] || p_idx_[q] != s_idx_[t]) {
          same = false;
          break;
        }
        p_val_[q] = s_val_[t];
      }
    }
  }
  if (!same) {  // P ← P ∪ pattern(S) (P is empty after a rebuild), values of S
    std::vector<std::int64_t> ptr(static_cast<std::size_t>(nk_) + 1, 0), idx;
    std::vector<double> val;
    idx.reserve(p_idx_.size() + s_idx_.size());
    val.reserve(idx.capacity());
    for (std::int64_t col = 0; col < nk_; ++col) {
      std::int64_t q = p_ptr_.empty() ? 0 : p_ptr_[col];
      const std::int64_t qe = p_ptr_.empty() ? 0 : p_ptr_[col + 1];
      std::int64_t t = s_ptr_[col];
      while (q < qe || t < s_ptr_[col + 1]) {
        const std::int64_t rq = q < qe ? p_idx_[q] : nk_, rt = t < s_ptr_[col + 1] ? s_idx_[t] : nk_;
        idx.push_back(std::min(rq, rt));
        val.push_back(rt <= rq ? s_val_[t] : 0.0);
        if (rq <= rt) ++q;
        if (rt <= rq) ++t;
      }
      ptr[col + 1] = static_cast<std::int64_t>(idx.size());
    }
    p_ptr_.swap(ptr);
    p_idx_.swap(idx);
    p_val_.swap(val);
  }
  if (same) {
    // old pivots; a poor refactorisation is redone with pivoting (SUNLinSol_KLU's test: rcond < ε^{2/3})
    const bool ok = klu_l_refactor(p_ptr_.data(), p_idx_.data(), p_val_.data(), symbolic(symbolic_),
                                   numeric(numeric_), c) != 0 &&
                    klu_l_rcond(symbolic(symbolic_), numeric(numeric_), c) != 0;
    ++stats_.refactors;
    if (ok && c->rcond >= std::pow(std::numeric_limits<double>::epsilon(), 2.0 / 3.0)) return 0;
    auto* p = numeric(numeric_);
    klu_l_free_numeric(&p, c);
    numeric_ = nullptr;
  } else {
    if (numeric_) {
      auto* p = numeric(numeric_);
      klu_l_free_numeric(&p, c);
      numeric_ = nullptr;
    }
    if (symbolic_) {
      auto* p = symbolic(symbolic_);
      klu_l_free_symbolic(&p, c);
    }
    symbolic_ = klu_l_analyze(nk_, p_ptr_.data(), p_idx_.data(), c);
    ++stats_.analyses;
    if (!symbolic_) {
      message_ = error_message("ReducedKlu: klu_analyze failed (status ", c->status, ")");
      return -1;
    }
  }
  numeric_ = klu_l_factor(p_ptr_.data(), p_idx_.data(), p_val_.data(), symbolic(symbolic_), c);
  ++stats_.factors;
  if (!numeric_) {
    message_ = error_message("ReducedKlu: klu_factor failed (status ", c->status, ")");
    return c->status == KLU_SINGULAR ? 1 : -1;
  }
  const klu_l_numeric* nu = numeric(numeric_);
  stats_.nnz_lu = static_cast<long>(nu->lnz + nu->unz + nu->nzoff);
  stats_.nnz_lu_max = std::max(stats_.nnz_lu_max, stats_.nnz_lu);
  return 0;
}

int ReducedKlu::solve(const double* b, double* x, const KrylovControl* control) {
  ++stats_.solves;
  const int d = l_.dim;
  const std::int64_t ox = l_.x.offset, ov = l_.v.offset, nx = l_.x.size;
  work_.assign(b, b + n_);
  // forward: the x fold, then the ζ elimination, into the reduced right-hand side
  for (std::int64_t e = 0; e < nx; ++e) {
    const double f = work_[ox + e] / xa_[e];
    if (f != 0.0)
      for (std::int64_t q = xcol_ptr_[e]; q < xcol_ptr_[e + 1]; ++q) work_[xcol_row_[q]] -= xcol_val_[q] * f;
  }
  double* rk = work_.data() + ov;  // kept unknowns are contiguous: v | w
  for (const SlotBlock& s : slots_) {
    if (s.g_rows.empty()) continue;
    double z[3] = {0, 0, 0};
    for (int a = 0; a < d; ++a)
      for (int bb = 0; bb < d; ++bb) z[a] += s.binv[a * d + bb] * work_[s.first + bb];
    for (std::size_t p = 0; p < s.g_rows.size(); ++p)
      for (int a = 0; a < d; ++a) rk[s.g_rows[p]] -= s.c[p * d + a] * z[a];
  }
  int status = 0;
  if (gmres_) {
    // without ARKODE (tests): unit weights, ‖r̃ − SΔ‖₂ ≤ 1e-10 ‖r̃‖₂; ARKODE's weights start at v, as rk does
    KrylovControl c = control ? *control : KrylovControl{};
    if (!control) {
      double sum = 0.0;
      for (std::int64_t i = 0; i < nk_; ++i) sum += rk[i] * rk[i];
      c.tol = 1e-8 * std::sqrt(sum);
    }
    status = gmres_->solve(rk, c.tol, c.res_weights ? c.res_weights + ov : nullptr,
                           c.sol_weights ? c.sol_weights + ov : nullptr);
    stats_.gmres_iters += gmres_->last_iters();
    if (status != 0) {
      ++stats_.gmres_failures;
      message_ = error_message("ReducedKlu: GMRES on S stopped with flag ", status, " after ", gmres_->last_iters(),
                               " iterations (residual ", gmres_->last_residual(), ", tolerance ", c.tol, ")");
      if (status < 0) return status;
    }
  } else if (nk_ > 0 && klu_l_solve(symbolic(symbolic_), numeric(numeric_), nk_, 1, rk, common(common_)) == 0) {
    message_ = "ReducedKlu: klu_solve failed";
    return 1;
  }
  // back substitution: ζ_k = B⁻¹ (b'_Ξ − R Δg), then x_e = (b_x − c_e Δv_e) / a_e
  for (const SlotBlock& s : slots_) {
    double t[3];
    for (int a = 0; a < d; ++a) t[a] = work_[s.first + a];
    for (std::size_t q = 0; q < s.g_cols.size(); ++q)
      for (int a = 0; a < d; ++a) t[a] -= s.r[q * d + a] * rk[s.g_cols[q]];
    for (int a = 0; a < d; ++a) {
      double v = 0.0;
      for (int bb = 0; bb < d; ++bb) v += s.binv[a * d + bb] * t[bb];
      x[s.first + a] = v;
    }
  }
  for (std::int64_t e = 0; e < nx; ++e) x[ox + e] = (work_[ox + e] - xc_[e] * rk[e]) / xa_[e];
  std::copy(rk, rk + nk_, x + ov);
  return status;
}

}  // namespace dem::arkode
