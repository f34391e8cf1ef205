// config.cpp — scene configuration: TOML text → validated SceneConfig (see config.hpp).
//
// Every key of SceneConfig has one entry in the key table (config_schema.cpp): kind, unit, range, doc and
// field. Parsing runs in three passes over the parsed TOML tree:
//   1. structure: every table and key must be in the table ("unknown key 'contact.frction'");
//   2. values: each key present is type-checked (integers are accepted for floats, never the reverse;
//      nan/inf are rejected everywhere), range-checked and stored; absent keys keep the struct defaults;
//   3. cross-key rules (n_grains even for a lattice, box large enough for the minimum image, flow needs
//      viscosity, φ_t < φ_m) and derived defaults (P1 vibration end).
// Every failure throws dem::ConfigError:
//   config error in '<origin>': key '<dotted.key>' = <value as TOML>: <reason>
// Units are those of SPEC §1 (σ_s = m_s = K = 1).
#include "config.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string_view>

#include "config_schema.hpp"
#include "errors.hpp"

namespace dem {
namespace {

constexpr double kMaxMagnitude = 1e15;         // the largest |value| of any float key
constexpr std::size_t kMaxStringLength = 4096;  // of any string key (PATH_MAX)

bool is_known_table(std::string_view name) {
  for (const ConfigKey& k : config_schema()) {
    const std::string_view d = k.dotted;
    if (d.size() > name.size() && d.substr(0, name.size()) == name && d[name.size()] == '.') return true;
  }
  return false;
}

/// "; did you mean 'fluid.shields'?" for a mistyped key: the known key nearest by edit distance (at most 2 edits,
/// or 3 in names of 12 characters or more), else one with the same name in another table; "" if none is near.
std::string did_you_mean(const std::string& dotted) {
  auto distance = [](const std::string& a, const std::string& b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
      std::size_t diagonal = row[0];
      row[0] = i;
      for (std::size_t j = 1; j <= b.size(); ++j) {
        const std::size_t up = row[j];
        row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
        diagonal = up;
      }
    }
    return row[b.size()];
  };
  const std::size_t limit = dotted.size() >= 12 ? 3 : 2;
  std::string best;
  std::size_t best_distance = limit + 1;
  const std::string leaf = dotted.substr(dotted.find('.') + 1);
  std::string same_leaf;
  for (const ConfigKey& k : config_schema()) {
    const std::string key = k.dotted;
    if (const std::size_t d = distance(dotted, key); d < best_distance) best = key, best_distance = d;
    if (same_leaf.empty() && key.substr(key.find('.') + 1) == leaf) same_leaf = key;
  }
  if (best.empty()) best = same_leaf;
  return best.empty() ? std::string() : "; did you mean '" + best + "'?";
}

std::string join(const std::vector<std::string>& names) {
  std::string list;
  for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
  return list;
}

// ---------------------------------------------------------------------------------------------------------
// printing values as TOML (for messages)

std::string format_node(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return toml_quote(node.as_string()->get());
    case toml::node_type::integer: return std::to_string(node.as_integer()->get());
    case toml::node_type::floating_point: return format_double(node.as_floating_point()->get());
    case toml::node_type::boolean: return node.as_boolean()->get() ? "true" : "false";
    case toml::node_type::array: {
      std::string out = "[";
      const toml::array& arr = *node.as_array();
      for (std::size_t k = 0; k < arr.size(); ++k) out += (k ? ", " : "") + format_node(arr[k]);
      return out + "]";
    }
    case toml::node_type::table: return "{...}";
    default: {
      // dates and times: toml++'s own TOML rendering
      std::ostringstream os;
      os << toml::toml_formatter(node);
      return os.str();
    }
  }
}

// ---------------------------------------------------------------------------------------------------------
// writing a document back as TOML (apply_overrides)

std::string format_key(std::string_view key) {
  const bool bare = !key.empty() && std::all_of(key.begin(), key.end(), [](char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-';
  });
  return bare ? std::string(key) : toml_quote(std::string(key));
}

/// a value format_node writes as valid TOML: a scalar, a date/time, or an array of those
bool is_plain_value(const toml::node& node) {
  if (node.is_table()) return false;
  if (const toml::array* arr = node.as_array()) return std::all_of(arr->begin(), arr->end(), is_plain_value);
  return true;
}

/// tables of plain values, nested to any depth, as "[a.b]" sections with shortest round-trip floats
/// (toml++'s printer writes 0.1 as 0.10000000000000001). False if something else (an array of tables, an
/// inline table in an array) is met; the caller then falls back to toml++.
bool write_sections(std::ostream& os, const toml::table& table, const std::string& path) {
  for (auto&& [key, node] : table) {
    if (node.is_table()) continue;
    if (!is_plain_value(node)) return false;
    os << format_key(key.str()) << " = " << format_node(node) << '\n';
  }
  for (auto&& [key, node] : table) {
    if (!node.is_table()) continue;
    const std::string sub = (path.empty() ? "" : path + ".") + format_key(key.str());
    os << (os.tellp() > 0 ? "\n" : "") << '[' << sub << "]\n";
    if (!write_sections(os, *node.as_table(), sub)) return false;
  }
  return true;
}

std::string write_toml(const toml::table& root) {
  std::ostringstream os;
  if (write_sections(os, root, "")) return os.str();
  std::ostringstream fallback;
  fallback << root << '\n';
  return fallback.str();
}

// ---------------------------------------------------------------------------------------------------------
// errors and TOML parsing

[[noreturn]] void fail(const std::string& origin, const std::string& what) {
  throw ConfigError(error_message("config error in '", origin, "': ", what));
}

toml::table parse_toml(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(std::string_view(text), std::string_view(origin));
  } catch (const toml::parse_error& e) {
    fail(origin, error_message("TOML syntax error at line ", e.source().begin.line, ", column ",
                               e.source().begin.column, ": ", e.description()));
  }
}

std::pair<std::string, std::string> split_dotted(std::string_view dotted) {
  const std::size_t dot = dotted.find('.');
  return {std::string(dotted.substr(0, dot)), std::string(dotted.substr(dot + 1))};
}

// ---------------------------------------------------------------------------------------------------------
// reader: typed, checked access to the keys of one parsed document

class Reader {
 public:
  Reader(const toml::table& root, const std::string& origin) : root_(root), origin_(origin) {}

  /// pass 1: every table and key must be in the schema, and every known table must be a table
  void check_structure() const {
    for (auto&& [name, node] : root_) {
      const std::string table_name(name.str());
      if (!is_known_table(table_name)) {
        fail(origin_, error_message(node.is_table() ? "unknown table '" : "unknown key '", table_name, "'"));
      }
      if (!node.is_table()) fail_key(table_name, format_node(node), "must be a table");
      for (auto&& [key, value] : *node.as_table()) {
        const std::string dotted = table_name + "." + std::string(key.str());
        (void)value;
        if (!find_config_key(dotted)) fail(origin_, error_message("unknown key '", dotted, "'", did_you_mean(dotted)));
      }
    }
  }

  [[noreturn]] void fail_key(const std::string& dotted, const std::string& shown,
                             const std::string& reason) const {
    fail(origin_, error_message("key '", dotted, "' = ", shown, ": ", reason));
  }

  /// the node of a key, or nullptr if the key is absent (pass 1 has checked the tables)
  const toml::node* find(const std::string& dotted) const {
    const auto [table, key] = split_dotted(dotted);
    const toml::table* t = root_.get_as<toml::table>(table);
    return t ? t->get(key) : nullptr;
  }

  /// the value of a key as written in the TOML text, or `fallback` (the struct value) when absent
  std::string shown(const std::string& dotted, const std::string& fallback) const {
    const toml::node* n = find(dotted);
    return n ? format_node(*n) : fallback;
  }

  /// pass 2 for one key: its value, type-checked and range-checked (ConfigError otherwise)
  KeyValue value(const ConfigKey& key, const toml::node& n) const {
    const std::string dotted = key.dotted;
    const auto reject = [&](const std::string& reason) { fail_key(dotted, format_node(n), reason); };
    switch (key.kind) {
      case KeyKind::Float: {
        double x = 0;
        if (n.is_integer()) x = static_cast<double>(n.as_integer()->get());
        else if (n.is_floating_point()) x = n.as_floating_point()->get();
        else reject("must be a number");
        if (!std::isfinite(x)) reject("must be finite");
        // no key has a meaning beyond this; larger values only overflow derived quantities (L, m g', dt)
        if (std::abs(x) > kMaxMagnitude) reject("magnitude must be <= 1e15");
        if (!key.range.contains(x)) reject("must be " + key.range.text(false));
        return x;
      }
      case KeyKind::Int: {
        if (!n.is_integer()) reject("must be an integer");
        const std::int64_t i = n.as_integer()->get();
        if (!key.range.contains(static_cast<double>(i))) reject("must be " + key.range.text(false));
        return i;
      }
      case KeyKind::Bool:
        if (!n.is_boolean()) reject("must be true or false");
        return n.as_boolean()->get();
      case KeyKind::String:
      case KeyKind::Choice: {
        if (!n.is_string()) reject("must be a string");
        const std::string str = n.as_string()->get();
        if (str.size() > kMaxStringLength)  // PATH_MAX; show only the start of such a value
          fail_key(dotted, toml_quote(str.substr(0, 40)) + error_message("... (", str.size(), " characters)"),
                   "longer than 4096 characters");
        if (key.non_empty && str.empty()) reject("must not be empty");
        if (key.kind == KeyKind::Choice && std::find(key.choices.begin(), key.choices.end(), str) == key.choices.end())
          reject("must be one of: " + join(key.choices));
        return str;
      }
      case KeyKind::StringList: {
        const toml::array* arr = n.as_array();
        if (!arr) reject("must be an array of strings");
        std::vector<std::string> list;
        for (const toml::node& e : *arr) {
          if (!e.is_string()) reject("must be an array of strings");
          list.push_back(e.as_string()->get());
          if (std::find(key.choices.begin(), key.choices.end(), list.back()) == key.choices.end())
            reject("unknown term " + toml_quote(list.back()) + " (known: " + join(key.choices) + ")");
        }
        return list;
      }
    }
    throw std::logic_error("config.cpp: unknown key kind of " + dotted);
  }

 private:
  const toml::table& root_;
  const std::string& origin_;
};

std::string trim(std::string_view s) {
  const char* ws = " \t\r\n";
  const std::size_t b = s.find_first_not_of(ws);
  if (b == std::string_view::npos) return {};
  const std::size_t e = s.find_last_not_of(ws);
  return std::string(s.substr(b, e - b + 1));
}

}  // namespace

// -----------------------------------------------------------------------------------------------------------

SceneConfig parse_config(const std::string& text, const std::string& origin) {
  const toml::table root = parse_toml(text, origin);
  const Reader r(root, origin);
  r.check_structure();  // pass 1

  // pass 2: every key present, in table order; absent keys keep the struct defaults
  SceneConfig cfg;
  for (const ConfigKey& key : config_schema()) {
    const toml::node* n = r.find(key.dotted);
    if (!n) continue;
    try {
      key.set(cfg, r.value(key, *n));
    } catch (const std::invalid_argument& e) {
      r.fail_key(key.dotted, format_node(*n), e.what());
    }
  }

  // pass 3: cross-key rules, each blaming the key the user can change
  const PhysicsParams& p = cfg.physics;
  const FluidParams& fl = p.fluid;
  const auto require = [&](bool ok, const std::string& dotted, double value, const std::string& reason) {
    if (!ok) r.fail_key(dotted, r.shown(dotted, format_double(value)), reason);
  };
  // cross-key rules
  if (cfg.bed.source == "lattice") {
    if (cfg.bed.n_grains % 2 != 0)
      r.fail_key("bed.n_grains", r.shown("bed.n_grains", ""), "must be even: half small, half large");
  }
  if (p.box_length > 0) {
    // minimum image (E19) needs every pair within cut-off σ_l + skin to be seen once: L > 2·(σ_l + skin)
    const double sigma_l = p.grains.ratio(p.dim);
    const double min_length = 2.0 * (sigma_l + cfg.neighbor.skin);
    require(p.box_length > min_length, "scene.box_length", p.box_length,
              error_message("must be 0 (derived from the lattice) or > 2*(sigma_l + neighbor.skin) = ",
                            format_double(min_length), " for the minimum image"));
  }
  const IntegratorSettings& it = cfg.integrator;
  const bool from_erk = it.method == IntegratorMethod::Erk || it.method == IntegratorMethod::Mri;
  if (it.handover_method != HandoverMethod::None && !is_verlet(it.method) && it.method != IntegratorMethod::Auto &&
      !(from_erk && it.handover_method != HandoverMethod::Erk))
    r.fail_key("integrator.handover_method", r.shown("integrator.handover_method", ""),
               from_erk ? std::string("an ERK or MRI run hands over only to an implicit method, \"imex\" or "
                                      "\"dirk\"")
                        : error_message("hands a Verlet run over to ARKODE, or an ERK or MRI run to \"imex\" or "
                                        "\"dirk\": not integrator.method = \"", method_name(it.method), "\""));
  if (it.method == IntegratorMethod::Auto) {  // (auto_method.hpp: these are its choice; a value set here would be lost)
    const IntegratorSettings d;
    const std::string why = "integrator.method = \"auto\" chooses it (docs/integrators.md); name a method to set it";
    if (!it.table.empty()) r.fail_key("integrator.table", r.shown("integrator.table", ""), why);
    if (it.rtol != d.rtol) r.fail_key("integrator.rtol", r.shown("integrator.rtol", ""), why);
    if (it.handover_method != HandoverMethod::None)
      r.fail_key("integrator.handover_method", r.shown("integrator.handover_method", ""), why);
    if (it.slow_step != d.slow_step) r.fail_key("integrator.slow_step", r.shown("integrator.slow_step", ""), why);
    if (!it.slow_table.empty()) r.fail_key("integrator.slow_table", r.shown("integrator.slow_table", ""), why);
    if (it.freeze_speed != 0.0)
      r.fail_key("integrator.freeze_speed", r.shown("integrator.freeze_speed", ""), why);
    if (it.stability_bound) r.fail_key("integrator.stability_bound", r.shown("integrator.stability_bound", ""), why);
  } else if (it.stability_bound && !from_erk && it.handover_method != HandoverMethod::Erk) {
    r.fail_key("integrator.stability_bound", r.shown("integrator.stability_bound", ""),
               error_message("bounds explicit steps: integrator.method = \"erk\" or \"mri\" (or a hand-over to "
                             "\"erk\"), not \"", method_name(it.method), "\""));
  }
  if (it.freeze_speed > 0 && it.method != IntegratorMethod::Auto) {
    if (is_verlet(it.method))
      r.fail_key("integrator.freeze_speed", r.shown("integrator.freeze_speed", ""),
                 "freezing is for the ARKODE methods; Verlet integrates every grain");
    else if (it.handover_method == HandoverMethod::None)
      r.fail_key("integrator.freeze_speed", r.shown("integrator.freeze_speed", ""),
                 "needs integrator.handover_method: a bed with frozen grains is not judged at rest, and the "
                 "hand-over gives every grain back to the state");
  }
  if (it.handover_method == HandoverMethod::None) {  // (the hand-over's own settings mean nothing without it)
    if (!it.handover_table.empty())
      r.fail_key("integrator.handover_table", r.shown("integrator.handover_table", ""),
                 "needs integrator.handover_method (none is set)");
    if (it.handover_rtol != 0.0)
      r.fail_key("integrator.handover_rtol", r.shown("integrator.handover_rtol", ""),
                 "needs integrator.handover_method (none is set)");
  }
  if (fl.shields > 0) {
    require(fl.viscosity > 0, "fluid.shields", fl.shields,
              "flow needs viscosity > 0 (fluid.viscosity = " + format_double(fl.viscosity) + ")");
  }
  if (p.dim == 2) {
    require(fl.flow_angle_deg == 0 || fl.flow_angle_deg == 180, "fluid.flow_angle_deg", fl.flow_angle_deg,
              "must be 0 or 180 in 2D (E21)");
  }
  if (!(fl.phi_t_3d < fl.phi_m_3d)) {
    // blame the key the user wrote (phi_t_3d if both are given)
    if (r.find("fluid.phi_t_3d") || !r.find("fluid.phi_m_3d")) {
      require(false, "fluid.phi_t_3d", fl.phi_t_3d,
                "must be < fluid.phi_m_3d = " + format_double(fl.phi_m_3d) + " (E26)");
    }
    require(false, "fluid.phi_m_3d", fl.phi_m_3d,
              "must be > fluid.phi_t_3d = " + format_double(fl.phi_t_3d) + " (E26)");
  }

  // derived defaults
  PlateParams& pl = cfg.physics.plate;
  if (pl.vibrate && pl.vibration_end == 0)
    pl.vibration_end = pl.vibration_start + PlateParams::end_time(pl.duration, pl.frequency);
  cfg.text = text;
  return cfg;
}

std::string override_key(const std::string& assignment) {
  const std::size_t eq = assignment.find('=');
  return eq == std::string::npos ? std::string() : trim(std::string_view(assignment).substr(0, eq));
}

SceneConfig load_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(error_message("cannot read config file '", path, "'"));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw FileError(error_message("cannot read config file '", path, "'"));
  return parse_config(text.str(), path);
}

bool config_sets(const std::string& text, const std::string& dotted, const std::string& origin) {
  const toml::table root = parse_toml(text, origin);
  return static_cast<bool>(root.at_path(std::string_view(dotted)));
}

std::string apply_overrides(const std::string& text, const std::vector<std::string>& assignments,
                            const std::string& text_origin) {
  // nothing to do: keep the text (and its comments) verbatim
  if (assignments.empty()) return text;

  toml::table root = parse_toml(text, text_origin);
  const std::string origin = "<override>";
  for (const std::string& assignment : assignments) {
    const auto malformed = [&](const std::string& why) {
      fail(origin, error_message("malformed override '", assignment, "': ", why));
    };
    const std::size_t eq = assignment.find('=');
    if (eq == std::string::npos) malformed("expected <table>.<key>=<value>");
    const std::string key = trim(std::string_view(assignment).substr(0, eq));
    const std::string rhs = trim(std::string_view(assignment).substr(eq + 1));
    if (key.empty()) malformed("empty key");

    // dotted path
    std::vector<std::string> path;
    for (std::size_t start = 0;;) {
      const std::size_t dot = key.find('.', start);
      path.push_back(trim(std::string_view(key).substr(start, dot == std::string::npos ? dot : dot - start)));
      if (path.back().empty()) malformed("empty key segment in '" + key + "'");
      if (dot == std::string::npos) break;
      start = dot + 1;
    }

    // the value: a TOML value if it parses as one, else a bare string (so method=erk works). Keys that the
    // schema knows as strings always take the bare text, so run.output=inf is the file "inf", not a float.
    toml::table parsed;
    bool is_value = false;
    try {
      parsed = toml::parse(std::string_view("v = " + rhs), std::string_view("<override>"));
      is_value = parsed.size() == 1 && parsed.contains("v");
    } catch (const toml::parse_error&) {
      is_value = false;
    }
    const ConfigKey* spec = find_config_key(key);
    const bool string_key = spec && (spec->kind == KeyKind::String || spec->kind == KeyKind::Choice);
    if (is_value && string_key && !parsed.get("v")->is_string()) is_value = false;

    // walk to (and create) the parent table
    toml::table* table = &root;
    std::string prefix;
    for (std::size_t k = 0; k + 1 < path.size(); ++k) {
      prefix += (k ? "." : "") + path[k];
      toml::node* child = table->get(path[k]);
      if (!child) child = &table->insert(path[k], toml::table{}).first->second;
      if (!child->is_table()) malformed("'" + prefix + "' is not a table");
      table = child->as_table();
    }
    // named here, as the user typed it: after the merge it would look like a key of the config file
    if (!spec) fail("--set " + assignment, error_message("unknown key '", key, "'", did_you_mean(key)));
    if (is_value) {
      parsed.get("v")->visit([&](auto& v) { table->insert_or_assign(path.back(), std::move(v)); });
    } else {
      table->insert_or_assign(path.back(), rhs);
    }
  }
  return write_toml(root);
}

std::vector<std::string> config_keys() {
  std::vector<std::string> keys;
  for (const ConfigKey& k : config_schema()) keys.emplace_back(k.dotted);
  return keys;
}

namespace {
/// `names[i]` of the enum value i of a Choice key
const char* choice_name(const char* dotted, std::size_t i) { return find_config_key(dotted)->choices.at(i).c_str(); }
/// the enum value (index) of a name of a Choice key; ConfigError naming the key if there is none
std::size_t choice_index(const char* dotted, const std::string& name) {
  const std::vector<std::string>& names = find_config_key(dotted)->choices;
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end())
    throw ConfigError(error_message("key '", dotted, "' = ", toml_quote(name), ": must be one of: ", join(names)));
  return static_cast<std::size_t>(it - names.begin());
}

/// characters (not bytes) of UTF-8 text
std::size_t utf8_length(const std::string& s) {
  return static_cast<std::size_t>(std::count_if(s.begin(), s.end(), [](char c) { return (c & 0xC0) != 0x80; }));
}

/// "# "-prefixed lines of at most `width` characters, broken at spaces
std::string wrap_comment(const std::string& text, std::size_t width) {
  std::string out, line;
  std::istringstream words(text);
  for (std::string word; words >> word;) {
    if (!line.empty() && utf8_length(line) + 1 + utf8_length(word) > width) {
      out += "# " + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  return out + "# " + line + "\n";
}

/// "[unit]" for a default-config comment, "" for dimensionless keys
std::string unit_suffix(const ConfigKey& k) { return std::string(k.unit) == "–" ? "" : std::string(" [") + k.unit + "]"; }

/// a markdown table cell: "|" as "\\|"
std::string escape_pipes(const std::string& s) {
  std::string out;
  for (const char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

/// the "allowed" column of docs/config-keys.md: the range or choices, then the cross-key note
std::string allowed_text(const ConfigKey& k) {
  std::string text;
  switch (k.kind) {
    case KeyKind::Float: text = k.range.text(true); if (text.empty()) text = "any finite value"; break;
    case KeyKind::Int: text = k.range.text(true) + " (integer)"; break;
    case KeyKind::Bool: text = "bool"; break;
    case KeyKind::String: text = k.non_empty ? "non-empty" : "string"; break;
    case KeyKind::Choice:
      for (const std::string& c : k.choices) text += (text.empty() ? "`" : ", `") + c + "`";
      break;
    case KeyKind::StringList:
      text = "distinct names from ";
      for (std::size_t i = 0; i < k.choices.size(); ++i) text += (i ? ", `" : "`") + k.choices[i] + "`";
      break;
  }
  const std::string note = k.note;
  if (note.empty()) return text;
  return k.kind == KeyKind::String ? note : text + "; " + note;
}
}  // namespace

const char* method_name(IntegratorMethod method) {
  return choice_name("integrator.method", static_cast<std::size_t>(method));
}
const char* linear_solver_name(LinearSolver solver) {
  return choice_name("integrator.linear_solver", static_cast<std::size_t>(solver));
}
IntegratorMethod method_named(const std::string& name) {
  return static_cast<IntegratorMethod>(choice_index("integrator.method", name));
}
LinearSolver linear_solver_named(const std::string& name) {
  return static_cast<LinearSolver>(choice_index("integrator.linear_solver", name));
}

IntegratorSettings handover_settings(const IntegratorSettings& s) {
  IntegratorSettings h = s;
  switch (s.handover_method) {
    case HandoverMethod::None: break;
    case HandoverMethod::Erk: h.method = IntegratorMethod::Erk; break;
    case HandoverMethod::Imex: h.method = IntegratorMethod::Imex; break;
    case HandoverMethod::Dirk: h.method = IntegratorMethod::Dirk; break;
  }
  if (!s.handover_table.empty()) h.table = s.handover_table, h.table_key = "integrator.handover_table";
  if (s.handover_rtol > 0.0) h.rtol = s.handover_rtol;
  h.handover_method = HandoverMethod::None;
  h.handover_table.clear(), h.handover_rtol = 0.0;
  h.freeze_speed = 0.0;  // the handed-over method integrates every grain
  return h;
}

std::string default_config_text() {
  std::string out =
      "# demark default scene (README quick start): a 2D bed of N = 800 grains built on the P0 lattice and left\n"
      "# to settle under gravity in a fluid at rest (MODEL.md P2). Units: sigma_s = m_s = K = 1; time is\n"
      "# sqrt(m_s/K), velocity sigma_s*sqrt(K/m_s). Every key is shown with its default (generated from the key\n"
      "# table, src/config_schema.cpp); delete a line to keep the default.\n";
  const SceneConfig defaults;
  std::string table;
  for (const ConfigKey& k : config_schema()) {
    const auto [section, name] = split_dotted(k.dotted);
    if (section != table) out += "\n[" + (table = section) + "]\n";
    std::string line = name + " = " + toml_text(k.get(defaults));
    const std::string comment = k.doc + unit_suffix(k);
    if (std::max<std::size_t>(line.size() + 1, 35) + 2 + utf8_length(comment) <= 118) {  // value, then its doc
      line.resize(std::max<std::size_t>(line.size() + 1, 35), ' ');
      out += line + "# " + comment + "\n";
    } else {  // a long doc: wrapped above the value
      out += wrap_comment(comment, 116) + line + "\n";
    }
  }
  return out;
}

std::string config_keys_markdown() {
  std::string out = "| key | default | units | allowed | meaning |\n|---|---|---|---|---|\n";
  const SceneConfig defaults;
  for (const ConfigKey& k : config_schema())
    out += std::string("| `") + k.dotted + "` | `" + toml_text(k.get(defaults)) + "` | " + k.unit + " | " +
           escape_pipes(allowed_text(k)) + " | " + escape_pipes(k.doc) + " |\n";
  return out;
}

std::vector<std::pair<std::string, double>> config_numbers(const SceneConfig& config) {
  std::vector<std::pair<std::string, double>> numbers;
  for (const ConfigKey& k : config_schema()) {
    const KeyValue v = k.get(config);
    if (const double* x = std::get_if<double>(&v)) numbers.emplace_back(k.dotted, *x);
    else if (const std::int64_t* i = std::get_if<std::int64_t>(&v)) numbers.emplace_back(k.dotted, static_cast<double>(*i));
  }
  return numbers;
}

std::vector<std::pair<std::string, std::string>> config_texts(const SceneConfig& config) {
  std::vector<std::pair<std::string, std::string>> texts;
  for (const ConfigKey& k : config_schema()) {
    const KeyValue v = k.get(config);
    if (!std::holds_alternative<double>(v) && !std::holds_alternative<std::int64_t>(v))
      texts.emplace_back(k.dotted, toml_text(v));
  }
  return texts;
}

}  // namespace dem
