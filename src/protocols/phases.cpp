// phases.cpp — the workflow's phases (phases.hpp): each builds its config from the protocol (MODEL.md §8) and
// runs its integrations through run_scene, or transforms and measures a bed without integrating.
#include "phases.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>

#include "code_version.hpp"
#include "config_schema.hpp"
#include "errors.hpp"
#include "dislodging_force.hpp"
#include "dislodging_trial.hpp"
#include "measures.hpp"
#include "preflight.hpp"
#include "run_scene.hpp"
#include "state_file.hpp"

namespace dem::protocols {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// The keys a phase sets itself: an override of one of them could not take effect, so it is refused.
const std::vector<std::string> kPhaseKeys = {"run.t_end", "bed.source", "run.output"};
/// The keys that do not change results (progress, checkpoints, a batch job's limit): no part of a request's key,
/// so a phase stopped by run.wall_limit is the same request when rerun without it.
const std::vector<std::string> kRunControlKeys = {"run.wall_limit", "run.progress_interval", "run.checkpoint_interval"};

struct Input {
  bool lattice = false;
  Bed bed;
  StateFileMeta meta;
};

Input read_input(const std::string& path) {
  Input in;
  if (path == "lattice") {
    in.lattice = true;
    return in;
  }
  in.bed = read_state_file(path, &in.meta);
  return in;
}

std::string strip_h5(const std::string& path) {
  return path.size() > 3 && path.compare(path.size() - 3, 3, ".h5") == 0 ? path.substr(0, path.size() - 3) : path;
}

/// A number as a --set value (TOML float).
std::string toml_number(double x) { return format_double(x); }

/// The most recent value of a /protocol field in a history, or "".
std::string history_field(const std::vector<ProtocolRecord>& history, const std::string& name) {
  for (auto it = history.rbegin(); it != history.rend(); ++it)
    if (const std::string v = record_field(*it, name); !v.empty()) return v;
  return {};
}

double number_field(const ProtocolRecord& r, const std::string& name) {
  const std::string v = record_field(r, name);
  return v.empty() ? std::nan("") : std::strtod(v.c_str(), nullptr);
}

/// The phase's config: base text, then the protocol's keys for this phase, then the user's --set.
SceneConfig phase_config(const PhaseRequest& r, const Input& in, std::vector<std::string> fixed,
                         const std::string& output) {
  for (const std::string& o : r.overrides) {
    const std::string key = override_key(o);
    if (std::find(kPhaseKeys.begin(), kPhaseKeys.end(), key) != kPhaseKeys.end())
      throw ConfigError(error_message("key '", key, "' (--set): set by the phase '", r.kind, "' itself (durations "
                                      "are protocol.* keys and count from the phase's start)"));
  }
  const std::string base = !r.config_text.empty() ? r.config_text : in.lattice ? default_config_text()
                                                                               : in.meta.config_text;
  const std::string origin = !r.config_text.empty() ? r.config_origin : in.lattice ? "<default scene>"
                                                                                   : "/config of '" + r.input + "'";
  fixed.push_back("bed.source=" + toml_quote(in.lattice ? "lattice" : r.input));
  fixed.push_back("run.output=" + toml_quote(output));
  std::string text = apply_overrides(base, fixed, origin);
  if (!r.overrides.empty()) text = apply_overrides(text, r.overrides, "--set");
  return parse_config(text, origin);
}

/// The config with run.t_end = the phase's start time + duration.
SceneConfig with_duration(SceneConfig c, double t0, double duration) {
  c = parse_config(apply_overrides(c.text, {"run.t_end=" + toml_number(t0 + duration)}, "<phase>"), "<phase>");
  return c;
}

/// Integrate one run of a phase, resuming from the output's checkpoint if one exists. Throws on bad input.
RunResult integrate(const SceneConfig& config, RunOptions options) {
  const std::string checkpoint = config.run.output + ".checkpoint.h5";
  std::error_code ec;
  if (fs::exists(checkpoint, ec) || fs::exists(previous_checkpoint(checkpoint), ec)) {
    StateFileMeta meta;
    std::string used;
    read_resume_state(checkpoint, &meta, &used, !options.quiet);
    const std::string phase = meta.protocol.empty() ? "" : record_field(meta.protocol.back(), "phase");
    if (phase != options.phase)
      throw FileError(error_message("checkpoint '", shown_path(used), "' belongs to phase '", phase, "', not '",
                                    options.phase, "': remove it to start the phase afresh"));
    if (record_field(meta.protocol.back(), "request") != record_field(options.record, "request"))
      throw FileError(error_message("checkpoint '", shown_path(used), "' was written by this phase with other "
                                    "settings (input, config or --set): remove it to start the phase afresh"));
    if (!options.quiet) std::fprintf(stderr, "demark %s: resuming from %s\n", options.phase.c_str(), used.c_str());
    options.resume = checkpoint;
  }
  RunResult result;
  options.result = &result;
  options.summary = false;
  result.status = run_scene(config, options);
  return result;
}

/// The surface set of a bed (indices), from its stored flags or, if it has none, from the probe (P4).
std::vector<Eigen::Index> surface_of(const Bed& bed, double box_length) {
  if (bed.surface.empty()) return surface_grains(bed, box_length);
  std::vector<Eigen::Index> s;
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g)
    if (bed.surface[static_cast<std::size_t>(g)]) s.push_back(g);
  return s;
}

double box_length_of(const StateFileMeta& meta, const std::string& path) {
  for (const auto& [key, value] : meta.parameters)
    if (key == "scene.box_length" && value > 0) return value;
  throw FileError(error_message("state file '", shown_path(path), "': no scene.box_length in /parameters"));
}

/// Write a bed with its input's metadata and one more /protocol record (the phases that do not integrate).
void write_with_record(const std::string& path, const Bed& bed, StateFileMeta meta, ProtocolRecord record) {
  meta.code_version = code_version();
  meta.protocol.push_back(std::move(record));
  write_state_file(path, bed, meta);
}

ProtocolRecord static_record(const PhaseRequest& r, double t, Clock::time_point start) {
  return {{"phase", r.kind}, {"outcome", "done"}, {"t_start", record_number(t)}, {"t_end", record_number(t)},
          {"wall_s", record_number(seconds_since(start))}, {"request", request_key(r)}};
}

/// The key of a sub-run (P5's runs, P6's two parts): its resolved config with the run-control keys at their
/// defaults (request_key leaves them out too)
std::string run_key(const SceneConfig& c) {
  const SceneConfig defaults;
  std::vector<std::string> reset;
  for (const std::string& key : kRunControlKeys) reset.push_back(key + "=" + toml_text(find_config_key(key)->get(defaults)));
  return text_key(apply_overrides(c.text, reset, "<phase>"));
}

/// A finished output of another request is never overwritten: the user removes it to rerun.
[[noreturn]] void refuse_other(const std::string& path) {
  throw FileError(error_message("'", shown_path(path), "' is the finished output of this phase with other settings "
                                "(input, config or --set); remove it, and what was made from it, to run it again"));
}

/// Θ_c for the phases after P5: protocol.theta_c, or the value P5 recorded in the bed's history.
double theta_c_of(const SceneConfig& c, const Input& in, const std::string& input) {
  if (c.protocol.theta_c > 0) return c.protocol.theta_c;
  const std::string v = history_field(in.meta.protocol, "theta_c");
  const double theta_c = v.empty() ? 0.0 : std::strtod(v.c_str(), nullptr);
  if (!(theta_c > 0))
    throw ConfigError(error_message("key 'protocol.theta_c' = 0: the bed '", shown_path(input), "' has no Θ_c in "
                                    "its /protocol history (run `demark phase theta-c` on its control bed first, or "
                                    "set protocol.theta_c)"));
  return theta_c;
}

/// The protocol keys of every phase that waits for rest or flows: plate at rest, the paper's ν.
std::vector<std::string> fluid_keys(double theta, double alpha_deg) {
  return {"plate.vibrate=false", "fluid.viscosity=0.1", "fluid.shields=" + toml_number(theta),
          "fluid.flow_angle_deg=" + toml_number(alpha_deg), "run.stop_at_rest=true"};
}

/// Options of one integration; `key` identifies it in its record (request_key, or text_key of a sub-run's config).
RunOptions run_options(const PhaseRequest& r, const std::string& phase, const Input& in, const std::string& key) {
  RunOptions o;
  o.quiet = r.quiet;
  o.phase = phase;
  o.history = &in.meta.protocol;
  o.record = {{"request", key}};
  return o;
}

int report(const std::string& phase, const RunResult& res, const std::string& output, const std::string& extra) {
  if (res.status != kExitDone) return res.status;
  std::printf("%s: %s at t = %.9g after %.6g time units, wall %.2f s%s; %s\n", phase.c_str(), res.outcome.c_str(),
              res.t_end, res.t_end - res.t_start, res.wall_s, extra.c_str(), output.c_str());
  // a flow response (P7) runs for its window whether or not the bed rests: reaching it is no warning
  if ((res.outcome == "creep" || res.outcome == "capped") && phase != "flow")
    std::fprintf(stderr, "demark: warning: phase '%s' ended '%s' (not at rest within its cap)\n", phase.c_str(),
                 res.outcome.c_str());
  return kExitDone;
}

// ---- P1, P2 -----------------------------------------------------------------------------------------------
int vibrate(const PhaseRequest& r, const Input& in) {
  const double t0 = in.lattice ? 0.0 : in.bed.time;
  SceneConfig c = phase_config(r, in,
                               {"plate.vibrate=true", "plate.vibration_start=" + toml_number(t0),
                                "plate.vibration_end=0.0", "fluid.viscosity=0.0", "fluid.shields=0.0",
                                "run.stop_at_rest=false"},
                               r.output);
  c = with_duration(c, t0, c.physics.plate.vibration_end - t0);  // the zero crossing after T_b (P1)
  RunOptions o = run_options(r, "vibrate", in, request_key(r));
  o.record.insert(o.record.end(), {{"T_b", record_number(c.physics.plate.duration)}, {"z0", record_number(c.physics.plate.amplitude)},
              {"omega_b", record_number(c.physics.plate.frequency)}});
  return report("vibrate", integrate(c, o), r.output, "");
}

int settle(const PhaseRequest& r, const Input& in) {
  const double t0 = in.lattice ? 0.0 : in.bed.time;
  SceneConfig c = phase_config(r, in, fluid_keys(0.0, 0.0), r.output);
  c = with_duration(c, t0, c.protocol.rest_cap);
  RunOptions o = run_options(r, "settle", in, request_key(r));
  o.creep_speed = c.protocol.creep_speed;
  o.record.emplace_back("rest_cap", record_number(c.protocol.rest_cap));
  return report("settle", integrate(c, o), r.output, "");
}

// ---- P3, P4 -----------------------------------------------------------------------------------------------
int fix_base(const PhaseRequest& r, Input in) {
  const Clock::time_point start = Clock::now();
  Bed& bed = in.bed;
  if (std::abs(in.meta.plate_height) > 0 || std::abs(in.meta.plate_velocity) > 0)
    throw FileError(error_message("state file '", shown_path(r.input), "': the plate is moving (z_b = ",
                                  in.meta.plate_height, "); fix the base of a settled bed (P3)"));
  // P3: every grain touching the plate (δ_iw = a_i − z_i > 0) is frozen and leaves the state
  Eigen::Index n_new = 0;
  for (Eigen::Index g = 0; g < bed.n_grains(); ++g) {
    const auto k = static_cast<std::size_t>(g);
    if (bed.fixed[k] || !(bed.radius[g] - bed.x(bed.dim - 1, g) > 0)) continue;
    bed.fixed[k] = 1;
    bed.v.col(g).setZero();
    bed.w.col(g).setZero();
    ++n_new;
  }
  // ζ is kept with mobile neighbours; a pair of fixed grains, or a fixed grain and the plate, has no history
  auto is_fixed = [&](std::int64_t id) {
    for (Eigen::Index g = 0; g < bed.n_grains(); ++g)
      if (bed.grain_id[static_cast<std::size_t>(g)] == id) return bed.fixed[static_cast<std::size_t>(g)] != 0;
    return false;
  };
  ContactHistory kept;
  kept.xi.resize(bed.dim, bed.contacts.size());
  Eigen::Index m = 0;
  for (Eigen::Index k = 0; k < bed.contacts.size(); ++k) {
    const PairKey& key = bed.contacts.keys[static_cast<std::size_t>(k)];
    const bool first_fixed = is_fixed(key.first);
    if (first_fixed && (key.is_plate() || is_fixed(key.second))) continue;
    kept.keys.push_back(key);
    kept.xi.col(m++) = bed.contacts.xi.col(k);
  }
  kept.xi.conservativeResize(bed.dim, m);
  bed.contacts = std::move(kept);
  bed.surface.clear();  // the surface set belongs to a state: identify it again (P4)
  ProtocolRecord rec = static_record(r, bed.time, start);
  rec.emplace_back("n_fixed_new", std::to_string(n_new));
  rec.emplace_back("n_fixed", std::to_string(bed.n_grains() - bed.n_mobile()));
  rec.emplace_back("n_mobile", std::to_string(bed.n_mobile()));
  const OutputClaim claim = check_output_path(r.output, {r.input});
  write_with_record(r.output, bed, in.meta, rec);
  std::printf("fix-base: %lld grains touching the plate fixed (%lld fixed, %lld mobile); %s\n",
              static_cast<long long>(n_new), static_cast<long long>(bed.n_grains() - bed.n_mobile()),
              static_cast<long long>(bed.n_mobile()), r.output.c_str());
  return kExitDone;
}

/// P4 on `bed`: its surface set stored in bed.surface; the set's size and the bed height as record fields.
ProtocolRecord identify_surface(Bed& bed, double box_length) {
  std::vector<Eigen::Index> surf;
  const double height = probe_bed_height(bed, box_length, &surf);
  bed.surface.assign(static_cast<std::size_t>(bed.n_grains()), 0);
  for (const Eigen::Index g : surf) bed.surface[static_cast<std::size_t>(g)] = 1;
  return {{"n_surface", std::to_string(surf.size())}, {"bed_height", record_number(height)}};
}

int surface(const PhaseRequest& r, Input in) {
  const Clock::time_point start = Clock::now();
  ProtocolRecord rec = static_record(r, in.bed.time, start);
  const ProtocolRecord found = identify_surface(in.bed, box_length_of(in.meta, r.input));
  rec.insert(rec.end(), found.begin(), found.end());
  const OutputClaim claim = check_output_path(r.output, {r.input});
  write_with_record(r.output, in.bed, in.meta, rec);
  std::printf("surface: %s surface grains, bed height %.4f; %s\n", record_field(found, "n_surface").c_str(),
              number_field(found, "bed_height"), r.output.c_str());
  return kExitDone;
}

// ---- flow runs (P5, P6, P7) -------------------------------------------------------------------------------
/// What a flow run measured on the surface set of its start state.
struct FlowRun {
  RunResult result;
  double f_p = 0.0;          ///< E33 at the end
  double u_g_mean = 0.0;     ///< E35 over the run's duration
  double u_g_final = 0.0;    ///< E34 at the end
  double f_e_final = 0.0;    ///< E36 at the end
};

/// Append the flow measurements to the run's output record (they need the start state, which run_scene
/// does not know): the output is rewritten with the fields added to its last record.
void add_fields(const std::string& output, const ProtocolRecord& fields) {
  StateFileMeta meta;
  const Bed bed = read_state_file(output, &meta);
  for (const auto& f : fields) meta.protocol.back().push_back(f);
  write_state_file(output, bed, meta);
}

/// The last /protocol record of a state file.
ProtocolRecord run_record(const std::string& path) {
  StateFileMeta meta;
  read_state_file(path, &meta);
  return meta.protocol.back();
}

ProtocolRecord flow_fields(const FlowRun& run) {
  return {{"f_p", record_number(run.f_p)}, {"u_g_mean", record_number(run.u_g_mean)},
          {"u_g_final", record_number(run.u_g_final)}, {"f_e_final", record_number(run.f_e_final)}};
}

/// One flow run from `in` at Θ in direction α for `duration` (stops at rest; with stop_on_erosion also once
/// f_p > protocol.erosion_fraction). A finished output is read back instead of run again. `series`: a CSV of
/// u_g(t), f_e(t), f_p(t) at every check.
FlowRun flow_run(const PhaseRequest& r, const Input& in, const std::string& phase, const std::string& output,
                 double theta, double alpha_deg, double duration, bool stop_on_erosion, const std::string& series,
                 ProtocolRecord fields) {
  SceneConfig c = with_duration(phase_config(r, in, fluid_keys(theta, alpha_deg), output), in.bed.time, duration);
  const double box = box_length_of(in.meta, r.input);
  const std::vector<Eigen::Index> surf = surface_of(in.bed, box);
  if (surf.empty()) throw FileError(error_message("state file '", shown_path(r.input), "': no surface grains"));
  const Eigen::VectorXd dir = flow_direction(c.physics.dim, alpha_deg);
  const double sigma_l = c.physics.grains.ratio(c.physics.dim);  // σ_l in units of σ_s (E33)
  const double v_f0 = c.physics.flow_speed();
  const double t0 = in.bed.time;
  FlowRun run;
  auto measure = [&](const Bed& end) {
    run.f_p = displaced_fraction(in.bed, end, surf, sigma_l);
    run.u_g_mean = mean_surface_velocity(in.bed, end, surf, dir, duration);
    run.u_g_final = surface_velocity(end, surf, dir);
    run.f_e_final = entrained_fraction(end, surf, dir, v_f0);
  };
  const std::string key = phase == "flow" ? request_key(r) : run_key(c);
  const PhaseOutput before = phase_output(output, phase, key);
  if (before == PhaseOutput::Other) refuse_other(output);
  if (before == PhaseOutput::Done) {  // finished before (a resumed P5 or P6)
    StateFileMeta meta;
    const Bed end = read_state_file(output, &meta);
    const ProtocolRecord& last = meta.protocol.back();
    run.result.outcome = record_field(last, "outcome");
    run.result.t_start = number_field(last, "t_start");
    run.result.t_end = number_field(last, "t_end");
    run.result.wall_s = number_field(last, "wall_s");
    run.result.bed = end;
    measure(end);
    return run;
  }
  RunOptions o = run_options(r, phase, in, key);
  o.creep_speed = c.protocol.creep_speed;
  o.record.insert(o.record.end(), {{"theta", record_number(theta)}, {"v_f0", record_number(v_f0)},
                                   {"alpha_deg", record_number(alpha_deg)}, {"duration", record_number(duration)},
                                   {"n_surface", std::to_string(surf.size())}});
  for (const auto& f : fields) o.record.push_back(f);
  const double erosion = c.protocol.erosion_fraction;
  if (stop_on_erosion)
    o.stop_when = [&](double, const Bed& bed) {
      return displaced_fraction(in.bed, bed, surf, sigma_l) > erosion ? std::string("eroded") : std::string();
    };
  std::unique_ptr<CheckedFile> csv;
  if (!series.empty()) {
    // a resumed run appends after the rows up to its checkpoint
    std::error_code ec;
    const bool resume = fs::exists(output + ".checkpoint.h5", ec) && fs::exists(series, ec);
    double t_resume = -1.0;
    if (resume) {
      StateFileMeta meta;  // read_resume_state fills both
      std::string used;
      t_resume = read_resume_state(output + ".checkpoint.h5", &meta, &used, false).time;
    }
    std::vector<std::string> rows;
    if (resume) {
      std::ifstream old(series);
      for (std::string line; std::getline(old, line);)
        if (rows.empty() || std::strtod(line.c_str(), nullptr) <= t_resume) rows.push_back(line);
    }
    csv = std::make_unique<CheckedFile>(series, false);
    if (rows.empty()) rows.push_back("t,u_g,f_e,f_p");
    for (const std::string& row : rows) csv->print("%s\n", row.c_str());
    o.on_check = [&](double t, const Bed& bed) {  // a row that does not fit ends the run (run_scene)
      csv->print("%.17g,%.9e,%.6f,%.6f\n", t - t0, surface_velocity(bed, surf, dir),
                 entrained_fraction(bed, surf, dir, v_f0), displaced_fraction(in.bed, bed, surf, sigma_l));
    };
  }
  run.result = integrate(c, o);
  if (csv) csv->close();
  if (run.result.status == kExitDone) {
    measure(run.result.bed);
    add_fields(output, flow_fields(run));
  }
  return run;
}

// P5: one flow run per Θ; passing = f_p ≤ protocol.erosion_fraction and the run ended at rest (or in creep)
int theta_c(const PhaseRequest& r, Input in) {
  const Clock::time_point start = Clock::now();
  const SceneConfig c = phase_config(r, in, fluid_keys(0.0, 0.0), r.output);
  const ProtocolSettings& p = c.protocol;
  if (!(p.theta_max >= p.theta_min))
    throw ConfigError(error_message("key 'protocol.theta_max' = ", p.theta_max, ": must be >= protocol.theta_min = ",
                                    p.theta_min));
  const std::string dir = strip_h5(r.output) + ".runs";
  const std::string table = strip_h5(r.output) + ".theta_c.csv";
  struct Row {
    double theta;
    FlowRun run;
    bool passes;
  };
  std::vector<Row> rows;
  auto run_theta = [&](double theta) -> int {
    char name[64];
    std::snprintf(name, sizeof name, "/theta_%.4f.h5", theta);
    FlowRun run = flow_run(r, in, "theta-c.run", dir + name, theta, 0.0, p.flow_duration, true, "", {});
    if (run.result.status != kExitDone) return run.result.status;
    const std::string& o = run.result.outcome;
    const bool at_rest = o == "rest" || (p.creep_passes && o == "creep");
    rows.push_back({theta, run, run.f_p <= p.erosion_fraction && at_rest});
    if (!r.quiet)
      std::fprintf(stderr, "demark theta-c: Theta = %.4g: %s, f_p = %.3f, t = %.6g, wall %.1f s -> %s\n", theta,
                   o.c_str(), run.f_p, run.result.t_end - run.result.t_start, run.result.wall_s,
                   rows.back().passes ? "passes" : "fails");
    return kExitDone;
  };
  // the coarse grid, ascending (all of it, or up to the first failure)
  const long n_grid = std::lround(std::floor((p.theta_max - p.theta_min) / p.theta_step + 1e-9));
  for (long k = 0; k <= n_grid; ++k) {
    const double theta = p.theta_min + static_cast<double>(k) * p.theta_step;
    if (const int s = run_theta(theta); s != kExitDone) return s;
    if (!rows.back().passes && !p.theta_full_grid) break;
  }
  double coarse_c = 0.0, first_failing = std::nan("");
  for (const Row& row : rows)
    if (row.passes) coarse_c = row.theta;
  for (const Row& row : rows)
    if (!row.passes && std::isnan(first_failing)) first_failing = row.theta;
  // contiguous: no passing value above a failing one
  bool contiguous = true;
  for (std::size_t k = 1; k < rows.size(); ++k)
    if (rows[k].passes && !rows[k - 1].passes) contiguous = false;
  // refinement above the largest passing grid value, up to the next grid value, until the first failure
  double theta_c = coarse_c;
  if (coarse_c > 0 && p.theta_refine > 0 && coarse_c + p.theta_step <= p.theta_max + 1e-9) {
    const long n_refine = std::lround(p.theta_step / p.theta_refine);
    for (long k = 1; k < n_refine; ++k) {
      const double theta = coarse_c + static_cast<double>(k) * p.theta_refine;
      if (const int s = run_theta(theta); s != kExitDone) return s;
      if (!rows.back().passes) break;
      theta_c = theta;
    }
  }
  // the table: one row per Θ run
  {
    CheckedFile f(table + ".tmp", false);
    f.print("theta,outcome,passes,f_p,u_g_mean,u_g_final,duration_reached,wall_s\n");
    for (const Row& row : rows)
      f.print("%.6g,%s,%d,%.6f,%.6e,%.6e,%.9g,%.3f\n", row.theta, row.run.result.outcome.c_str(),
              row.passes ? 1 : 0, row.run.f_p, row.run.u_g_mean, row.run.u_g_final,
              row.run.result.t_end - row.run.result.t_start, row.run.result.wall_s);
    f.close();
    fs::rename(table + ".tmp", table);
  }
  std::string grid;
  int n_creep_decided = 0;
  for (const Row& row : rows) {
    grid += (grid.empty() ? "" : " ") + record_number(row.theta) + ":" + row.run.result.outcome + ":" +
            (row.passes ? "pass" : "fail");
    n_creep_decided += row.passes && row.run.result.outcome == "creep";
  }
  ProtocolRecord rec = static_record(r, in.bed.time, start);
  rec.emplace_back("theta_c", record_number(theta_c));
  rec.emplace_back("theta_c_coarse", record_number(coarse_c));
  rec.emplace_back("first_failing", record_number(first_failing));
  rec.emplace_back("contiguous", contiguous ? "true" : "false");
  rec.emplace_back("passes_by_creep", std::to_string(n_creep_decided));
  rec.emplace_back("flow_duration", record_number(p.flow_duration));
  rec.emplace_back("runs", grid);
  const OutputClaim claim = check_output_path(r.output, {r.input});
  write_with_record(r.output, in.bed, in.meta, rec);
  if (!contiguous)
    std::fprintf(stderr, "demark: warning: theta-c: the passing set is not contiguous (%s)\n", grid.c_str());
  std::printf("theta-c: Theta_c = %.4g (first failing grid value %.4g, %s), %zu runs, wall %.1f s; %s, %s\n",
              theta_c, first_failing, contiguous ? "contiguous" : "NOT contiguous", rows.size(), seconds_since(start),
              table.c_str(), r.output.c_str());
  return kExitDone;
}

// P6: flow at Θ_p for T_d (early exit at rest), then rest with the flow off, then the surface again (P4)
int condition(const PhaseRequest& r, Input in) {
  const Clock::time_point start = Clock::now();
  const SceneConfig c = phase_config(r, in, fluid_keys(0.0, 0.0), r.output);
  const double theta_c = theta_c_of(c, in, r.input);
  const double theta_p = c.protocol.theta_ratio * theta_c;
  const std::string dir = strip_h5(r.output) + ".runs";
  const std::string flow_out = dir + "/flow.h5", rest_out = dir + "/rest.h5";
  FlowRun flow = flow_run(r, in, "condition.flow", flow_out, theta_p, 0.0, c.protocol.flow_duration, false, "",
                          {{"theta_c", record_number(theta_c)}, {"theta_ratio", record_number(c.protocol.theta_ratio)}});
  if (flow.result.status != kExitDone) return flow.result.status;
  PhaseRequest rest_request = r;
  rest_request.input = flow_out;
  const Input flowed = read_input(flow_out);
  SceneConfig rc = with_duration(phase_config(rest_request, flowed, fluid_keys(0.0, 0.0), rest_out), flowed.bed.time,
                                 c.protocol.rest_cap);
  RunResult rest;
  const PhaseOutput rested = phase_output(rest_out, "condition.rest", run_key(rc));
  if (rested == PhaseOutput::Other) refuse_other(rest_out);
  if (rested == PhaseOutput::Done) {
    StateFileMeta meta;
    rest.bed = read_state_file(rest_out, &meta);
    rest.outcome = record_field(meta.protocol.back(), "outcome");
  } else {
    RunOptions o = run_options(rest_request, "condition.rest", flowed, run_key(rc));
    o.creep_speed = c.protocol.creep_speed;
    rest = integrate(rc, o);
    if (rest.status != kExitDone) return rest.status;
  }
  // the conditioned bed: the rest state with its own surface set
  Input conditioned = read_input(rest_out);
  const ProtocolRecord found = identify_surface(conditioned.bed, box_length_of(conditioned.meta, rest_out));
  ProtocolRecord rec = static_record(r, conditioned.bed.time, start);
  rec.emplace_back("theta_c", record_number(theta_c));
  rec.emplace_back("theta_p", record_number(theta_p));
  rec.emplace_back("theta_ratio", record_number(c.protocol.theta_ratio));
  rec.emplace_back("flow_outcome", flow.result.outcome);
  rec.emplace_back("flow_f_p", record_number(flow.f_p));
  rec.emplace_back("rest_outcome", rest.outcome);
  rec.insert(rec.end(), found.begin(), found.end());
  const OutputClaim claim = check_output_path(r.output, {r.input});
  write_with_record(r.output, conditioned.bed, conditioned.meta, rec);
  std::printf("condition: Theta_p = %.4g (%.3g Theta_c): flow %s (f_p = %.3f), rest %s, %s surface grains, wall "
              "%.1f s; %s\n", theta_p, c.protocol.theta_ratio, flow.result.outcome.c_str(), flow.f_p,
              rest.outcome.c_str(), record_field(found, "n_surface").c_str(), seconds_since(start), r.output.c_str());
  if (rest.outcome != "rest")
    std::fprintf(stderr, "demark: warning: phase 'condition' rest ended '%s'\n", rest.outcome.c_str());
  return kExitDone;
}

// P7: Θ = protocol.theta_ratio · Θ_c in direction α for T_w; u_g(t), f_e(t) as a time series, ⟨u_g⟩ (E35)
int flow(const PhaseRequest& r, Input in) {
  const SceneConfig c = phase_config(r, in, fluid_keys(0.0, 0.0), r.output);
  const double theta_c = theta_c_of(c, in, r.input);
  const double theta = c.protocol.theta_ratio * theta_c;
  const double alpha = c.physics.fluid.flow_angle_deg;  // the only fluid key a flow phase takes from --set
  const double window = c.protocol.window > 0 ? c.protocol.window : (c.physics.dim == 2 ? 1e4 : 5e4);
  const std::string series = strip_h5(r.output) + ".series.csv";
  ProtocolRecord fields{{"theta_c", record_number(theta_c)}, {"theta_ratio", record_number(c.protocol.theta_ratio)}};
  FlowRun run = flow_run(r, in, "flow", r.output, theta, alpha, window, false, series, fields);
  if (run.result.status != kExitDone) return run.result.status;
  ProtocolRecord extra;  // flow_run recorded the measurements (flow_fields)
  extra.emplace_back("series", fs::path(series).filename().string());
  double star = std::nan("");
  if (!c.protocol.reference.empty()) {  // ⟨u_g⟩* = ⟨u_g⟩(this bed, α) / ⟨u_g⟩(control, α = 0) at the same Θ
    StateFileMeta ref;
    read_state_file(c.protocol.reference, &ref);
    const ProtocolRecord* control = nullptr;
    for (const ProtocolRecord& rec : ref.protocol)
      if (record_field(rec, "phase") == "flow") control = &rec;
    if (!control || record_field(*control, "u_g_mean").empty())
      throw FileError(error_message("protocol.reference '", shown_path(c.protocol.reference), "': no flow record "
                                    "with u_g_mean (the control bed's flow phase output)"));
    if (number_field(*control, "theta") != theta)
      throw ConfigError(error_message("key 'protocol.reference' = '", c.protocol.reference, "': its flow ran at "
                                      "Theta = ", number_field(*control, "theta"), ", this one at ", theta));
    star = run.u_g_mean / number_field(*control, "u_g_mean");
    extra.emplace_back("reference", c.protocol.reference);
    extra.emplace_back("u_g_star", record_number(star));
  }
  add_fields(r.output, extra);
  char buf[160];
  std::snprintf(buf, sizeof buf, ", Theta = %.4g, alpha = %g: <u_g> = %.4e (%.4g v_f0), f_p = %.3f%s", theta, alpha,
                run.u_g_mean, run.u_g_mean / number_field(run_record(r.output), "v_f0"), run.f_p,
                std::isnan(star) ? "" : (", <u_g>* = " + record_number(star)).c_str());
  return report("flow", run.result, r.output, buf);
}

// P8, §9, P9: per surface grain and direction F_gc⁰ (E41–E43), F_gc (trials of the grain alone), Θ_gc (E37);
// then M_c(α) = M(Θ_c) (E38), the fit E39 and, against the control bed's fgc output, ΔM_c^± (T11)
int fgc(const PhaseRequest& r, Input in) {
  const Clock::time_point start = Clock::now();
  const SceneConfig c = phase_config(r, in, fluid_keys(0.0, 0.0), r.output);
  PhysicsParams physics = c.physics;
  physics.box_length = box_length_of(in.meta, r.input);
  const std::vector<Eigen::Index> surf = surface_of(in.bed, physics.box_length);
  const bool has_theta_c = c.protocol.theta_c > 0 || !history_field(in.meta.protocol, "theta_c").empty();
  const double theta_c = has_theta_c ? theta_c_of(c, in, r.input) : std::nan("");
  std::vector<double> angles = {0.0, 180.0};
  if (c.physics.dim == 3) angles = {0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0};
  const Eigen::VectorXd phi = packing_fractions(in.bed, physics);
  DislodgingSettings settings;
  settings.integrator = c.integrator;
  settings.neighbor = c.neighbor;
  const std::string table = strip_h5(r.output) + ".fgc.csv";
  CheckedFile f(table + ".tmp", false);
  f.print("grain_id,alpha_deg,F0,F_gc,F_gc_over_F0_minus_1,phi,theta_gc,trials,creep,immovable,wall_s\n");
  ProtocolRecord rec = static_record(r, in.bed.time, start);
  std::vector<double> ratios, m_c;
  std::vector<std::vector<double>> theta_gc_of(angles.size());  // per direction, per surface grain
  long long n_creep = 0, n_immovable = 0, n_undefined = 0;
  for (std::size_t a = 0; a < angles.size(); ++a) {
    const double alpha = angles[a];
    std::vector<double>& theta_gc = theta_gc_of[a];
    for (const Eigen::Index g : surf) {
      const double f0 = analytic_dislodging_force(in.bed, physics.box_length, physics.grains.gravity, g, alpha);
      const std::int64_t id = in.bed.grain_id[static_cast<std::size_t>(g)];
      const DislodgingResult d = dislodging_force(physics, in.bed, id, alpha, f0, settings);
      PhysicsParams fluid = physics;
      fluid.fluid.viscosity = 0.1;
      const double tgc = grain_critical_shields(fluid, 2.0 * in.bed.radius[g], phi[g], d.force);
      theta_gc.push_back(tgc);
      const double ratio = d.force / f0 - 1.0;
      if (std::isfinite(ratio)) ratios.push_back(ratio);
      n_creep += d.creep, n_immovable += d.immovable, n_undefined += std::isnan(f0);
      f.print("%lld,%g,%.9e,%.9e,%.6e,%.6f,%.6e,%d,%d,%d,%.4f\n", static_cast<long long>(id), alpha, f0, d.force,
              ratio, phi[g], tgc, d.trials, d.creep ? 1 : 0, d.immovable ? 1 : 0, d.wall_seconds);
    }
    m_c.push_back(has_theta_c ? mobility(theta_gc, theta_c) : std::nan(""));
    rec.emplace_back(error_message("M_c_", alpha), record_number(m_c.back()));
    if (!r.quiet)
      std::fprintf(stderr, "demark fgc: alpha = %g: %zu surface grains, M_c = %.4f, wall %.1f s\n", alpha, surf.size(),
                   m_c.back(), seconds_since(start));
  }
  f.close();
  fs::rename(table + ".tmp", table);
  {  // M(Θ) (E38) per direction, Θ in steps of protocol.theta_refine (or theta_step) up to protocol.theta_max
    const std::string mobility_table = strip_h5(r.output) + ".mobility.csv";
    CheckedFile m(mobility_table + ".tmp", false);
    m.print("theta");
    for (const double alpha : angles) m.print(",M_%g", alpha);
    m.print("\n");
    const double step = c.protocol.theta_refine > 0 ? c.protocol.theta_refine : c.protocol.theta_step;
    const long n_theta = std::lround(c.protocol.theta_max / step);
    for (long k = 1; k <= n_theta; ++k) {
      const double theta = static_cast<double>(k) * step;
      m.print("%.6g", theta);
      for (const auto& theta_gc : theta_gc_of) m.print(",%.6f", mobility(theta_gc, theta));
      m.print("\n");
    }
    m.close();
    fs::rename(mobility_table + ".tmp", mobility_table);
  }
  // F_gc/F⁰ − 1 over the grains and directions where both are finite
  double mean = 0.0, sq = 0.0, worst = 0.0;
  for (const double x : ratios) mean += x / static_cast<double>(ratios.size());
  for (const double x : ratios) sq += (x - mean) * (x - mean), worst = std::max(worst, std::abs(x));
  const double sd = ratios.size() > 1 ? std::sqrt(sq / static_cast<double>(ratios.size() - 1)) : std::nan("");
  rec.emplace_back("n_surface", std::to_string(surf.size()));
  rec.emplace_back("theta_c", record_number(theta_c));
  rec.emplace_back("ratio_n", std::to_string(ratios.size()));
  rec.emplace_back("ratio_mean", record_number(mean));
  rec.emplace_back("ratio_sd", record_number(sd));
  rec.emplace_back("ratio_max_abs", record_number(worst));
  rec.emplace_back("n_creep", std::to_string(n_creep));
  rec.emplace_back("n_immovable", std::to_string(n_immovable));
  rec.emplace_back("n_f0_undefined", std::to_string(n_undefined));
  if (has_theta_c) {
    const CosineFit fit = fit_mobility_cosine(angles, m_c);
    rec.emplace_back("M_ac", record_number(fit.m_ac));
    rec.emplace_back("M_dc", record_number(fit.m_dc));
  }
  if (!c.protocol.reference.empty()) {  // ΔM_c^± = M_c(0°), M_c(180°) − M_c(control) (T11)
    StateFileMeta ref;
    read_state_file(c.protocol.reference, &ref);
    const std::string control = history_field(ref.protocol, "M_c_0");
    if (control.empty())
      throw FileError(error_message("protocol.reference '", shown_path(c.protocol.reference), "': no fgc record with "
                                    "M_c_0 (the control bed's fgc output)"));
    const double m_control = std::strtod(control.c_str(), nullptr);
    rec.emplace_back("reference", c.protocol.reference);
    rec.emplace_back("delta_M_c_plus", record_number(m_c.front() - m_control));
    rec.emplace_back("delta_M_c_minus", record_number(m_c.back() - m_control));
  }
  for (auto& [key, value] : rec)
    if (key == "wall_s") value = record_number(seconds_since(start));  // the record was begun before the trials
  const OutputClaim claim = check_output_path(r.output, {r.input});
  write_with_record(r.output, in.bed, in.meta, rec);
  std::printf("fgc: %zu surface grains x %zu directions, F_gc/F0 - 1 = %.4f +- %.4f (max |.| %.4f, n = %zu), M_c(0) = "
              "%.4f, wall %.1f s; %s, %s\n", surf.size(), angles.size(), mean, sd, worst, ratios.size(), m_c.front(),
              seconds_since(start), table.c_str(), r.output.c_str());
  return kExitDone;
}

// P10: Δ⟨φ⟩ (E40) of this bed's surface against the control bed's (protocol.reference), each over its own set
int compaction(const PhaseRequest& r, Input in) {
  const Clock::time_point start = Clock::now();
  const SceneConfig c = phase_config(r, in, {}, r.output);
  if (c.protocol.reference.empty())
    throw ConfigError("key 'protocol.reference' = \"\": phase 'compaction' compares with the control bed; name its "
                      "state file");
  const Input control = read_input(c.protocol.reference);
  PhysicsParams physics = c.physics;
  physics.box_length = box_length_of(in.meta, r.input);
  const std::vector<Eigen::Index> surf = surface_of(in.bed, physics.box_length);
  const std::vector<Eigen::Index> surf_control = surface_of(control.bed, box_length_of(control.meta, c.protocol.reference));
  const Eigen::VectorXd phi = packing_fractions(in.bed, physics), phi_control = packing_fractions(control.bed, physics);
  const double delta = surface_compaction(phi, surf, phi_control, surf_control);
  double mean = 0.0;
  for (const Eigen::Index g : surf) mean += phi[g] / static_cast<double>(surf.size());
  ProtocolRecord rec = static_record(r, in.bed.time, start);
  rec.emplace_back("reference", c.protocol.reference);
  rec.emplace_back("phi_surface_mean", record_number(mean));
  rec.emplace_back("delta_phi", record_number(delta));
  const OutputClaim claim = check_output_path(r.output, {r.input});
  write_with_record(r.output, in.bed, in.meta, rec);
  std::printf("compaction: <phi>_surf = %.5f, Delta<phi> = %+.5f against %s; %s\n", mean, delta,
              c.protocol.reference.c_str(), r.output.c_str());
  return kExitDone;
}

}  // namespace

const std::vector<std::string>& phase_kinds() {
  static const std::vector<std::string> kinds = {"vibrate",   "settle", "fix-base", "surface",   "theta-c",
                                                 "condition", "flow",   "fgc",      "compaction"};
  return kinds;
}

namespace {
/// The last /protocol record of `path` if it is a finished output of a phase of this kind; nothing if the file is
/// missing, damaged (run again) or unfinished.
std::optional<ProtocolRecord> finished_record(const std::string& path, const std::string& kind) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  try {
    StateFileMeta meta;
    read_state_file(path, &meta);
    if (meta.protocol.empty()) return std::nullopt;
    const std::string outcome = record_field(meta.protocol.back(), "outcome");
    if (record_field(meta.protocol.back(), "phase") != kind || outcome.empty() || outcome == "running")
      return std::nullopt;
    return meta.protocol.back();
  } catch (const FileError&) {
    return std::nullopt;
  }
}
}  // namespace

bool phase_done(const std::string& path, const std::string& kind) { return finished_record(path, kind).has_value(); }

std::string text_key(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a, 64 bits
  for (const unsigned char ch : text) h = (h ^ ch) * 1099511628211ull;
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string request_key(const PhaseRequest& r) {
  std::string text = r.kind + '\0' + r.input + '\0' + r.config_text;
  for (const std::string& o : r.overrides)
    if (std::find(kRunControlKeys.begin(), kRunControlKeys.end(), override_key(o)) == kRunControlKeys.end())
      text += '\0' + o;
  return text_key(text);
}

PhaseOutput phase_output(const std::string& path, const std::string& kind, const std::string& key) {
  const std::optional<ProtocolRecord> last = finished_record(path, kind);
  if (!last) return PhaseOutput::Missing;
  return record_field(*last, "request") == key ? PhaseOutput::Done : PhaseOutput::Other;
}

int run_phase(const PhaseRequest& r) {
  const auto& kinds = phase_kinds();
  if (std::find(kinds.begin(), kinds.end(), r.kind) == kinds.end()) {
    std::string list;
    for (const std::string& k : kinds) list += (list.empty() ? "" : ", ") + k;
    throw ConfigError(error_message("unknown phase '", r.kind, "' (expected one of ", list, ")"));
  }
  if (r.input == "lattice" && r.kind != "vibrate" && r.kind != "settle")
    throw ConfigError(error_message("phase '", r.kind, "' needs a state file as its input, not the lattice"));
  Input in = read_input(r.input);
  if (r.kind == "vibrate") return vibrate(r, in);
  if (r.kind == "settle") return settle(r, in);
  if (r.kind == "fix-base") return fix_base(r, std::move(in));
  if (r.kind == "surface") return surface(r, std::move(in));
  if (r.kind == "theta-c") return theta_c(r, std::move(in));
  if (r.kind == "condition") return condition(r, std::move(in));
  if (r.kind == "flow") return flow(r, std::move(in));
  if (r.kind == "compaction") return compaction(r, std::move(in));
  return fgc(r, std::move(in));
}

}  // namespace dem::protocols
