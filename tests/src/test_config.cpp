// test_config.cpp — src/config.cpp: TOML → SceneConfig (defaults, types, ranges, unknown keys, syntax errors),
// command-line overrides, the default scene text, and the derived plate end time of SPEC P1.
#define BOOST_TEST_MODULE test_config
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "config.hpp"
#include "errors.hpp"

namespace tt = boost::test_tools;
using dem::ConfigError;
using dem::SceneConfig;

namespace {

/// every field of a SceneConfig as "dotted.key = value" lines (exact: 17 significant digits)
std::string describe(const SceneConfig& c) {
  std::ostringstream os;
  os.precision(17);
  const dem::PhysicsParams& p = c.physics;
  os << "physics.dim = " << p.dim << "\nscene.box_length = " << p.box_length << "\nbed.source = " << c.bed.source
     << "\nbed.n_grains = " << c.bed.n_grains << "\nbed.seed = " << c.bed.seed
     << "\nbed.lattice_factor = " << c.bed.lattice_factor << "\nbed.sites_x = " << c.bed.sites_x
     << "\ngrains.size_ratio = " << p.grains.size_ratio << "\ngrains.gravity = " << p.grains.gravity
     << "\ncontact.stiffness = " << p.contact.stiffness
     << "\ncontact.tangential_stiffness = " << p.contact.tangential_stiffness
     << "\ncontact.restitution_coefficient = " << p.contact.restitution_coefficient
     << "\ncontact.restitution = " << static_cast<int>(p.contact.restitution)
     << "\ncontact.friction = " << p.contact.friction << "\ncontact.wall_friction = " << p.contact.wall_friction
     << "\ncontact.rolling_term = " << static_cast<int>(p.contact.rolling_term)
     << "\ncontact.fixed_real_mass = " << p.contact.fixed_real_mass << "\nfluid.viscosity = " << p.fluid.viscosity
     << "\nfluid.shields = " << p.fluid.shields << "\nfluid.flow_angle_deg = " << p.fluid.flow_angle_deg
     << "\nfluid.b = " << p.fluid.b << "\nfluid.phi_m_2d = " << p.fluid.phi_m_2d
     << "\nfluid.phi_t_3d = " << p.fluid.phi_t_3d << "\nfluid.phi_m_3d = " << p.fluid.phi_m_3d
     << "\nfluid.clamp_3d = " << p.fluid.clamp_3d << "\nplate.vibrate = " << p.plate.vibrate
     << "\nplate.amplitude = " << p.plate.amplitude << "\nplate.frequency = " << p.plate.frequency
     << "\nplate.duration = " << p.plate.duration << "\nplate.vibration_end = " << p.plate.vibration_end;
  const dem::IntegratorSettings& in = c.integrator;
  os << "\nintegrator.method = " << dem::method_name(in.method) << "\nintegrator.dt = " << in.dt << "\nintegrator.table = " << in.table
     << "\nintegrator.rtol = " << in.rtol << "\nintegrator.atol_x = " << in.atol_x
     << "\nintegrator.atol_v = " << in.atol_v << "\nintegrator.atol_w = " << in.atol_w
     << "\nintegrator.atol_xi = " << in.atol_xi << "\nintegrator.h_init = " << in.h_init
     << "\nintegrator.h_max = " << in.h_max << "\nintegrator.max_steps = " << in.max_steps
     << "\nintegrator.fixed_step = " << in.fixed_step << "\nintegrator.root_events = " << in.root_events
     << "\nintegrator.linear_solver = " << dem::linear_solver_name(in.linear_solver) << "\nintegrator.implicit_terms = " << in.implicit_terms
     << "\nintegrator.post_step_truncation = " << in.post_step_truncation;
  const dem::RunSettings& r = c.run;
  os << "\nneighbor.skin = " << c.neighbor.skin << "\nneighbor.rebuild_every = " << c.neighbor.rebuild_every
     << "\nrun.t_end = " << r.t_end << "\nrun.stop_at_rest = " << r.stop_at_rest
     << "\nrun.stop_tolerance = " << r.stop_tolerance << "\nrun.check_interval = " << r.check_interval
     << "\nrun.output = " << r.output << "\nrun.checkpoint_interval = " << r.checkpoint_interval
     << "\nrun.progress_interval = " << r.progress_interval << "\nrun.overlap_warn = " << r.overlap_warn
     << "\nrun.overlap_limit = " << r.overlap_limit << "\n";
  return os.str();
}

/// predicate for BOOST_CHECK_EXCEPTION: the message contains every fragment
struct MessageHas {
  std::vector<std::string> fragments;
  template <typename E>
  bool operator()(const E& e) const {
    const std::string what = e.what();
    for (const std::string& f : fragments) {
      if (what.find(f) == std::string::npos) {
        BOOST_TEST_MESSAGE("message '" << what << "' lacks '" << f << "'");
        return false;
      }
    }
    return true;
  }
};

/// parse_config(text) must throw ConfigError "config error in 't.toml': key '<key>' = <value>: ..."
void check_rejects(const std::string& text, const std::string& key, const std::string& value,
                   const std::string& reason = "") {
  BOOST_TEST_CONTEXT("config text: " << text) {
    MessageHas has{{"config error in 't.toml': key '" + key + "' = " + value + ": "}};
    if (!reason.empty()) has.fragments.push_back(reason);
    BOOST_CHECK_EXCEPTION(dem::parse_config(text, "t.toml"), ConfigError, has);
  }
}

SceneConfig parse(const std::string& text) { return dem::parse_config(text, "t.toml"); }

}  // namespace

// ---------------------------------------------------------------------------------------------------------
// defaults

BOOST_AUTO_TEST_CASE(empty_text_keeps_struct_defaults) {
  const SceneConfig c = parse("");
  BOOST_TEST(describe(c) == describe(SceneConfig{}));
  BOOST_TEST(c.text.empty());
  BOOST_TEST(c.integrator.implicit_terms == dem::kDefaultImplicitTerms);
  BOOST_TEST(c.physics.plate.vibration_end == 0.0);  // not vibrating: nothing derived
}

BOOST_AUTO_TEST_CASE(default_config_text_parses_to_the_defaults) {
  const std::string text = dem::default_config_text();
  const SceneConfig c = parse(text);
  BOOST_TEST(describe(c) == describe(SceneConfig{}));
  BOOST_TEST(c.text == text);
  // the README scene as stated
  BOOST_TEST(c.physics.dim == 2);
  BOOST_TEST(c.bed.n_grains == 800);
  BOOST_TEST(c.bed.source == "lattice");
  BOOST_TEST(c.physics.fluid.shields == 0.0);
  BOOST_TEST(!c.physics.plate.vibrate);
  BOOST_TEST(c.integrator.method == dem::IntegratorMethod::Auto);
  BOOST_TEST(c.run.stop_at_rest);
}

BOOST_AUTO_TEST_CASE(values_are_stored) {
  const SceneConfig c = parse(R"(
[scene]
dim = 3
box_length = 15.756
[bed]
source = "data/bed.h5"
n_grains = 801
seed = 9223372036854775807
[contact]
friction = 3          # an integer for a float key
restitution = "exact"
rolling_term = "mean"
fixed_real_mass = true
[fluid]
flow_angle_deg = 90.0 # any angle in 3D
shields = 0.8
[integrator]
method = "imex"
table = "ARK324L2SA_DIRK_4_2_3"
max_steps = 5
linear_solver = "spgmr"
)");
  BOOST_TEST(c.physics.dim == 3);  // physics.dim = scene.dim
  BOOST_TEST(c.physics.box_length == 15.756);
  BOOST_TEST(c.bed.source == "data/bed.h5");
  BOOST_TEST(c.bed.n_grains == 801);  // odd is fine for a state file
  BOOST_TEST(c.bed.seed == 9223372036854775807ull);
  BOOST_TEST(c.physics.contact.friction == 3.0);
  BOOST_TEST((c.physics.contact.restitution == dem::Restitution::Exact));
  BOOST_TEST((c.physics.contact.rolling_term == dem::RollingTerm::Mean));
  BOOST_TEST(c.physics.contact.fixed_real_mass);
  BOOST_TEST(c.physics.fluid.flow_angle_deg == 90.0);
  BOOST_TEST(c.physics.fluid.shields == 0.8);
  BOOST_TEST(c.integrator.method == dem::IntegratorMethod::Imex);
  BOOST_TEST(c.integrator.table == "ARK324L2SA_DIRK_4_2_3");
  BOOST_TEST(c.integrator.max_steps == 5);
  BOOST_TEST(c.integrator.linear_solver == dem::LinearSolver::Spgmr);
}

// ---------------------------------------------------------------------------------------------------------
// ranges

BOOST_AUTO_TEST_CASE(range_rules_name_key_and_value) {
  // scene
  check_rejects("[scene]\ndim = 4", "scene.dim", "4", "must be 2 or 3");
  check_rejects("[scene]\nbox_length = -1.0", "scene.box_length", "-1.0");
  // 2D: 2·(σ_l + skin) = 2·(1.4 + 0.3) = 3.4
  check_rejects("[scene]\nbox_length = 3.0", "scene.box_length", "3.0", "minimum image");
  // bed
  check_rejects("[bed]\nsource = \"\"", "bed.source", "\"\"");
  check_rejects("[bed]\nn_grains = 0", "bed.n_grains", "0");
  check_rejects("[bed]\nn_grains = 801", "bed.n_grains", "801", "must be even: half small, half large");
  check_rejects("[bed]\nseed = -1", "bed.seed", "-1");
  check_rejects("[bed]\nlattice_factor = 0.99", "bed.lattice_factor", "0.99");
  check_rejects("[bed]\nsites_x = -1", "bed.sites_x", "-1");
  // grains
  check_rejects("[grains]\nsize_ratio = 0.5", "grains.size_ratio", "0.5");
  check_rejects("[grains]\ngravity = -1e-4", "grains.gravity", "-0.0001");
  // contact
  check_rejects("[contact]\nstiffness = 0", "contact.stiffness", "0", "must be > 0");
  check_rejects("[contact]\ntangential_stiffness = -0.5", "contact.tangential_stiffness", "-0.5");
  check_rejects("[contact]\nrestitution_coefficient = 0.0", "contact.restitution_coefficient", "0.0",
                "(0, 1]");
  check_rejects("[contact]\nrestitution_coefficient = 1.5", "contact.restitution_coefficient", "1.5");
  check_rejects("[contact]\nrestitution = \"approx\"", "contact.restitution", "\"approx\"", "paper, exact");
  check_rejects("[contact]\nfriction = -1", "contact.friction", "-1", "must be >= 0");
  check_rejects("[contact]\nfriction = inf", "contact.friction", "inf", "finite");
  check_rejects("[contact]\nwall_friction = nan", "contact.wall_friction", "nan", "finite");
  check_rejects("[contact]\nrolling_term = \"median\"", "contact.rolling_term", "\"median\"");
  // fluid
  check_rejects("[fluid]\nviscosity = -0.1", "fluid.viscosity", "-0.1");
  check_rejects("[fluid]\nshields = -1", "fluid.shields", "-1");
  check_rejects("[fluid]\nviscosity = 0\nshields = 0.5", "fluid.shields", "0.5", "flow needs viscosity > 0");
  check_rejects("[fluid]\nflow_angle_deg = 90", "fluid.flow_angle_deg", "90", "0 or 180");
  check_rejects("[scene]\ndim = 3\n[fluid]\nflow_angle_deg = -inf", "fluid.flow_angle_deg", "-inf");
  check_rejects("[fluid]\nb = 0", "fluid.b", "0");
  // freezing: ARKODE only, and a hand-over thaws the bed before it is judged at rest
  check_rejects("[integrator]\nmethod = \"verlet\"\nfreeze_speed = 1e-6", "integrator.freeze_speed", "1e-6",
                "Verlet integrates every grain");
  check_rejects("[integrator]\nmethod = \"erk\"\nfreeze_speed = 1e-6", "integrator.freeze_speed", "1e-6",
                "needs integrator.handover_method");
  check_rejects("[integrator]\nfreeze_speed = -1e-6", "integrator.freeze_speed", "-1e-6");
  check_rejects("[fluid]\nphi_m_2d = 1.0", "fluid.phi_m_2d", "1.0", "(0, 1)");
  check_rejects("[fluid]\nphi_t_3d = 0.0", "fluid.phi_t_3d", "0.0");
  check_rejects("[fluid]\nphi_m_3d = 1.2", "fluid.phi_m_3d", "1.2");
  check_rejects("[fluid]\nphi_t_3d = 0.6", "fluid.phi_t_3d", "0.6", "fluid.phi_m_3d = 0.5");
  check_rejects("[fluid]\nphi_m_3d = 0.3", "fluid.phi_m_3d", "0.3", "fluid.phi_t_3d = 0.38");
  // plate
  check_rejects("[plate]\namplitude = -1", "plate.amplitude", "-1");
  check_rejects("[plate]\nfrequency = 0.0", "plate.frequency", "0.0");
  check_rejects("[plate]\nduration = -5", "plate.duration", "-5");
  check_rejects("[plate]\nvibration_end = -1.5", "plate.vibration_end", "-1.5");
  // integrator
  check_rejects("[integrator]\nmethod = \"rk4\"", "integrator.method", "\"rk4\"",
                "verlet, verlet_continuous, erk, imex, dirk");
  check_rejects("[integrator]\ndt = -0.1", "integrator.dt", "-0.1");
  check_rejects("[integrator]\nrtol = 0", "integrator.rtol", "0");
  check_rejects("[integrator]\natol_x = 0", "integrator.atol_x", "0");
  check_rejects("[integrator]\natol_v = -1e-10", "integrator.atol_v", "-1e-10");
  check_rejects("[integrator]\natol_w = 0.0", "integrator.atol_w", "0.0");
  check_rejects("[integrator]\natol_xi = 0", "integrator.atol_xi", "0");
  check_rejects("[integrator]\nh_init = -1", "integrator.h_init", "-1");
  check_rejects("[integrator]\nh_max = -1", "integrator.h_max", "-1");
  check_rejects("[integrator]\nmax_steps = 0", "integrator.max_steps", "0", ">= 1");
  check_rejects("[integrator]\nlinear_solver = \"lu\"", "integrator.linear_solver", "\"lu\"");
  check_rejects("[integrator]\nimplicit_terms = [\"kinematics\", \"spring\"]", "integrator.implicit_terms",
                "[\"kinematics\", \"spring\"]", "unknown term \"spring\"");
  check_rejects("[integrator]\nimplicit_terms = [\"gravity\", \"gravity\"]", "integrator.implicit_terms",
                "[\"gravity\", \"gravity\"]", "twice");
  // neighbor
  check_rejects("[neighbor]\nskin = 0", "neighbor.skin", "0");
  check_rejects("[neighbor]\nrebuild_every = -1", "neighbor.rebuild_every", "-1");
  // run
  check_rejects("[run]\nt_end = 0", "run.t_end", "0");
  check_rejects("[run]\nt_end = inf", "run.t_end", "inf");
  check_rejects("[run]\nstop_tolerance = 0", "run.stop_tolerance", "0");
  check_rejects("[run]\ncheck_interval = -10", "run.check_interval", "-10");
  check_rejects("[run]\noutput = \"\"", "run.output", "\"\"");
  check_rejects("[run]\ncheckpoint_interval = -1", "run.checkpoint_interval", "-1");
  check_rejects("[run]\nprogress_interval = -1", "run.progress_interval", "-1");
  check_rejects("[run]\noverlap_warn = 0", "run.overlap_warn", "0");
  check_rejects("[run]\noverlap_limit = -0.5", "run.overlap_limit", "-0.5");
}

BOOST_AUTO_TEST_CASE(range_boundaries_accepted) {
  // the edges that are allowed
  BOOST_CHECK_NO_THROW(parse("[scene]\nbox_length = 3.5"));  // > 3.4 in 2D
  BOOST_CHECK_NO_THROW(parse("[bed]\nlattice_factor = 1\nseed = 0\nsites_x = 0"));
  BOOST_CHECK_NO_THROW(parse("[grains]\nsize_ratio = 1\ngravity = 0"));
  BOOST_CHECK_NO_THROW(parse("[contact]\nrestitution_coefficient = 1\nfriction = 0\nwall_friction = -5"));
  BOOST_CHECK_NO_THROW(parse("[fluid]\nviscosity = 0\nflow_angle_deg = 180"));
  BOOST_CHECK_NO_THROW(parse("[plate]\namplitude = 0\nduration = 0"));
  BOOST_CHECK_NO_THROW(parse("[integrator]\nimplicit_terms = []"));
  BOOST_CHECK_NO_THROW(parse("[bed]\nsource = \"bed.h5\"\nn_grains = 1"));
}

// ---------------------------------------------------------------------------------------------------------
// types, unknown keys, syntax

BOOST_AUTO_TEST_CASE(wrong_types) {
  check_rejects("[contact]\nfriction = \"high\"", "contact.friction", "\"high\"", "must be a number");
  check_rejects("[bed]\nn_grains = 800.0", "bed.n_grains", "800.0", "must be an integer");
  check_rejects("[bed]\nn_grains = 4294967296", "bed.n_grains", "4294967296", "out of range");
  check_rejects("[plate]\nvibrate = 1", "plate.vibrate", "1", "must be true or false");
  check_rejects("[run]\noutput = 5", "run.output", "5", "must be a string");
  check_rejects("[integrator]\nimplicit_terms = \"gravity\"", "integrator.implicit_terms", "\"gravity\"",
                "array of strings");
  check_rejects("[integrator]\nimplicit_terms = [1]", "integrator.implicit_terms", "[1]", "array of strings");
  check_rejects("contact = 1", "contact", "1", "must be a table");
  check_rejects("[run]\nt_end = 1979-05-27", "run.t_end", "1979-05-27", "must be a number");
}

BOOST_AUTO_TEST_CASE(unknown_keys_and_tables) {
  BOOST_CHECK_EXCEPTION(dem::parse_config("[contact]\nfrction = 0.3\n", "scene.toml"), ConfigError,
                        [](const ConfigError& e) {
                          return std::string(e.what()) == "config error in 'scene.toml': unknown key 'contact.frction'; "
                                                          "did you mean 'contact.friction'?";
                        });
  BOOST_CHECK_EXCEPTION(parse("[fluids]\nviscosity = 0.1\n"), ConfigError,
                        (MessageHas{{"config error in 't.toml': ", "unknown table 'fluids'"}}));
  BOOST_CHECK_EXCEPTION(parse("dim = 2\n"), ConfigError, (MessageHas{{"unknown key 'dim'"}}));
  BOOST_CHECK_EXCEPTION(parse("[contact.extra]\nx = 1\n"), ConfigError, (MessageHas{{"unknown key 'contact.extra'"}}));
  BOOST_CHECK_EXCEPTION(parse("run.outptu = \"x\"\n"), ConfigError, (MessageHas{{"unknown key 'run.outptu'"}}));
}

BOOST_AUTO_TEST_CASE(syntax_error_reports_line_and_column) {
  BOOST_CHECK_EXCEPTION(parse("[scene]\ndim = 2\nbox_length = = 1\n"), ConfigError,
                        (MessageHas{{"config error in 't.toml': TOML syntax error at line 3, column "}}));
  BOOST_CHECK_EXCEPTION(parse("[contact]\nfriction = 1\nfriction = 2\n"), ConfigError,
                        (MessageHas{{"TOML syntax error at line 3"}}));
}

// ---------------------------------------------------------------------------------------------------------
// implicit terms, derived values, files

BOOST_AUTO_TEST_CASE(implicit_terms_to_mask) {
  BOOST_TEST(parse("[integrator]\nimplicit_terms = [\"gravity\", \"fluid_forcing\"]").integrator.implicit_terms ==
             (dem::kTermGravity | dem::kTermFluidForcing));
  BOOST_TEST(parse("[integrator]\nimplicit_terms = []").integrator.implicit_terms == 0u);
  BOOST_TEST(parse("[integrator]\nimplicit_terms = [\"kinematics\", \"normal_spring\", \"normal_dashpot\", "
                   "\"tangential\", \"gravity\", \"drag_linear\", \"drag_quadratic\", \"fluid_forcing\", "
                   "\"drag_rotational\"]")
                 .integrator.implicit_terms == dem::kTermAll);
  BOOST_TEST(parse("[integrator]\nimplicit_terms = [\"drag_linear\", \"tangential\", \"normal_dashpot\", "
                   "\"normal_spring\", \"kinematics\", \"drag_rotational\"]")
                 .integrator.implicit_terms == dem::kDefaultImplicitTerms);
}

BOOST_AUTO_TEST_CASE(vibration_end_is_derived_p1) {
  // SPEC P1: first (2k+1)π/ω_b ≥ T_b; 319π for T_b = 1000, ω_b = 1. Same formula, so 1 ulp-level tolerance.
  const SceneConfig c = parse("[plate]\nvibrate = true\nduration = 1000\nfrequency = 1\n");
  BOOST_TEST(c.physics.plate.vibration_end == 319.0 * M_PI, tt::tolerance(1e-14));
  BOOST_TEST(c.physics.plate.vibration_end >= 1000.0);
  // an explicit end is kept; a static plate derives nothing
  BOOST_TEST(parse("[plate]\nvibrate = true\nvibration_end = 500.0").physics.plate.vibration_end == 500.0);
  BOOST_TEST(parse("[plate]\nvibrate = false\nduration = 1000").physics.plate.vibration_end == 0.0);
}

BOOST_AUTO_TEST_CASE(load_config_reads_file_and_names_it) {
  const std::string missing = "/nonexistent/dir/scene_missing.toml";
  BOOST_CHECK_EXCEPTION(dem::load_config(missing), dem::FileError,
                        (MessageHas{{"cannot read config file '" + missing + "'"}}));

  const std::string path = "/tmp/test_config_" + std::to_string(::getpid()) + ".toml";
  {
    std::ofstream out(path);
    out << "[contact]\nfriction = 0.3\n";
  }
  const SceneConfig c = dem::load_config(path);
  BOOST_TEST(c.physics.contact.friction == 0.3);
  BOOST_TEST(c.text == "[contact]\nfriction = 0.3\n");
  {
    std::ofstream out(path);
    out << "[contact]\nfriction = -0.3\n";
  }
  BOOST_CHECK_EXCEPTION(dem::load_config(path), ConfigError,
                        (MessageHas{{"config error in '" + path + "': key 'contact.friction' = -0.3"}}));
  std::remove(path.c_str());
}

// ---------------------------------------------------------------------------------------------------------
// overrides

BOOST_AUTO_TEST_CASE(overrides_set_values) {
  const std::string text = dem::apply_overrides(
      "", {"contact.friction=0.3", "plate.vibrate=true", "run.output=\"x.h5\"", "integrator.method=erk",
           "bed.n_grains = 400", " fluid.viscosity = 2 ", "integrator.implicit_terms=[\"gravity\"]"});
  const SceneConfig c = parse(text);
  BOOST_TEST(c.physics.contact.friction == 0.3);  // number
  BOOST_TEST(c.physics.plate.vibrate);           // bool
  BOOST_TEST(c.run.output == "x.h5");            // quoted string
  BOOST_TEST(c.integrator.method == dem::IntegratorMethod::Erk);  // bare string
  BOOST_TEST(c.bed.n_grains == 400);             // integer, spaces around '='
  BOOST_TEST(c.physics.fluid.viscosity == 2.0);  // integer for a float key
  BOOST_TEST(c.integrator.implicit_terms == dem::kTermGravity);
  BOOST_TEST(c.text == text);
}

BOOST_AUTO_TEST_CASE(overrides_replace_and_create) {
  const std::string base = "[contact]\nfriction = 1.0\nstiffness = 2.0\n";
  const SceneConfig c = parse(dem::apply_overrides(base, {"contact.friction=0.03", "fluid.shields=0.5"}));
  BOOST_TEST(c.physics.contact.friction == 0.03);   // replaced
  BOOST_TEST(c.physics.contact.stiffness == 2.0);   // untouched neighbour
  BOOST_TEST(c.physics.fluid.shields == 0.5);       // new table [fluid]
  // later assignments win
  BOOST_TEST(parse(dem::apply_overrides(base, {"contact.friction=3", "contact.friction=10"})).physics.contact.friction ==
             10.0);
  // a string key takes the bare text even if it reads as another TOML value
  BOOST_TEST(parse(dem::apply_overrides("", {"run.output=inf"})).run.output == "inf");
  // floats are written back in their shortest round-trip form
  BOOST_TEST(dem::apply_overrides("", {"contact.friction=0.1"}).find("friction = 0.1\n") != std::string::npos);
  // odd content still serialises to valid TOML (here caught as unknown keys, not syntax errors)
  BOOST_CHECK_EXCEPTION(parse(dem::apply_overrides("[run]\n\"odd key\" = 1979-05-27\n", {"run.t_end=5"})),
                        ConfigError, (MessageHas{{"unknown key 'run.odd key'"}}));
  BOOST_CHECK_EXCEPTION(parse(dem::apply_overrides("[[x]]\na = 1\n", {"run.output=\"a\\\"b\""})), ConfigError,
                        (MessageHas{{"unknown key 'x'"}}));
  BOOST_TEST(parse(dem::apply_overrides("", {"run.output=\"a\\\"b\\u007f\""})).run.output == "a\"b\x7f");
  // no overrides: the text (with its comments) is returned verbatim
  BOOST_TEST(dem::apply_overrides(dem::default_config_text(), {}) == dem::default_config_text());
}

BOOST_AUTO_TEST_CASE(overrides_round_trip_the_default_scene_exactly) {
  // serialising back must not lose digits (K_t = 1/3, 319π)
  const std::string text =
      dem::apply_overrides(dem::default_config_text(), {"contact.friction=0.3", "plate.vibration_end=1002.1680564561578"});
  SceneConfig expected = parse(dem::default_config_text());
  expected.physics.contact.friction = 0.3;
  expected.physics.plate.vibration_end = 1002.1680564561578;
  BOOST_TEST(describe(parse(text)) == describe(expected));
}

BOOST_AUTO_TEST_CASE(malformed_overrides) {
  BOOST_CHECK_EXCEPTION(dem::apply_overrides("", {"contact.friction"}), ConfigError,
                        (MessageHas{{"malformed override 'contact.friction'"}}));
  BOOST_CHECK_EXCEPTION(dem::apply_overrides("", {"=3"}), ConfigError, (MessageHas{{"malformed override '=3'", "empty key"}}));
  BOOST_CHECK_EXCEPTION(dem::apply_overrides("", {"contact..friction=1"}), ConfigError,
                        (MessageHas{{"malformed override 'contact..friction=1'"}}));
  BOOST_CHECK_EXCEPTION(dem::apply_overrides("[contact]\nfriction = 1\n", {"contact.friction.x=1"}), ConfigError,
                        (MessageHas{{"malformed override 'contact.friction.x=1'", "'contact.friction' is not a table"}}));
  // an unknown key is refused by apply_overrides, which names the override and the key meant
  BOOST_CHECK_EXCEPTION(dem::apply_overrides("", {"contact.frction=0.3"}), ConfigError,
                        (MessageHas{{"config error in '--set contact.frction=0.3'", "unknown key 'contact.frction'",
                                     "did you mean 'contact.friction'?"}}));
  // a syntax error in the base text
  BOOST_CHECK_EXCEPTION(dem::apply_overrides("a = = 1", {"contact.friction=1"}), ConfigError,
                        (MessageHas{{"TOML syntax error at line 1"}}));
}

// docs/config-keys.md holds the key table that `demark keys` generates from the schema (so it documents every key
// exactly once, with its default, unit and range), and `demark default-config` shows every key.
namespace {
/// The first markdown table of docs/config-keys.md: its lines, each with its newline.
std::string key_table_of_docs() {
  std::ifstream in(std::string(DEM_TEST_DATA_DIR) + "/../docs/config-keys.md");
  BOOST_REQUIRE_MESSAGE(in, "docs/config-keys.md is missing");
  std::string table, line;
  bool in_table = false;
  while (std::getline(in, line)) {
    if (line.rfind("|", 0) == 0) in_table = true;
    else if (in_table) break;
    if (in_table) table += line + "\n";
  }
  return table;
}
}  // namespace

BOOST_AUTO_TEST_CASE(docs_key_table_is_generated_from_the_key_table) {
  BOOST_TEST(key_table_of_docs() == dem::config_keys_markdown(),
             "docs/config-keys.md key table is out of date: replace it with the output of `demark keys`");
}

// The docs key table documents every key of the schema exactly once, and nothing else, and
// `demark default-config` shows every key: a key added in one place fails here until the others have it.
BOOST_AUTO_TEST_CASE(docs_and_default_config_list_every_key) {
  std::vector<std::string> documented;
  std::istringstream table(key_table_of_docs());
  std::string line;
  while (std::getline(table, line))
    if (line.rfind("| `", 0) == 0) documented.push_back(line.substr(3, line.find('`', 3) - 3));
  const std::vector<std::string> keys = dem::config_keys();
  BOOST_TEST(documented.size() == keys.size());
  const std::string shown = dem::default_config_text();
  for (const std::string& key : keys) {
    BOOST_TEST(std::count(documented.begin(), documented.end(), key) == 1, key << " in the docs/config-keys.md key table");
    BOOST_TEST(dem::config_sets(shown, key), key << " in demark default-config");
  }
  for (const std::string& d : documented)
    BOOST_TEST(std::count(keys.begin(), keys.end(), d) == 1, d << " (docs/config-keys.md) is a config key");
}
