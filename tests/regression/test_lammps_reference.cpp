#define BOOST_TEST_MODULE test_lammps_reference
#include <boost/test/unit_test.hpp>

// demark with contact.convention = "lammps" (MODEL.md §3a) against trajectories computed by LAMMPS (Debian 12
// package `lammps` 20220106, `lmp -h`: "29 Sep 2021 - Update 2"; pair gran/hooke/history, fix wall/gran
// hooke/history, fix nve/sphere), stored in data/lammps/ with their inputs (data/README.md; regenerate with data/lammps/make_references.py). LAMMPS is
// not needed to run this test: it reads the committed data file (the initial state) and dump (the frames).
//
// The test first checks that the LAMMPS input uses demark's numbers bit for bit (Kn, Kt, γ_n, μ, g', dt), then
// runs demark's velocity Verlet (method "verlet", E13a) from the same initial state and compares every frame.
// Both codes do the same operations in a different order (sums of forces, 1/m vs dt/2m, the lever arm as a/r
// times F×r or a times F×r/r, ...), so they agree to rounding, amplified by the dynamics:
//  - collisions (2D and 3D, μ = 0.5, one contact that sticks and slips): the error stays at rounding,
//    asserted ≤ 1e-12 in x, v and ω (absolute; |x| ~ 5, |v| ~ 0.05, |ω| ~ 0.3);
//  - the 50-grain μ = 0 pile over 200 time units: many collisions amplify rounding. The bound is measured here:
//    demark is run again with one position component moved by one ulp, and again with every position
//    component moved by one ulp (random signs); the demark–LAMMPS difference must stay within kUlpFactor (10)
//    times the larger of the two perturbations' growth at every frame (see kUlpFactor).
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace tt = boost::test_tools;
using namespace dem;
using namespace dem::test;

namespace {

const std::string kDir = std::string(DEM_TEST_DATA_DIR) + "/lammps/";

struct Atom {
  int type = 0;
  double diameter = 0;
  std::array<double, 3> x{}, v{}, w{};
};

struct Scene {
  int dim = 3;
  double box = 0;                  ///< periodic length (x, and y in 3D)
  std::vector<Atom> atoms;         ///< initial state, by id
  double kn = 0, kt = 0, gamma_n = 0, mu = 0, gravity = 0, dt = 0;
  struct Frame {
    long step = 0;
    std::vector<Atom> atoms;
  };
  std::vector<Frame> frames;       ///< LAMMPS dump, by id
};

std::vector<std::string> words(const std::string& line) {
  std::istringstream is(line);
  std::vector<std::string> w;
  for (std::string s; is >> s;) w.push_back(s);
  return w;
}

Scene read_scene(const std::string& name) {
  Scene sc;
  {  // the input: dimension and the numbers demark must use too
    std::ifstream in(kDir + name + ".in");
    BOOST_REQUIRE_MESSAGE(in, "cannot read " << kDir << name << ".in");
    for (std::string line; std::getline(in, line);) {
      const auto w = words(line);
      if (w.empty()) continue;
      if (w[0] == "dimension") sc.dim = std::stoi(w[1]);
      if (w[0] == "pair_style") {
        BOOST_REQUIRE(w.size() == 8 && w[1] == "gran/hooke/history" && w[5] == "0.0" && w[7] == "0");
        sc.kn = std::stod(w[2]), sc.kt = std::stod(w[3]), sc.gamma_n = std::stod(w[4]), sc.mu = std::stod(w[6]);
      }
      if (w[0] == "timestep") sc.dt = std::stod(w[1]);
      if (w.size() > 4 && w[3] == "gravity") sc.gravity = std::stod(w[4]);
    }
  }
  {  // the data file: box, Atoms (id type diameter density x y z), Velocities (id vx vy vz wx wy wz)
    std::ifstream in(kDir + name + ".data");
    BOOST_REQUIRE(in);
    std::string section;
    for (std::string line; std::getline(in, line);) {
      const auto w = words(line);
      if (w.empty()) continue;
      if (w.size() >= 4 && w[2] == "xlo") sc.box = std::stod(w[1]) - std::stod(w[0]);
      if (w.size() == 2 && w[1] == "atoms") sc.atoms.resize(std::stoul(w[0]));
      if (w[0] == "Atoms" || w[0] == "Velocities") { section = w[0]; continue; }
      if (section == "Atoms" && w.size() == 7) {
        Atom& a = sc.atoms.at(std::stoul(w[0]) - 1);
        a.type = std::stoi(w[1]), a.diameter = std::stod(w[2]);
        for (int k = 0; k < 3; ++k) a.x[k] = std::stod(w[4 + k]);
      }
      if (section == "Velocities" && w.size() == 7) {
        Atom& a = sc.atoms.at(std::stoul(w[0]) - 1);
        for (int k = 0; k < 3; ++k) a.v[k] = std::stod(w[1 + k]), a.w[k] = std::stod(w[4 + k]);
      }
    }
  }
  {  // the dump: ITEM: ATOMS id xu yu zu vx vy vz omegax omegay omegaz, sorted by id, %.17g
    std::ifstream in(kDir + name + ".dump");
    BOOST_REQUIRE(in);
    std::string line;
    while (std::getline(in, line)) {
      if (line != "ITEM: TIMESTEP") continue;
      Scene::Frame f;
      std::getline(in, line);
      f.step = std::stol(line);
      while (std::getline(in, line) && line.rfind("ITEM: ATOMS", 0) != 0) {}
      f.atoms.resize(sc.atoms.size());
      for (std::size_t k = 0; k < sc.atoms.size(); ++k) {
        std::getline(in, line);
        const auto w = words(line);
        BOOST_REQUIRE_EQUAL(w.size(), 10u);
        Atom& a = f.atoms.at(std::stoul(w[0]) - 1);
        for (int c = 0; c < 3; ++c)
          a.x[c] = std::stod(w[1 + c]), a.v[c] = std::stod(w[4 + c]), a.w[c] = std::stod(w[7 + c]);
      }
      sc.frames.push_back(f);
    }
  }
  BOOST_REQUIRE(sc.frames.size() >= 2);
  return sc;
}

/// demark's physics for the scene: contact.convention = "lammps", ν = 0, e_n = 0.05 ("paper"), K = 1, K_t = 1/3
PhysicsParams physics_of(const Scene& sc) {
  PhysicsParams p;
  p.dim = sc.dim;
  p.box_length = sc.box;
  p.grains.gravity = sc.gravity;
  p.fluid.viscosity = 0.0;
  p.contact.convention = ContactConvention::Lammps;
  p.contact.friction = sc.mu;
  return p;
}

// LAMMPS frame → demark: 3D as is; 2D x–y → x–z, ω_z(LAMMPS) = −ω_y(demark) (benchmarks/lammps_bed.py)
Bed bed_of(const Scene& sc) {
  Bed b = empty_bed(sc.dim);
  for (const Atom& a : sc.atoms) {
    Eigen::VectorXd x(sc.dim), v(sc.dim);
    for (int k = 0; k < sc.dim; ++k) x[k] = a.x[k], v[k] = a.v[k];
    const Eigen::Index g = add_grain(b, a.diameter, x, v);
    if (sc.dim == 3)
      for (int k = 0; k < 3; ++k) b.w(k, g) = a.w[k];
    else
      b.w(0, g) = -a.w[2];
  }
  return b;
}

struct Error {
  double x = 0, v = 0, w = 0;
  double max() const { return std::max({x, v, w}); }
};

Error difference(const Bed& b, const std::vector<Atom>& ref) {
  Error e;
  const int d = b.dim;
  for (Eigen::Index g = 0; g < b.n_grains(); ++g) {
    const Atom& a = ref[static_cast<std::size_t>(g)];
    for (int k = 0; k < d; ++k) {
      e.x = std::max(e.x, std::abs(b.x(k, g) - a.x[k]));
      e.v = std::max(e.v, std::abs(b.v(k, g) - a.v[k]));
    }
    if (d == 3)
      for (int k = 0; k < 3; ++k) e.w = std::max(e.w, std::abs(b.w(k, g) - a.w[k]));
    else
      e.w = std::max(e.w, std::abs(b.w(0, g) + a.w[2]));
  }
  return e;
}

Error difference(const Bed& a, const Bed& b) {
  Error e;
  e.x = (a.x - b.x).cwiseAbs().maxCoeff();
  e.v = (a.v - b.v).cwiseAbs().maxCoeff();
  e.w = a.w.size() ? (a.w - b.w).cwiseAbs().maxCoeff() : 0.0;
  return e;
}

/// The numbers of the LAMMPS input are demark's (bit for bit, γ_n to an ulp).
void check_parameters(const Scene& sc, const PhysicsParams& p) {
  BOOST_TEST(sc.kn == p.contact.stiffness);
  BOOST_TEST(sc.kt == p.contact.tangential_stiffness);
  // γ_n goes through log(): equal bit for bit with glibc (the references were written with Python's math.log on
  // the same libm); another libm may differ by an ulp, which the trajectories do not resolve
  BOOST_TEST(sc.gamma_n == p.contact.gamma_n_lammps(), tt::tolerance(1e-15));
  BOOST_TEST(sc.dt == M_PI * std::sqrt(0.5 / p.contact.stiffness) / 50.0);  // scene.cpp default_time_step
}

/// demark's trajectory at the frames of the scene (bed at each frame's step·dt), from `bed`.
std::vector<Bed> run_frames(const Scene& sc, const PhysicsParams& p, const Bed& bed) {
  Run r = make_run(p, bed, verlet(sc.dt));
  std::vector<Bed> out;
  for (const Scene::Frame& f : sc.frames) {
    if (f.step > 0) r.integrator->advance_to(static_cast<double>(f.step) * sc.dt);
    out.push_back(r.bed());
  }
  return out;
}

/// The pile's bound: |demark − LAMMPS| ≤ kUlpFactor × (the larger growth of the two one-ulp perturbations) at
/// every frame. Measured (GCC 12, -O3, x86-64 without FMA): ratio ≤ 7.5 in the first frames, where the codes'
/// per-step rounding differences add up faster than one initial ulp grows, and 1.01 at t = 200 (1.75e-12
/// against 1.73e-12: the growth is dominated by one event between steps 3500 and 4000, amplifying ~50×).
constexpr double kUlpFactor = 10.0;

void check_collision(const std::string& name) {
  const Scene sc = read_scene(name);
  const PhysicsParams p = physics_of(sc);
  check_parameters(sc, p);
  const Bed bed = bed_of(sc);
  BOOST_TEST(difference(bed, sc.frames.front().atoms).max() == 0.0);  // the dump's frame 0 is the data file

  // the scene must exercise stick and slip of the one contact (μ = 0.5) and its dashpot-dependent bound
  // (a contact "slips" when K_t|ζ_t| is at the bound μ|F_n| after the E13a clip: BedDiagnostics::n_at_cap)
  Run probe = make_run(p, bed, verlet(sc.dt));
  long stick = 0, slip = 0;
  for (long s = 1; s <= sc.frames.back().step; ++s) {
    probe.integrator->advance_to(static_cast<double>(s) * sc.dt);
    const BedDiagnostics d = probe.model->diagnostics(probe.integrator->time(), probe.y(), 1e-10);
    BOOST_REQUIRE(d.n_plate_contacts == 0);
    stick += d.n_contacts - d.n_at_cap, slip += d.n_at_cap;
  }
  BOOST_TEST_MESSAGE(name << ": grain-grain contact steps sticking " << stick << ", slipping " << slip);
  BOOST_TEST(stick >= 5);
  BOOST_TEST(slip >= 5);

  const std::vector<Bed> beds = run_frames(sc, p, bed);
  Error worst;
  for (std::size_t k = 0; k < sc.frames.size(); ++k) {
    const Error e = difference(beds[k], sc.frames[k].atoms);
    worst.x = std::max(worst.x, e.x), worst.v = std::max(worst.v, e.v), worst.w = std::max(worst.w, e.w);
  }
  BOOST_TEST_MESSAGE(name << ": max |x - x_LAMMPS| = " << worst.x << ", |v - v_LAMMPS| = " << worst.v
                          << ", |w - w_LAMMPS| = " << worst.w << " over " << sc.frames.size() << " frames");
  BOOST_TEST(worst.x <= 1e-12);
  BOOST_TEST(worst.v <= 1e-12);
  BOOST_TEST(worst.w <= 1e-12);

  // the test discriminates: with the SPEC forms (E10–E15) the same collision ends far from LAMMPS's
  PhysicsParams spec = p;
  spec.contact.convention = ContactConvention::Spec;
  const double apart = difference(run_frames(sc, spec, bed).back(), sc.frames.back().atoms).max();
  BOOST_TEST_MESSAGE(name << ": with contact.convention = spec, |demark - LAMMPS| = " << apart);
  BOOST_TEST(apart > 1e-4);
}

}  // namespace

BOOST_AUTO_TEST_CASE(collision_3d) { check_collision("collision3d"); }
BOOST_AUTO_TEST_CASE(collision_2d) { check_collision("collision2d"); }

BOOST_AUTO_TEST_CASE(pile_2d) {
  const Scene sc = read_scene("pile2d");
  const PhysicsParams p = physics_of(sc);
  check_parameters(sc, p);
  BOOST_REQUIRE(sc.mu == 0.0);
  const Bed bed = bed_of(sc);
  Bed one = bed, all = bed;  // one coordinate moved by one ulp; every coordinate by one ulp, random sign
  one.x(0, 0) = std::nextafter(one.x(0, 0), 1e300);
  std::mt19937 rng(5);
  for (Eigen::Index k = 0; k < all.x.size(); ++k)
    all.x.data()[k] = std::nextafter(all.x.data()[k], (rng() & 1) ? 1e300 : -1e300);
  const std::vector<Bed> a = run_frames(sc, p, bed), b = run_frames(sc, p, one), c = run_frames(sc, p, all);
  double final_lammps = 0.0, final_ulp = 0.0, worst_ratio = 0.0;
  for (std::size_t k = 0; k < sc.frames.size(); ++k) {
    const double lammps = difference(a[k], sc.frames[k].atoms).max(), ulp = difference(a[k], b[k]).max();
    const double ulps = difference(a[k], c[k]).max();
    BOOST_TEST_MESSAGE("pile2d step " << sc.frames[k].step << ": max |demark - LAMMPS| = " << lammps
                                      << ", one-ulp perturbation grown to " << ulp << ", all-ulp " << ulps);
    const double growth = std::max(ulp, ulps);
    BOOST_TEST(lammps <= kUlpFactor * growth);
    if (k > 0) worst_ratio = std::max(worst_ratio, lammps / growth);
    final_lammps = lammps, final_ulp = growth;
  }
  BOOST_TEST_MESSAGE("pile2d at t = " << sc.frames.back().step * sc.dt << ": |demark - LAMMPS| = " << final_lammps
                                      << ", one-ulp growth " << final_ulp << "; largest ratio over the frames "
                                      << worst_ratio);
}

