// main.cpp — the `demark` command line: it parses and dispatches; the work is in src/protocols.
//   demark run [CONFIG] [--set key=value]... [--resume FILE] [--quiet]
//   demark phase KIND INPUT OUTPUT [--config FILE] [--set key=value]... [--quiet]
//   demark chain CHAIN [--set key=value]... [--quiet]
//   demark control-bed DIRECTORY [--config FILE] [--set key=value]... [--quiet]
//   demark sweep SWEEP [-j N] [--status | --aggregate | --snakemake DIR] [--quiet]
//   demark export STATE [--xyz FILE] [--vtk FILE]
//   demark inspect FILE
//   demark default-config | keys
// Errors: one line on stderr, exit status 1 (bad input), 2 (integration failure; state saved), 3 (run.wall_limit;
// checkpoint written), 128 + signal (SIGINT, SIGTERM; checkpoint written).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <new>
#include <fstream>
#include <sstream>

#include "chain.hpp"
#include "config.hpp"
#include "config_schema.hpp"
#include "errors.hpp"
#include "export.hpp"
#include "float_env.hpp"
#include "inspect.hpp"
#include "phases.hpp"
#include "preflight.hpp"
#include "run_scene.hpp"
#include "sweep.hpp"

namespace {

/// The text of a config file: a regular file of at most 1 MB (so `demark run /dev/zero` does not read forever).
std::string read_config_file(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const std::string shown = dem::shown_path(path);
  if (!fs::exists(path, ec)) throw dem::FileError("config file '" + shown + "': no such file");
  if (!fs::is_regular_file(path, ec)) throw dem::FileError("config file '" + shown + "': not a regular file");
  if (fs::file_size(path, ec) > (1u << 20)) throw dem::FileError("config file '" + shown + "': larger than 1 MB");
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  if (!in) throw dem::FileError("config file '" + shown + "': cannot be read");
  return ss.str();
}

/// What a state file supplies when the user set neither in a config file nor with --set: its dimension and its
/// size ratio σ_l/σ_s (the box length comes from the file in resolve_box_length). The file is bed.source for a
/// new run, and the resumed state for --resume (its /parameters hold what the first run used, defaults applied).
/// So a 3D bed runs as 3D without --set scene.dim=3, and resumes so. Returns the overrides to apply.
std::vector<std::string> state_file_defaults(const std::string& source, bool resume, const dem::SceneConfig& config,
                                             const std::string& user_text, const std::string& user_origin,
                                             const std::vector<std::string>& overrides) {
  if (source == "lattice") return {};
  auto user_sets = [&](const std::string& key) {
    for (const std::string& o : overrides)
      if (dem::override_key(o) == key) return true;
    return !user_text.empty() && dem::config_sets(user_text, key, user_origin);
  };
  dem::StateFileMeta meta;
  dem::Bed bed;
  if (!resume) {
    bed = dem::read_state_file(source, &meta);
  } else {
    // the state run_scene resumes from (with its fallback to the previous checkpoint); one that cannot be read
    // supplies nothing here: run_scene reports it
    std::string used;
    try {
      bed = dem::read_resume_state(source, &meta, &used, false);
    } catch (const dem::FileError&) {
      return {};
    }
  }
  std::vector<std::string> defaults;
  if (!user_sets("scene.dim") && bed.dim != config.physics.dim)
    defaults.push_back("scene.dim=" + std::to_string(bed.dim));
  if (!user_sets("grains.size_ratio"))
    for (const auto& [key, value] : meta.parameters)
      if (key == "grains.size_ratio" && value > 0) defaults.push_back(dem::error_message("grains.size_ratio=", value));
  return defaults;
}

}  // namespace

int run_command(int argc, char** argv) {
  dem::flush_subnormals_to_zero();
  CLI::App app{"demark: DEM of granular beds sheared by a model fluid, for comparing time integrators"};
  app.require_subcommand(1);

  std::string config_path;
  std::vector<std::string> overrides;
  dem::RunOptions run_options;
  CLI::App* run = app.add_subcommand("run", "run a scene config (default: the README's default scene)");
  run->add_option("config", config_path, "scene config (TOML); omitted = the default scene");
  run->add_option("--set", overrides, "override a config key, e.g. --set contact.friction=0.3 (repeatable)");
  run->add_option("--resume", run_options.resume, "continue from this state file (checkpoint or output)");
  run->add_flag("--quiet", run_options.quiet, "no progress lines on stderr");

  std::string kind, input, output, phase_config;
  CLI::App* phase = app.add_subcommand("phase", "run one phase of the workflow on a state file (docs/workflow.md)");
  phase->add_option("kind", kind, "vibrate, settle, fix-base, surface, theta-c, condition, flow, fgc, compaction")
      ->required();
  phase->add_option("input", input, "the state file the phase starts from (\"lattice\": the P0 lattice)")->required();
  phase->add_option("output", output, "the phase's state file")->required();
  phase->add_option("--config", phase_config, "base config (TOML); default: the input bed's own /config");
  phase->add_option("--set", overrides, "override a config key after the phase's own (repeatable)");
  phase->add_flag("--quiet", run_options.quiet, "no progress lines on stderr");

  std::string chain_path;
  CLI::App* chain = app.add_subcommand("chain", "run the phases of a chain file, resuming where it stopped");
  chain->add_option("file", chain_path, "chain file (TOML: a scene config plus [chain])")->required();
  chain->add_option("--set", overrides, "override a config key in every phase (repeatable)");
  chain->add_flag("--quiet", run_options.quiet, "no progress lines on stderr");

  std::string control_dir;
  CLI::App* control = app.add_subcommand("control-bed", "P0-P4: vibrate, settle, fix the base, find the surface");
  control->add_option("directory", control_dir, "where the phases' state files go")->required();
  control->add_option("--config", phase_config, "scene config (TOML); default: the default scene");
  control->add_option("--set", overrides, "override a config key in every phase (repeatable)");
  control->add_flag("--quiet", run_options.quiet, "no progress lines on stderr");

  std::string sweep_path, snakemake_dir;
  int processes = 0;
  bool sweep_status = false, sweep_aggregate = false;
  CLI::App* sweep = app.add_subcommand("sweep", "run every job of a sweep file (a chain per point of its axes)");
  sweep->add_option("file", sweep_path, "sweep file (TOML: a scene config plus [sweep] and [chain])")->required();
  sweep->add_option("-j,--jobs", processes, "jobs at a time (default: sweep.processes, else the cores)");
  CLI::Option* status_flag = sweep->add_flag("--status", sweep_status, "list the jobs and their states; run nothing");
  CLI::Option* aggregate_flag =
      sweep->add_flag("--aggregate", sweep_aggregate, "write the tables from the jobs' outputs; run nothing");
  sweep->add_option("--snakemake", snakemake_dir, "write a Snakemake workflow (DIR/Snakefile); run nothing")
      ->excludes(status_flag)
      ->excludes(aggregate_flag);
  status_flag->excludes(aggregate_flag);
  sweep->add_flag("--quiet", run_options.quiet, "no progress lines on stderr");

  std::string export_path, xyz_path, vtk_path;
  CLI::App* exporter = app.add_subcommand("export", "write a state file as extended XYZ (OVITO) and legacy VTK (ParaView)");
  exporter->add_option("file", export_path, "HDF5 state file")->required();
  exporter->add_option("--xyz", xyz_path, "extended XYZ output (default: the state's name with .xyz)");
  exporter->add_option("--vtk", vtk_path, "legacy VTK output (default: the state's name with .vtk)");

  std::string state_path;
  CLI::App* inspect = app.add_subcommand("inspect", "summarise a state file");
  inspect->add_option("file", state_path, "HDF5 state file")->required();

  app.add_subcommand("default-config", "print the default scene config (TOML)");
  CLI::App* keys = app.add_subcommand("keys", "print the table of config keys (markdown, as in docs/config-keys.md)");

  // CLI11 would report a mistyped subcommand as "A subcommand is required"; name it instead
  if (argc > 1 && argv[1][0] != '-') {
    const std::string first = argv[1];
    if (first != "run" && first != "phase" && first != "chain" && first != "control-bed" && first != "inspect" &&
        first != "sweep" && first != "export" &&
        first != "default-config" && first != "keys") {
      std::fprintf(stderr, "demark: unknown command '%s' (expected run, phase, chain, control-bed, sweep, "
                           "export, inspect, default-config or keys; see demark --help)\n",
                   dem::shown_path(first).c_str());
      return 1;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);  // --help: usage on stdout, status 0
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "demark: %s (see demark --help)\n", e.what());
    return 1;
  }
  try {
    if (*run) {
      std::string text = dem::default_config_text(), origin = "<default scene>";
      if (!config_path.empty()) {
        text = read_config_file(config_path);
        origin = config_path;
      }
      const std::string user_text = config_path.empty() ? std::string() : text;
      if (!overrides.empty()) text = dem::apply_overrides(text, overrides, origin);
      dem::SceneConfig config = dem::parse_config(text, origin);
      // the [protocol] keys belong to the phases; a run would ignore them, so a changed one is refused
      const dem::SceneConfig default_config;
      for (const dem::ConfigKey& k : dem::config_schema())
        if (std::string(k.dotted).rfind("protocol.", 0) == 0 && !(k.get(config) == k.get(default_config)))
          throw dem::ConfigError(std::string("key '") + k.dotted + "' = " + dem::toml_text(k.get(config)) +
                                 ": used by `demark phase` and `demark chain`, not by `demark run`");
      const std::string source = run_options.resume.empty() ? config.bed.source : run_options.resume;
      const std::vector<std::string> defaults =
          state_file_defaults(source, !run_options.resume.empty(), config, user_text, origin, overrides);
      if (!defaults.empty()) config = dem::parse_config(dem::apply_overrides(text, defaults, origin), origin);
      return dem::run_scene(std::move(config), run_options);
    }
    if (*phase) {
      dem::protocols::PhaseRequest r;
      r.kind = kind;
      r.input = input;
      r.output = output;
      if (!phase_config.empty()) r.config_text = read_config_file(phase_config), r.config_origin = phase_config;
      r.overrides = overrides;
      r.quiet = run_options.quiet;
      return dem::protocols::run_phase(r);
    }
    if (*chain) return dem::protocols::run_chain(chain_path, overrides, run_options.quiet);
    if (*control) {
      const std::string text = phase_config.empty() ? std::string() : read_config_file(phase_config);
      return dem::protocols::make_control_bed(control_dir, text, phase_config.empty() ? "<default scene>" : phase_config,
                                              overrides, run_options.quiet);
    }
    if (*sweep) {
      if (sweep_status) return dem::protocols::sweep_status(sweep_path);
      if (sweep_aggregate) return dem::protocols::aggregate_sweep(sweep_path);
      if (!snakemake_dir.empty()) return dem::protocols::write_snakemake(sweep_path, snakemake_dir);
      return dem::protocols::run_sweep(sweep_path, processes, run_options.quiet);
    }
    if (*exporter) return dem::protocols::export_state(export_path, xyz_path, vtk_path);
    if (*inspect) return dem::inspect_state(state_path);
    if (*keys) {
      std::printf("%s", dem::config_keys_markdown().c_str());
      return 0;
    }
    std::printf("%s", dem::default_config_text().c_str());
    return 0;
  } catch (const dem::ConfigError& e) {
    std::fprintf(stderr, "demark: %s\n", e.what());
  } catch (const dem::FileError& e) {
    std::fprintf(stderr, "demark: %s\n", e.what());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "demark: out of memory while setting up or running (reduce bed.n_grains or the bed)\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "demark: error: %s\n", e.what());
  }
  return 1;
}

int main(int argc, char** argv) {
  dem::install_stop_handlers();  // first: a SIGTERM while the command line is parsed must still give a checkpoint
  const int status = run_command(argc, argv);
  dem::end_of_startup();  // a signal no run has acted on (a command that does not integrate) takes effect now
  return status;
}
