// bench_accuracy.cpp — one work-precision point (issue 8): a scene of accuracy_scenes.hpp, one integrator
// setting; prints one CSV row (errors, cost counters, wall time, peak RSS, status).
//
//   bench_accuracy --scene NAME --method M [--table T] [--rtol R | --dt H] [--fixed-step] [--roots]
//                  [--linsol klu|spgmr] [--repeats K] [--ref REF.h5 [--ref-check REF2.h5]] [--sparse] [--header]
//   bench_accuracy --scene NAME --write-ref OUT.h5 --rtol R       (a reference trajectory: Verner 8(5)6)
//   bench_accuracy --scene NAME --write-regression OUT.h5         (data/regression/: reference + 3 methods)
//
// Errors: closed forms for r1, walton, r5; otherwise against --ref (group "reference"); --ref-check gives the
// disagreement of two references (column ref_floor1/2), the floor below which errors are not charted.
// Wall time: median over K in-process repeats of the advance calls only. Peak RSS: getrusage(RUSAGE_SELF)
// of this process, which runs only this point. benchmarks/accuracy.py runs one process per point.
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <string>

#include "accuracy_scenes.hpp"
#include "code_version.hpp"

using namespace dem;
using namespace dem::accuracy;

namespace {

std::string csv_clean(std::string s) {
  for (char& c : s)
    if (c == ',' || c == '\n' || c == '\r' || c == '"') c = ';';
  if (s.size() > 300) s = s.substr(0, 300);
  return s;
}

const char* kHeader =
    "scene,method,table,kind,setting,dt_over_tc,roots,linsol,status,failure,err1_name,err1,err2_name,err2,"
    "ref_floor1,ref_floor2,rhs_explicit,rhs_implicit,rhs_total,jac_evals,newton_iters,lin_iters,steps,"
    "attempted_steps,rhs_retries,wall_s_median,wall_s_min,repeats,peak_rss_kb,max_overlap,t_reached";

std::string settings_text(const IntegratorSettings& s) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "method=%s table=%s dt=%.17g rtol=%.3g atol=%.3g fixed_step=%d root_events=%d linsol=%s",
                method_name(s.method), s.table.c_str(), s.dt, s.rtol, s.atol_x, s.fixed_step ? 1 : 0,
                s.root_events ? 1 : 0, linear_solver_name(s.linear_solver));
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"work-precision point: one scene, one integrator setting, one CSV row"};
  std::string scene_name, method = "verlet", table, linsol = "klu", ref, ref_check, write_ref, write_regression;
  double rtol = 0, dt = 0;
  int repeats = 1;
  bool fixed_step = false, roots = false, header = false, header_only = false, sparse_outputs = false;
  app.add_option("--scene", scene_name, "r1 walton r5 oblique pile2d_mu0 pile2d_mu1 pile3d_mu0 pile3d_mu1")
      ->required();
  app.add_option("--method", method, "verlet verlet_continuous erk imex dirk");
  app.add_option("--table", table, "ARKODE table name (\"\" = default)");
  app.add_option("--rtol", rtol, "ARKODE rtol (atol = rtol x the scene's scale)");
  app.add_option("--dt", dt, "fixed step (Verlet, or ARKODE with --fixed-step)");
  app.add_flag("--fixed-step", fixed_step, "ARKODE fixed-step mode with --dt");
  app.add_flag("--roots", roots, "ARKODE root-located contact events");
  app.add_option("--linsol", linsol, "klu or spgmr");
  app.add_option("--repeats", repeats, "in-process repeats (median wall time)");
  app.add_option("--ref", ref, "reference trajectory (HDF5, group 'reference')");
  app.add_option("--ref-check", ref_check, "second reference, 10x tighter or looser, for the floor");
  app.add_option("--write-ref", write_ref, "run the reference (Verner 8(5)6 at --rtol) and write it here");
  app.add_option("--write-regression", write_regression, "write the regression file (reference + 3 methods)");
  app.add_flag("--sparse", sparse_outputs, "sample only the final time (stability maps: no output stops)");
  app.add_flag("--header", header, "print the CSV header first");
  app.add_flag("--header-only", header_only, "print the CSV header and exit");
  CLI11_PARSE(app, argc, argv);
  if (header_only) {
    std::printf("%s\n", kHeader);
    return 0;
  }
  std::string command;
  for (int k = 0; k < argc; ++k) command += (k ? " " : "") + std::string(argv[k]);
  try {
    const Scene sc = sparse_outputs ? sparse(make_scene(scene_name)) : make_scene(scene_name);
    const std::vector<std::pair<std::string, std::string>> file_attrs = {
        {"scene", sc.name}, {"description", sc.description}, {"command", command},
        {"code_version", dem::code_version()}, {"format", "demark-trajectory"},
        {"content", "groups of t (n), x, v, w (n x N*d, N*d, N*s): unwrapped positions, velocities, spins of every "
                    "grain at the output times, grain by grain"}};
    if (!write_ref.empty()) {
      const IntegratorSettings s = reference_settings(sc, rtol > 0 ? rtol : 1e-11);
      const PointResult r = run_point(sc, s);
      if (r.status != "ok") throw std::runtime_error("reference run failed: " + r.status + " " + r.failure);
      write_trajectories(write_ref, {{"reference", r.traj, {{"settings", settings_text(s)}}}}, file_attrs);
      std::fprintf(stderr, "%s: reference %s, %g steps, %.3g s\n", sc.name.c_str(), settings_text(s).c_str(),
                   r.stats.get("steps"), r.wall_s);
      return 0;
    }
    if (!write_regression.empty()) {
      // The regression file: the reference (Verner 1e-11) and the three methods the regression tests rerun.
      std::vector<NamedTrajectory> items;
      const auto runs = regression_runs(sc);
      for (const auto& [name, s] : runs) {
        const PointResult r = run_point(sc, s);
        if (r.status != "ok") throw std::runtime_error(name + " run failed: " + r.status + " " + r.failure);
        items.push_back({name, r.traj, {{"settings", settings_text(s)}}});
        std::fprintf(stderr, "%s %s: %g steps, %.3g s\n", sc.name.c_str(), name.c_str(), r.stats.get("steps"),
                     r.wall_s);
      }
      write_trajectories(write_regression, items, file_attrs);
      return 0;
    }

    IntegratorSettings s;
    const bool verlet = method == "verlet" || method == "verlet_continuous";
    if (verlet || fixed_step) {
      if (dt <= 0) throw std::invalid_argument("--dt > 0 needed for " + method + (fixed_step ? " --fixed-step" : ""));
      s = adaptive(sc, method, table, rtol > 0 ? rtol : 1e-6, roots, linsol);
      s.dt = dt;
      s.fixed_step = fixed_step && !verlet;
    } else {
      if (rtol <= 0) throw std::invalid_argument("--rtol > 0 needed for " + method);
      s = adaptive(sc, method, table, rtol, roots, linsol);
    }
    Trajectory reference, check;
    const bool have_ref = !ref.empty(), have_check = !ref_check.empty();
    if (have_ref) reference = read_trajectory(ref, "reference");
    if (have_check) check = read_trajectory(ref_check, "reference");
    std::vector<double> walls;
    PointResult r;
    for (int k = 0; k < std::max(1, repeats); ++k) {
      r = run_point(sc, s);
      walls.push_back(r.wall_s);
      if (r.status != "ok") break;
    }
    std::sort(walls.begin(), walls.end());
    double e1 = NAN, e2 = NAN, f1 = NAN, f2 = NAN;
    if (r.status == "ok") {
      const auto e = errors(sc, r.traj, have_ref ? &reference : nullptr);
      e1 = e.first, e2 = e.second;
      if (!std::isfinite(e1) || !std::isfinite(e2)) r.status = "non-finite", r.failure = "non-finite error";
    }
    if (have_ref && have_check) {
      f1 = position_error(check, reference, sc.bed.dim);
      f2 = secondary_error(sc, check, reference);
    }
    struct rusage ru {};
    getrusage(RUSAGE_SELF, &ru);
    const RunStats& st = r.stats;
    const double fe = verlet ? st.get("force_evals") : st.get("rhs_evals_explicit");
    const double fi = st.get("rhs_evals_implicit");
    const double t_reached = r.n_done > 0 ? sc.outputs[static_cast<std::size_t>(r.n_done - 1)] : 0.0;
    if (header) std::printf("%s\n", kHeader);
    std::printf("%s,%s,%s,%s,%.6g,%.6g,%d,%s,%s,%s,%s,%.6e,%s,%.6e,%.6e,%.6e,%.0f,%.0f,%.0f,%.0f,%.0f,%.0f,%.0f,%.0f,"
                "%.0f,%.6e,%.6e,%d,%ld,%.6e,%.6g\n",
                sc.name.c_str(), method.c_str(), table.empty() ? "-" : table.c_str(),
                verlet ? "fixed" : (fixed_step ? "fixed" : "adaptive"), (verlet || fixed_step) ? dt : rtol,
                (verlet || fixed_step) ? dt / kTc : NAN, roots ? 1 : 0, verlet ? "-" : linsol.c_str(), r.status.c_str(),
                csv_clean(r.failure).c_str(), sc.err1_name.c_str(), e1, sc.err2_name.c_str(), e2, f1, f2, fe, fi,
                fe + fi, st.get("jac_evals"), st.get("newton_iters"), st.get("lin_iters"), st.get("steps"),
                verlet ? st.get("steps") : st.get("attempted_steps"), st.get("rhs_retries"), walls[walls.size() / 2],
                walls.front(), static_cast<int>(walls.size()), static_cast<long>(ru.ru_maxrss), r.max_overlap,
                t_reached);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_accuracy: %s\n", e.what());
    return 1;
  }
  return 0;
}
