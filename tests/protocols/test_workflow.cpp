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
#include "measures.hpp"
#include "phases.hpp"
#include "run_scene.hpp"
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

// P5 on a bed whose answer is bracketed by hand: a 2D layer of small grains, each in the pocket of two fixed
// grains of a touching row below (β = 30°, F⁰ = m g' tan 30° = 5.77e-5). The flow's drag on a top grain,
// B1 v_f0 f(φ) = 0.8 · 1.875e-4 Θ · f(φ), passes F⁰ near Θ ≈ 0.4 / f(φ): low Θ comes to rest in its pocket, high Θ
// rolls the layer over. So Θ_c lies strictly inside the grid, and every Θ's record agrees with its outcome.
BOOST_AUTO_TEST_CASE(theta_c_of_a_layer_in_pockets) {
  TempDir tmp;
  const int n = 16;
  dem::Bed bed;
  bed.dim = 2;
  const Eigen::Index total = 2 * n;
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
  for (int k = 0; k < n; ++k) {
    bed.grain_id[k] = k, bed.fixed[k] = 1, bed.x.col(k) << k + 0.5, 0.5;                   // the fixed row
    bed.grain_id[n + k] = n + k, bed.x.col(n + k) << k + 1.0, 0.5 + std::sqrt(0.75) - 1e-4;  // in its pocket
  }
  dem::SceneConfig config = dem::parse_config(dem::default_config_text() + "\n", "<test>");
  config = dem::parse_config(dem::apply_overrides(config.text, {"scene.box_length=16.0"}), "<test>");
  dem::StateFileMeta meta;
  meta.config_text = config.text;
  dem::record_parameters(config, &meta);
  dem::write_state_file(tmp.file("layer.h5"), bed, meta);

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

  // across a phase boundary: the chain stopped inside settle resumes there and skips vibrate
  const std::string c = "chain --quiet '" + tmp.file("chain.toml") + "'";
  BOOST_TEST_REQUIRE(demark(c + " --set run.wall_limit=0.05").status == 3);
  BOOST_TEST(std::filesystem::exists(dir + "/01_vibrate.h5"));
  BOOST_TEST(!std::filesystem::exists(dir + "/03_fix-base.h5"));
  const robust::Result resumed = demark(c);
  BOOST_TEST_REQUIRE(resumed.status == 0, resumed.err);
  BOOST_TEST(resumed.out.find("vibrate: done before") != std::string::npos, resumed.out);
  BOOST_TEST(std::filesystem::exists(dir + "/08_compaction.h5"));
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
  const robust::Result kind = demark("phase shake lattice '" + tmp.file("z.h5") + "'");
  BOOST_TEST(kind.status == 1);
  BOOST_TEST(kind.err.find("unknown phase 'shake'") != std::string::npos, kind.err);
}
