// test_sweep.cpp — `demark sweep`: a tiny ensemble (two 2D beds of 100 grains, shortened times) run as separate
// chain processes, skipped when done, extended by an axis value (only the new job runs, resuming from where it
// was stopped), the same sweep run by Snakemake with identical tables, and a failed job that does not stop the
// others.
#define BOOST_TEST_MODULE test_sweep
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "cli_support.hpp"

namespace {

namespace fs = std::filesystem;
using robust::demark;
using robust::TempDir;

/// The sweep file: `axes` is the [sweep.axes] body; `phases` the chain's phases after the control bed.
std::string sweep_file(const std::string& axes, const std::string& phases) {
  return "[bed]\nn_grains = 100\nsites_x = 25\n[plate]\nduration = 20.0\namplitude = 0.01\n"
         "[protocol]\nrest_cap = 2000.0\nflow_duration = 100.0\nwindow = 100.0\ntheta_c = 0.5\n"
         "[run]\ncheckpoint_interval = 0.0\nprogress_interval = 1000.0\n"
         "[sweep]\ndirectory = \"runs\"\nprocesses = 2\n[sweep.axes]\n" + axes +
         "\n[chain]\ninput = \"lattice\"\n[[chain.phase]]\nkind = \"vibrate\"\n[[chain.phase]]\nkind = \"settle\"\n"
         "[[chain.phase]]\nkind = \"fix-base\"\n[[chain.phase]]\nkind = \"surface\"\n" + phases;
}

const std::string kPhases =
    "[[chain.phase]]\nkind = \"flow\"\nname = \"flow_control\"\n"
    "[[chain.phase]]\nkind = \"condition\"\ninput = \"surface\"\n"
    "[[chain.phase]]\nkind = \"flow\"\nname = \"flow_0\"\nreference = \"flow_control\"\n"
    "[[chain.phase]]\nkind = \"compaction\"\ninput = \"condition\"\nreference = \"surface\"\n";

/// A CSV file (no quoted commas in these tables) as rows of fields, the header first.
std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(robust::read_text(path));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> fields;
    std::istringstream l(line);
    for (std::string f; std::getline(l, f, ',');) fields.push_back(f);
    if (!line.empty() && line.back() == ',') fields.emplace_back();
    rows.push_back(fields);
  }
  return rows;
}

std::string field(const std::vector<std::vector<std::string>>& t, std::size_t row, const std::string& column) {
  for (std::size_t c = 0; c < t.front().size(); ++c)
    if (t.front()[c] == column) return c < t[row].size() ? t[row][c] : "";
  BOOST_FAIL("no column " << column);
  return "";
}

double number(const std::vector<std::vector<std::string>>& t, std::size_t row, const std::string& column) {
  return std::strtod(field(t, row, column).c_str(), nullptr);
}

/// A numeric column of the sweep's tables.h5 (group `table`, `means` or `wall`).
std::vector<double> h5_column(const std::string& path, const std::string& dataset) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  BOOST_TEST_REQUIRE(f >= 0, path);
  const hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
  std::vector<double> x;
  if (d >= 0) {
    const hid_t space = H5Dget_space(d);
    x.resize(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)));
    if (H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, x.data()) < 0) x.clear();
    H5Sclose(space);
    H5Dclose(d);
  }
  H5Fclose(f);
  BOOST_TEST_REQUIRE(!x.empty(), dataset);
  return x;
}

int shell(const std::string& cmd) {
  const int raw = std::system(cmd.c_str());
  return raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

}  // namespace

BOOST_AUTO_TEST_CASE(a_sweep_runs_skips_extends_and_matches_snakemake) {
  TempDir tmp;
  fs::create_directories(tmp.file("a"));
  fs::create_directories(tmp.file("b"));
  const std::string text = sweep_file("bed.seed = [1, 2]\n", kPhases);
  robust::write_text(tmp.file("a/sweep.toml"), text);
  robust::write_text(tmp.file("b/sweep.toml"), text);
  const std::string a = "'" + tmp.file("a/sweep.toml") + "'";

  const robust::Result run = demark("sweep " + a);
  BOOST_TEST_REQUIRE(run.status == 0, run.err);
  BOOST_TEST(run.err.find("2 jobs (0 done before), 2 to run, 2 at a time") != std::string::npos, run.err);
  BOOST_TEST(run.err.find("2/2 done, 0 running, 0 failed") != std::string::npos, run.err);
  const auto manifest = read_csv(tmp.file("a/runs/manifest.csv"));
  BOOST_TEST_REQUIRE(manifest.size() == 3u);
  BOOST_TEST(field(manifest, 1, "bed.seed") == "1");
  BOOST_TEST(field(manifest, 2, "bed.seed") == "2");
  const auto table = read_csv(tmp.file("a/runs/table.csv"));
  BOOST_TEST_REQUIRE(table.size() == 3u);
  for (std::size_t r = 1; r <= 2; ++r) {
    BOOST_TEST(field(table, r, "job") == field(manifest, r, "job"));
    BOOST_TEST(field(table, r, "state") == "done");
    BOOST_TEST(fs::exists(field(manifest, r, "directory") + "/08_compaction.h5"));
    BOOST_TEST(number(table, r, "flow_0.theta") == 0.4, boost::test_tools::tolerance(1e-12));  // 0.8 Θ_c
    BOOST_TEST(std::isfinite(number(table, r, "flow_0.u_g_star")));
    BOOST_TEST(std::isfinite(number(table, r, "compaction.delta_phi")));
    BOOST_TEST(number(table, r, "flow_0.u_g_mean_over_v_f0") ==
                   number(table, r, "flow_0.u_g_mean") / number(table, r, "flow_0.v_f0"),
               boost::test_tools::tolerance(1e-12));
  }
  BOOST_TEST(field(table, 1, "surface.bed_height") != field(table, 2, "surface.bed_height"));  // two beds
  // the ensemble: one group (the seed is the only axis), its mean and standard error
  const auto means = read_csv(tmp.file("a/runs/means.csv"));
  BOOST_TEST_REQUIRE(means.size() == 2u);
  BOOST_TEST(field(means, 1, "n_jobs") == "2");
  const double u1 = number(table, 1, "flow_0.u_g_mean"), u2 = number(table, 2, "flow_0.u_g_mean");
  BOOST_TEST(number(means, 1, "flow_0.u_g_mean.mean") == (u1 + u2) / 2, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(number(means, 1, "flow_0.u_g_mean.sem") == std::abs(u1 - u2) / 2, boost::test_tools::tolerance(1e-9));
  const auto wall = read_csv(tmp.file("a/runs/wall.csv"));
  BOOST_TEST_REQUIRE(wall.size() == 3u);
  BOOST_TEST(number(wall, 1, "total_wall_s") > 0.0);
  BOOST_TEST(robust::read_text(tmp.file("a/runs/table.csv")).find("wall_s") == std::string::npos);
  // tables.h5 holds the same numbers
  const std::string h5 = tmp.file("a/runs/tables.h5");
  const std::vector<double> u = h5_column(h5, "table/flow_0.u_g_mean");
  BOOST_TEST_REQUIRE(u.size() == 2u);
  BOOST_TEST(u[0] == number(table, 1, "flow_0.u_g_mean"));
  BOOST_TEST(u[1] == number(table, 2, "flow_0.u_g_mean"));
  BOOST_TEST(h5_column(h5, "means/flow_0.u_g_mean.mean")[0] == number(means, 1, "flow_0.u_g_mean.mean"));
  BOOST_TEST(h5_column(h5, "wall/total_wall_s")[0] == number(wall, 1, "total_wall_s"));

  // done jobs are skipped
  const auto written = fs::last_write_time(field(manifest, 1, "directory") + "/02_settle.h5");
  const robust::Result again = demark("sweep " + a);
  BOOST_TEST_REQUIRE(again.status == 0, again.err);
  BOOST_TEST(again.err.find("2 jobs (2 done before), 0 to run") != std::string::npos, again.err);
  BOOST_TEST((fs::last_write_time(field(manifest, 1, "directory") + "/02_settle.h5") == written));
  const robust::Result status = demark("sweep " + a + " --status");
  BOOST_TEST(status.status == 0);
  BOOST_TEST(status.out.find("2 jobs: 2 done") != std::string::npos, status.out);

  // the same sweep through Snakemake: the same jobs (directories keyed by their configuration), the same tables
  const robust::Result wf = demark("sweep '" + tmp.file("b/sweep.toml") + "' --snakemake '" + tmp.file("b/wf") + "'");
  BOOST_TEST_REQUIRE(wf.status == 0, wf.err);
  BOOST_TEST_REQUIRE(shell("command -v snakemake >/dev/null") == 0, "snakemake is not installed (.ci/setup)");
  const int sm = shell("snakemake -s '" + tmp.file("b/wf/Snakefile") + "' -j 2 --quiet >'" + tmp.file("sm.log") +
                       "' 2>&1");
  BOOST_TEST_REQUIRE(sm == 0, robust::read_text(tmp.file("sm.log")));
  BOOST_TEST(fs::exists(tmp.file("b/runs/wall.csv")));
  BOOST_TEST(robust::read_text(tmp.file("b/runs/table.csv")) == robust::read_text(tmp.file("a/runs/table.csv")));
  BOOST_TEST(robust::read_text(tmp.file("b/runs/means.csv")) == robust::read_text(tmp.file("a/runs/means.csv")));

  // a third seed: only its job runs; stopped by the wall limit first, the sweep resumes it from its checkpoint
  robust::write_text(tmp.file("a/sweep.toml"), sweep_file("bed.seed = [1, 2, 3]\n", kPhases));
  BOOST_TEST_REQUIRE(demark("sweep " + a + " --snakemake '" + tmp.file("a/wf") + "'").status == 0);
  const auto manifest3 = read_csv(tmp.file("a/runs/manifest.csv"));
  BOOST_TEST_REQUIRE(manifest3.size() == 4u);
  BOOST_TEST(field(manifest3, 1, "job") == field(manifest, 1, "job"));
  const std::string job3 = field(manifest3, 3, "directory");
  BOOST_TEST_REQUIRE(shell("cd '" + job3 + "' && '" DEM_BINARY "' chain chain.toml --quiet --set run.wall_limit=1e-9 "
                           ">/dev/null 2>&1") == 3);
  BOOST_TEST(demark("sweep " + a + " --status").out.find("2 done 1 started") != std::string::npos);
  const robust::Result extended = demark("sweep " + a);
  BOOST_TEST_REQUIRE(extended.status == 0, extended.err);
  BOOST_TEST(extended.err.find("3 jobs (2 done before), 1 to run") != std::string::npos, extended.err);
  BOOST_TEST(robust::read_text(job3 + "/stderr.log").find("resuming from") != std::string::npos);
  BOOST_TEST(read_csv(tmp.file("a/runs/table.csv")).size() == 4u);
  BOOST_TEST(field(read_csv(tmp.file("a/runs/means.csv")), 1, "n_jobs") == "3");
}

BOOST_AUTO_TEST_CASE(a_failed_job_is_reported_and_the_others_finish) {
  TempDir tmp;
  // Θ_c = 0 with no theta-c phase: that job's flow phase refuses to run
  robust::write_text(tmp.file("sweep.toml"), sweep_file("protocol.theta_c = [0.5, 0.0]\n",
                                                        "[[chain.phase]]\nkind = \"flow\"\n"));
  const robust::Result r = demark("sweep '" + tmp.file("sweep.toml") + "' -j 1");
  BOOST_TEST(r.status == 4, r.err);
  BOOST_TEST(r.err.find("failed (exit status 1): demark: key 'protocol.theta_c' = 0") != std::string::npos, r.err);
  BOOST_TEST(r.err.find("1 of 2 jobs done, 1 failed") != std::string::npos, r.err);
  const auto manifest = read_csv(tmp.file("runs/manifest.csv"));
  BOOST_TEST_REQUIRE(manifest.size() == 3u);
  BOOST_TEST(fs::exists(field(manifest, 1, "directory") + "/05_flow.h5"));
  const std::string failed = robust::read_text(field(manifest, 2, "directory") + "/failed.txt");
  BOOST_TEST(failed.find("exit status 1") == 0u, failed);
  BOOST_TEST(failed.find("no Θ_c") != std::string::npos, failed);
  const robust::Result status = demark("sweep '" + tmp.file("sweep.toml") + "' --status");
  BOOST_TEST(status.out.find("2 jobs: 1 done 1 failed") != std::string::npos, status.out);
  const auto table = read_csv(tmp.file("runs/table.csv"));
  BOOST_TEST(field(table, 1, "state") == "done");
  BOOST_TEST(field(table, 2, "state") == "failed");
  // bad sweep files are named before anything runs
  robust::write_text(tmp.file("bad.toml"), sweep_file("contact.frixion = [0.3]\n", ""));
  const robust::Result bad = demark("sweep '" + tmp.file("bad.toml") + "'");
  BOOST_TEST(bad.status == 1);
  BOOST_TEST(bad.err.find("sweep.axes.contact.frixion") != std::string::npos, bad.err);
}
