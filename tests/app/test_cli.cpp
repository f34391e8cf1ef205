// test_cli.cpp — the `demark` command line (src/app/main.cpp, STYLE §8) run as a child process (DEM_BINARY):
//  - bad input (unknown key, out-of-range value, wrong type, missing config file, inspect of a missing,
//    garbage or truncated state file) gives a one-line error on stderr naming the key and value or the file,
//    and a non-zero exit status;
//  - a failed run leaves a pre-existing output file untouched and writes nothing else;
//  - a tiny good run, inspect and --resume work; --help of every subcommand exits 0.
// Every run sets run.output inside a private temp dir and a short run.t_end, so a check that wrongly passes
// validation cannot write into the working directory or run the 800-grain default scene for long.
#define BOOST_TEST_MODULE test_cli
#include <boost/test/unit_test.hpp>

#include "cli_support.hpp"
#include "config.hpp"
#include "config_schema.hpp"
#include "state_file.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace tt = boost::test_tools;

namespace {

// TempDir, read_text, write_text: shared with the robustness corpus
using robust::TempDir;
using robust::read_text;
using robust::write_text;

using robust::Result;

/// Run `demark ARGS` (shell text), capturing stdout and stderr (cli_support.hpp; outside dir).
Result demark(const TempDir&, const std::string& args) { return robust::demark(args); }

std::size_t count_lines(const std::string& s) { return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')); }

/// A non-zero exit, and stderr is exactly one line that contains every piece of `names`.
void expect_error(const Result& r, const std::vector<std::string>& names, bool one_line = true) {
  BOOST_TEST(r.status != 0);
  BOOST_TEST(r.status != -1);  // exited, not crashed
  BOOST_TEST(!r.err.empty());
  if (one_line) BOOST_TEST(count_lines(r.err) == 1u, "stderr has " << count_lines(r.err) << " lines: " << r.err);
  for (const std::string& n : names) BOOST_TEST(r.err.find(n) != std::string::npos, "'" << n << "' in: " << r.err);
}

/// `--set run.output="<path>"` as shell text (TOML string in single quotes).
std::string output_to(const std::string& path) { return "--set 'run.output=\"" + path + "\"'"; }

/// The tiny good run of the brief: 40 grains, 10 sites per row, to t = 50.
std::string tiny_run(const std::string& output) {
  return "run --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=50 " + output_to(output) + " --quiet";
}

/// The value printed after `label` at the start of a line of inspect's output (e.g. "time", "grains").
std::string field(const std::string& text, const std::string& label) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(label + " ", 0) == 0) {
      std::istringstream ls(line.substr(label.size()));
      std::string value;
      ls >> value;
      return value;
    }
  return "";
}

/// Bad-input runs: a short horizon and a private output, in case validation wrongly lets them through.
std::string bad_run(const TempDir& dir, const std::string& set) {
  return "run --quiet --set run.t_end=1 " + output_to(dir.file("never.h5")) + " --set " + set;
}

}  // namespace

BOOST_AUTO_TEST_CASE(binary_exists) { BOOST_REQUIRE(fs::exists(DEM_BINARY)); }

BOOST_AUTO_TEST_CASE(unknown_key) {
  TempDir dir;
  expect_error(demark(dir, bad_run(dir, "contact.frction=1")), {"demark:", "'contact.frction'"});
}

BOOST_AUTO_TEST_CASE(out_of_range_values) {
  TempDir dir;
  expect_error(demark(dir, bad_run(dir, "contact.friction=-1")), {"'contact.friction'", "= -1"});
  expect_error(demark(dir, bad_run(dir, "contact.restitution_coefficient=0")),
               {"'contact.restitution_coefficient'", "= 0"});
  expect_error(demark(dir, bad_run(dir, "bed.n_grains=801")), {"'bed.n_grains'", "= 801"});
  expect_error(demark(dir, bad_run(dir, "scene.box_length=-5")), {"'scene.box_length'", "= -5"});
  BOOST_TEST(!fs::exists(dir.file("never.h5")));
}

BOOST_AUTO_TEST_CASE(wrong_type) {
  TempDir dir;
  expect_error(demark(dir, bad_run(dir, "bed.n_grains=1.5")), {"'bed.n_grains'", "1.5"});
}

// A missing config file is reported by main.cpp itself (not CLI11's ExistingFile check, which printed a second
// line and exited 105): one line naming the file, status 1.
BOOST_AUTO_TEST_CASE(missing_config_file_names_it) {
  TempDir dir;
  const std::string missing = dir.file("no_such_scene.toml");
  expect_error(demark(dir, "run '" + missing + "' --quiet"), {missing}, false);
}

BOOST_AUTO_TEST_CASE(missing_config_file_one_line) {
  TempDir dir;
  const std::string missing = dir.file("no_such_scene.toml");
  const Result r = demark(dir, "run '" + missing + "' --quiet");
  BOOST_TEST(count_lines(r.err) == 1u, "stderr: " << r.err);
}

BOOST_AUTO_TEST_CASE(inspect_bad_files) {
  TempDir dir;
  const std::string missing = dir.file("missing.h5");
  expect_error(demark(dir, "inspect '" + missing + "'"), {"demark:", missing});

  const std::string garbage = dir.file("garbage.h5");
  write_text(garbage, "this is not an HDF5 file\n");
  expect_error(demark(dir, "inspect '" + garbage + "'"), {"demark:", garbage});

  // a real state file cut in half
  const std::string good = dir.file("good.h5"), cut = dir.file("truncated.h5");
  BOOST_REQUIRE(demark(dir, tiny_run(good)).status == 0);
  const std::string bytes = read_text(good);
  BOOST_REQUIRE(bytes.size() > 1000u);
  write_text(cut, bytes.substr(0, bytes.size() / 2));
  expect_error(demark(dir, "inspect '" + cut + "'"), {"demark:", cut});
}

BOOST_AUTO_TEST_CASE(failed_run_keeps_existing_output) {
  TempDir dir;
  const std::string out = dir.file("out.h5"), sentinel = "sentinel: must survive a failed run\n";
  const std::vector<std::string> bad = {
      "--set contact.frction=1",
      "--set contact.friction=-1",
      "--set bed.n_grains=1.5",
      "--resume '" + dir.file("no_such_state.h5") + "'",
  };
  for (const std::string& b : bad) {
    write_text(out, sentinel);
    const Result r = demark(dir, "run --quiet --set run.t_end=1 " + output_to(out) + " " + b);
    BOOST_TEST(r.status != 0, b);
    BOOST_TEST(read_text(out) == sentinel, b);
  }
  // nothing else was written (no temporary, checkpoint or failure file)
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir.path())) names.push_back(e.path().filename().string());
  BOOST_TEST(names.size() == 1u);
  for (const std::string& n : names) BOOST_TEST(n == "out.h5");
}

BOOST_AUTO_TEST_CASE(good_run_inspect_resume) {
  TempDir dir;
  const std::string a = dir.file("a.h5"), b = dir.file("b.h5");
  const Result run = demark(dir, tiny_run(a));
  BOOST_TEST(run.status == 0);
  BOOST_TEST(run.err.empty(), "--quiet run printed: " << run.err);
  BOOST_REQUIRE(fs::exists(a));

  const Result ia = demark(dir, "inspect '" + a + "'");
  BOOST_TEST(ia.status == 0);
  BOOST_TEST(ia.out.find("grains") != std::string::npos);
  BOOST_TEST(field(ia.out, "grains") == "40");
  BOOST_TEST(field(ia.out, "dimension") == "2");
  BOOST_TEST(std::stod(field(ia.out, "time")) == 50.0);  // Verlet lands exactly on t_end

  const Result resumed = demark(dir, "run --resume '" + a + "' --set run.t_end=100 " + output_to(b) + " --quiet");
  BOOST_TEST(resumed.status == 0);
  BOOST_REQUIRE(fs::exists(b));
  const Result ib = demark(dir, "inspect '" + b + "'");
  BOOST_TEST(ib.status == 0);
  BOOST_TEST(field(ib.out, "grains") == "40");
  BOOST_TEST(std::stod(field(ib.out, "time")) == 100.0);
  BOOST_TEST(std::stod(field(ia.out, "time")) == 50.0);
}

BOOST_AUTO_TEST_CASE(help_exits_zero) {
  TempDir dir;
  for (const std::string args : {"--help", "run --help", "inspect --help"}) {
    const Result r = demark(dir, args);
    BOOST_TEST(r.status == 0, args);
    BOOST_TEST(r.out.find("Usage") != std::string::npos, args << " printed: " << r.out);
  }
  // and no subcommand at all is an error
  BOOST_TEST(demark(dir, "").status != 0);
}

// A bed read from a state file supplies its dimension and size ratio unless the user sets them: a 3D bed runs
// as 3D without --set scene.dim=3; an explicit scene.dim that contradicts the file is still an error naming it.
BOOST_AUTO_TEST_CASE(bed_file_supplies_dimension_and_size_ratio) {
  TempDir dir;
  const std::string bed3 = dir.file("bed3.h5"), next = dir.file("next.h5");
  BOOST_REQUIRE(demark(dir, "run --set scene.dim=3 --set bed.n_grains=20 --set bed.sites_x=3 "
                            "--set grains.size_ratio=1.1 --set run.t_end=20 " + output_to(bed3) + " --quiet")
                    .status == 0);
  const std::string from_file = "run --quiet --set 'bed.source=\"" + bed3 + "\"' --set run.t_end=30 ";
  BOOST_REQUIRE(demark(dir, from_file + output_to(next)).status == 0);
  const Result shown = demark(dir, "inspect '" + next + "'");
  BOOST_TEST(field(shown.out, "dimension") == "3");
  BOOST_TEST(field(shown.out, "time") == "30");
  // the file's σ_l/σ_s = 1.1 is the new run's (not the 3D default 1.2)
  dem::StateFileMeta meta;
  dem::read_state_file(next, &meta);
  double ratio = 0;
  for (const auto& [key, value] : meta.parameters)
    if (key == "grains.size_ratio") ratio = value;
  BOOST_TEST(ratio == 1.1);
  expect_error(demark(dir, from_file + "--set scene.dim=2 " + output_to(dir.file("never.h5"))),
               {"'scene.dim' = 2", bed3, "3D"});
  // a resumed run takes them from the state it resumes: no --set scene.dim or grains.size_ratio needed
  const std::string resumed = dir.file("resumed.h5");
  BOOST_REQUIRE(demark(dir, "run --quiet --resume '" + next + "' --set run.t_end=40 " + output_to(resumed)).status == 0);
  BOOST_TEST(field(demark(dir, "inspect '" + resumed + "'").out, "dimension") == "3");
  BOOST_TEST(field(demark(dir, "inspect '" + resumed + "'").out, "time") == "40");
  // ... but a value the user sets is the user's, and other physics is refused
  expect_error(demark(dir, "run --quiet --resume '" + next + "' --set grains.size_ratio=1.3 --set run.t_end=40 " +
                               output_to(dir.file("never.h5"))),
               {"'grains.size_ratio' = 1.3", next});
}

// /parameters records every config key at the value the run used, under its key name: numbers as doubles,
// the rest as TOML text; the derived defaults (size ratio, wall friction, box length, dt) resolved. Written back
// as TOML, the record parses to the run's configuration.
BOOST_AUTO_TEST_CASE(parameters_record_every_key) {
  TempDir dir;
  const std::string out = dir.file("p.h5");
  BOOST_REQUIRE(demark(dir, "run --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=5 --set contact.friction=0.3 "
                            "--set integrator.method=verlet_continuous --set fluid.clamp_3d=false "
                            "--set 'integrator.implicit_terms=[\"gravity\"]' " + output_to(out) + " --quiet")
                    .status == 0);
  dem::StateFileMeta meta;
  dem::read_state_file(out, &meta);
  std::vector<std::string> recorded;
  std::string toml;
  auto add = [&](const std::string& dotted, const std::string& value) {
    recorded.push_back(dotted);
    if (dotted.rfind("derived.", 0) == 0) return;
    const std::size_t dot = dotted.find('.');
    toml += "[" + dotted.substr(0, dot) + "]\n" + dotted.substr(dot + 1) + " = " + value + "\n";
  };
  for (const auto& [key, value] : meta.parameters) {
    const dem::ConfigKey* k = dem::find_config_key(key);
    add(key, k && k->kind == dem::KeyKind::Int ? std::to_string(static_cast<long long>(value)) : dem::format_double(value));
  }
  for (const auto& [key, text] : meta.parameter_texts) add(key, text);
  std::vector<std::string> expected = dem::config_keys();
  expected.push_back("derived.flow_speed");
  std::sort(recorded.begin(), recorded.end());
  std::sort(expected.begin(), expected.end());
  BOOST_TEST(recorded == expected, tt::per_element());

  // TOML allows a table header once; merge the per-key sections by re-parsing through apply_overrides
  std::vector<std::string> sets;
  std::istringstream lines(toml);
  for (std::string header, line; std::getline(lines, header) && std::getline(lines, line);)
    sets.push_back(header.substr(1, header.size() - 2) + "." + line.substr(0, line.find(" = ")) + "=" +
                   line.substr(line.find(" = ") + 3));
  const dem::SceneConfig used = dem::parse_config(dem::apply_overrides("", sets), "/parameters");
  const dem::SceneConfig asked = dem::parse_config(meta.config_text, "/config");
  BOOST_TEST(used.physics.contact.friction == 0.3);
  BOOST_TEST(used.physics.contact.wall_friction == 0.3);  // "< 0 = same as friction", resolved
  BOOST_TEST(asked.physics.contact.wall_friction == -1.0);
  BOOST_TEST(used.physics.grains.size_ratio == 1.4);      // "0 = dimension default", resolved
  BOOST_TEST(used.physics.box_length == 10 * 1.01 * 1.4, tt::tolerance(1e-15));
  BOOST_TEST(used.integrator.dt > 0);
  BOOST_TEST(used.integrator.method == dem::IntegratorMethod::VerletContinuous);
  BOOST_TEST(used.integrator.implicit_terms == dem::TermMask{dem::kTermGravity});
  BOOST_TEST(!used.physics.fluid.clamp_3d);
  BOOST_TEST(used.bed.n_grains == 40);
  BOOST_TEST(used.run.output == out);
}

// integrator.handover_method: a Verlet run goes on with ARKODE from the first check at which |v|max falls below
// integrator.handover_speed. On the 40-grain bed, under ten times the default gravity so that it collapses in
// ~5e3 time units instead of ~5e4 (the sanitizer build runs this too), both the plain Verlet run and the
// hand-over run reach S(1e-10); their rest states agree (measured: 7e-9 σ_s). The history rows (one per check)
// show the hand-over at the first slow check; a run resumed after the hand-over stays with ARKODE and keeps the
// Verlet part's counters.
BOOST_AUTO_TEST_CASE(verlet_hands_over_to_arkode) {
  TempDir dir;
  const std::string settle = "run --quiet --set bed.n_grains=40 --set bed.sites_x=10 --set grains.gravity=1e-3 "
                             "--set run.check_interval=100 --set integrator.method=verlet ";
  const std::string handover = "--set integrator.handover_method=imex --set integrator.handover_speed=1e-5 ";
  const std::string verlet_run = "integrator.method=verlet --set ";
  const std::string verlet = dir.file("verlet.h5"), handed = dir.file("handed.h5");
  BOOST_REQUIRE(demark(dir, settle + "--set run.t_end=1e5 " + output_to(verlet)).status == 0);
  BOOST_REQUIRE(demark(dir, settle + handover + "--set run.t_end=1e5 --set run.history_interval=100 " +
                                output_to(handed)).status == 0);
  dem::StateFileMeta mv, mh;
  const dem::Bed bv = dem::read_state_file(verlet, &mv), bh = dem::read_state_file(handed, &mh);
  BOOST_TEST(mv.stats.integrator == "verlet");
  BOOST_TEST(mh.stats.integrator.rfind("imex:", 0) == 0u, mh.stats.integrator);
  BOOST_REQUIRE(mh.stats.has("handover_time"));
  const double t_h = mh.stats.get("handover_time");
  BOOST_TEST(bv.time < 1e5);  // both at rest before the cap
  BOOST_TEST(bh.time < 1e5);
  BOOST_TEST(bh.time > t_h);
  BOOST_TEST(mh.stats.get("verlet_steps") == std::round(t_h / 0.0444288293815837), tt::tolerance(1e-3));
  BOOST_TEST((bv.x - bh.x).cwiseAbs().maxCoeff() < 1e-6);

  // history: every check before t_h had |v|max ≥ 1e-5, the one at t_h below
  std::istringstream csv(read_text(handed + ".history.csv"));
  std::string line;
  std::getline(csv, line);
  int before = 0, at = 0;
  while (std::getline(csv, line)) {
    std::vector<double> cols;
    std::istringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cols.push_back(std::stod(c));
    const double t = cols.at(0), speed = cols.at(5);
    const bool at_handover = std::abs(t - t_h) < 1e-3;  // the CSV has 9 significant digits
    if (t < t_h && !at_handover) before += speed >= 1e-5 ? 1 : -1000;
    if (at_handover) at += speed < 1e-5 ? 1 : -1000;
  }
  BOOST_TEST(before > 30);  // the hand-over came after the bed had collapsed (measured: t_h = 4500)
  BOOST_TEST(at == 1);

  // integrator.handover_hold: the hand-over waits until every check over the hold was slow
  const std::string held = dir.file("held.h5");
  BOOST_REQUIRE(demark(dir, settle + handover + "--set integrator.handover_hold=300 --set run.t_end=1e5 "
                                "--set run.history_interval=100 " + output_to(held)).status == 0);
  dem::StateFileMeta mheld;
  const dem::Bed bheld = dem::read_state_file(held, &mheld);
  BOOST_REQUIRE(mheld.stats.has("handover_time"));
  const double t_held = mheld.stats.get("handover_time");
  BOOST_TEST(t_held >= t_h + 300 - 1e-6);  // measured: t_h = 4500, rest at 5279
  BOOST_TEST((bheld.x - bv.x).cwiseAbs().maxCoeff() < 1e-6);
  std::istringstream held_csv(read_text(held + ".history.csv"));
  std::getline(held_csv, line);
  int slow_in_hold = 0;
  while (std::getline(held_csv, line)) {
    std::vector<double> cols;
    std::istringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cols.push_back(std::stod(c));
    if (cols.at(0) >= t_held - 300 - 1e-3 && cols.at(0) <= t_held + 1e-3) slow_in_hold += cols.at(5) < 1e-5 ? 1 : -1000;
  }
  BOOST_TEST(slow_in_hold >= 4);  // every check of the hold window (every 100) was below the threshold

  // stop just after the hand-over, resume: ARKODE from the start, the Verlet counters carried over
  const std::string part = dir.file("part.h5"), rest = dir.file("rest.h5");
  BOOST_REQUIRE(demark(dir, settle + handover + "--set run.t_end=" + std::to_string(t_h + 50) + " " +
                                output_to(part)).status == 0);
  BOOST_REQUIRE(demark(dir, "run --quiet --resume '" + part + "' --set grains.gravity=1e-3 --set integrator.method=verlet " + handover +
                                "--set run.t_end=1e5 " + output_to(rest)).status == 0);
  dem::StateFileMeta mr;
  const dem::Bed br = dem::read_state_file(rest, &mr);
  BOOST_TEST(mr.stats.integrator == mh.stats.integrator);
  BOOST_TEST(mr.stats.get("handover_time") == t_h);
  BOOST_TEST(mr.stats.get("verlet_steps") == mh.stats.get("verlet_steps"));
  BOOST_TEST(br.time < 1e5);
  BOOST_TEST((br.x - bh.x).cwiseAbs().maxCoeff() < 1e-6);

  // a Verlet or ERK run hands over (ERK only to an implicit method); the settings are checked before the run starts
  expect_error(demark(dir, bad_run(dir, "integrator.handover_method=imex --set integrator.method=imex")),
               {"'integrator.handover_method'", "imex"});
  expect_error(demark(dir, bad_run(dir, "integrator.handover_method=erk --set integrator.method=erk")),
               {"'integrator.handover_method'", "erk"});
  expect_error(demark(dir, bad_run(dir, verlet_run + "'integrator.handover_table=\"ARK436L2SA\"'")),
               {"'integrator.handover_table'", "handover_method"});
  expect_error(demark(dir, bad_run(dir, verlet_run + "integrator.handover_rtol=1e-6")),
               {"'integrator.handover_rtol'", "handover_method"});
  expect_error(demark(dir, bad_run(dir, verlet_run + "integrator.handover_method=imex --set integrator.handover_rtol=-1")),
               {"'integrator.handover_rtol'", "-1"});
  expect_error(demark(dir, bad_run(dir, verlet_run + "integrator.handover_method=imex "
                                        "--set 'integrator.handover_table=\"nonsense\"'")),
               {"'integrator.handover_table'", "nonsense"});
  expect_error(demark(dir, bad_run(dir, verlet_run + "integrator.handover_method=imex --set 'integrator.table=\"nonsense\"'")),
               {"'integrator.table'", "nonsense"});
  BOOST_TEST(!fs::exists(dir.file("never.h5")));
}

// An ERK run hands over to IMEX in the same way, with the hand-over's own table and rtol (the collapse is cheaper
// in ERK than in Verlet, the creep in IMEX: benchmarks/RESULTS.md "Long settles"); its counters go on as erk_*.
BOOST_AUTO_TEST_CASE(erk_hands_over_to_imex) {
  TempDir dir;
  const std::string out = dir.file("erk_imex.h5");
  BOOST_REQUIRE(demark(dir, "run --quiet --set bed.n_grains=40 --set bed.sites_x=10 --set grains.gravity=1e-3 "
                            "--set run.check_interval=100 --set run.t_end=1e5 --set integrator.method=erk "
                            "--set integrator.table=ARKODE_BOGACKI_SHAMPINE_4_2_3 --set integrator.rtol=1e-4 "
                            "--set integrator.handover_method=imex --set integrator.handover_table=ARK436L2SA "
                            "--set integrator.handover_rtol=1e-6 " + output_to(out)).status == 0);
  dem::StateFileMeta m;
  const dem::Bed b = dem::read_state_file(out, &m);
  BOOST_TEST(m.stats.integrator.rfind("imex:ARK436L2SA", 0) == 0u, m.stats.integrator);
  BOOST_REQUIRE(m.stats.has("handover_time"));
  BOOST_TEST(m.stats.get("handover_time") > 1000.0);  // after the collapse (~5e3 time units under g' = 1e-3)
  BOOST_TEST(b.time > m.stats.get("handover_time"));
  BOOST_TEST(b.time < 1e5);  // at rest before the cap
  BOOST_TEST(m.stats.get("erk_steps") > 100.0);
  BOOST_TEST(!m.stats.has("verlet_steps"));
  BOOST_TEST(m.stats.get("steps") > 0.0);  // the IMEX part's own
}

// run.stop_at_rest = false: a bed that comes to rest is reported once (a progress line and a history row where it
// comes to rest), not at every check after it — a quiescent run of 1e7 time units would print 1e6 lines.
BOOST_AUTO_TEST_CASE(rest_is_reported_once_when_the_run_goes_on) {
  TempDir dir;
  const std::string out = dir.file("on.h5");
  // this 40-grain bed comes to rest at t ≈ 5.0e4 (checks every 10 time units): ~200 checks at rest before t_end
  const Result r = robust::demark("run --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=5.2e4 "
                                  "--set integrator.method=verlet "
                                  "--set run.stop_at_rest=false --set run.progress_interval=1e6 "
                                  "--set run.history_interval=1e9 --set run.checkpoint_interval=0 " + output_to(out));
  BOOST_REQUIRE(r.status == 0);
  BOOST_TEST(dem::read_state_file(out).time == 5.2e4);
  // stderr: the start line, the line where rest begins, the line at t_end
  BOOST_TEST(count_lines(r.err) == 3u, r.err.substr(0, 3000));
  // history: the header, the first check, the check where rest begins, t_end
  BOOST_TEST(count_lines(read_text(out + ".history.csv")) == 4u);
}

// SIGTERM (a batch system's time limit) or Ctrl-C: the run stops at its next check, writes a checkpoint, exits with
// 128 + the signal and writes no output; --resume continues from the checkpoint.
BOOST_AUTO_TEST_CASE(sigterm_writes_a_checkpoint_to_resume_from) {
  TempDir dir;
  const std::string out = dir.file("long.h5"), checkpoint = out + ".checkpoint.h5", rest = dir.file("rest.h5");
  // 40 grains to t = 1e6 take ~20 s (not stopping at rest, which this bed reaches at t ≈ 5e4, in under 1 s on a
  // quiet machine): the signal after 1 s arrives mid-run
  const std::string long_args = "run --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=1e6 "
                                "--set integrator.method=verlet "
                                "--set run.stop_at_rest=false "
                                "--set run.checkpoint_interval=0 --set run.progress_interval=1e6 ";
  const std::string long_run = long_args + output_to(out);
  const Result r = robust::demark(long_run, "timeout --preserve-status -s TERM 1 ");
  BOOST_TEST(r.status == 128 + 15);
  BOOST_TEST(r.err.find("signal 15") != std::string::npos, r.err);
  BOOST_TEST(r.err.find("checkpoint written") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(out));
  BOOST_REQUIRE(fs::exists(checkpoint));
  const double t_stop = dem::read_state_file(checkpoint).time;
  BOOST_TEST(t_stop > 0.0);
  BOOST_TEST(t_stop < 1e6);
  const Result resumed = demark(dir, "run --quiet --resume '" + checkpoint + "' --set run.stop_at_rest=false " +
                                         "--set run.t_end=" + std::to_string(t_stop + 100) + " " + output_to(rest));
  BOOST_TEST(resumed.status == 0);
  BOOST_TEST(dem::read_state_file(rest).time == t_stop + 100, tt::tolerance(1e-9));  // to_string: 6 decimals

  // the same signal twice in a row, as `timeout` delivers it (to the process, then to its group): still a
  // checkpoint, not a kill (before the fix: killed without a checkpoint in 8 of 8 tries)
  const std::string twice = dir.file("twice.h5"), twice_checkpoint = twice + ".checkpoint.h5";
  // (bash: its two `kill`s in a row reproduce the kill reliably, dash's did not)
  const std::string script = dir.file("twice.sh");
  write_text(script, "'" + std::string(DEM_BINARY) + "' " + long_args + output_to(twice) +
                         " >/dev/null 2>&1 & p=$!\nsleep 1\nkill -TERM $p; kill -TERM $p\nwait $p\n");
  const int raw = std::system(("bash '" + script + "'").c_str());  // the status of `wait`, i.e. demark's
  BOOST_TEST((raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1) == 128 + 15);
  BOOST_TEST(fs::exists(twice_checkpoint));
  BOOST_TEST(!fs::exists(twice));
}

// --resume continues a run with its own physics: a config that differs from the one recorded in the state's
// /parameters (here a forgotten --set) is refused, naming the key and both values, before anything is written.
BOOST_AUTO_TEST_CASE(resume_refuses_other_physics) {
  TempDir dir;
  const std::string part = dir.file("part.h5"), next = dir.file("next.h5");
  BOOST_REQUIRE(demark(dir, "run --quiet --set bed.n_grains=40 --set bed.sites_x=10 --set grains.gravity=1e-3 "
                            "--set run.t_end=100 " + output_to(part)).status == 0);
  expect_error(demark(dir, "run --quiet --resume '" + part + "' --set run.t_end=200 " + output_to(next)),
               {"'grains.gravity' = 0.0001", "0.001", part});
  expect_error(demark(dir, "run --quiet --resume '" + part + "' --set grains.gravity=1e-3 --set contact.friction=0.5 "
                            "--set run.t_end=200 " + output_to(next)),
               {"'contact.friction' = 0.5", part});
  BOOST_TEST(!fs::exists(next));
  // the same physics (and another integrator, horizon or output) resumes
  BOOST_TEST(demark(dir, "run --quiet --resume '" + part + "' --set grains.gravity=1e-3 --set integrator.method=erk "
                         "--set run.t_end=200 " + output_to(next)).status == 0);
}
