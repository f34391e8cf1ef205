// test_workflow.cpp — the workflow's phases end to end (MODEL.md §8): a chain from the P0 lattice in 2D and 3D
// with shortened times, Θ_c (P5) on a bed whose answer is known, and kill/resume inside a phase and across a phase
// boundary.
#define BOOST_TEST_MODULE test_workflow
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_support.hpp"
#include "config.hpp"
#include "errors.hpp"
#include "measures.hpp"
#include "auto_method.hpp"
#include "phases.hpp"
#include "run_scene.hpp"
#include "snapshot_file.hpp"
#include "state_file.hpp"

namespace {

using robust::demark;
using robust::TempDir;

/// The phases of a bed's /protocol history, in order.
std::vector<std::string> phases_of(const dem::StateFileMeta& meta) {
  std::vector<std::string> p;
  for (const dem::ProtocolRecord& r : meta.protocol) p.push_back(dem::record_field(r, "phase"));
  return p;
}

double recorded(const dem::StateFileMeta& meta, const char* key) {
  for (const auto& [k, v] : meta.parameters)
    if (k == key) return v;
  return std::nan("");
}

/// A short chain from the lattice: vibrate, settle, fix-base, surface, a flow response of the control bed,
/// conditioning and a flow response of the conditioned bed against it, compaction. Θ_c is given (P5 is tested
/// below on a bed where it is known); every time is shortened (stated in the config).
std::string small_chain(const std::string& dir, int dim) {
  std::ostringstream c;
  c << "[scene]\ndim = " << dim << "\n[bed]\nn_grains = 100\nsites_x = " << (dim == 2 ? 25 : 5) << "\n"
    << "[plate]\nduration = 20.0\namplitude = 0.01\n"  // a gentle, short P1: grains stay within the box height
    << "[protocol]\nrest_cap = 3000.0\nflow_duration = 100.0\nwindow = 100.0\ntheta_c = 0.5\n"
    << "[run]\ncheckpoint_interval = 0.0\nprogress_interval = 1000.0\n"
    << "[integrator]\nmethod = \"verlet\"\n"  // (the kill-and-resume test compares bit for bit)
    << "[chain]\ndirectory = \"" << dir << "\"\n"
    << "[[chain.phase]]\nkind = \"vibrate\"\n[[chain.phase]]\nkind = \"settle\"\n"
    << "[[chain.phase]]\nkind = \"fix-base\"\n[[chain.phase]]\nkind = \"surface\"\n"
    << "[[chain.phase]]\nkind = \"flow\"\nname = \"flow_control\"\n"
    << "[[chain.phase]]\nkind = \"condition\"\ninput = \"surface\"\n"
    << "[[chain.phase]]\nkind = \"flow\"\nname = \"flow_180\"\nreference = \"flow_control\"\n"
    << "set = [\"fluid.flow_angle_deg = 180\"]\n"
    << "[[chain.phase]]\nkind = \"compaction\"\ninput = \"condition\"\nreference = \"surface\"\n";
  return c.str();
}

void check_chain(int dim) {
  TempDir tmp;
  const std::string dir = tmp.file("bed");
  robust::write_text(tmp.file("chain.toml"), small_chain(dir, dim));
  const robust::Result r = demark("chain --quiet '" + tmp.file("chain.toml") + "'");
  BOOST_TEST_REQUIRE(r.status == 0, r.err);
  for (const char* name : {"01_vibrate", "02_settle", "03_fix-base", "04_surface", "05_flow_control", "06_condition",
                           "07_flow_180", "08_compaction"})
    BOOST_TEST(std::filesystem::exists(dir + "/" + name + ".h5"), name);
  BOOST_TEST(std::filesystem::exists(dir + "/05_flow_control.series.csv"));

  // the final file says how the bed was made, phase by phase
  dem::StateFileMeta meta;
  const dem::Bed bed = dem::read_state_file(dir + "/08_compaction.h5", &meta);
  const std::vector<std::string> expected = {"vibrate",        "settle",    "fix-base",  "surface", "condition.flow",
                                             "condition.rest", "condition", "compaction"};
  BOOST_TEST(phases_of(meta) == expected, boost::test_tools::per_element());
  for (const dem::ProtocolRecord& rec : meta.protocol) {
    BOOST_TEST(!dem::record_field(rec, "outcome").empty());
    BOOST_TEST(dem::record_field(rec, "outcome") != "running");
    BOOST_TEST(std::strtod(dem::record_field(rec, "t_end").c_str(), nullptr) >=
               std::strtod(dem::record_field(rec, "t_start").c_str(), nullptr));
  }
  // durations count from each phase's start: P1 ends at the first zero crossing after T_b = 20 (7π), P2 a cap
  // later at most
  BOOST_TEST(std::strtod(dem::record_field(meta.protocol[0], "t_end").c_str(), nullptr) == 7 * M_PI,
             boost::test_tools::tolerance(1e-12));
  const double t_settled = std::strtod(dem::record_field(meta.protocol[1], "t_end").c_str(), nullptr);
  BOOST_TEST(t_settled <= 7 * M_PI + 3000.0 + 1e-9);

  // sane beds: no grain below the plate, the basal layer fixed, a surface of mobile grains with 0 < φ < 1
  const int up = dim - 1;
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g) BOOST_TEST(bed.x(up, g) > 0.0);
  BOOST_TEST(bed.n_mobile() < bed.n_grains());
  BOOST_TEST_REQUIRE(bed.surface.size() == static_cast<std::size_t>(bed.n_grains()));
  dem::PhysicsParams physics;
  physics.dim = dim;
  physics.box_length = recorded(meta, "scene.box_length");
  const Eigen::VectorXd phi = dem::protocols::packing_fractions(bed, physics);
  int n_surface = 0;
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g) {
    if (!bed.surface[static_cast<std::size_t>(g)]) continue;
    ++n_surface;
    BOOST_TEST(!bed.fixed[static_cast<std::size_t>(g)]);
    BOOST_TEST((phi[g] > 0.0 && phi[g] < 1.0), "phi = " << phi[g]);
  }
  BOOST_TEST(n_surface > 0);
  const double delta_phi = std::strtod(dem::record_field(meta.protocol.back(), "delta_phi").c_str(), nullptr);
  BOOST_TEST(std::abs(delta_phi) < 0.5);

  // the flow response: ⟨u_g⟩ recorded, ⟨u_g⟩* against the control run at the same Θ = 0.8 · 0.5
  dem::StateFileMeta flow;
  dem::read_state_file(dir + "/07_flow_180.h5", &flow);
  const dem::ProtocolRecord& f = flow.protocol.back();
  BOOST_TEST(dem::record_field(f, "phase") == "flow");
  BOOST_TEST(std::strtod(dem::record_field(f, "theta").c_str(), nullptr) == 0.4, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(std::isfinite(std::strtod(dem::record_field(f, "u_g_star").c_str(), nullptr)));
}

}  // namespace

BOOST_AUTO_TEST_CASE(chain_from_the_lattice_2d) { check_chain(2); }
BOOST_AUTO_TEST_CASE(chain_from_the_lattice_3d) { check_chain(3); }

/// A 2D layer of small grains in the pockets of a touching row of n fixed grains (β = 30°), one in every
/// `every`-th pocket, in a periodic box of length n, written to `path`. With every = 3 a grain rolled over its
/// downstream support finds two empty pockets (it is out, σ_l = 1.4, before it meets the next grain); with
/// every = 1 its neighbours touch it (δ = 0) and, held fixed in a P8 trial, block it.
void write_pocket_layer(const std::string& path, int n, int every = 1) {
  dem::Bed bed;
  bed.dim = 2;
  const int n_top = n / every;
  const Eigen::Index total = n + n_top;
  bed.grain_id.resize(total);
  bed.species.assign(total, static_cast<std::int32_t>(dem::Species::Small));
  bed.fixed.assign(total, 0);
  bed.radius = Eigen::VectorXd::Constant(total, 0.5);
  bed.mass = Eigen::VectorXd::Constant(total, 1.0);
  bed.inertia = Eigen::VectorXd::Constant(total, 0.125);
  bed.x.resize(2, total);
  bed.v = Eigen::MatrixXd::Zero(2, total);
  bed.w = Eigen::MatrixXd::Zero(1, total);
  bed.contacts.xi.resize(2, 0);
  for (int k = 0; k < n; ++k) bed.grain_id[k] = k, bed.fixed[k] = 1, bed.x.col(k) << k + 0.5, 0.5;  // the fixed row
  for (int k = 0; k < n_top; ++k)  // in its pocket, at about the static overlap
    bed.grain_id[n + k] = n + k, bed.x.col(n + k) << every * k + 1.0, 0.5 + std::sqrt(0.75) - 1e-4;
  dem::SceneConfig config = dem::parse_config(dem::default_config_text() + "\n", "<test>");
  config = dem::parse_config(dem::apply_overrides(config.text, {"scene.box_length=" + std::to_string(n) + ".0"}), "<test>");
  dem::StateFileMeta meta;
  meta.config_text = config.text;
  dem::record_parameters(config, &meta);
  dem::write_state_file(path, bed, meta);

}

// P5 on a bed whose answer is bracketed by hand: a 2D layer of small grains, each in the pocket of two fixed
// grains of a touching row below (β = 30°, F⁰ = m g' tan 30° = 5.77e-5). The flow's drag on a top grain,
// B1 v_f0 f(φ) = 0.8 · 1.875e-4 Θ · f(φ), passes F⁰ near Θ ≈ 0.4 / f(φ): low Θ comes to rest in its pocket, high Θ
// rolls the layer over. So Θ_c lies strictly inside the grid, and every Θ's record agrees with its outcome.
BOOST_AUTO_TEST_CASE(theta_c_of_a_layer_in_pockets) {
  TempDir tmp;
  write_pocket_layer(tmp.file("layer.h5"), 16);
  dem::protocols::PhaseRequest r;
  r.kind = "theta-c";
  r.input = tmp.file("layer.h5");
  r.output = tmp.file("theta_c.h5");
  r.quiet = true;
  r.overrides = {"protocol.theta_min=0.1", "protocol.theta_step=0.4", "protocol.theta_max=2.1",
                 "protocol.theta_refine=0.1", "protocol.flow_duration=1500.0", "run.checkpoint_interval=0.0"};
  BOOST_TEST_REQUIRE(dem::protocols::run_phase(r) == 0);
  dem::StateFileMeta out;
  dem::read_state_file(r.output, &out);
  const dem::ProtocolRecord& rec = out.protocol.back();
  const double theta_c = std::strtod(dem::record_field(rec, "theta_c").c_str(), nullptr);
  const double first_failing = std::strtod(dem::record_field(rec, "first_failing").c_str(), nullptr);
  BOOST_TEST_MESSAGE("Theta_c = " << theta_c << ", runs: " << dem::record_field(rec, "runs"));
  BOOST_TEST(theta_c > 0.1);
  BOOST_TEST(theta_c < 2.1);
  BOOST_TEST(first_failing > theta_c);
  BOOST_TEST(dem::record_field(rec, "contiguous") == "true");
  // every row: passes exactly when f_p ≤ 0.1 and the run ended at rest (or creep); Θ_c = the largest passing Θ
  std::ifstream csv(tmp.file("theta_c.theta_c.csv"));
  std::string line;
  std::getline(csv, line);
  double largest_passing = 0.0;
  int rows = 0;
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string theta, outcome, passes, f_p;
    std::getline(ss, theta, ','), std::getline(ss, outcome, ','), std::getline(ss, passes, ','), std::getline(ss, f_p, ',');
    const bool at_rest = outcome == "rest" || outcome == "creep";
    BOOST_TEST((passes == "1") == (at_rest && std::stod(f_p) <= 0.1), line);
    if (passes == "1") largest_passing = std::max(largest_passing, std::stod(theta));
    ++rows;
  }
  BOOST_TEST(rows >= 6);
  BOOST_TEST(largest_passing == theta_c, boost::test_tools::tolerance(1e-9));
}

// A phase stopped by run.wall_limit (status 3, checkpoint written) resumes with the same command; a damaged
// newest checkpoint is skipped for the previous one with a message; the chain skips the phases it finished.
// Verlet's resumed trajectory matches the uninterrupted one to within the stated bound.
BOOST_AUTO_TEST_CASE(kill_and_resume_inside_a_phase_and_across_phases) {
  TempDir tmp;
  const std::string dir = tmp.file("bed");
  std::string chain = small_chain(dir, 2);
  robust::write_text(tmp.file("chain.toml"), chain);
  // the uninterrupted reference: vibrate and settle only
  const std::string set = " --set protocol.rest_cap=20000.0";
  BOOST_TEST_REQUIRE(demark("phase vibrate lattice '" + tmp.file("v.h5") + "' --quiet --config '" +
                            tmp.file("chain.toml") + "'").status == 1);  // a chain file is no scene config: named
  std::string scene = chain.substr(0, chain.find("[chain]"));
  robust::write_text(tmp.file("scene.toml"), scene);
  BOOST_TEST_REQUIRE(demark("phase vibrate lattice '" + tmp.file("v.h5") + "' --quiet --config '" +
                            tmp.file("scene.toml") + "'").status == 0);
  BOOST_TEST_REQUIRE(demark("phase settle '" + tmp.file("v.h5") + "' '" + tmp.file("a.h5") + "' --quiet" + set).status == 0);
  // interrupted twice by the wall limit, then finished; the newest checkpoint damaged before the last resume
  const std::string b = "phase settle '" + tmp.file("v.h5") + "' '" + tmp.file("b.h5") + "' --quiet" + set;
  BOOST_TEST_REQUIRE(demark(b + " --set run.wall_limit=0.05").status == 3);
  BOOST_TEST_REQUIRE(std::filesystem::exists(tmp.file("b.h5.checkpoint.h5")));
  BOOST_TEST_REQUIRE(demark(b + " --set run.wall_limit=0.05").status == 3);
  std::filesystem::resize_file(tmp.file("b.h5.checkpoint.h5"), 1000);
  const robust::Result last = demark(b);
  BOOST_TEST_REQUIRE(last.status == 0, last.err);
  BOOST_TEST(last.err.find("previous checkpoint") != std::string::npos, last.err);
  dem::StateFileMeta ma, mb;
  const dem::Bed a = dem::read_state_file(tmp.file("a.h5"), &ma), bb = dem::read_state_file(tmp.file("b.h5"), &mb);
  BOOST_TEST(a.time == bb.time);
  BOOST_TEST(phases_of(mb) == phases_of(ma), boost::test_tools::per_element());
  const double dx = (a.x - bb.x).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("Verlet resumed twice vs uninterrupted: max |dx| = " << dx);
  // bit for bit: the checkpoints carry Verlet's last accelerations and step grid (/integrator/resume)
  BOOST_TEST(dx == 0.0);
  BOOST_TEST((a.v == bb.v && a.w == bb.w && a.contacts.keys == bb.contacts.keys && a.contacts.xi == bb.contacts.xi));
  // the wall time of the phase adds up over its three processes
  BOOST_TEST(std::strtod(dem::record_field(mb.protocol.back(), "wall_s").c_str(), nullptr) > 0.05);

  // across a phase boundary: the chain stopped inside settle resumes there and skips vibrate (the settle made
  // long by the larger cap, ~10× the wall limit: at the chain's own cap it once ended within the limit)
  const std::string c = "chain --quiet '" + tmp.file("chain.toml") + "'" + set;
  BOOST_TEST_REQUIRE(demark(c + " --set run.wall_limit=0.05").status == 3);
  BOOST_TEST(std::filesystem::exists(dir + "/01_vibrate.h5"));
  BOOST_TEST(!std::filesystem::exists(dir + "/03_fix-base.h5"));
  const robust::Result resumed = demark(c);
  BOOST_TEST_REQUIRE(resumed.status == 0, resumed.err);
  BOOST_TEST(resumed.out.find("vibrate: done before") != std::string::npos, resumed.out);
  BOOST_TEST(std::filesystem::exists(dir + "/08_compaction.h5"));
  // a finished output of other settings is never overwritten: the rerun names it and stops
  const robust::Result changed = demark(c + " --set protocol.window=50.0");
  BOOST_TEST(changed.status == 1);
  BOOST_TEST(changed.err.find("01_vibrate.h5' was made with other settings") != std::string::npos, changed.err);
}

// A flow phase stopped by the wall limit resumes from its checkpoint and appends to its u_g(t) series (reading the
// checkpoint's time for the series once crashed the resumed process).
BOOST_AUTO_TEST_CASE(a_flow_phase_resumes_with_its_series) {
  TempDir tmp;
  const std::string flow = "phase flow '" + std::string(DEM_TEST_DATA_DIR) + "/beds/settled_2d.h5' '" +
                           tmp.file("f.h5") + "' --quiet --set protocol.theta_c=0.5 --set protocol.window=500.0";
  BOOST_TEST_REQUIRE(demark(flow + " --set run.wall_limit=0.05").status == 3);
  BOOST_TEST_REQUIRE(std::filesystem::exists(tmp.file("f.h5.checkpoint.h5")));
  const robust::Result resumed = demark(flow);
  BOOST_TEST_REQUIRE(resumed.status == 0, resumed.err);
  std::istringstream series(robust::read_text(tmp.file("f.series.csv")));
  std::string line;
  std::getline(series, line);
  BOOST_TEST(line == "t,u_g,f_e,f_p");
  double t_prev = -1.0;
  int rows = 0;
  while (std::getline(series, line)) {
    const double t = std::strtod(line.c_str(), nullptr);
    BOOST_TEST(t > t_prev, "series rows in time order: " << t << " after " << t_prev);
    t_prev = t, ++rows;
  }
  BOOST_TEST(rows == 50);  // one row per check (every 10 time units) over T_w = 500, none twice
}

// Requests that cannot take effect are errors naming the key: a phase's own keys, a vibration in the past.
BOOST_AUTO_TEST_CASE(requests_that_cannot_take_effect) {
  TempDir tmp;
  const robust::Result t_end = demark("phase settle lattice '" + tmp.file("x.h5") + "' --set run.t_end=10.0");
  BOOST_TEST(t_end.status == 1);
  BOOST_TEST(t_end.err.find("run.t_end") != std::string::npos, t_end.err);
  const robust::Result past = demark("run --quiet --set plate.vibrate=true --set plate.vibration_end=1.0 --set "
                                     "run.t_end=2e6 --set "
                                     "'bed.source=\"" + std::string(DEM_TEST_DATA_DIR) + "/beds/settled_2d.h5\"' " +
                                     robust::output_to(tmp.file("y.h5")));
  BOOST_TEST(past.status == 1);
  BOOST_TEST(past.err.find("plate.vibration_end") != std::string::npos, past.err);
  const robust::Result ignored = demark("run --set protocol.window=5.0 " + robust::output_to(tmp.file("w.h5")));
  BOOST_TEST(ignored.status == 1);
  BOOST_TEST(ignored.err.find("protocol.window") != std::string::npos, ignored.err);
  BOOST_TEST(!std::filesystem::exists(tmp.file("w.h5")));
  const robust::Result kind = demark("phase shake lattice '" + tmp.file("z.h5") + "'");
  BOOST_TEST(kind.status == 1);
  BOOST_TEST(kind.err.find("unknown phase 'shake'") != std::string::npos, kind.err);
}

// run.snapshot_interval: the run's states at the first check at or after each multiple of the interval from the
// phase's start, plus the start and the end; the last one is the output's state, and u_g from a snapshot's
// velocities (E34) is the series' value at that time. A run stopped and resumed writes the same times.
BOOST_AUTO_TEST_CASE(snapshots_at_simulated_time_intervals) {
  TempDir tmp;
  const std::string bed = std::string(DEM_TEST_DATA_DIR) + "/beds/settled_2d.h5";
  BOOST_TEST_REQUIRE(demark("phase fix-base '" + bed + "' '" + tmp.file("base.h5") + "'").status == 0);
  BOOST_TEST_REQUIRE(demark("phase surface '" + tmp.file("base.h5") + "' '" + tmp.file("control.h5") + "'").status == 0);
  const std::string flow = "phase flow '" + tmp.file("control.h5") + "' '%s' --quiet --set protocol.theta_c=0.6 "
                           "--set protocol.window=300.0 --set run.snapshot_interval=50.0";
  auto command = [&](const std::string& out) {
    std::string c = flow;
    c.replace(c.find("%s"), 2, out);
    return c;
  };
  BOOST_TEST_REQUIRE(demark(command(tmp.file("a.h5"))).status == 0);
  const dem::SnapshotSeries s = dem::read_snapshots(tmp.file("a.h5.snapshots.h5"));
  dem::StateFileMeta meta;
  const dem::Bed end = dem::read_state_file(tmp.file("a.h5"), &meta), start = dem::read_state_file(tmp.file("control.h5"));
  BOOST_TEST_REQUIRE(s.time.size() == 7u);  // t0, then the 6 multiples of 50 (the last is the end, t0 + 300)
  BOOST_TEST(s.time.front() == start.time);
  for (std::size_t k = 1; k + 1 < s.time.size(); ++k) {
    BOOST_TEST(s.time[k] >= start.time + 50.0 * double(k));
    BOOST_TEST(s.time[k] < start.time + 50.0 * double(k) + 10.0 + 1e-9);  // within one check interval
  }
  BOOST_TEST(s.time.back() == end.time);
  BOOST_TEST((s.x.back().array() == end.x.array()).all());
  // u_g (E34) of the snapshot at k = 3 against the series row of the same time
  std::vector<Eigen::Index> surf;
  for (Eigen::Index g = 0; g < start.n_grains(); ++g)
    if (start.surface[static_cast<std::size_t>(g)]) surf.push_back(g);
  dem::Bed at = start;
  at.v = s.v[3];
  const double u_g = dem::protocols::surface_velocity(at, surf, dem::protocols::flow_direction(2, 0.0));
  std::ifstream csv(tmp.file("a.series.csv"));
  std::string line;
  double series_u_g = std::nan("");
  while (std::getline(csv, line))
    if (std::abs(std::strtod(line.c_str(), nullptr) - (s.time[3] - start.time)) < 1e-9)
      series_u_g = std::strtod(line.substr(line.find(',') + 1).c_str(), nullptr);
  BOOST_TEST(u_g == series_u_g, boost::test_tools::tolerance(1e-8));

  // stopped and resumed: the same snapshot times
  const robust::Result stopped = demark(command(tmp.file("b.h5")) + " --set run.wall_limit=0.2");
  BOOST_TEST_REQUIRE((stopped.status == 3 || stopped.status == 0));
  if (stopped.status == 3) BOOST_TEST_REQUIRE(demark(command(tmp.file("b.h5"))).status == 0);
  const dem::SnapshotSeries r = dem::read_snapshots(tmp.file("b.h5.snapshots.h5"));
  BOOST_TEST(r.time == s.time, boost::test_tools::tolerance(1e-14) << boost::test_tools::per_element());
}

// P8, §9, P9 as a phase on frictionless pockets (MODEL.md R8): for every surface grain and both directions the
// DEM F_gc brackets the analytical F⁰ = m g' tan 30° within +0.5%; the table and the record agree with E37 and E38.
BOOST_AUTO_TEST_CASE(fgc_phase_on_frictionless_pockets) {
  TempDir tmp;
  write_pocket_layer(tmp.file("layer.h5"), 6, 3);  // two free pockets downstream of each grain, both ways
  dem::protocols::PhaseRequest surface{"surface", tmp.file("layer.h5"), tmp.file("control.h5"), "", "", {}, true};
  BOOST_TEST_REQUIRE(dem::protocols::run_phase(surface) == 0);
  dem::protocols::PhaseRequest r{"fgc", tmp.file("control.h5"), tmp.file("fgc.h5"), "", "",
                                 {"contact.friction=0.0", "contact.wall_friction=0.0", "protocol.theta_c=0.5"}, true};
  BOOST_TEST_REQUIRE(dem::protocols::run_phase(r) == 0);
  std::ifstream csv(tmp.file("fgc.fgc.csv"));
  std::string line;
  std::getline(csv, line);
  int rows = 0;
  std::vector<double> theta_gc_0;
  const double f0 = 1e-4 * std::tan(M_PI / 6);
  while (std::getline(csv, line)) {
    std::vector<std::string> c;
    std::stringstream ss(line);
    for (std::string v; std::getline(ss, v, ',');) c.push_back(v);
    BOOST_TEST_REQUIRE(c.size() == 11u);
    const double F0 = std::stod(c[2]), F_gc = std::stod(c[3]), phi = std::stod(c[5]), theta_gc = std::stod(c[6]);
    BOOST_TEST(F0 == f0, boost::test_tools::tolerance(2e-3));  // the static overlaps tilt the pocket slightly
    BOOST_TEST(F_gc / F0 - 1 >= 0.0, line);
    BOOST_TEST(F_gc / F0 - 1 <= 0.005, line);
    // E37 in 2D: Θ_gc = (2/3)(σ_s/σ_i) F_gc/(f(φ) m_s g') for the small grain (σ_i = 1)
    BOOST_TEST(theta_gc == (2.0 / 3.0) * F_gc / (std::exp(-9.0 * (phi - 0.5)) * 1e-4),
               boost::test_tools::tolerance(1e-5));  // the table's digits
    if (std::stod(c[1]) == 0.0) theta_gc_0.push_back(theta_gc);
    ++rows;
  }
  BOOST_TEST(rows == 4);  // 2 surface grains x 2 directions
  dem::StateFileMeta meta;
  dem::read_state_file(tmp.file("fgc.h5"), &meta);
  const dem::ProtocolRecord& rec = meta.protocol.back();
  BOOST_TEST(std::stod(dem::record_field(rec, "M_c_0")) == dem::protocols::mobility(theta_gc_0, 0.5));
  BOOST_TEST(std::stod(dem::record_field(rec, "ratio_max_abs")) <= 0.005);
  BOOST_TEST(std::filesystem::exists(tmp.file("fgc.mobility.csv")));
}

/// integrator.method = "auto" (auto_method.hpp): each rule on the scene it names, the keys it chooses refused
/// beside it, and a run names the rule in its record and runs the method the rule chose.
BOOST_AUTO_TEST_CASE(auto_method_rules) {
  auto scene = [](const std::string& extra) {
    return dem::parse_config("[integrator]\nmethod = \"auto\"\n" + extra, "<test>");
  };
  dem::SceneConfig vibrating = scene("[plate]\nvibrate = true\n");
  BOOST_TEST(dem::protocols::resolve_auto_method(vibrating).find("verlet") != std::string::npos);
  BOOST_TEST((vibrating.integrator.method == dem::IntegratorMethod::Verlet));
  BOOST_TEST((vibrating.integrator.handover_method == dem::HandoverMethod::None));
  BOOST_TEST(vibrating.integrator.freeze_speed == 0.0);
  dem::SceneConfig flowing = scene("[fluid]\nshields = 0.3\n");
  BOOST_TEST(dem::protocols::resolve_auto_method(flowing).find("mri") != std::string::npos);
  BOOST_TEST((flowing.integrator.method == dem::IntegratorMethod::Mri));
  BOOST_TEST(flowing.integrator.slow_step == 20.0);
  BOOST_TEST(flowing.integrator.rtol == 1e-3);
  BOOST_TEST((flowing.integrator.handover_method == dem::HandoverMethod::Imex));
  BOOST_TEST(flowing.integrator.freeze_speed == 5e-7);
  BOOST_TEST(dem::handover_settings(flowing.integrator).freeze_speed == 0.0);  // the hand-over thaws
  for (const std::string& rest : {std::string(), std::string("[fluid]\nviscosity = 0.0\n")}) {
    dem::SceneConfig c = scene(rest);
    BOOST_TEST(dem::protocols::resolve_auto_method(c).find("erk") != std::string::npos, rest);
    BOOST_TEST((c.integrator.method == dem::IntegratorMethod::Erk));
    BOOST_TEST(c.integrator.table == "ARKODE_BOGACKI_SHAMPINE_4_2_3");
    BOOST_TEST(c.integrator.rtol == 1e-2);
    BOOST_TEST(c.integrator.handover_table == "ARK548L2SAb");
    BOOST_TEST(c.integrator.freeze_speed == 1e-6);
  }
  dem::SceneConfig landing_3d = scene("[scene]\ndim = 3\n");
  BOOST_TEST(dem::protocols::resolve_auto_method(landing_3d).find("erk") != std::string::npos);
  BOOST_TEST((landing_3d.integrator.method == dem::IntegratorMethod::Erk));
  BOOST_TEST(landing_3d.integrator.table == "DEMARK_DAMPED_5_2_3");
  BOOST_TEST(landing_3d.integrator.rtol == 1e-2);
  BOOST_TEST((landing_3d.integrator.handover_method == dem::HandoverMethod::Imex));
  BOOST_TEST(landing_3d.integrator.freeze_speed == 0.0);
  dem::SceneConfig flowing_3d = scene("[scene]\ndim = 3\n[fluid]\nshields = 0.3\n");
  dem::protocols::resolve_auto_method(flowing_3d);
  BOOST_TEST((flowing_3d.integrator.method == dem::IntegratorMethod::Mri));
  BOOST_TEST(flowing_3d.integrator.table == "DEMARK_DAMPED_5_2_3");
  BOOST_TEST(flowing_3d.integrator.stability_bound);
  BOOST_TEST(flowing_3d.integrator.slow_step == 40.0);
  BOOST_TEST(flowing.integrator.table == "ARKODE_BOGACKI_SHAMPINE_4_2_3");
  BOOST_TEST(!flowing.integrator.stability_bound);
  BOOST_TEST(!landing_3d.integrator.stability_bound);
  dem::SceneConfig fixed = scene("");
  fixed.integrator.method = dem::IntegratorMethod::Erk;
  BOOST_TEST(dem::protocols::resolve_auto_method(fixed).empty());  // a named method is left alone
  BOOST_TEST((dem::SceneConfig().integrator.method == dem::IntegratorMethod::Auto));  // the default
  for (const char* key_text : {"table = \"ARKODE_HEUN_EULER_2_1_2\"", "rtol = 1e-4", "handover_method = \"imex\"",
                                 "slow_step = 5.0", "slow_table = \"ARKODE_MIS_KW3\"", "freeze_speed = 1e-7",
                                 "stability_bound = true"}) {
    const std::string key = key_text;
    const std::string name = "integrator." + key.substr(0, key.find(' '));
    try {
      scene(key + "\n");
      BOOST_ERROR("auto with " << key << " was accepted");
    } catch (const dem::ConfigError& e) {
      BOOST_TEST(std::string(e.what()).find("'" + name + "'") != std::string::npos, e.what());
    }
  }
  // a short run of the default scene: the record names the rule, the stats the method
  TempDir dir;
  const std::string out = dir.file("auto.h5");
  const robust::Result r = demark("run --quiet --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=50 "
                                  "--set 'run.output=\"" + out + "\"'");
  BOOST_REQUIRE(r.status == 0);
  dem::StateFileMeta meta;
  dem::read_state_file(out, &meta);
  BOOST_TEST(meta.stats.integrator.rfind("erk:ARKODE_BOGACKI_SHAMPINE_4_2_3", 0) == 0u, meta.stats.integrator);
}
