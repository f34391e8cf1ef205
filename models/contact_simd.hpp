// contact_simd.hpp — the contact pass of the usual model (dem_rhs.cpp: the Verlet update, kVerlet and kUsual, and
// the continuous rhs) for the grain–grain slots (two mobile grains, or a mobile and a held one), several slots at
// a time in SIMD lanes (AVX2: 4, AVX-512: 8), chosen at run time by what the CPU supports (contact_simd_avx2.cpp,
// contact_simd_avx512.cpp); without AVX2 dem_rhs.cpp's scalar loop runs.
//
// Same numbers as the scalar loop, bit for bit: every lane performs the scalar kernel's floating-point operations
// (contact_kernel.hpp, contact_laws.hpp, the usual model in the Verlet update, SPEC or LAMMPS forms) in the same
// order, with every branch (contact, E13a clip, stick or slip) a per-lane select; and the forces and torques are
// added into the grains in slot order, the plate's (computed by the scalar code first, OtherSlotResult) merged
// in at their place. So the result does not depend on the SIMD width or the CPU
// (tests/models/test_invariance.cpp compares the paths bitwise).
//
// Three passes over the pair table (the grain–grain slots in slot order, structure of arrays, built at every
// rebuild):
//   A. the contact test on |r|² and δ for every pair (the squared distance and the data it reads contiguous);
//      ζ of the separated pairs is zeroed (E14), the in-contact ones listed;
//   B. the kernel for the listed pairs, W at a time (their table data from TouchingPairs, the grains' by
//      gathers), ζ written back;
//   C. (fused with B) the forces and torques added per grain in slot order.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace dem::models::simd {

/// The grain–grain slots, in slot order, with what the kernel reads (structure of arrays). A grain is named by
/// its row: a mobile grain's is its state index; a held grain's (basal or frozen) is ≥ n_mobile, in copies of the
/// state blocks that hold its fixed x and v = ω = 0 (PairArgs), and nothing is added to it, as in the scalar loop.
/// Every array has kPad entries beyond size() (harmless values: grain 0, σ² = 0) so that a last partial group of
/// lanes reads in bounds.
template <int D>
struct PairTable {
  static constexpr std::size_t kPad = 8;
  std::vector<std::int32_t> slot, i, j;  ///< slot index (ζ), rows of the two grains
  std::vector<double> shift[D];          ///< periodic image shift, per component
  std::vector<double> sigma2, sigma, a_i, a_j, arm_i, arm_j, dashpot;
  std::vector<std::int32_t> others;      ///< every other slot (the plate's), in slot order
  std::size_t n = 0;                     ///< number of pairs
  std::int32_t n_mobile = 0;             ///< rows ≥ n_mobile are held grains
  bool held = false;                     ///< some pair has a held grain (the kernel then reads the copies)
  std::size_t size() const { return n; }
  void clear();
  /// append a pair (slot order)
  void add(std::int32_t k, std::int32_t gi, std::int32_t gj, const double* sh, double s2, double s, double ai,
           double aj, double armi, double armj, double c);
  void pad();  ///< after the last add(): the kPad padding entries
};

/// The in-contact pairs of the last Verlet pass (pass A's list of table entries) with what pass B reads of the
/// pair table copied contiguous, so that pass B loads where it would gather. The kernel refills it only when the
/// list changes (contacts formed or broke), from the first entry that differs on, or whole after reset(); it
/// allocates nothing: reset() gives every array room for the table's size + kPad entries.
template <int D>
struct TouchingPairs {
  std::vector<std::int32_t> entry, slot, i, j;       ///< table entry, its slot and state indices
  std::vector<double> shift[D], sigma, dashpot;      ///< as in the table
  std::vector<double> c_i, c_j;                      ///< torque factors: a/σ (SPEC forms) or the arms a (LAMMPS)
  std::size_t n = 0;                                 ///< entries held (a last partial group repeated after them)
  int convention = -1;                               ///< whose c_i, c_j are held; −1: nothing (after reset())
  void reset(std::size_t capacity);
};

/// The scalar code's result for a slot that is not in the table (a plate slot: one mobile grain), in contact:
/// added into the grain at its place in slot order.
template <int D>
struct OtherSlotResult {
  static constexpr int kS = D == 3 ? 3 : 1;
  OtherSlotResult() {}  // (user-provided: emplace_back() does not zero the arrays, which are all written)
  std::int32_t slot = 0, i = 0;  ///< i: the grain's state index
  double f[D], t_i[kS];
};

/// What both passes read and write: the Verlet update (verlet_pairs) and the continuous rhs (rate_pairs).
template <int D>
struct PairArgs {
  const PairTable<D>* table = nullptr;
  const double *x = nullptr, *v = nullptr, *w = nullptr;  ///< state blocks of y, or by row with the held grains'
  double* zeta = nullptr;                                  ///< Verlet: ζ block of y, updated in place
  const double* zeta_in = nullptr;                         ///< rate_pairs: ζ block of y (read only)
  double* zeta_rate = nullptr;                             ///< rate_pairs: ζ block of ydot (u written, E12/E13b)
  double mu_kn = 0, overlap_limit = 0;                     ///< rate_pairs: the law's μK (E11); the overlap limit
  bool spins = true;                                       ///< rate_pairs: ω in the state (torques added)
  double *f = nullptr, *t = nullptr;                       ///< force and torque blocks of ydot: added to
  double k_n = 1, dt = 0;                                  ///< K (E8), the step
  double k_t = 1, mu = 0, cap_slope = 0;                   ///< the grain law's K_t, μ and μK/K_t (E11, E13)
  std::int32_t* scratch = nullptr;                         ///< 2·(table size + kPad) entries
  TouchingPairs<D>* touching = nullptr;                    ///< reset() at every rebuild
  const OtherSlotResult<D>* others = nullptr;              ///< in slot order
  std::size_t n_others = 0;
};


/// The three passes above with the widest kernel available (simd_width() > 0 required, simd_width.hpp).
/// kConvention: 0 SPEC forms, 1 LAMMPS forms (contact_kernel.hpp).
template <int D, int kConvention>
void verlet_pairs(const PairArgs<D>& args);

/// The continuous rhs's grain–grain slots (the usual model in rhs_terms: every contact term on, E13b, W
/// weighted, SPEC forms; with friction or with no spins at all): forces and torques added into ydot as the scalar
/// loop adds them, u written to zeta_rate for the pairs in contact (ydot passed zeroed). The same numbers as
/// the scalar loop, bit for bit. Returns false as soon as an in-contact pair's overlap is above overlap_limit
/// (ydot then partly written; the rhs returns "recoverable").
template <int D>
bool rate_pairs(const PairArgs<D>& args);

// the kernels of each instruction set (contact_simd_avx2.cpp, contact_simd_avx512.cpp)
template <int D, int kConvention>
void verlet_pairs_avx2(const PairArgs<D>& args);
template <int D, int kConvention>
void verlet_pairs_avx512(const PairArgs<D>& args);
template <int D>
bool rate_pairs_avx2(const PairArgs<D>& args);
template <int D>
bool rate_pairs_avx512(const PairArgs<D>& args);

}  // namespace dem::models::simd
