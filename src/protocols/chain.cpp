// chain.cpp — run the phases of a chain file in order (chain.hpp).
#include "chain.hpp"

#include <cstdio>
#include <filesystem>
#include <algorithm>
#include <fstream>
#include <sstream>

#include <toml++/toml.h>

#include "config.hpp"
#include "config_schema.hpp"
#include "errors.hpp"
#include "phases.hpp"
#include "preflight.hpp"
#include "run_scene.hpp"

namespace dem::protocols {
namespace {

struct ChainPhase {
  std::string kind, name, input, reference;
  std::vector<std::string> set;
};

struct Chain {
  std::string directory, input = "lattice", base_text, origin;
  std::vector<ChainPhase> phases;
};

std::string output_of(const Chain& chain, std::size_t k) {
  char prefix[16];
  std::snprintf(prefix, sizeof prefix, "%02zu_", k + 1);
  return (std::filesystem::path(chain.directory) / (prefix + chain.phases[k].name + ".h5")).string();
}

/// The index of the phase called `name` before phase k, or a ConfigError naming the key.
std::size_t earlier(const Chain& chain, std::size_t k, const std::string& name, const std::string& key) {
  for (std::size_t j = 0; j < k; ++j)
    if (chain.phases[j].name == name) return j;
  throw ConfigError(error_message("chain phase ", k + 1, " ('", chain.phases[k].name, "'): key '", key, "' = '", name,
                                  "' names no earlier phase"));
}

Chain read_chain(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(error_message("chain file '", shown_path(path), "': cannot be read"));
  std::stringstream text;
  text << in.rdbuf();
  toml::table root;
  try {
    root = toml::parse(text.str(), path);
  } catch (const toml::parse_error& e) {
    throw ConfigError(error_message("chain file '", shown_path(path), "': ", e.description()));
  }
  Chain chain;
  chain.origin = path;
  const toml::table* c = root["chain"].as_table();
  if (!c) throw ConfigError(error_message("chain file '", shown_path(path), "': no [chain] table"));
  auto fail = [&](const std::string& key, const std::string& why) {
    throw ConfigError(error_message("chain file '", shown_path(path), "': key '", key, "': ", why));
  };
  for (const auto& [key, node] : *c) {
    const std::string k(key.str());
    if (k != "directory" && k != "input" && k != "phase") fail("chain." + k, "unknown (expected directory, input, phase)");
  }
  if (auto d = (*c)["directory"].value<std::string>(); d && !d->empty()) chain.directory = *d;
  else fail("chain.directory", "a non-empty string is required");
  if (auto i = (*c)["input"].value<std::string>()) chain.input = *i;
  else if ((*c)["input"]) fail("chain.input", "must be a string");
  const toml::array* phases = (*c)["phase"].as_array();
  if (!phases || phases->empty()) fail("chain.phase", "at least one [[chain.phase]] is required");
  for (std::size_t k = 0; k < phases->size(); ++k) {
    const toml::table* t = (*phases)[k].as_table();
    const std::string where = error_message("chain.phase[", k + 1, "]");
    if (!t) fail(where, "must be a table");
    ChainPhase p;
    for (const auto& [key, node] : *t) {
      const std::string name(key.str());
      if (name == "set") {
        const toml::array* a = node.as_array();
        if (!a) fail(where + ".set", "must be a list of \"key = value\" strings");
        for (const toml::node& s : *a) {
          if (!s.is_string()) fail(where + ".set", "must be a list of \"key = value\" strings");
          p.set.push_back(s.as_string()->get());
        }
      } else if (name == "kind" || name == "name" || name == "input" || name == "reference") {
        if (!node.is_string()) fail(where + "." + name, "must be a string");
        const std::string v = node.as_string()->get();
        (name == "kind" ? p.kind : name == "name" ? p.name : name == "input" ? p.input : p.reference) = v;
      } else {
        fail(where + "." + name, "unknown (expected kind, name, input, reference, set)");
      }
    }
    const auto& kinds = phase_kinds();
    if (std::find(kinds.begin(), kinds.end(), p.kind) == kinds.end()) fail(where + ".kind", "'" + p.kind + "' is no phase");
    if (p.name.empty()) p.name = p.kind;
    for (const ChainPhase& q : chain.phases)
      if (q.name == p.name) fail(where + ".name", "'" + p.name + "' is used twice");
    chain.phases.push_back(std::move(p));
  }
  root.erase("chain");
  std::ostringstream base;
  base << toml::toml_formatter(root);
  chain.base_text = base.str();
  parse_config(chain.base_text, path);  // the scene part's errors, named, before any phase runs
  return chain;
}

int run(const Chain& chain, const std::vector<std::string>& overrides, bool quiet) {
  for (std::size_t k = 0; k < chain.phases.size(); ++k) {
    const ChainPhase& p = chain.phases[k];
    PhaseRequest r;
    r.kind = p.kind;
    r.output = output_of(chain, k);
    r.input = k == 0 ? (p.input.empty() ? chain.input : p.input)
                     : output_of(chain, p.input.empty() ? k - 1 : earlier(chain, k, p.input, "input"));
    r.config_text = chain.base_text;
    r.config_origin = chain.origin;
    r.overrides = p.set;
    if (!p.reference.empty())
      r.overrides.push_back("protocol.reference=" + toml_quote(output_of(chain, earlier(chain, k, p.reference, "reference"))));
    r.overrides.insert(r.overrides.end(), overrides.begin(), overrides.end());
    r.quiet = quiet;
    const PhaseOutput before = phase_output(r.output, p.kind, request_key(r));
    if (before == PhaseOutput::Done) {
      std::printf("%s: done before (%s)\n", p.name.c_str(), r.output.c_str());
      continue;
    }
    if (before == PhaseOutput::Other)
      throw FileError(error_message("chain phase ", k + 1, " ('", p.name, "'): '", shown_path(r.output), "' was made "
                                    "with other settings (the chain file, its input or --set changed); remove it and "
                                    "the outputs after it to run it again"));
    std::fflush(stdout);
    if (const int status = run_phase(r); status != kExitDone) {
      std::fprintf(stderr, "demark: chain stopped in phase %zu ('%s'); run the same command to resume\n", k + 1,
                   p.name.c_str());
      return status;
    }
  }
  std::printf("chain done: %s\n", output_of(chain, chain.phases.size() - 1).c_str());
  return kExitDone;
}

}  // namespace

int run_chain(const std::string& path, const std::vector<std::string>& overrides, bool quiet) {
  return run(read_chain(path), overrides, quiet);
}

std::vector<ChainOutput> chain_outputs(const std::string& path) {
  const Chain chain = read_chain(path);
  std::vector<ChainOutput> out;
  for (std::size_t k = 0; k < chain.phases.size(); ++k)
    out.push_back({chain.phases[k].name, chain.phases[k].kind, output_of(chain, k)});
  return out;
}

int make_control_bed(const std::string& directory, const std::string& config_text, const std::string& origin,
                     const std::vector<std::string>& overrides, bool quiet) {
  Chain chain;
  chain.directory = directory;
  chain.base_text = config_text;
  chain.origin = origin;
  for (const char* kind : {"vibrate", "settle", "fix-base", "surface"}) chain.phases.push_back({kind, kind, "", "", {}});
  parse_config(chain.base_text, origin);
  return run(chain, overrides, quiet);
}

}  // namespace dem::protocols
