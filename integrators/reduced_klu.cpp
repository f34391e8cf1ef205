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

int ReducedKlu::plan(const std::int64_t* cp, const std::int64_t* ri) {
  const int d = l_.dim;
  const std::int64_t ox = l_.x.offset, ov = l_.v.offset, nx = l_.x.size;
  auto is_x = [&](std::int64_t i) { return i >= ox && i < ox + nx; };
  auto is_xi = [&](std::int64_t i) { return i >= l_.xi.offset; };
  auto bad = [&](std::int64_t row, std::int64_t col, const char* why) {
    message_ = error_message("ReducedKlu: entry (", row, ", ", col, ") of I - gamma J ", why);
    a_ptr_.clear();  // no half-made plan is reused
    return -1;
  };
  a_ptr_.assign(cp, cp + n_ + 1);
  a_idx_.assign(ri, ri + cp[n_]);
  // x columns: the pivot a_e and the entries folded into v_e's column (S rows or R); c_e = A(x_e, v_e)
  xa_pos_.assign(static_cast<std::size_t>(nx), -1);
  xc_pos_.assign(static_cast<std::size_t>(nx), -1);
  fold_ptr_.assign(static_cast<std::size_t>(nx) + 1, 0);
  fold_row_.clear();
  fold_apos_.clear();
  for (std::int64_t e = 0; e < nx; ++e) {
    for (std::int64_t q = cp[ox + e]; q < cp[ox + e + 1]; ++q) {
      const std::int64_t r = ri[q];
      if (r == ox + e) xa_pos_[e] = q;
      else if (is_x(r)) return bad(r, ox + e, "couples two positions (J_xx must be 0, E4)");
      else {
        fold_row_.push_back(r);
        fold_apos_.push_back(q);
      }
    }
    fold_ptr_[e + 1] = static_cast<std::int64_t>(fold_row_.size());
  }
  // per slot: B, C (kept rows of its ξ columns), R (its ξ rows in kept columns, and in x columns via the fold)
  std::vector<std::vector<std::int64_t>> rows(slots_.size()), cols(slots_.size());
  struct Entry {
    std::int64_t apos, slot, key, comp;  // key: kept row (C) or kept column (R); comp: the ξ component
  };
  std::vector<Entry> c_entries, r_entries;
  std::vector<std::pair<std::int64_t, std::int64_t>> r_fold;  // (fold entry, kept column v_e)
  direct_apos_.clear();
  std::vector<std::pair<std::int64_t, std::int64_t>> direct_rc;  // (row, col) of the direct entries
  for (SlotBlock& s : slots_) std::fill(s.b_pos, s.b_pos + 9, -1);
  for (std::int64_t j = 0; j < n_; ++j) {
    if (is_x(j)) continue;
    if (!is_xi(j)) {
      const std::int64_t gj = red_[static_cast<std::size_t>(j)];
      for (std::int64_t q = cp[j]; q < cp[j + 1]; ++q) {
        const std::int64_t r = ri[q];
        if (is_x(r)) {
          if (j < ov || j >= ov + nx || r != ox + (j - ov)) return bad(r, j, "couples x to anything but its v");
          xc_pos_[r - ox] = q;
        } else if (is_xi(r)) {
          const int k = slot_of(r, l_);
          r_entries.push_back({q, k, gj, r - slots_[static_cast<std::size_t>(k)].first});
        } else {
          direct_apos_.push_back(q);
          direct_rc.emplace_back(red_[static_cast<std::size_t>(r)], gj);
        }
      }
    } else {
      const int k = slot_of(j, l_);
      SlotBlock& s = slots_[static_cast<std::size_t>(k)];
      const std::int64_t cj = j - s.first;
      for (std::int64_t q = cp[j]; q < cp[j + 1]; ++q) {
        const std::int64_t r = ri[q];
        if (is_x(r)) return bad(r, j, "couples x to a history component");
        if (is_xi(r)) {
          if (r < s.first || r >= s.first + d) return bad(r, j, "couples the histories of two slots");
          s.b_pos[(r - s.first) * d + cj] = q;
        } else {
          c_entries.push_back({q, k, red_[static_cast<std::size_t>(r)], cj});
        }
      }
    }
  }
  for (std::int64_t e = 0; e < nx; ++e)
    for (std::int64_t t = fold_ptr_[e]; t < fold_ptr_[e + 1]; ++t)
      if (is_xi(fold_row_[t])) r_fold.emplace_back(t, red_[static_cast<std::size_t>(ov + e)]);
  // the kept rows and columns of each slot, in order of appearance
  for (const Entry& c : c_entries) slot_index(rows[static_cast<std::size_t>(c.slot)], c.key);
  for (const Entry& r : r_entries) slot_index(cols[static_cast<std::size_t>(r.slot)], r.key);
  for (const auto& [t, gcol] : r_fold) slot_index(cols[static_cast<std::size_t>(slot_of(fold_row_[t], l_))], gcol);
  g_rows_.clear();
  g_cols_.clear();
  std::int64_t c_size = 0, r_size = 0, prod_size = 0;
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    SlotBlock& s = slots_[k];
    s.g_off = static_cast<std::int64_t>(g_rows_.size());  // g_rows_ and g_cols_ share offsets: pad to max
    s.n_rows = static_cast<std::int64_t>(rows[k].size());
    s.n_cols = static_cast<std::int64_t>(cols[k].size());
    const std::size_t width = std::max(rows[k].size(), cols[k].size());
    rows[k].resize(width, -1);
    cols[k].resize(width, -1);
    g_rows_.insert(g_rows_.end(), rows[k].begin(), rows[k].end());
    g_cols_.insert(g_cols_.end(), cols[k].begin(), cols[k].end());
    s.c_off = c_size;
    s.r_off = r_size;
    s.prod_off = prod_size;
    c_size += s.n_rows * d;
    r_size += s.n_cols * d;
    prod_size += s.n_rows * s.n_cols;
  }
  auto local = [&](const SlotBlock& s, const std::int64_t* list, std::int64_t key) {
    return std::find(list + s.g_off, list + s.g_off + std::max(s.n_rows, s.n_cols), key) - (list + s.g_off);
  };
  c_apos_.clear();
  c_dest_.clear();
  for (const Entry& c : c_entries) {
    const SlotBlock& s = slots_[static_cast<std::size_t>(c.slot)];
    c_apos_.push_back(c.apos);
    c_dest_.push_back(s.c_off + local(s, g_rows_.data(), c.key) * d + c.comp);
  }
  r_apos_.clear();
  r_dest_.clear();
  for (const Entry& r : r_entries) {
    const SlotBlock& s = slots_[static_cast<std::size_t>(r.slot)];
    r_apos_.push_back(r.apos);
    r_dest_.push_back(s.r_off + local(s, g_cols_.data(), r.key) * d + r.comp);
  }
  // the structural pattern of S: direct entries, the fold into kept rows, every slot's C B⁻¹ R, the diagonal
  std::vector<std::pair<std::int64_t, std::int64_t>> rc = direct_rc;  // (row, col)
  for (std::int64_t e = 0; e < nx; ++e)
    for (std::int64_t t = fold_ptr_[e]; t < fold_ptr_[e + 1]; ++t)
      if (!is_xi(fold_row_[t])) rc.emplace_back(red_[static_cast<std::size_t>(fold_row_[t])], red_[ov + e]);
  for (const SlotBlock& s : slots_)
    for (std::int64_t p = 0; p < s.n_rows; ++p)
      for (std::int64_t q = 0; q < s.n_cols; ++q) rc.emplace_back(g_rows_[s.g_off + p], g_cols_[s.g_off + q]);
  for (std::int64_t c = 0; c < nk_; ++c) rc.emplace_back(c, c);
  // bucket by column, then sort and deduplicate each column's rows
  st_ptr_.assign(static_cast<std::size_t>(nk_) + 1, 0);
  for (const auto& e : rc) ++st_ptr_[static_cast<std::size_t>(e.second) + 1];
  for (std::int64_t c = 0; c < nk_; ++c) st_ptr_[c + 1] += st_ptr_[c];
  st_idx_.resize(rc.size());
  {
    std::vector<std::int64_t> next(st_ptr_.begin(), st_ptr_.end() - 1);
    for (const auto& e : rc) st_idx_[static_cast<std::size_t>(next[static_cast<std::size_t>(e.second)]++)] = e.first;
  }
  std::int64_t kept = 0;
  for (std::int64_t c = 0; c < nk_; ++c) {
    const auto b = st_idx_.begin() + st_ptr_[c], e = st_idx_.begin() + st_ptr_[c + 1];
    std::sort(b, e);
    const auto u = std::unique(b, e);
    st_ptr_[c] = kept;  // safe: column c's old start is no longer needed, and kept ≤ it
    kept = static_cast<std::int64_t>(std::copy(b, u, st_idx_.begin() + kept) - st_idx_.begin());
  }
  st_ptr_[static_cast<std::size_t>(nk_)] = kept;
  st_idx_.resize(static_cast<std::size_t>(kept));
  auto position = [&](std::int64_t row, std::int64_t col) {
    const auto b = st_idx_.begin() + st_ptr_[col], e = st_idx_.begin() + st_ptr_[col + 1];
    return static_cast<std::int64_t>(std::lower_bound(b, e, row) - st_idx_.begin());
  };
  direct_spos_.resize(direct_rc.size());
  for (std::size_t t = 0; t < direct_rc.size(); ++t) direct_spos_[t] = position(direct_rc[t].first, direct_rc[t].second);
  fold_dest_.resize(fold_row_.size());
  for (std::int64_t e = 0; e < nx; ++e)
    for (std::int64_t t = fold_ptr_[e]; t < fold_ptr_[e + 1]; ++t)
      if (!is_xi(fold_row_[t])) fold_dest_[t] = position(red_[static_cast<std::size_t>(fold_row_[t])], red_[ov + e]);
  for (const auto& [t, gcol] : r_fold) {
    const SlotBlock& s = slots_[static_cast<std::size_t>(slot_of(fold_row_[t], l_))];
    fold_dest_[t] = -1 - (s.r_off + local(s, g_cols_.data(), gcol) * d + (fold_row_[t] - s.first));
  }
  prod_dest_.resize(static_cast<std::size_t>(prod_size));
  for (const SlotBlock& s : slots_)
    for (std::int64_t p = 0; p < s.n_rows; ++p)
      for (std::int64_t q = 0; q < s.n_cols; ++q)
        prod_dest_[s.prod_off + p * s.n_cols + q] = position(g_rows_[s.g_off + p], g_cols_[s.g_off + q]);
  c_.resize(static_cast<std::size_t>(c_size));
  r_.resize(static_cast<std::size_t>(r_size));
  st_val_.resize(st_idx_.size());
  return 0;
}

int ReducedKlu::setup(const std::int64_t* cp, const std::int64_t* ri, const double* av) {
  ++stats_.setups;
  const int d = l_.dim;
  const std::int64_t nx = l_.x.size;
  if (a_ptr_.empty() || !std::equal(cp, cp + n_ + 1, a_ptr_.begin()) || !std::equal(ri, ri + cp[n_], a_idx_.begin())) {
    const int status = plan(cp, ri);
    if (status != 0) return status;
  }
  // x pivots, and the x columns kept for the solve: x_e = (b_x − c_e Δv_e) / a_e
  for (std::int64_t e = 0; e < nx; ++e) {
    xa_[e] = xa_pos_[e] >= 0 ? av[xa_pos_[e]] : 0.0;
    xc_[e] = xc_pos_[e] >= 0 ? av[xc_pos_[e]] : 0.0;
    if (!(xa_[e] != 0.0)) {
      message_ = "ReducedKlu: zero pivot in an x row";
      return 1;
    }
  }
  std::fill(st_val_.begin(), st_val_.end(), 0.0);
  std::fill(c_.begin(), c_.end(), 0.0);
  std::fill(r_.begin(), r_.end(), 0.0);
  for (std::size_t t = 0; t < direct_apos_.size(); ++t) st_val_[direct_spos_[t]] += av[direct_apos_[t]];
  for (std::size_t t = 0; t < c_apos_.size(); ++t) c_[c_dest_[t]] += av[c_apos_[t]];
  for (std::size_t t = 0; t < r_apos_.size(); ++t) r_[r_dest_[t]] += av[r_apos_[t]];
  // the x elimination folded into the v columns: S1(:, v_e) = A(:, v_e) − A(:, x_e) c_e / a_e; the x columns'
  // entries that are not exact zeros (slots not in force) are kept for the solve's forward pass
  live_fold_ptr_.assign(static_cast<std::size_t>(nx) + 1, 0);
  live_fold_row_.clear();
  live_fold_val_.clear();
  for (std::int64_t e = 0; e < nx; ++e) {
    const double f = -xc_[e] / xa_[e];
    for (std::int64_t t = fold_ptr_[e]; t < fold_ptr_[e + 1]; ++t) {
      const double a = av[fold_apos_[t]];
      if (a == 0.0) continue;
      live_fold_row_.push_back(fold_row_[t]), live_fold_val_.push_back(a);
      if (f == 0.0) continue;
      const std::int64_t dest = fold_dest_[t];
      if (dest >= 0) st_val_[dest] += f * a;
      else r_[-1 - dest] += f * a;
    }
    live_fold_ptr_[e + 1] = static_cast<std::int64_t>(live_fold_row_.size());
  }
  // per slot: B⁻¹ and S −= C B⁻¹ R (slots whose C or R vanish, i.e. not in contact, are skipped)
  for (SlotBlock& s : slots_) {
    for (int t = 0; t < d * d; ++t) s.binv[t] = s.b_pos[t] >= 0 ? av[s.b_pos[t]] : 0.0;
    if (!invert_small(s.binv, d)) {
      message_ = "ReducedKlu: singular history block";
      return 1;
    }
    const double* c = c_.data() + s.c_off;
    const double* r = r_.data() + s.r_off;
    s.has_c = std::any_of(c, c + s.n_rows * d, [](double v) { return v != 0.0; });
    s.has_r = std::any_of(r, r + s.n_cols * d, [](double v) { return v != 0.0; });
    if (!s.has_c || !s.has_r) continue;
    const std::int64_t* dest = prod_dest_.data() + s.prod_off;
    for (std::int64_t p = 0; p < s.n_rows; ++p) {
      double m[3] = {0, 0, 0};  // row p of C B⁻¹
      for (int a = 0; a < d; ++a)
        for (int b = 0; b < d; ++b) m[a] += c[p * d + b] * s.binv[b * d + a];
      for (std::int64_t q = 0; q < s.n_cols; ++q) {
        double v = 0.0;
        for (int a = 0; a < d; ++a) v += m[a] * r[q * d + a];
        st_val_[dest[p * s.n_cols + q]] -= v;
      }
    }
  }
  // S without its exact zeros (the diagonal kept): contacts not in force cost nothing in the factor
  s_ptr_.assign(static_cast<std::size_t>(nk_) + 1, 0);
  s_idx_.clear();
  s_val_.clear();
  for (std::int64_t c = 0; c < nk_; ++c) {
    for (std::int64_t q = st_ptr_[c]; q < st_ptr_[c + 1]; ++q)
      if (st_val_[q] != 0.0 || st_idx_[q] == c) {
        s_idx_.push_back(st_idx_[q]);
        s_val_.push_back(st_val_[q]);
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
  return l_.dim == 2 ? solve_in<2>(b, x, control) : solve_in<3>(b, x, control);
}

// the solve with the dimension known at compile time (the d × d and d-wide loops unrolled)
template <int kDim>
int ReducedKlu::solve_in(const double* b, double* x, const KrylovControl* control) {
  ++stats_.solves;
  constexpr int d = kDim;
  const std::int64_t ox = l_.x.offset, ov = l_.v.offset, nx = l_.x.size;
  work_.assign(b, b + n_);
  // forward: the x fold (its entries that are not exact zeros), then the ζ elimination, into the reduced
  // right-hand side
  for (std::int64_t e = 0; e < nx; ++e) {
    const double f = work_[ox + e] / xa_[e];
    if (f != 0.0)
      for (std::int64_t t = live_fold_ptr_[e]; t < live_fold_ptr_[e + 1]; ++t)
        work_[live_fold_row_[t]] -= live_fold_val_[t] * f;
  }
  double* rk = work_.data() + ov;  // kept unknowns are contiguous: v | w
  for (const SlotBlock& s : slots_) {
    if (!s.has_c) continue;
    double z[3] = {0, 0, 0};
    for (int a = 0; a < d; ++a)
      for (int bb = 0; bb < d; ++bb) z[a] += s.binv[a * d + bb] * work_[s.first + bb];
    const double* c = c_.data() + s.c_off;
    for (std::int64_t p = 0; p < s.n_rows; ++p)
      for (int a = 0; a < d; ++a) rk[g_rows_[s.g_off + p]] -= c[p * d + a] * z[a];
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
    const double* r = r_.data() + s.r_off;
    if (s.has_r)
      for (std::int64_t q = 0; q < s.n_cols; ++q)
        for (int a = 0; a < d; ++a) t[a] -= r[q * d + a] * rk[g_cols_[s.g_off + q]];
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
