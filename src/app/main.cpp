// main.cpp — the `demark` command line.
//   demark run [CONFIG] [--set key=value]... [--resume FILE] [--quiet]
//   demark inspect FILE
//   demark default-config
// Errors: one line on stderr, exit status 1 (bad input) or 2 (integration failure; state saved).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "config.hpp"
#include "errors.hpp"
#include "float_env.hpp"
#include "inspect.hpp"
#include "run_scene.hpp"

int main(int argc, char** argv) {
  dem::flush_subnormals_to_zero();
  CLI::App app{"demark: DEM of granular beds sheared by a model fluid, for comparing time integrators"};
  app.require_subcommand(1);

  std::string config_path;
  std::vector<std::string> overrides;
  dem::RunOptions run_options;
  CLI::App* run = app.add_subcommand("run", "run a scene config (default: the README's default scene)");
  run->add_option("config", config_path, "scene config (TOML); omitted = the default scene")->check(CLI::ExistingFile);
  run->add_option("--set", overrides, "override a config key, e.g. --set contact.friction=0.3 (repeatable)");
  run->add_option("--resume", run_options.resume, "continue from this state file (checkpoint or output)");
  run->add_flag("--quiet", run_options.quiet, "no progress lines on stderr");

  std::string state_path;
  CLI::App* inspect = app.add_subcommand("inspect", "summarise a state file");
  inspect->add_option("file", state_path, "HDF5 state file")->required();

  app.add_subcommand("default-config", "print the default scene config (TOML)");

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
        std::ifstream in(config_path);
        std::stringstream ss;
        ss << in.rdbuf();
        text = ss.str();
        origin = config_path;
      }
      if (!overrides.empty()) text = dem::apply_overrides(text, overrides);
      return dem::run_scene(dem::parse_config(text, origin), run_options);
    }
    if (*inspect) return dem::inspect_state(state_path);
    std::printf("%s", dem::default_config_text().c_str());
    return 0;
  } catch (const dem::ConfigError& e) {
    std::fprintf(stderr, "demark: %s\n", e.what());
  } catch (const dem::FileError& e) {
    std::fprintf(stderr, "demark: %s\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "demark: error: %s\n", e.what());
  }
  return 1;
}
