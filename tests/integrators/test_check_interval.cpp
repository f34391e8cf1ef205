#define BOOST_TEST_MODULE check_interval
#include <boost/test/unit_test.hpp>

// SPEC §8.0 [C, decided]: a check never ends a step. An integrator driven by advance_past(t_check, t_stop)
// takes exactly the steps it takes in one advance_to(t_stop), wherever the checks fall: the same accepted
// steps, bitwise the same state. Checked on the 50-grain 2D and 3D piles (contacts forming and ending,
// rebuilds, E14 resets) with Verlet (both variants), ERK and IMEX, and through the `demark run` loop.

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "cli_support.hpp"
#include "state_file.hpp"
#include "test_support.hpp"

using namespace dem;
using namespace dem::test;
namespace fs = std::filesystem;

namespace {

/// The state and step count after reaching t_end with checks every dt_check (0: one advance_to(t_end)).
struct Outcome {
  std::vector<double> y;
  double t = 0, steps = 0;
};

Outcome run_with_checks(int dim, const IntegratorSettings& s, double t_end, double dt_check) {
  Run r = make_run(pile_physics(dim), pile(dim, 11u), s);
  if (dt_check == 0) {
    r.integrator->advance_to(t_end);
  } else {
    for (int k = 1; r.integrator->time() < t_end; ++k) {
      const double t_check = std::min(t_end, k * dt_check);
      if (t_check > r.integrator->time()) r.integrator->advance_past(t_check, t_end);
    }
  }
  return {r.integrator->state(), r.integrator->time(), r.integrator->stats().get("steps")};
}

void check_independent(int dim, const IntegratorSettings& s, double t_end) {
  const Outcome one = run_with_checks(dim, s, t_end, 0.0);
  BOOST_TEST_MESSAGE("  " << dim << "D " << dem::method_name(s.method) << ": " << one.steps << " steps to t = " << t_end);
  BOOST_TEST(one.steps > 10);
  for (double dt_check : {10.0, 3.7, 0.01}) {
    const Outcome checked = run_with_checks(dim, s, t_end, dt_check);
    BOOST_TEST(checked.t == t_end);
    BOOST_TEST(checked.steps == one.steps, dim << "D " << dem::method_name(s.method) << ", checks every " << dt_check);
    BOOST_TEST(checked.y == one.y, dim << "D " << dem::method_name(s.method) << ", checks every " << dt_check << ": bitwise state");
  }
}

IntegratorSettings adaptive(const char* method) {
  IntegratorSettings s;
  s.method = dem::method_named(method);
  s.rtol = 1e-5;
  return s;
}


}  // namespace

BOOST_AUTO_TEST_CASE(verlet_steps_do_not_depend_on_checks) {
  for (int dim : {2, 3})
    for (bool discrete : {true, false}) check_independent(dim, verlet(0.0444, discrete), 60.0);
}

BOOST_AUTO_TEST_CASE(adaptive_steps_do_not_depend_on_checks) {
  for (int dim : {2, 3}) {
    check_independent(dim, adaptive("erk"), 30.0);
    check_independent(dim, adaptive("imex"), 30.0);
  }
}

// The run loop of `demark run`: run.check_interval changes when S is tested, not the trajectory. 40 grains
// falling from the lattice (with the default velocity noise) to t = 150, Verlet and IMEX; 0.01 is shorter than
// Verlet's step t_c/50 = 0.044 (one step then passes several check times).
BOOST_AUTO_TEST_CASE(run_loop_output_does_not_depend_on_check_interval) {
  const fs::path dir = fs::temp_directory_path() / ("demark_test_check_interval_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const char* method : {"verlet", "imex"}) {
    std::vector<Bed> beds;
    std::vector<double> steps;
    for (const char* interval : {"10", "2.5", "37", "0.01"}) {
      const std::string out = (dir / (std::string(method) + "_" + interval + ".h5")).string();
      const std::string args = std::string("run --set bed.n_grains=40 --set bed.sites_x=10") +
                               " --set integrator.method=" + method + " --set run.t_end=150" +
                               " --set run.stop_at_rest=false --set run.check_interval=" + interval +
                               " --set 'run.output=\"" + out + "\"' --quiet";
      BOOST_REQUIRE_EQUAL(robust::demark(args).status, 0);
      StateFileMeta meta;
      beds.push_back(read_state_file(out, &meta));
      steps.push_back(meta.stats.get("steps"));
    }
    for (std::size_t k = 1; k < beds.size(); ++k) {
      BOOST_TEST(beds[k].time == 150.0);
      BOOST_TEST(steps[k] == steps[0], method);
      BOOST_TEST((beds[k].x == beds[0].x), method);  // bitwise
      BOOST_TEST((beds[k].v == beds[0].v), method);
      BOOST_TEST((beds[k].w == beds[0].w), method);
    }
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
}
