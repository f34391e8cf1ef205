// config.cpp — scene configuration: TOML text → validated SceneConfig (see config.hpp).
//
// Every key of SceneConfig has one entry in kSchema below (dotted name "table.key" and its TOML kind).
// Parsing runs in three passes over the parsed TOML tree:
//   1. structure: every table and key must be in kSchema ("unknown key 'contact.frction'");
//   2. values: each key present is type-checked (integers are accepted for floats, never the reverse;
//      nan/inf are rejected everywhere), range-checked and stored; absent keys keep the struct defaults;
//   3. cross-key rules (n_grains even for a lattice, box large enough for the minimum image, flow needs
//      viscosity, φ_t < φ_m) and derived defaults (P1 vibration end, physics.dim).
// Every failure throws dem::ConfigError:
//   config error in '<origin>': key '<dotted.key>' = <value as TOML>: <reason>
// Units are those of SPEC §1 (σ_s = m_s = K = 1).
#include "config.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string_view>
#include <type_traits>

#include "errors.hpp"

namespace dem {
namespace {

// ---------------------------------------------------------------------------------------------------------
// schema

constexpr double kMaxMagnitude = 1e15;         // the largest |value| of any float key
constexpr std::size_t kMaxStringLength = 4096;  // of any string key (PATH_MAX)

enum class Kind { Float, Int, Bool, String, StringArray };

struct KeySpec {
  const char* dotted;
  Kind kind;
};

// the one list of keys; the order is the order of config.hpp / params.hpp
constexpr KeySpec kSchema[] = {
    {"scene.dim", Kind::Int},
    {"scene.box_length", Kind::Float},
    {"bed.source", Kind::String},
    {"bed.n_grains", Kind::Int},
    {"bed.seed", Kind::Int},
    {"bed.lattice_factor", Kind::Float},
    {"bed.sites_x", Kind::Int},
    {"bed.velocity_noise", Kind::Float},
    {"grains.size_ratio", Kind::Float},
    {"grains.gravity", Kind::Float},
    {"contact.stiffness", Kind::Float},
    {"contact.tangential_stiffness", Kind::Float},
    {"contact.restitution_coefficient", Kind::Float},
    {"contact.restitution", Kind::String},
    {"contact.friction", Kind::Float},
    {"contact.wall_friction", Kind::Float},
    {"contact.rolling_term", Kind::String},
    {"contact.fixed_real_mass", Kind::Bool},
    {"fluid.viscosity", Kind::Float},
    {"fluid.shields", Kind::Float},
    {"fluid.flow_angle_deg", Kind::Float},
    {"fluid.b", Kind::Float},
    {"fluid.phi_m_2d", Kind::Float},
    {"fluid.phi_t_3d", Kind::Float},
    {"fluid.phi_m_3d", Kind::Float},
    {"fluid.clamp_3d", Kind::Bool},
    {"fluid.rotational_drag", Kind::String},
    {"plate.vibrate", Kind::Bool},
    {"plate.amplitude", Kind::Float},
    {"plate.frequency", Kind::Float},
    {"plate.duration", Kind::Float},
    {"plate.vibration_end", Kind::Float},
    {"integrator.method", Kind::String},
    {"integrator.dt", Kind::Float},
    {"integrator.table", Kind::String},
    {"integrator.rtol", Kind::Float},
    {"integrator.atol_x", Kind::Float},
    {"integrator.atol_v", Kind::Float},
    {"integrator.atol_w", Kind::Float},
    {"integrator.atol_xi", Kind::Float},
    {"integrator.h_init", Kind::Float},
    {"integrator.h_max", Kind::Float},
    {"integrator.max_steps", Kind::Int},
    {"integrator.fixed_step", Kind::Bool},
    {"integrator.root_events", Kind::Bool},
    {"integrator.linear_solver", Kind::String},
    {"integrator.lsetup_frequency", Kind::Int},
    {"integrator.implicit_terms", Kind::StringArray},
    {"integrator.post_step_truncation", Kind::Bool},
    {"neighbor.skin", Kind::Float},
    {"neighbor.rebuild_every", Kind::Int},
    {"run.t_end", Kind::Float},
    {"run.stop_at_rest", Kind::Bool},
    {"run.stop_tolerance", Kind::Float},
    {"run.check_interval", Kind::Float},
    {"run.output", Kind::String},
    {"run.checkpoint_interval", Kind::Float},
    {"run.progress_interval", Kind::Float},
    {"run.history_interval", Kind::Float},
    {"run.overlap_warn", Kind::Float},
    {"run.overlap_limit", Kind::Float},
};

const KeySpec* find_spec(std::string_view dotted) {
  for (const KeySpec& s : kSchema)
    if (dotted == s.dotted) return &s;
  return nullptr;
}

bool is_known_table(std::string_view name) {
  for (const KeySpec& s : kSchema) {
    const std::string_view d = s.dotted;
    if (d.size() > name.size() && d.substr(0, name.size()) == name && d[name.size()] == '.') return true;
  }
  return false;
}

/// TermMask bits by config name (ode_system.hpp)
struct TermName {
  const char* name;
  Term bit;
};
constexpr TermName kTermNames[] = {
    {"kinematics", kTermKinematics},       {"normal_spring", kTermNormalSpring},
    {"normal_dashpot", kTermNormalDashpot}, {"tangential", kTermTangential},
    {"gravity", kTermGravity},             {"drag_linear", kTermDragLinear},
    {"drag_quadratic", kTermDragQuadratic}, {"fluid_forcing", kTermFluidForcing},
    {"drag_rotational", kTermDragRotational},
};

// ---------------------------------------------------------------------------------------------------------
// printing values as TOML (for messages)

/// shortest decimal that reads back as x, always recognisably a float: "800.0", "0.0001", "1e-10", "nan"
std::string format_double(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  // fewest significant digits that round-trip
  char buf[64];
  int digits = 1;
  for (; digits < 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*e", digits - 1, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  std::snprintf(buf, sizeof buf, "%.*e", digits - 1, x);
  const int exponent = std::atoi(std::strchr(buf, 'e') + 1);
  // fixed notation for moderate magnitudes, scientific otherwise (as %g would choose)
  if (exponent >= -5 && exponent < 17) std::snprintf(buf, sizeof buf, "%.*f", std::max(0, digits - 1 - exponent), x);
  else std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  std::string s = buf;
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

/// a TOML basic string: "..." with backslash escapes
std::string quote(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {  // TOML: control characters escaped
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string format_node(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return quote(node.as_string()->get());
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
  return bare ? std::string(key) : quote(key);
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
        if (!find_spec(dotted)) fail(origin_, error_message("unknown key '", dotted, "'"));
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

  // typed reads: false (and `out` untouched) when absent; ConfigError on a wrong type or non-finite float
  bool read(const std::string& dotted, double& out) const {
    const toml::node* n = lookup(dotted, Kind::Float);
    if (!n) return false;
    if (n->is_integer()) {
      out = static_cast<double>(n->as_integer()->get());
    } else if (n->is_floating_point()) {
      out = n->as_floating_point()->get();
    } else {
      fail_key(dotted, format_node(*n), "must be a number");
    }
    if (!std::isfinite(out)) fail_key(dotted, format_node(*n), "must be finite");
    // no key has a meaning beyond this; larger values only overflow derived quantities (L, m g', dt)
    if (std::abs(out) > kMaxMagnitude) fail_key(dotted, format_node(*n), "magnitude must be <= 1e15");
    return true;
  }
  /// integers (int, long, std::int64_t): a TOML integer that fits the target type
  template <typename I, std::enable_if_t<std::is_integral_v<I> && !std::is_same_v<I, bool>, int> = 0>
  bool read(const std::string& dotted, I& out) const {
    const toml::node* n = lookup(dotted, Kind::Int);
    if (!n) return false;
    if (!n->is_integer()) fail_key(dotted, format_node(*n), "must be an integer");
    const std::int64_t v = n->as_integer()->get();
    if (v < static_cast<std::int64_t>(std::numeric_limits<I>::min()) ||
        (v > 0 && static_cast<std::uint64_t>(v) > static_cast<std::uint64_t>(std::numeric_limits<I>::max()))) {
      fail_key(dotted, format_node(*n), "out of range for its integer type");
    }
    out = static_cast<I>(v);
    return true;
  }
  bool read(const std::string& dotted, bool& out) const {
    const toml::node* n = lookup(dotted, Kind::Bool);
    if (!n) return false;
    if (!n->is_boolean()) fail_key(dotted, format_node(*n), "must be true or false");
    out = n->as_boolean()->get();
    return true;
  }
  bool read(const std::string& dotted, std::string& out) const {
    const toml::node* n = lookup(dotted, Kind::String);
    if (!n) return false;
    if (!n->is_string()) fail_key(dotted, format_node(*n), "must be a string");
    out = n->as_string()->get();
    if (out.size() > kMaxStringLength)  // PATH_MAX; show only the start of such a value
      fail_key(dotted, quote(out.substr(0, 40)) + error_message("... (", out.size(), " characters)"),
               "longer than 4096 characters");
    return true;
  }
  bool read(const std::string& dotted, std::vector<std::string>& out) const {
    const toml::node* n = lookup(dotted, Kind::StringArray);
    if (!n) return false;
    const toml::array* arr = n->as_array();
    if (!arr) fail_key(dotted, format_node(*n), "must be an array of strings");
    out.clear();
    for (const toml::node& e : *arr) {
      if (!e.is_string()) fail_key(dotted, format_node(*n), "must be an array of strings");
      out.push_back(e.as_string()->get());
    }
    return true;
  }

 private:
  const toml::node* lookup(const std::string& dotted, Kind kind) const {
    const KeySpec* spec = find_spec(dotted);
    if (!spec || spec->kind != kind) throw std::logic_error("config.cpp: schema mismatch for " + dotted);
    return find(dotted);
  }

  const toml::table& root_;
  const std::string& origin_;
};

// ---------------------------------------------------------------------------------------------------------
// range checks: each names the key and the offending value

class Checker {
 public:
  explicit Checker(const Reader& reader) : r_(reader) {}

  void require(bool ok, const std::string& dotted, double value, const std::string& reason) const {
    if (!ok) r_.fail_key(dotted, r_.shown(dotted, format_double(value)), reason);
  }
  void require(bool ok, const std::string& dotted, std::int64_t value, const std::string& reason) const {
    if (!ok) r_.fail_key(dotted, r_.shown(dotted, std::to_string(value)), reason);
  }
  void require(bool ok, const std::string& dotted, const std::string& value, const std::string& reason) const {
    if (!ok) r_.fail_key(dotted, r_.shown(dotted, quote(value)), reason);
  }

  void positive(const std::string& dotted, double v) const { require(v > 0, dotted, v, "must be > 0"); }
  void non_negative(const std::string& dotted, double v) const { require(v >= 0, dotted, v, "must be >= 0"); }
  void fraction(const std::string& dotted, double v) const {
    require(v > 0 && v < 1, dotted, v, "must be in (0, 1)");
  }
  /// `value` must be one of `choices`; returns its index
  std::size_t one_of(const std::string& dotted, const std::string& value,
                     const std::vector<std::string>& choices) const {
    const auto it = std::find(choices.begin(), choices.end(), value);
    if (it == choices.end()) {
      std::string list;
      for (const std::string& c : choices) list += (list.empty() ? "" : ", ") + c;
      require(false, dotted, value, "must be one of: " + list);
    }
    return static_cast<std::size_t>(it - choices.begin());
  }

 private:
  const Reader& r_;
};

/// implicit_terms names → TermMask (unknown or repeated names are errors)
TermMask parse_terms(const Reader& r, const std::string& dotted, const std::vector<std::string>& names) {
  TermMask mask = 0;
  for (const std::string& name : names) {
    const TermName* term = nullptr;
    for (const TermName& t : kTermNames)
      if (name == t.name) term = &t;
    if (!term) {
      std::string list;
      for (const TermName& t : kTermNames) list += (list.empty() ? "" : ", ") + std::string(t.name);
      r.fail_key(dotted, r.shown(dotted, ""), "unknown term " + quote(name) + " (known: " + list + ")");
    }
    if (mask & term->bit) r.fail_key(dotted, r.shown(dotted, ""), "term " + quote(name) + " listed twice");
    mask |= term->bit;
  }
  return mask;
}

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
  const Checker c(r);
  r.check_structure();

  SceneConfig cfg;
  PhysicsParams& p = cfg.physics;
  BedSpec& bed = cfg.bed;
  IntegratorSettings& in = cfg.integrator;
  NeighborSettings& nb = cfg.neighbor;
  RunSettings& run = cfg.run;
  std::string s;

  // [scene]
  r.read("scene.dim", p.dim);
  c.require(p.dim == 2 || p.dim == 3, "scene.dim", std::int64_t{p.dim}, "must be 2 or 3");
  r.read("scene.box_length", p.box_length);
  c.non_negative("scene.box_length", p.box_length);

  // [bed] (P0)
  r.read("bed.source", bed.source);
  c.require(!bed.source.empty(), "bed.source", bed.source, "must be \"lattice\" or the path of a state file");
  r.read("bed.n_grains", bed.n_grains);
  c.require(bed.n_grains >= 1, "bed.n_grains", std::int64_t{bed.n_grains}, "must be >= 1");
  std::int64_t seed = 0;
  if (r.read("bed.seed", seed)) {
    c.require(seed >= 0, "bed.seed", seed, "must be >= 0");
    bed.seed = static_cast<std::uint64_t>(seed);
  }
  r.read("bed.lattice_factor", bed.lattice_factor);
  c.require(bed.lattice_factor >= 1, "bed.lattice_factor", bed.lattice_factor,
            "must be >= 1 so that lattice sites do not overlap (l_c >= sigma_l)");
  r.read("bed.sites_x", bed.sites_x);
  c.require(bed.sites_x >= 0, "bed.sites_x", std::int64_t{bed.sites_x}, "must be >= 0 (0 = dimension default)");
  r.read("bed.velocity_noise", bed.velocity_noise);
  c.require(bed.velocity_noise >= 0, "bed.velocity_noise", bed.velocity_noise, "must be >= 0");

  // [grains]
  r.read("grains.size_ratio", p.grains.size_ratio);
  c.require(p.grains.size_ratio == 0 || p.grains.size_ratio >= 1, "grains.size_ratio", p.grains.size_ratio,
            "must be 0 (dimension default) or >= 1");
  r.read("grains.gravity", p.grains.gravity);
  c.non_negative("grains.gravity", p.grains.gravity);

  // [contact] (E8–E18)
  ContactParams& ct = p.contact;
  r.read("contact.stiffness", ct.stiffness);
  c.positive("contact.stiffness", ct.stiffness);
  r.read("contact.tangential_stiffness", ct.tangential_stiffness);
  c.positive("contact.tangential_stiffness", ct.tangential_stiffness);
  r.read("contact.restitution_coefficient", ct.restitution_coefficient);
  c.require(ct.restitution_coefficient > 0 && ct.restitution_coefficient <= 1, "contact.restitution_coefficient",
            ct.restitution_coefficient, "must be in (0, 1]");
  if (r.read("contact.restitution", s)) {
    ct.restitution = c.one_of("contact.restitution", s, {"paper", "exact"}) == 0 ? Restitution::Paper
                                                                                  : Restitution::Exact;
  }
  r.read("contact.friction", ct.friction);
  c.non_negative("contact.friction", ct.friction);
  r.read("contact.wall_friction", ct.wall_friction);  // any finite value; < 0 = same as friction
  if (r.read("contact.rolling_term", s)) {
    ct.rolling_term = c.one_of("contact.rolling_term", s, {"weighted", "mean"}) == 0 ? RollingTerm::Weighted
                                                                                      : RollingTerm::Mean;
  }
  r.read("contact.fixed_real_mass", ct.fixed_real_mass);

  // [fluid] (E20–E28)
  FluidParams& fl = p.fluid;
  r.read("fluid.viscosity", fl.viscosity);
  c.non_negative("fluid.viscosity", fl.viscosity);
  r.read("fluid.shields", fl.shields);
  c.non_negative("fluid.shields", fl.shields);
  r.read("fluid.flow_angle_deg", fl.flow_angle_deg);
  r.read("fluid.b", fl.b);
  c.positive("fluid.b", fl.b);
  r.read("fluid.phi_m_2d", fl.phi_m_2d);
  c.fraction("fluid.phi_m_2d", fl.phi_m_2d);
  r.read("fluid.phi_t_3d", fl.phi_t_3d);
  c.fraction("fluid.phi_t_3d", fl.phi_t_3d);
  r.read("fluid.phi_m_3d", fl.phi_m_3d);
  c.fraction("fluid.phi_m_3d", fl.phi_m_3d);
  r.read("fluid.clamp_3d", fl.clamp_3d);
  if (r.read("fluid.rotational_drag", s)) {
    static constexpr RotationalDrag kForms[] = {RotationalDrag::Auto, RotationalDrag::On, RotationalDrag::Off};
    fl.rotational_drag = kForms[c.one_of("fluid.rotational_drag", s, {"auto", "on", "off"})];
  }

  // [plate] (E17, P1)
  PlateParams& pl = p.plate;
  r.read("plate.vibrate", pl.vibrate);
  r.read("plate.amplitude", pl.amplitude);
  c.non_negative("plate.amplitude", pl.amplitude);
  r.read("plate.frequency", pl.frequency);
  c.positive("plate.frequency", pl.frequency);
  r.read("plate.duration", pl.duration);
  c.non_negative("plate.duration", pl.duration);
  r.read("plate.vibration_end", pl.vibration_end);
  c.non_negative("plate.vibration_end", pl.vibration_end);

  // [integrator]
  r.read("integrator.method", in.method);
  c.one_of("integrator.method", in.method, {"verlet", "verlet_continuous", "erk", "imex", "dirk"});
  r.read("integrator.dt", in.dt);
  c.non_negative("integrator.dt", in.dt);
  r.read("integrator.table", in.table);
  r.read("integrator.rtol", in.rtol);
  c.positive("integrator.rtol", in.rtol);
  r.read("integrator.atol_x", in.atol_x);
  c.positive("integrator.atol_x", in.atol_x);
  r.read("integrator.atol_v", in.atol_v);
  c.positive("integrator.atol_v", in.atol_v);
  r.read("integrator.atol_w", in.atol_w);
  c.positive("integrator.atol_w", in.atol_w);
  r.read("integrator.atol_xi", in.atol_xi);
  c.positive("integrator.atol_xi", in.atol_xi);
  r.read("integrator.h_init", in.h_init);
  c.non_negative("integrator.h_init", in.h_init);
  r.read("integrator.h_max", in.h_max);
  c.non_negative("integrator.h_max", in.h_max);
  r.read("integrator.max_steps", in.max_steps);
  c.require(in.max_steps >= 1, "integrator.max_steps", std::int64_t{in.max_steps}, "must be >= 1");
  r.read("integrator.fixed_step", in.fixed_step);
  r.read("integrator.root_events", in.root_events);
  r.read("integrator.linear_solver", in.linear_solver);
  c.one_of("integrator.linear_solver", in.linear_solver, {"klu", "klu_reduced", "spgmr"});
  r.read("integrator.lsetup_frequency", in.lsetup_frequency);
  c.require(in.lsetup_frequency >= 1, "integrator.lsetup_frequency", std::int64_t{in.lsetup_frequency}, "must be >= 1");
  std::vector<std::string> terms;
  if (r.read("integrator.implicit_terms", terms)) in.implicit_terms = parse_terms(r, "integrator.implicit_terms", terms);
  r.read("integrator.post_step_truncation", in.post_step_truncation);

  // [neighbor]
  r.read("neighbor.skin", nb.skin);
  c.positive("neighbor.skin", nb.skin);
  r.read("neighbor.rebuild_every", nb.rebuild_every);
  c.require(nb.rebuild_every >= 0, "neighbor.rebuild_every", std::int64_t{nb.rebuild_every},
            "must be >= 0 (0 = on displacement > 0.4 skin)");

  // [run]
  r.read("run.t_end", run.t_end);
  c.positive("run.t_end", run.t_end);
  r.read("run.stop_at_rest", run.stop_at_rest);
  r.read("run.stop_tolerance", run.stop_tolerance);
  c.positive("run.stop_tolerance", run.stop_tolerance);
  r.read("run.check_interval", run.check_interval);
  c.positive("run.check_interval", run.check_interval);
  r.read("run.output", run.output);
  c.require(!run.output.empty(), "run.output", run.output, "must not be empty");
  r.read("run.checkpoint_interval", run.checkpoint_interval);
  c.non_negative("run.checkpoint_interval", run.checkpoint_interval);
  r.read("run.progress_interval", run.progress_interval);
  c.non_negative("run.progress_interval", run.progress_interval);
  r.read("run.history_interval", run.history_interval);
  c.non_negative("run.history_interval", run.history_interval);
  r.read("run.overlap_warn", run.overlap_warn);
  c.positive("run.overlap_warn", run.overlap_warn);
  r.read("run.overlap_limit", run.overlap_limit);
  c.positive("run.overlap_limit", run.overlap_limit);

  // cross-key rules
  if (bed.source == "lattice") {
    c.require(bed.n_grains % 2 == 0, "bed.n_grains", std::int64_t{bed.n_grains},
              "must be even: half small, half large");
  }
  if (p.box_length > 0) {
    // minimum image (E19) needs every pair within cut-off σ_l + skin to be seen once: L > 2·(σ_l + skin)
    const double sigma_l = p.grains.ratio(p.dim);
    const double min_length = 2.0 * (sigma_l + nb.skin);
    c.require(p.box_length > min_length, "scene.box_length", p.box_length,
              error_message("must be 0 (derived from the lattice) or > 2*(sigma_l + neighbor.skin) = ",
                            format_double(min_length), " for the minimum image"));
  }
  if (fl.shields > 0) {
    c.require(fl.viscosity > 0, "fluid.shields", fl.shields,
              "flow needs viscosity > 0 (fluid.viscosity = " + format_double(fl.viscosity) + ")");
  }
  if (p.dim == 2) {
    c.require(fl.flow_angle_deg == 0 || fl.flow_angle_deg == 180, "fluid.flow_angle_deg", fl.flow_angle_deg,
              "must be 0 or 180 in 2D (E21)");
  }
  if (!(fl.phi_t_3d < fl.phi_m_3d)) {
    // blame the key the user wrote (phi_t_3d if both are given)
    if (r.find("fluid.phi_t_3d") || !r.find("fluid.phi_m_3d")) {
      c.require(false, "fluid.phi_t_3d", fl.phi_t_3d,
                "must be < fluid.phi_m_3d = " + format_double(fl.phi_m_3d) + " (E26)");
    }
    c.require(false, "fluid.phi_m_3d", fl.phi_m_3d,
              "must be > fluid.phi_t_3d = " + format_double(fl.phi_t_3d) + " (E26)");
  }

  // derived defaults
  if (pl.vibrate && pl.vibration_end == 0) pl.vibration_end = PlateParams::end_time(pl.duration, pl.frequency);
  cfg.text = text;
  return cfg;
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
    const KeySpec* spec = find_spec(key);
    if (is_value && spec && spec->kind == Kind::String && !parsed.get("v")->is_string()) is_value = false;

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
  for (const KeySpec& k : kSchema) keys.emplace_back(k.dotted);
  return keys;
}

std::string default_config_text() {
  return R"(# demark default scene (README quick start): a 2D bed of N = 800 grains built on the P0 lattice and left to
# settle under gravity in a fluid at rest (SPEC P2). Units: sigma_s = m_s = K = 1 (SPEC §1); time is
# sqrt(m_s/K), velocity sigma_s*sqrt(K/m_s). Every key is shown with its default; delete a line to keep the default.

[scene]
dim = 2                            # 2 (x-z plane) or 3
box_length = 0.0                   # periodic length L_x (= L_y in 3D) [sigma_s] (E19); 0 = sites_x * l_c (P0)

[bed]
source = "lattice"                 # "lattice" (SPEC P0) or the path of a state file to start from
n_grains = 800                     # N; even for a lattice: N/2 small + N/2 large (SPEC §1)
seed = 1                           # seed of the random species permutation (P0); identifies the bed
lattice_factor = 1.01              # l_c = lattice_factor * sigma_l (P0), >= 1 so sites do not overlap
sites_x = 0                        # lattice sites along x (and y in 3D); 0 = 200 (2D) or 13 (3D)
velocity_noise = 1e-3              # initial velocity components uniform in [-s, s] (seeded, P0); 0 = perfect columns

[grains]
size_ratio = 0.0                   # sigma_l/sigma_s; 0 = 1.4 (2D) or 1.2 (3D) (SPEC §1)
gravity = 1e-4                     # g' [sigma_s K/m_s]; weight m_i g' along -z (SPEC §1, T16)

[contact]
stiffness = 1.0                    # K, normal spring [K] (E8)
tangential_stiffness = 0.3333333333333333  # K_t = K/3, tangential spring [K] (E11)
restitution_coefficient = 0.05     # e_n in (0, 1], sets the dashpot gamma (E10)
restitution = "paper"              # "paper": gamma of E10 as printed (effective e ~ 5e-5); "exact": e = e_n (§7)
friction = 1.0                     # mu >= 0, grain-grain Coulomb coefficient (E11, E13)
wall_friction = -1.0               # mu_wall at the plate (E18); < 0 = same as friction
rolling_term = "weighted"          # E12 rotation term: "weighted" (a_i w_i + a_j w_j)/sigma_ij or "mean" (w_i + w_j)/2
fixed_real_mass = false            # fixed grains act with their true mass instead of infinite mass (§4)

[fluid]
viscosity = 0.1                    # nu [sigma_s^2/time]; drag B1 = 3 pi rho_f nu sigma (E3, E20); 0 = no drag
shields = 0.0                      # Theta; flow speed v_f0 from E28 (0 = fluid at rest); > 0 needs viscosity > 0
flow_angle_deg = 0.0               # alpha [deg], flow direction (E21); 2D: 0 (+x) or 180 (-x)
b = 9.0                            # exponent b of f(phi) (E25, E26)
phi_m_2d = 0.5                     # phi_m of f_2D (E25)
phi_t_3d = 0.38                    # phi_t of f_3D (E26), < phi_m_3d
phi_m_3d = 0.5                     # phi_m of f_3D (E26)
clamp_3d = true                    # clamp f_3D at 0 (E26)
rotational_drag = "auto"           # E20b torque -B3 w, B3 = B1 sigma^2/3: "auto" (on in 3D, off in 2D) | "on" | "off"

[plate]
vibrate = false                    # vibrate the bottom plate z_b = z0 sin(w_b t) (E17, P1); false = static plate
amplitude = 1.0                    # z0 [sigma_s] (E17)
frequency = 1.0                    # w_b [1/time] (E17)
duration = 1000.0                  # T_b [time] (P1)
vibration_end = 0.0                # stop time [time]; 0 = first (2k+1) pi/w_b >= T_b (P1: 319 pi for T_b = 1000)

[integrator]
method = "verlet"                  # verlet | verlet_continuous | erk | imex | dirk (SPEC §11)
dt = 0.0                           # fixed step [time]; 0 = t_c,ss/50 ~ 0.044 for Verlet (§11)
table = ""                         # ARKODE Butcher table name; "" = method default
rtol = 1e-6                        # ARKODE relative tolerance
atol_x = 1e-8                      # absolute tolerance of positions [sigma_s]
atol_v = 1e-10                     # absolute tolerance of velocities [velocity]
atol_w = 1e-10                     # absolute tolerance of spins [1/time]
atol_xi = 1e-8                     # absolute tolerance of tangential elongations [sigma_s]
h_init = 0.0                       # first ARKODE step [time]; 0 = ARKODE's estimate
h_max = 0.0                        # largest ARKODE step [time]; 0 = no limit
max_steps = 100000000              # steps per advance call
fixed_step = false                 # ARKODE fixed-step mode with step dt
root_events = false                # locate contact onset/release (delta = 0) by root finding
linear_solver = "klu"              # implicit solves: "klu" (sparse direct), "klu_reduced" (KLU on v | w only) or "spgmr" (Krylov)
lsetup_frequency = 1               # klu_reduced: steps between Newton-matrix refreshes (ARKStepSetLSetupFrequency)
implicit_terms = ["kinematics", "normal_spring", "normal_dashpot", "tangential", "drag_linear", "drag_rotational"]  # IMEX f_I (§11)
post_step_truncation = false       # ARKODE: apply E13a after each step (voids error control; default E13b)

[neighbor]
skin = 0.3                         # neighbour-list skin [sigma_s]; slots cover pairs within cut-off + skin
rebuild_every = 0                  # 0 = rebuild when a displacement exceeds 0.4 skin; n > 0 = every n steps

[run]
t_end = 1e6                        # time cap [time] (SPEC T_d = 1e7); the run ends earlier at rest
stop_at_rest = true                # stop once S(stop_tolerance) holds (§8.0)
stop_tolerance = 1e-10             # tol of S: |F|, |T|, |v|, |w| < tol for every mobile grain (§8.0)
check_interval = 10.0              # Delta t_chk between stopping tests [time] (§8.0)
output = "runs/default/bed.h5"     # final state file (HDF5)
checkpoint_interval = 600.0        # wall-clock seconds between checkpoints; 0 = never
progress_interval = 10.0           # wall-clock seconds between progress lines on stderr
history_interval = 0.0             # simulated time between rows of <output>.history.csv (rest report); 0 = none
overlap_warn = 0.1                 # warn when the largest overlap exceeds this [sigma_s] (§12.1)
overlap_limit = 0.5                # the rhs reports "recoverable" above this overlap [sigma_s]
)";
}

}  // namespace dem
