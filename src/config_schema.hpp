// config_schema.hpp — the key table: every config key once, with its kind, unit, allowed values, one-line
// documentation and the field of SceneConfig it sets (src/config_schema.cpp).
//
// Everything else about keys is generated from this table: parsing and range checks (config.cpp), the text
// of `demark default-config`, the key table of docs/config-keys.md (`demark keys`, compared by a test), and the
// /parameters group of state files. A key's default is the initial value of its field in config.hpp /
// params.hpp, read through the same accessor.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <variant>
#include <vector>

#include "config.hpp"

namespace dem {

/// A key's value as TOML sees it: float, integer, bool, string (also the names of enum choices), string list.
using KeyValue = std::variant<double, std::int64_t, bool, std::string, std::vector<std::string>>;

enum class KeyKind { Float, Int, Bool, String, Choice, StringList };

/// The allowed range of a number: lo ≤ v ≤ hi, each end open or closed, optionally also exactly 0.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
  bool zero_allowed = false;  ///< 0 is allowed besides [lo, hi] (a "0 = derived default" key)
  bool contains(double v) const;
  /// "> 0", ">= 1", "in (0, 1]", "2 or 3", "0 or >= 1"; "" if every finite value is allowed
  std::string text(bool unicode) const;
};

struct ConfigKey {
  const char* dotted;   ///< "table.key"
  KeyKind kind;
  const char* unit;     ///< units column of docs/config-keys.md ("–" for none)
  Range range;          ///< numbers only
  const char* note;     ///< allowed values beyond the range (cross-key rules), or ""
  const char* doc;      ///< one line: the symbol, its meaning, the SPEC/MODEL equation
  std::vector<std::string> choices;  ///< Choice: names in enum order; StringList: the allowed names
  bool non_empty = false;            ///< String: "" is not allowed
  std::function<KeyValue(const SceneConfig&)> get;
  /// store a value that passed the kind and range checks; throws std::invalid_argument(reason) if the
  /// value is still not allowed (an integer too large for its field, a repeated term name)
  std::function<void(SceneConfig&, const KeyValue&)> set;
};

/// The table, in the order of config.hpp / params.hpp (the order of default-config and /parameters).
const std::vector<ConfigKey>& config_schema();
/// The entry of a dotted key, or nullptr.
const ConfigKey* find_config_key(const std::string& dotted);

/// shortest decimal that reads back as x, always recognisably a float: "800.0", "0.0001", "1e-10"
std::string format_double(double x);
/// a TOML basic string with escapes
std::string toml_quote(const std::string& s);
/// a value as TOML text: 1e-10, 800, true, "verlet", ["a", "b"]
std::string toml_text(const KeyValue& value);

}  // namespace dem
