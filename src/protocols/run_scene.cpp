#include "run_scene.hpp"

#include "auto_method.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <signal.h>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>

#include "code_version.hpp"
#include "config_schema.hpp"
#include "dem_model.hpp"
#include "errors.hpp"
#include "integrator.hpp"
#include "lattice.hpp"
#include "scene.hpp"
#include "measures.hpp"
#include "preflight.hpp"
#include "snapshot_file.hpp"

namespace dem {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// /integrator's settings: the integrator.* and neighbor.* keys under their short names ("method", "skin"),
/// strings as they are, everything else as TOML text
std::vector<std::pair<std::string, std::string>> integrator_settings(const SceneConfig& c) {
  std::vector<std::pair<std::string, std::string>> settings;
  for (const ConfigKey& k : config_schema()) {
    const std::string dotted = k.dotted;
    const std::size_t dot = dotted.find('.');
    const std::string table = dotted.substr(0, dot);
    if (table != "integrator" && table != "neighbor") continue;
    const KeyValue v = k.get(c);
    const std::string* str = std::get_if<std::string>(&v);
    settings.emplace_back(dotted.substr(dot + 1), str ? *str : toml_text(v));
  }
  return settings;
}

StateFileMeta make_meta(const SceneConfig& config, const DemModel& model, double t, const RunStats& stats,
                        std::vector<ProtocolRecord> protocol) {
  StateFileMeta meta;
  meta.protocol = std::move(protocol);
  meta.code_version = code_version();
  meta.config_text = config.text;
  meta.plate_height = model.physics().plate.height(t);
  meta.plate_velocity = model.physics().plate.velocity(t);
  record_parameters(config, &meta);
  meta.integrator_settings = integrator_settings(config);
  meta.stats = stats;
  return meta;
}

std::string format_duration(double s) {
  if (!std::isfinite(s)) return "?";
  char buf[64];
  if (s < 120) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 7200) std::snprintf(buf, sizeof buf, "%.1fmin", s / 60);
  else std::snprintf(buf, sizeof buf, "%.1fh", s / 3600);
  return buf;
}

// SIGTERM / SIGINT (a batch system's time limit, Ctrl-C): the run stops at its next check and writes a checkpoint
// it can resume from; a second signal kills at once — unless it comes within 1 s of the first: `timeout` (and batch
// systems that signal the process group) send the same signal to the process and to its group, i.e. twice, and the
// second copy used to kill a run before its checkpoint (seen in CI: status 143, no checkpoint).
// Outside a run (between the phases of a chain, in a phase's own loops) a signal acts at once, as by default;
// during start-up (from main's first line to the first run) it waits for the run's first check.
volatile std::sig_atomic_t g_stop_signal = 0;
volatile std::sig_atomic_t g_runs = 0;       // run_scene calls in progress
volatile std::sig_atomic_t g_starting = 0;   // main started and no run has begun yet
timespec g_first_signal{};  // written by the handler at the first signal only
extern "C" void request_stop(int sig) {
  if (g_runs == 0 && g_starting == 0) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);  // async-signal-safe (POSIX)
  if (g_stop_signal == 0) {
    g_first_signal = now;
    g_stop_signal = sig;
    return;
  }
  const double since =
      double(now.tv_sec - g_first_signal.tv_sec) + 1e-9 * double(now.tv_nsec - g_first_signal.tv_nsec);
  if (since >= 1.0) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}
void set_stop_handlers() {
  std::signal(SIGTERM, request_stop);
  std::signal(SIGINT, request_stop);
}
/// While run_scene runs: signals stop it at its next check
struct ActiveRun {
  ActiveRun() {
    set_stop_handlers();
    ++g_runs;
    g_starting = 0;  // a signal of the start-up is the run's now (g_stop_signal stays set)
  }
  ~ActiveRun() { --g_runs; }
};

/// --resume continues a run: its physics (the scene, grains, contact, fluid and plate keys, derived defaults
/// resolved) must be the one the resumed state was computed with, as recorded in its /parameters; a config that
/// differs (a forgotten --set, another config file) would silently change the run's equations midway.
void check_resumed_physics(const SceneConfig& config, const StateFileMeta& file, const std::string& path) {
  StateFileMeta now;
  record_parameters(config, &now);
  auto physics = [](const std::string& key) {
    for (const char* table : {"scene.", "grains.", "contact.", "fluid.", "plate."})
      if (key.rfind(table, 0) == 0) return true;
    return false;
  };
  auto refuse = [&](const std::string& key, const std::string& value, const std::string& recorded) {
    throw ConfigError(error_message("key '", key, "' = ", value, ": the run resumed from '", shown_path(path),
                                    "' used ", recorded, "; a resumed run keeps its physics (pass the config it "
                                    "was started with, or start a new run from that state with bed.source)"));
  };
  for (const auto& [key, value] : now.parameters)
    for (const auto& [k, recorded] : file.parameters)
      if (k == key && physics(key) && !(value == recorded)) refuse(key, format_double(value), format_double(recorded));
  for (const auto& [key, text] : now.parameter_texts)
    for (const auto& [k, recorded] : file.parameter_texts)
      if (k == key && physics(key) && text != recorded) refuse(key, text, recorded);
}

/// §8.0: how a run that reached its end without S(tol) ended — `creep` if every mobile grain has |F|, |T| < tol
/// and |v|, |ω| < creep_speed, else `capped`
std::string capped_outcome(const BedDiagnostics& d, double tol, double creep_speed) {
  const bool balanced = d.max_force < tol && d.max_torque < tol;
  return balanced && d.max_speed < creep_speed && d.max_spin < creep_speed ? "creep" : "capped";
}

constexpr const char* kRunning = "running";  // the outcome of the record a checkpoint carries

}  // namespace

void install_stop_handlers() {
  g_starting = 1;
  set_stop_handlers();
  // a signal blocked by the parent (and maybe already pending) reaches the handler now, not never
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigprocmask(SIG_UNBLOCK, &set, nullptr);
}

void end_of_startup() {
  if (g_starting == 0) return;
  g_starting = 0;
  if (const int sig = g_stop_signal; sig != 0) {  // taken during start-up, and no run came to act on it
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}

std::string record_number(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  for (int p = 1; p <= 17; ++p) {  // the shortest text that reads back as x
    char b[32];
    std::snprintf(b, sizeof b, "%.*g", p, x);
    if (std::strtod(b, nullptr) == x) return b;
  }
  return buf;
}

std::string format_rest_report(const BedDiagnostics& d, double tol) {
  std::string out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "max |F|, |T|      %.3e, %.3e   (S tolerance %.3g)\nmax |v|, |w|      %.3e, %.3e\n",
                d.max_force, d.max_torque, tol, d.max_speed, d.max_spin);
  out += buf;
  std::snprintf(buf, sizeof buf,
                "contacts at cap   %lld (K_t|xi_t| >= mu K delta), largest slip speed %.3e\n"
                "single-contact spinners %lld (|w.n| >= tol on a grain's only contact)\n",
                static_cast<long long>(d.n_at_cap), d.max_slip_speed,
                static_cast<long long>(d.n_single_contact_spinners));
  out += buf;
  if (d.blockers.empty()) {
    out += "holding S back    none (S holds)\n";
  } else {
    out += "holding S back   ";
    for (const BedDiagnostics::Blocker& b : d.blockers) {
      std::snprintf(buf, sizeof buf, " id %lld %s = %.2e;", static_cast<long long>(b.grain_id), b.quantity, b.value);
      out += buf;
    }
    out += "\n";
  }
  return out;
}

void record_parameters(const SceneConfig& config, StateFileMeta* meta) {
  // the values the run used: derived defaults resolved (box length and dt are resolved by run_scene)
  SceneConfig used = config;
  used.physics.grains.size_ratio = config.physics.grains.ratio(config.physics.dim);
  used.physics.contact.wall_friction = config.physics.contact.mu_wall();
  meta->parameters = config_numbers(used);
  meta->parameters.emplace_back("derived.flow_speed", used.physics.flow_speed());  // v_f0 of E28
  meta->parameter_texts = config_texts(used);
}

int run_scene(SceneConfig config, const RunOptions& options) {
  // main installs the handlers before it parses anything; a signal since then (or while the bed and the model
  // are built) stops the run at its first check with a checkpoint
  const ActiveRun active;
  // 1. the initial bed; everything that can be checked is checked before the run computes anything
  Bed bed;
  StateFileMeta file_meta;
  std::string input;  // the state file the bed comes from, "" for the lattice
  if (!options.resume.empty()) bed = read_resume_state(options.resume, &file_meta, &input);
  else if (config.bed.source != "lattice") bed = read_state_file(input = config.bed.source, &file_meta);
  else check_lattice(config);
  const bool from_file = !input.empty();
  const std::string bed_origin = from_file ? "state file '" + shown_path(input) + "'" : "the P0 lattice";
  if (from_file) check_memory(bed.n_grains(), bed_origin);
  else bed = make_lattice_bed(config);
  if (bed.dim != config.physics.dim)
    throw ConfigError(error_message("key 'scene.dim' = ", config.physics.dim, ": the initial bed (", bed_origin,
                                    ") is ", bed.dim, "D"));
  const std::string box_from =
      config.physics.box_length > 0 ? error_message("key 'scene.box_length' = ", config.physics.box_length)
      : from_file ? bed_origin + " (its scene.box_length)"
                  : error_message("keys 'bed.sites_x' = ", config.bed.sites_x, ", 'bed.lattice_factor' = ",
                                  config.bed.lattice_factor, ", 'grains.size_ratio' (derived box length)");
  config.physics.box_length = resolve_box_length(config, from_file ? &file_meta : nullptr);
  // integrator.method = "auto": the method its rules choose for this scene (auto_method.hpp), named in the
  // banner and the record
  const std::string auto_rule = protocols::resolve_auto_method(config);
  const bool dt_derived = config.integrator.dt <= 0;
  if (dt_derived) config.integrator.dt = default_time_step(config.physics);
  check_run_scales(config, bed.time, box_from, dt_derived, bed_origin);
  if (!options.resume.empty()) check_resumed_physics(config, file_meta, input);
  const PlateParams& plate = config.physics.plate;
  if (plate.vibrate && !(plate.vibration_end > bed.time))
    throw ConfigError(error_message("key 'plate.vibration_end' = ", plate.vibration_end, ": the vibration would end "
                                    "before the bed's time t = ", bed.time, " (", bed_origin, "); `demark phase "
                                    "vibrate` starts it at the bed's time"));
  // the bed's history (/protocol) and this phase's start and wall time so far: a checkpoint carries the phase's
  // record as "running", which a resumed run takes up again
  std::vector<ProtocolRecord> protocol_history = options.history ? *options.history : file_meta.protocol;
  double phase_start = bed.time, wall_before = 0.0;
  const ProtocolRecord* running = nullptr;  // the checkpoint's record of this phase, when resuming
  if (!options.resume.empty() && !file_meta.protocol.empty() &&
      record_field(file_meta.protocol.back(), "outcome") == kRunning) {
    running = &file_meta.protocol.back();
    phase_start = std::strtod(record_field(file_meta.protocol.back(), "t_start").c_str(), nullptr);
    wall_before = std::strtod(record_field(file_meta.protocol.back(), "wall_s").c_str(), nullptr);
    if (!options.history) protocol_history.pop_back();
  }
  const std::string output = config.run.output;
  const OutputClaim claim =
      check_output_path(output, {input, config.bed.source == "lattice" ? std::string() : config.bed.source});

  std::unique_ptr<DemModel> model = make_model(config, bed);
  // Verlet → ARKODE or ERK → IMEX/DIRK hand-over (integrator.handover_method): its settings are checked now, not
  // hours into the run; a run resumed from a state written after the hand-over goes on with the second method at once
  const bool handover = config.integrator.handover_method != HandoverMethod::None;
  const IntegratorSettings handed_over = handover_settings(config.integrator);
  if (handover) check_integrator_settings(handed_over);
  const bool resumed_after_handover = handover && !options.resume.empty() && file_meta.stats.has("handover_time");
  bool handover_pending = handover && !resumed_after_handover;
  // a checkpoint's /integrator/resume: what the integrator and this loop carry from one check to the next
  const ResumeState* resume = !options.resume.empty() && !file_meta.resume.empty() ? &file_meta.resume : nullptr;
  // first check of the current run of slow checks (kept across a resume: the hold goes on where it was)
  double slow_since = resume ? resume->number("run.handover_slow_since", std::numeric_limits<double>::quiet_NaN())
                             : std::numeric_limits<double>::quiet_NaN();
  std::unique_ptr<Integrator> integrator =
      make_integrator(*model, resumed_after_handover ? handed_over : config.integrator, config.neighbor, bed.time,
                      model->initial_state(), resume);
  // after a hand-over: the first part's counters ("verlet_steps", …, or "erk_steps", …) and "handover_time"
  RunStats carried;
  const std::string first_part = is_verlet(config.integrator.method) ? "verlet" : method_name(config.integrator.method);

  const std::string checkpoint = output + ".checkpoint.h5";
  const std::string previous = previous_checkpoint(checkpoint);
  const std::string failed = output + ".failed.h5";
  remove_stale_tmp({output, checkpoint, failed});  // left by a write that was killed midway
  {  // the output's .tmp; checkpoints: a signal's or the wall limit's one, or two kept and a third being written
    const int copies = config.run.checkpoint_interval > 0 ? 3 : 2;
    const double t = integrator->time();
    StateFileMeta meta = make_meta(config, *model, t, integrator->stats(), protocol_history);
    meta.resume = integrator->resume_state();  // a checkpoint's extra arrays
    check_free_space(output, state_file_bytes(model->bed_at(t, integrator->state().data()), meta), copies);
  }
  // statistics of the whole run: a resumed run adds the counters stored with the state it resumed from
  auto run_stats = [&] {
    RunStats s = integrator->stats();
    for (const auto& [name, value] : carried.counters) s.add(name, value);
    if (!options.resume.empty() && file_meta.stats.integrator == s.integrator)
      for (const auto& [name, value] : file_meta.stats.counters) s.add(name, value);
    return s;
  };
  const Clock::time_point start = Clock::now();
  double max_overlap_seen = 0.0;  // P1's, at the checks; a resumed vibration goes on from its checkpoint's
  if (running) max_overlap_seen = std::strtod(record_field(*running, "max_overlap_at_checks").c_str(), nullptr);
  bool warned_overlap = max_overlap_seen > config.run.overlap_warn;
  // this phase's /protocol record: what it was, how it ended, what it cost, then the phase's own fields
  auto phase_record = [&](const std::string& outcome) {
    ProtocolRecord r{{"phase", options.phase}, {"outcome", outcome}, {"t_start", record_number(phase_start)},
                     {"t_end", record_number(integrator->time())},
                     {"wall_s", record_number(wall_before + seconds_since(start))},
                     {"integrator", method_name(config.integrator.method)}};
    if (handover) r.emplace_back("handover_method", method_name(handed_over.method));
    if (!auto_rule.empty()) r.emplace_back("auto", auto_rule);
    if (plate.vibrate) r.emplace_back("max_overlap_at_checks", record_number(max_overlap_seen));
    for (const auto& [name, value] : run_stats().counters) r.emplace_back("stats." + name, record_number(value));
    for (const auto& field : options.record) r.push_back(field);
    return r;
  };
  double t0 = 0.0;  // the origin of the check times (set below; a resumed run keeps the first run's)
  auto save_with = [&](const std::string& path, const std::string& outcome) {
    const double t = integrator->time();
    std::vector<ProtocolRecord> protocol = protocol_history;
    protocol.push_back(phase_record(outcome));
    StateFileMeta meta = make_meta(config, *model, t, run_stats(), std::move(protocol));
    if (outcome == kRunning) {  // a state to resume from: what the next step and the next check need
      meta.resume = integrator->resume_state();
      meta.resume.numbers.emplace_back("run.check_origin", t0);
      if (!std::isnan(slow_since)) meta.resume.numbers.emplace_back("run.handover_slow_since", slow_since);
    }
    write_state_file(path, model->bed_at(t, integrator->state().data()), meta);
  };
  auto save = [&](const std::string& path) { save_with(path, kRunning); };
  // the last two checkpoints are kept: a kill or a damaged file costs one interval, not the run. After a
  // fallback to the previous checkpoint the newest is the damaged one: replace it instead of keeping it.
  bool rotate = input != previous;
  double t_checkpoint = std::numeric_limits<double>::quiet_NaN();  // of the last checkpoint written
  auto save_checkpoint = [&] {
    std::error_code ec;
    const bool rotated =
        rotate && std::filesystem::is_regular_file(checkpoint, ec) && (std::filesystem::rename(checkpoint, previous, ec), !ec);
    try {
      save(checkpoint);
    } catch (const FileError&) {
      if (rotated) std::filesystem::rename(previous, checkpoint, ec);  // the last good one stays the newest
      throw;
    }
    rotate = true;
    t_checkpoint = integrator->time();
  };
  // a state file or the history that cannot be written (a full disk): the run ends at once, with one line that
  // names the file and says what a resume would start from; the files already written stay as they are
  auto stop_on_write_error = [&](const FileError& e) {
    std::error_code ec;
    const std::string kept = std::filesystem::is_regular_file(checkpoint, ec)
                                 ? error_message("; the last good checkpoint is ", shown_path(checkpoint),
                                                 std::isnan(t_checkpoint) ? std::string()
                                                                          : error_message(" (t = ", t_checkpoint, ")"))
                                 : std::string("; no checkpoint was written");
    std::fprintf(stderr, "demark: %s at t = %.9g%s\n", e.what(), integrator->time(), kept.c_str());
    if (options.result) options.result->status = kExitBadInput;
    return kExitBadInput;
  };

  // check times t0 + k·Δt_chk: a resumed run keeps the grid of the run it continues, so that its checks (and a
  // hand-over decided at them) fall where the uninterrupted run's would
  t0 = resume ? resume->number("run.check_origin", integrator->time()) : integrator->time();
  const double t_begin = integrator->time(), t_end = config.run.t_end;
  const FluidParams& fluid = config.physics.fluid;
  if (!options.quiet) {
    std::string physics = error_message("nu = ", fluid.viscosity);
    if (fluid.shields > 0)
      physics += error_message(", Theta = ", fluid.shields, " (v_f0 = ", config.physics.flow_speed(),
                               "), alpha = ", fluid.flow_angle_deg, " deg");
    if (plate.vibrate)
      physics += error_message(", plate z0 = ", plate.amplitude, ", w_b = ", plate.frequency, " until t = ",
                               plate.vibration_end);
    std::fprintf(stderr, "demark %s: %dD, %lld grains (%lld mobile), %s, %s%s%s, dt = %.4g, from t = %.6g to %.6g%s\n",
                 options.phase.c_str(), config.physics.dim, static_cast<long long>(bed.n_grains()),
                 static_cast<long long>(bed.n_mobile()), physics.c_str(),
                 method_name(resumed_after_handover ? handed_over.method : config.integrator.method),
                 handover_pending ? ", then " : "", handover_pending ? method_name(handed_over.method) : "",
                 config.integrator.dt, t_begin, t_end, config.run.stop_at_rest ? " or rest" : "");
    if (!auto_rule.empty()) std::fprintf(stderr, "demark: integrator.method = \"auto\": %s\n", auto_rule.c_str());
  }
  Clock::time_point last_progress = start, last_checkpoint = start;
  std::string hook_outcome;  // set when options.stop_when ends the run
  bool at_rest = false;
  const double tol = config.run.stop_tolerance, dt_check = config.run.check_interval;
  // the largest k with t0 + k·Δt_chk <= t, in the arithmetic of the check times themselves: the quotient
  // (t − t0)/Δt_chk alone can round below k when a step lands on a check time, which then never advances
  auto checks_at_or_before = [&](double t) {
    auto k = static_cast<long long>(std::floor((t - t0) / dt_check));
    while (t0 + static_cast<double>(k + 1) * dt_check <= t) ++k;
    while (k > 0 && t0 + static_cast<double>(k) * dt_check > t) --k;
    return k;
  };
  long long checks_done = checks_at_or_before(integrator->time());  // check times are t0 + k·Δt_chk (§8.0)
  // the rest report as a time series: one row at the first check at or after each multiple of history_interval
  const std::string history_path = output + ".history.csv";
  std::unique_ptr<CheckedFile> history;
  double next_history = t0;
  if (config.run.history_interval > 0) {
    const bool append = !options.resume.empty() && std::filesystem::exists(history_path);
    history = std::make_unique<CheckedFile>(history_path, append);
    if (!append)
      history->print("t,wall_s,kinetic_energy,max_force,max_torque,max_speed,max_spin,contacts,plate_contacts,at_cap,"
                     "max_slip_speed,single_contact_spinners,bed_height,packing_fraction,max_overlap\n");
  }
  // snapshots at phase_start + k·snapshot_interval (the first check at or after each), and the final state
  std::unique_ptr<SnapshotFile> snapshots;
  const double h_snap = config.run.snapshot_interval;
  double next_snapshot = std::numeric_limits<double>::infinity();
  auto write_snapshot = [&](double t, const double* y) {
    const Bed now = model->bed_at(t, y);
    snapshots->append(now, protocols::packing_fractions(now, config.physics));
    next_snapshot = phase_start + (std::floor((t - phase_start) / h_snap) + 1.0) * h_snap;
  };
  if (h_snap > 0) {
    const bool resumed = !options.resume.empty();
    snapshots = std::make_unique<SnapshotFile>(output + ".snapshots.h5", bed,
                                               resumed ? t_begin : std::numeric_limits<double>::quiet_NaN());
    if (resumed) next_snapshot = phase_start + (std::floor((t_begin - phase_start) / h_snap) + 1.0) * h_snap;
    else write_snapshot(t_begin, integrator->state().data());
  }
  auto write_history = [&](double t, const BedDiagnostics& d) {
    history->print("%.9g,%.4f,%.6e,%.6e,%.6e,%.6e,%.6e,%lld,%lld,%lld,%.6e,%lld,%.6f,%.6f,%.6e\n", t,
                   seconds_since(start), d.kinetic_energy, d.max_force, d.max_torque, d.max_speed, d.max_spin,
                   static_cast<long long>(d.n_contacts), static_cast<long long>(d.n_plate_contacts),
                   static_cast<long long>(d.n_at_cap), d.max_slip_speed,
                   static_cast<long long>(d.n_single_contact_spinners), d.bed_height, d.packing_fraction,
                   d.max_overlap);
  };
  try {
    while (integrator->time() < t_end) {
      // a check never ends a step: advance past the next check time, cutting steps only at t_end and at
      // the end of the plate's vibration (a discontinuity of the rhs) (§8.0)
      const double t_now = integrator->time();
      const double t_stop = plate.active(t_now) && plate.vibration_end < t_end ? plate.vibration_end : t_end;
      // checks_done counts the check times at or before t_now, so this is the next one (one step may pass several)
      const double t_check = t0 + static_cast<double>(checks_done + 1) * dt_check;
      if (!(t_check > t_now))
        throw ConfigError(error_message("key 'run.check_interval' = ", dt_check, ": does not advance t = ", t_now));
      integrator->advance_past(std::min(t_check, t_stop), t_stop);
      const double t = integrator->time();
      checks_done = checks_at_or_before(t);
      const double* y = integrator->state().data();
      // backstop of the finiteness invariant (the integrators check every step): never test or save NaN
      const std::vector<double>& state = integrator->state();
      if (!std::all_of(state.begin(), state.end(), [](double v) { return std::isfinite(v); }))
        throw IntegrationError(error_message("non-finite state at t = ", t, " after an accepted step"));
      const bool was_at_rest = at_rest;
      at_rest = model->at_rest(t, y, tol);
      if (snapshots && (t >= next_snapshot || t >= t_end)) write_snapshot(t, y);
      if (options.stop_when || options.on_check) {
        const Bed now = model->bed_at(t, y);
        if (options.stop_when) hook_outcome = options.stop_when(t, now);
        if (options.on_check) options.on_check(t, now);
      }
      // P1: the largest overlap at the checks while the plate moves (a full diagnostics pass: not after it),
      // recorded and warned about once (§12.1)
      if (plate.vibrate && t <= plate.vibration_end) {
        max_overlap_seen = std::max(max_overlap_seen, model->diagnostics(t, y, tol).max_overlap);
        if (!warned_overlap && max_overlap_seen > config.run.overlap_warn) {
          std::fprintf(stderr, "demark: warning: overlap %.3g exceeds run.overlap_warn = %.3g (SPEC §12.1)\n",
                       max_overlap_seen, config.run.overlap_warn);
          warned_overlap = true;
        }
      }
      // rest is reported once: where the run stops at rest, or (run.stop_at_rest = false) where the bed comes to
      // rest — not at every check after it
      const bool report_rest = at_rest && (config.run.stop_at_rest || !was_at_rest);
      if (history && (t >= next_history || report_rest || t >= t_end)) {
        write_history(t, model->diagnostics(t, y, tol));
        const double h = config.run.history_interval;
        next_history = t0 + (std::floor((t - t0) / h) + 1.0) * h;
      }
      const double wall = seconds_since(start);
      if (!options.quiet &&
          (seconds_since(last_progress) >= config.run.progress_interval || report_rest || t >= t_end)) {
        const BedDiagnostics d = model->diagnostics(t, y, tol);
        max_overlap_seen = std::max(max_overlap_seen, d.max_overlap);
        if (!warned_overlap && d.max_overlap > config.run.overlap_warn) {
          std::fprintf(stderr, "demark: warning: overlap %.3g exceeds run.overlap_warn = %.3g (SPEC §12.1)\n",
                       d.max_overlap, config.run.overlap_warn);
          warned_overlap = true;
        }
        const double rate = (t - t_begin) / std::max(wall, 1e-9);
        std::fprintf(stderr,
                     "  %s t = %-11.6g (%.1f%%)  rate = %.4g t.u./s  ETA %s  KE = %.3e  |F|,|T|,|v|,|w| max = %.2e "
                     "%.2e %.2e %.2e  at cap %lld  slip %.2e  spinners %lld  overlap %.3g\n",
                     options.phase.c_str(), t, 100.0 * (t - phase_start) / std::max(t_end - phase_start, 1e-300),
                     rate, format_duration((t_end - t) / rate).c_str(), d.kinetic_energy, d.max_force,
                     d.max_torque, d.max_speed, d.max_spin, static_cast<long long>(d.n_at_cap), d.max_slip_speed,
                     static_cast<long long>(d.n_single_contact_spinners), d.max_overlap);
        last_progress = Clock::now();
      }
      // before any checkpoint of this check: a run resumed from it must find the hand-over state of this check
      const bool continues = hook_outcome.empty() && !(at_rest && config.run.stop_at_rest);
      // hand over once |v|max < handover_speed (plate at rest) has held at every check for handover_hold
      const double speed = handover_pending && !plate.active(t) ? model->max_grain_speed(t, y)
                                                                  : std::numeric_limits<double>::infinity();
      const bool slow = speed < config.integrator.handover_speed;
      if (!slow) slow_since = std::numeric_limits<double>::quiet_NaN();
      else if (std::isnan(slow_since)) slow_since = t;
      if (slow && t - slow_since >= config.integrator.handover_hold && continues) {
        for (const auto& [name, value] : run_stats().counters) carried.set(first_part + "_" + name, value);
        carried.set("handover_time", t);
        if (!options.quiet)
          std::fprintf(stderr, "demark: t = %.6g: |v|max = %.3g < integrator.handover_speed = %.3g since t = %.6g: "
                               "%s hands over to %s\n", t, speed, config.integrator.handover_speed, slow_since,
                       method_name(config.integrator.method), method_name(handed_over.method));
        integrator = make_integrator(*model, handed_over, config.neighbor, t, integrator->state());
        handover_pending = false;
      }
      if (config.run.checkpoint_interval > 0 && seconds_since(last_checkpoint) >= config.run.checkpoint_interval) {
        save_checkpoint();
        last_checkpoint = Clock::now();
      }
      if (!hook_outcome.empty()) break;
      const bool wall_limit = config.run.wall_limit > 0 && wall >= config.run.wall_limit;
      if ((g_stop_signal != 0 || wall_limit) && !(at_rest && config.run.stop_at_rest) && t < t_end) {
        save_checkpoint();
        const std::string why = g_stop_signal != 0 ? error_message("signal ", static_cast<int>(g_stop_signal))
                                                   : error_message("run.wall_limit = ", config.run.wall_limit, " s");
        std::fprintf(stderr, "demark: %s at t = %.9g: checkpoint written to %s (continue with the same command%s); "
                             "%s not written\n", why.c_str(), integrator->time(), shown_path(checkpoint).c_str(),
                     options.phase == "run" ? " and --resume" : "", shown_path(output).c_str());
        const int status = g_stop_signal != 0 ? 128 + static_cast<int>(g_stop_signal) : kExitWallLimit;
        if (options.result) options.result->status = status;
        return status;
      }
      if (at_rest && config.run.stop_at_rest) break;
    }
  } catch (const FileError& e) {
    try {  // a history row that did not fit: a checkpoint may still fit, and the run continues from there
      save_checkpoint();
    } catch (const FileError&) {
    }
    return stop_on_write_error(e);
  } catch (const IntegrationError& e) {
    std::fprintf(stderr, "demark: integration failed: %s\n", e.what());
    try {
      save(failed);  // refuses a non-finite state: a failure file is always a state one can resume from
    } catch (const FileError& f) {
      std::fprintf(stderr, "demark: no failure state saved: %s\n", f.what());
      return 2;
    }
    std::fprintf(stderr, "demark: last good state (t = %.9g) written to %s; %s left untouched\n", integrator->time(),
                 shown_path(failed).c_str(), shown_path(output).c_str());
    if (options.result) options.result->status = kExitFailed;
    return kExitFailed;
  }
  const double t_final = integrator->time();
  const BedDiagnostics d = model->diagnostics(t_final, integrator->state().data(), tol);
  const std::string outcome = !hook_outcome.empty() ? hook_outcome
                              : at_rest             ? "rest"
                              : options.creep_speed > 0 ? capped_outcome(d, tol, options.creep_speed)
                                                        : "done";
  try {
    save_with(output, outcome);
  } catch (const FileError& e) {
    return stop_on_write_error(e);
  }
  std::error_code ec;
  std::filesystem::remove(checkpoint, ec);  // the output supersedes them
  std::filesystem::remove(previous, ec);

  const double t = t_final;
  const RunStats stats = run_stats();
  if (options.result) {
    RunResult& r = *options.result;
    r.status = kExitDone;
    r.outcome = outcome;
    r.t_start = phase_start;
    r.t_end = t;
    r.wall_s = wall_before + seconds_since(start);
    r.stats = stats;
    r.diagnostics = d;
    r.bed = model->bed_at(t, integrator->state().data());
  }
  if (!options.summary) return kExitDone;
  std::printf("t = %.6g (%s), wall %.3f s\n", t, at_rest ? "at rest: S(tol) holds" : "not at rest: S(tol) fails",
              seconds_since(start));
  std::printf("grains %lld (mobile %lld), contacts %lld + %lld on the plate, bed height %.4f, packing %.4f\n",
              static_cast<long long>(d.n_grains), static_cast<long long>(d.n_mobile),
              static_cast<long long>(d.n_contacts), static_cast<long long>(d.n_plate_contacts), d.bed_height,
              d.packing_fraction);
  std::printf("kinetic energy %.6e, elastic energy %.6e, max overlap %.6e\n", d.kinetic_energy, d.elastic_energy,
              d.max_overlap);
  std::printf("%s", format_rest_report(d, tol).c_str());
  std::printf("%s", stats.format().c_str());
  std::printf("state written to %s\n", output.c_str());
  return kExitDone;
}

}  // namespace dem
